"""A client for any OpenAI-compatible chat-completions endpoint that answers the package's
relevance prompt and writes the answers into the relevance table, atomically after each batch.

Only the standard library is used (``urllib``). The API key is read from the environment
variable named in the settings at request time; it is never stored, logged or put in an error.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from loat_graph.affinity.prompt import (
    PROMPT_VERSION,
    SYSTEM_PROMPT,
    USER_PROMPT,
    MalformedAnswerError,
    build_messages,
    parse_answer,
)
from loat_graph.affinity.relevance import RelevanceTable

log = logging.getLogger(__name__)


class EndpointError(RuntimeError):
    """The endpoint could not be reached or kept failing after all retries."""


@dataclass(frozen=True)
class EndpointSettings:
    """Where and how to ask.

    Args:
        base_url (str): e.g. ``"https://api.openai.com/v1"``; ``/chat/completions`` is appended.
        model (str): the model name the endpoint knows.
        api_key_env (str, optional): name of the environment variable holding the key;
            ``None`` sends no key (local servers). (default: ``"OPENAI_API_KEY"``)
        timeout_s (float): per-request timeout. (default: ``60``)
        max_retries (int): retries after the first try, on timeouts, connection errors, HTTP 429
            and 5xx and malformed answers. (default: ``4``)
        backoff_s (float): first wait; doubled after each failure. (default: ``1``)
        backoff_max_s (float): longest wait. (default: ``30``)
        temperature (float): sampling temperature. (default: ``0``)
        json_mode (bool): send ``response_format={"type": "json_object"}``. (default: ``True``)
    """

    base_url: str
    model: str
    api_key_env: str | None = "OPENAI_API_KEY"
    timeout_s: float = 60.0
    max_retries: int = 4
    backoff_s: float = 1.0
    backoff_max_s: float = 30.0
    temperature: float = 0.0
    json_mode: bool = True

    @property
    def url(self) -> str:
        return self.base_url.rstrip("/") + "/chat/completions"


class ChatCompletionsClient:
    """Sends chat requests with timeouts and exponential backoff.

    Args:
        settings (EndpointSettings): endpoint, model, key variable, retry policy.
        sleep (callable): waits between retries (tests pass a recorder). (default: ``time.sleep``)
    """

    def __init__(
        self, settings: EndpointSettings, sleep: Callable[[float], None] = time.sleep
    ) -> None:
        if settings.max_retries < 0 or settings.timeout_s <= 0:
            raise ValueError(
                f"EndpointSettings: max_retries ({settings.max_retries}) must be >= 0 "
                f"and timeout_s ({settings.timeout_s}) > 0"
            )
        self.settings = settings
        self._sleep = sleep

    def _key(self) -> str | None:
        env = self.settings.api_key_env
        if env is None:
            return None
        key = os.environ.get(env)
        if not key:
            raise EndpointError(
                f"the environment variable {env} that should hold the API key for "
                f"{self.settings.base_url} is not set; export it, or set "
                "api_key_env=None for an endpoint without a key"
            )
        return key

    def _scrub(self, text: str, key: str | None) -> str:
        return text.replace(key, "***") if key else text

    def _post(self, body: dict[str, Any], key: str | None) -> dict[str, Any]:
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if key:
            headers["Authorization"] = f"Bearer {key}"
        req = urllib.request.Request(
            self.settings.url, data=json.dumps(body).encode(), headers=headers, method="POST"
        )
        with urllib.request.urlopen(req, timeout=self.settings.timeout_s) as resp:
            raw = resp.read()
        try:
            doc = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise MalformedAnswerError(
                f"{self.settings.url} answered non-JSON: {raw[:200]!r}"
            ) from exc
        if not isinstance(doc, dict):
            raise MalformedAnswerError(
                f"{self.settings.url} answered {type(doc).__name__}, not a chat-completions object"
            )
        return doc

    def _with_retries(self, what: str, call: Callable[[], Any]) -> Any:
        s = self.settings
        key = None
        for attempt in range(s.max_retries + 1):
            try:
                key = self._key()
                return call()
            except urllib.error.HTTPError as exc:
                retry = exc.code == 429 or exc.code >= 500
                detail = self._scrub(exc.read()[:300].decode("utf-8", "replace"), key)
                err = f"HTTP {exc.code} from {s.url}: {detail}"
                if not retry:
                    raise EndpointError(
                        f"{what}: {err} (not retried; check the model name, the "
                        f"key in {s.api_key_env} and the base URL)"
                    ) from None
            except (urllib.error.URLError, TimeoutError, ConnectionError) as exc:
                err = self._scrub(f"{type(exc).__name__} from {s.url}: {exc}", key)
            except MalformedAnswerError as exc:
                if attempt == s.max_retries:
                    raise MalformedAnswerError(
                        f"{what}: still malformed after {attempt + 1} tries: {exc}"
                    ) from None
                err = str(exc)
            if attempt == s.max_retries:
                raise EndpointError(
                    f"{what}: giving up after {attempt + 1} tries; last error: {err}"
                )
            wait = min(s.backoff_max_s, s.backoff_s * 2**attempt)
            log.warning(
                "%s: try %d/%d failed (%s); retrying in %.1f s",
                what,
                attempt + 1,
                s.max_retries + 1,
                err,
                wait,
            )
            self._sleep(wait)
        raise AssertionError("unreachable")

    def _body(self, messages: list[dict[str, str]]) -> dict[str, Any]:
        body: dict[str, Any] = {
            "model": self.settings.model,
            "messages": messages,
            "temperature": self.settings.temperature,
        }
        if self.settings.json_mode:
            body["response_format"] = {"type": "json_object"}
        return body

    def complete(self, messages: list[dict[str, str]]) -> str:
        """The content of the first choice of one chat completion (with retries)."""
        body = self._body(messages)

        def call() -> str:
            return _content(self._post(body, self._key()), self.settings.url)

        return self._with_retries(f"chat completion ({self.settings.model})", call)

    def ask_relevance(self, target: str, objects: Sequence[str]) -> frozenset[str]:
        """Which of ``objects`` the model marks relevant to ``target``; a malformed answer is
        asked again (it counts as a failed try) and raises once the retries are spent."""
        body = self._body(build_messages(target, objects))

        def call() -> frozenset[str]:
            text = _content(self._post(body, self._key()), self.settings.url)
            return parse_answer(text, target, objects)

        return self._with_retries(f"relevance of {target!r} ({self.settings.model})", call)


def _content(doc: dict[str, Any], url: str) -> str:
    try:
        content = doc["choices"][0]["message"]["content"]
    except (KeyError, IndexError, TypeError):
        raise MalformedAnswerError(
            f"{url}: answer has no choices[0].message.content: {json.dumps(doc)[:200]}"
        ) from None
    if not isinstance(content, str):
        raise MalformedAnswerError(f"{url}: choices[0].message.content is not text")
    return content


def fill_table(
    client: ChatCompletionsClient,
    path: str | Path,
    targets: Sequence[str],
    objects: Sequence[str],
    overwrite: bool = False,
    batch_size: int | None = None,
    today: str | None = None,
) -> RelevanceTable:
    """Ask the endpoint for every (target, object) pair the table at ``path`` lacks.

    A missing file starts a new table. Each target is asked about its uncovered objects (all of
    ``objects`` with ``overwrite``) in batches of ``batch_size`` (default: all at once); the table
    is written atomically after every batch, so an interrupted or failed run leaves the last
    complete table, and a rerun continues where it stopped.
    """
    path = Path(path)
    s = client.settings
    today = today or _dt.date.today().isoformat()
    if path.exists():
        table = RelevanceTable.load(path)
    else:
        table = RelevanceTable(
            (),
            {},
            {
                "produced_by": f"{s.model} via {s.base_url}",
                "date": today,
                "prompt_version": PROMPT_VERSION,
                "system_prompt": SYSTEM_PROMPT,
                "user_prompt": USER_PROMPT,
                "method": "scripts/query_relevance.py: one chat completion per target and batch of "
                "object types, JSON answers parsed by loat_graph.affinity.prompt",
                "self_relevance": "S(t, t) = 1 for every target (implicit, not listed)",
            },
            path,
        )
    prov = dict(table.provenance)
    prov["runs"] = [
        *prov.get("runs", []),
        {
            "date": today,
            "model": s.model,
            "base_url": s.base_url,
            "prompt_version": PROMPT_VERSION,
            "targets": list(targets),
        },
    ]
    table = RelevanceTable(table.objects, table.rows, prov, path)
    by = f"{s.model} via {s.base_url}"
    for target in targets:
        todo = [o for o in objects if o != target and (overwrite or not table.covers(target, o))]
        if not todo and target in table.rows:
            continue
        step = batch_size or len(todo) or 1
        batches = [todo[k : k + step] for k in range(0, len(todo), step)] or [[]]
        for i, batch in enumerate(batches):
            relevant = client.ask_relevance(target, batch) if batch else frozenset()
            table = table.with_row(target, relevant, batch, by, today)
            table.save(path)
            log.info(
                "relevance: %s: %d/%d relevant (batch %d/%d), written to %s",
                target,
                len(relevant),
                len(batch),
                i + 1,
                len(batches),
                path,
            )
    return table
