"""The package's relevance prompt and the parser of its structured (JSON) answer.

The same prompt produced the shipped table (answered offline, see docs/relevance.md) and is what
:mod:`loat_graph.affinity.llm_client` sends to an endpoint, so both sources answer one question.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence

from loat_graph.affinity.text import category_to_words

PROMPT_VERSION = 1

SYSTEM_PROMPT = (
    "You are a household-knowledge assistant for a robot that searches the rooms of a house "
    "(kitchens, living rooms, bedrooms, bathrooms) for objects. You answer only with JSON."
)

USER_PROMPT = (
    "The robot is looking for a {target_words} (category {target}).\n"
    "Which of the object types listed below help it find the {target_words}? Mark a type when, "
    "in most homes, a {target_words} is usually on, in or under an object of that type, or "
    "usually within about one metre of one. Do not mark a type only because it is in the same "
    "room.\n"
    "Object types (category name: words):\n{object_lines}\n"
    'Answer with one JSON object {{"relevant": [...]}} whose list holds the exact category '
    "names of the relevant types, taken from the list above and no others; the list may be empty."
)


def build_messages(target: str, objects: Sequence[str]) -> list[dict[str, str]]:
    """Chat messages asking which of ``objects`` are relevant to finding ``target``."""
    lines = "\n".join(f"- {o}: {category_to_words(o)}" for o in objects)
    user = USER_PROMPT.format(
        target=target, target_words=category_to_words(target), object_lines=lines
    )
    return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": user}]


class MalformedAnswerError(ValueError):
    """An answer that is not the JSON the prompt asks for."""


_FENCE = re.compile(r"^\s*```(?:json)?\s*(.*?)\s*```\s*$", re.DOTALL)


def parse_answer(text: str, target: str, objects: Sequence[str]) -> frozenset[str]:
    """The set of relevant types in an answer ``{"relevant": [names]}``.

    A Markdown code fence around the JSON is tolerated. Raises :class:`MalformedAnswerError`
    naming the target and quoting the answer when it is not such an object, when the list holds
    something other than strings, or names a type that was not asked about.
    """
    snippet = text if len(text) <= 200 else text[:200] + "..."
    m = _FENCE.match(text)
    body = m.group(1) if m else text
    try:
        doc = json.loads(body)
    except json.JSONDecodeError as exc:
        raise MalformedAnswerError(
            f"answer for target {target!r} is not JSON ({exc.msg}): {snippet!r}"
        ) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("relevant"), list):
        raise MalformedAnswerError(
            f'answer for target {target!r} is not an object {{"relevant": [...]}}: {snippet!r}'
        )
    names = doc["relevant"]
    if not all(isinstance(n, str) for n in names):
        raise MalformedAnswerError(
            f"answer for target {target!r}: 'relevant' must list category names: {snippet!r}"
        )
    asked = set(objects)
    unknown = sorted({n for n in names if n not in asked})
    if unknown:
        raise MalformedAnswerError(
            f"answer for target {target!r} names types that were not asked about: {unknown}"
        )
    return frozenset(names)
