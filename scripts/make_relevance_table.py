"""Turn the human-readable LLM answers into the versioned relevance table; optionally rebuild the
text-embedding cache.

    python scripts/make_relevance_table.py            # data/relevance/ithor-relevance-v1.json
    python scripts/make_relevance_table.py --embeddings [--model all-MiniLM-L6-v2]

The answers file (YAML: target -> list of relevant types) holds the answers of an LLM to the
package's prompt (loat_graph.affinity.prompt); see docs/relevance.md for how the shipped one was
produced. Every other type of the vocabulary is recorded as not relevant.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from loat_graph.affinity.prompt import PROMPT_VERSION, SYSTEM_PROMPT, USER_PROMPT
from loat_graph.affinity.relevance import RelevanceTable, TableRow, default_table_path
from loat_graph.affinity.text import DEFAULT_MODEL, build_embedding_cache
from loat_graph.paths import REPO_ROOT, data_dir
from loat_graph.scenes import check_category, vocabulary

ANSWERS = "answers-claude-2026-12-13.yaml"
PRODUCER = "Claude (Anthropic), the coding assistant, answering offline"
DATE = "2026-12-13"
METHOD = (
    "The coding assistant (Claude, a large language model by Anthropic) answered the package's "
    "prompt (system and user text below, PROMPT_VERSION {pv}) itself, offline, once per target "
    "category against all object types of the iTHOR vocabulary, from common-sense household "
    "knowledge, on {date}: no chat-completions endpoint is reachable from the development "
    "machine. The answers were written without consulting the scene data or the Prompter table "
    "(the references of scripts/relevance_report.py). The answers are kept in {answers}; this "
    "table was built from them by scripts/make_relevance_table.py. scripts/query_relevance.py "
    "regenerates or extends it with any OpenAI-compatible endpoint."
)


def build_table(answers_path: Path, objects: tuple[str, ...]) -> RelevanceTable:
    doc = yaml.safe_load(answers_path.read_text())
    if not isinstance(doc, dict):
        raise ValueError(f"{answers_path}: expected a mapping target -> list of relevant types")
    rows = {}
    for target, relevant in doc.items():
        check_category(target, objects)
        if not isinstance(relevant, list):
            raise ValueError(f"{answers_path}: {target}: expected a list, got {relevant!r}")
        for o in relevant:
            try:
                check_category(o, objects)
            except ValueError as exc:
                raise ValueError(f"{answers_path}: {target}: {exc}") from None
        rows[target] = TableRow(frozenset(relevant) - {target}, frozenset(), PRODUCER, DATE)
    try:
        answers_rel = str(answers_path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        answers_rel = str(answers_path)
    provenance = {
        "produced_by": PRODUCER,
        "date": DATE,
        "prompt_version": PROMPT_VERSION,
        "method": METHOD.format(pv=PROMPT_VERSION, date=DATE, answers=answers_rel),
        "answers_file": answers_rel,
        "system_prompt": SYSTEM_PROMPT,
        "user_prompt": USER_PROMPT,
        "self_relevance": "S(t, t) = 1 for every target (implicit, not listed)",
        "vocabulary": "the 117 object types of the committed iTHOR scene file",
    }
    return RelevanceTable(objects, rows, provenance)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--answers", type=Path, default=data_dir() / "relevance" / ANSWERS)
    ap.add_argument("--out", type=Path, default=default_table_path())
    ap.add_argument(
        "--embeddings",
        action="store_true",
        help="rebuild data/embeddings/<model>.npz instead (loads the model)",
    )
    ap.add_argument("--model", default=DEFAULT_MODEL)
    args = ap.parse_args(argv)
    if args.embeddings:
        print(build_embedding_cache(model_name=args.model))
        return 0
    table = build_table(args.answers, vocabulary())
    table.save(args.out)
    n = sum(len(r.relevant) for r in table.rows.values())
    print(
        f"{args.out}: {len(table.rows)} targets x {len(table.objects)} types, "
        f"{n} relevant pairs (+ S(t, t))"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
