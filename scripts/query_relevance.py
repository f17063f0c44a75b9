"""Regenerate or extend a relevance table by asking an OpenAI-compatible chat-completions endpoint
the package's prompt (loat_graph.affinity.prompt).

    export OPENAI_API_KEY=...
    python scripts/query_relevance.py --base-url https://api.openai.com/v1 --model gpt-4o \\
        --table data/relevance/my-table.json --targets hoz22 small

Only the pairs the table lacks are asked (``--overwrite`` asks all again). The table is written
atomically after each batch, so an interrupted run leaves a valid table and a rerun resumes.
The key is read from the variable named by --api-key-env and never printed; it is sent to the
--base-url host only (redirects elsewhere are refused). --timeout bounds each whole request.
An endpoint that keeps failing ends the run with one line naming it on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from loat_graph.affinity.llm_client import (
    ChatCompletionsClient,
    EndpointError,
    EndpointSettings,
    fill_table,
)
from loat_graph.affinity.prompt import MalformedAnswerError
from loat_graph.affinity.relevance import default_table_path
from loat_graph.scenes import check_category, vocabulary
from loat_graph.suites import load_suite, suite_dir


def expand_targets(items: list[str], known: tuple[str, ...]) -> list[str]:
    """Suite names (``hoz22``, ``small``), ``vocabulary``, or category names, in order."""
    suites = {p.stem for p in suite_dir().glob("*.yaml")}
    out: list[str] = []
    for item in items:
        if item == "vocabulary":
            out += known
        elif item in suites or item.endswith((".yaml", ".yml")):
            out += load_suite(item).targets
        else:
            out.append(check_category(item, known))
    return list(dict.fromkeys(out))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base-url", required=True, help="e.g. https://api.openai.com/v1")
    ap.add_argument("--model", required=True)
    ap.add_argument(
        "--api-key-env",
        default="OPENAI_API_KEY",
        help="name of the environment variable holding the key ('' for none)",
    )
    ap.add_argument("--table", type=Path, default=default_table_path())
    ap.add_argument(
        "--targets",
        nargs="+",
        default=["hoz22", "small"],
        help="suite names, 'vocabulary' or category names",
    )
    ap.add_argument(
        "--objects",
        nargs="*",
        default=None,
        help="object types to ask about (default: the whole vocabulary)",
    )
    ap.add_argument("--overwrite", action="store_true", help="ask again for covered pairs")
    ap.add_argument("--batch-size", type=int, default=None, help="object types per request")
    ap.add_argument(
        "--timeout", type=float, default=60.0, help="seconds for each whole request (each try)"
    )
    ap.add_argument("--retries", type=int, default=4)
    ap.add_argument("--backoff", type=float, default=1.0)
    ap.add_argument(
        "--no-json-mode",
        action="store_true",
        help="do not send response_format (for endpoints that reject it)",
    )
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")

    known = vocabulary()
    objects = [check_category(o, known) for o in args.objects] if args.objects else list(known)
    targets = expand_targets(args.targets, known)
    settings = EndpointSettings(
        base_url=args.base_url,
        model=args.model,
        api_key_env=args.api_key_env or None,
        timeout_s=args.timeout,
        max_retries=args.retries,
        backoff_s=args.backoff,
        json_mode=not args.no_json_mode,
    )
    try:
        table = fill_table(
            ChatCompletionsClient(settings),
            args.table,
            targets,
            objects,
            overwrite=args.overwrite,
            batch_size=args.batch_size,
        )
    except (EndpointError, MalformedAnswerError) as exc:
        # one line naming the endpoint (never the key); the table keeps every finished batch
        print(f"query_relevance.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.table}: {len(table.rows)} targets x {len(table.objects)} object types")
    return 0


if __name__ == "__main__":
    sys.exit(main())
