"""Measure the relevance table (and the embedding fallback, as a baseline) and write
docs/relevance.md.

    python scripts/relevance_report.py --json relevance_report.json

(a) against co-location in the training scenes (parent receptacle or within --radius metres);
(b) against Prompter's GPT receptacle scores in ../shared (skipped when ../shared is absent).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from loat_graph.affinity.quality import (
    PrecisionRecall,
    colocated_types,
    load_prompter,
    precision_recall,
    prompter_agreement,
    relevant_sets,
)
from loat_graph.affinity.relevance import EmbeddingFallback, RelevanceTable, default_table_path
from loat_graph.affinity.text import DEFAULT_MODEL, CachedEncoder
from loat_graph.io import atomic_write_json, atomic_write_text
from loat_graph.paths import REPO_ROOT, shared_dir
from loat_graph.scenes import load_scenes, vocabulary
from loat_graph.suites import load_suite

PROMPTER_CSV = Path("data/prompter-gpt-collocation/mlmscore_gpt.csv")


def budget_matched(
    fb: EmbeddingFallback, targets: list[str], objects: list[str], n: int
) -> dict[str, set[str]]:
    """The fallback's n most similar (target, object) pairs: its answer at the table's size."""
    pairs = []
    for t in targets:
        sim = fb.similarity(t, objects)
        pairs += [(float(s), t, o) for s, o in zip(sim, objects, strict=True) if o != t]
    pairs.sort(key=lambda p: (-p[0], p[1], p[2]))
    out: dict[str, set[str]] = {t: set() for t in targets}
    for _, t, o in pairs[:n]:
        out[t].add(o)
    return out


def _f(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _pr_row(name: str, pr: PrecisionRecall) -> str:
    return (
        f"| {name} | {_f(pr.precision)} | {_f(pr.recall)} | {_f(pr.f1)} | {pr.n_predicted} "
        f"| {pr.n_true} | {pr.n_pairs} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, required=True, help="write the figures here")
    ap.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "relevance.md")
    ap.add_argument("--table", type=Path, default=default_table_path())
    ap.add_argument("--radius", type=float, default=1.0)
    ap.add_argument("--threshold", type=float, default=0.5, help="embedding fallback threshold")
    ap.add_argument("--model", default=DEFAULT_MODEL)
    ap.add_argument("--k", type=int, default=3, help="Prompter receptacles per object")
    args = ap.parse_args(argv)

    table = RelevanceTable.load(args.table)
    vocab = list(vocabulary())
    fb = EmbeddingFallback(CachedEncoder(args.model), args.threshold)
    scenes = load_scenes(split="train")
    present = sorted({o.type for s in scenes for o in s.objects})
    targets = [t for t in table.targets if t in present]
    truth = colocated_types(scenes, args.radius, point=True)
    truth_box = colocated_types(scenes, args.radius, point=False)

    tab_sets = relevant_sets(table, targets, present)
    fb_sets = relevant_sets(fb, targets, present)
    n_tab = sum(len(v) for v in tab_sets.values())
    fb_matched = budget_matched(fb, targets, present, n_tab)
    a = {
        "table": precision_recall(tab_sets, truth, targets, present),
        "fallback": precision_recall(fb_sets, truth, targets, present),
        "fallback_matched": precision_recall(fb_matched, truth, targets, present),
        "table_box": precision_recall(tab_sets, truth_box, targets, present),
        "fallback_box": precision_recall(fb_sets, truth_box, targets, present),
    }
    base_rate = a["table"].n_true / a["table"].n_pairs
    suites = {}
    for name in ("hoz22", "small"):
        st = [t for t in load_suite(name).targets if t in targets]
        suites[name] = {
            "table": precision_recall(tab_sets, truth, st, present),
            "fallback": precision_recall(fb_sets, truth, st, present),
        }

    b = None
    shared = shared_dir()
    if shared is not None and (shared / PROMPTER_CSV).exists():
        prompter = load_prompter(shared / PROMPTER_CSV)
        b = {
            "table": prompter_agreement(
                relevant_sets(table, list(table.targets), vocab), prompter, vocab, args.k
            ),
            "fallback": prompter_agreement(
                relevant_sets(fb, vocab, vocab), prompter, vocab, args.k
            ),
        }

    sweep = []
    for tau in (0.2, 0.3, 0.4, 0.5, 0.6):
        fb_t = EmbeddingFallback(fb.encoder, tau)
        row = {
            "threshold": tau,
            "cooccurrence": asdict(
                precision_recall(relevant_sets(fb_t, targets, present), truth, targets, present)
            ),
        }
        if b is not None:
            row["agreement_prompter"] = prompter_agreement(
                relevant_sets(fb_t, vocab, vocab), prompter, vocab, args.k
            ).f1_at_k
        sweep.append(row)
    everything = precision_recall({t: set(present) for t in targets}, truth, targets, present)
    beats_a = (
        a["table"].precision > a["fallback"].precision
        and a["table"].recall > a["fallback"].recall
        and a["table"].precision > a["fallback_matched"].precision
    )
    beats_b = None if b is None else b["table"].f1_at_k > b["fallback"].f1_at_k
    figures = {
        "table": str(args.table.name),
        "model": args.model,
        "fallback_threshold": args.threshold,
        "radius_m": args.radius,
        "n_train_scenes": len(scenes),
        "n_targets": len(targets),
        "n_object_types": len(present),
        "precision_cooccurrence": a["table"].precision,
        "recall_cooccurrence": a["table"].recall,
        "f1_cooccurrence": a["table"].f1,
        "cooccurrence_base_rate": base_rate,
        "fallback_precision_cooccurrence": a["fallback"].precision,
        "fallback_recall_cooccurrence": a["fallback"].recall,
        "fallback_matched_precision_cooccurrence": a["fallback_matched"].precision,
        "fallback_matched_recall_cooccurrence": a["fallback_matched"].recall,
        "agreement_prompter": None if b is None else b["table"].f1_at_k,
        "fallback_agreement_prompter": None if b is None else b["fallback"].f1_at_k,
        "table_beats_fallback_cooccurrence": beats_a,
        "table_beats_fallback_prompter": beats_b,
        "cooccurrence": {k: asdict(v) for k, v in a.items()},
        "suites": {s: {k: asdict(v) for k, v in d.items()} for s, d in suites.items()},
        "prompter": None if b is None else {k: asdict(v) for k, v in b.items()},
        "fallback_threshold_sweep": sweep,
        "everything_relevant": asdict(everything),
    }
    atomic_write_json(args.json, figures)
    atomic_write_text(args.out, render(table, figures, a, suites, b, args))
    print(
        f"wrote {args.out} and {args.json}: P={a['table'].precision:.3f} "
        f"R={a['table'].recall:.3f} agreement={_f(figures['agreement_prompter'])}"
    )
    return 0


def render(
    table: RelevanceTable,
    fig: dict,
    a: dict,
    suites: dict,
    b: dict | None,
    args: argparse.Namespace,
) -> str:
    prov = table.provenance
    n_rel = sum(len(r.relevant) for r in table.rows.values())
    sizes = [len(r.relevant) for r in table.rows.values()]
    L = [
        "# The LLM relevance table and how good it is",
        "",
        "<!-- Generated by scripts/relevance_report.py; edit that script, not this file. -->",
        "",
        "## What it is",
        f"`data/relevance/{args.table.name}` (format `loat_graph.relevance`, version 1) gives the "
        "binary relevance S(o, t) of every iTHOR object type o to a target category t, the input "
        "of LOAT's generalized affinities (eq. 3). It has "
        f"{len(table.rows)} target rows (the whole vocabulary, so both suites, `hoz22` and "
        f"`small`, are covered) x {len(table.objects)} object types, {n_rel} relevant pairs "
        f"(median {int(np.median(sizes))} per target, {min(sizes)} to {max(sizes)}), plus "
        "S(t, t) = 1.",
        "",
        "## File format",
        'JSON: `format` (`"loat_graph.relevance"`), `version` (1; a table of another version '
        "is refused with an error saying how to regenerate it), `provenance` (producer, date, "
        "prompt text and version, method, and one `runs` entry per `scripts/query_relevance.py` "
        "run), `objects` (the column types) and `targets`: target -> `{relevant: [...], "
        "missing: [...], answered_by, date}`. A pair is covered when the target has a row and the "
        "object is a column not in `missing`; covered pairs not in `relevant` are S = 0. "
        "`RelevanceTable.relevance` raises on an uncovered pair; `TableWithFallback` uses the "
        "embedding fallback there.",
        "",
        "## How it was made (provenance)",
        f"Produced on {prov.get('date', '?')} by the coding assistant (Claude, a large language "
        "model by Anthropic) answering the package's own prompt offline, since no chat-completions "
        "endpoint is reachable from the development machine. This follows the paper's approach "
        '("GPT-4 is introduced to store semantic scores") with a different LLM. The assistant '
        "answered, for each target category, which of the 117 object types a target of that "
        "category is usually on, in, under or within about a metre of, from common-sense household "
        "knowledge, without consulting the scene data or the Prompter table (the two references "
        f"measured below). The answers are kept, readable, in `{prov.get('answers_file', '?')}`; "
        "`scripts/make_relevance_table.py` turns them into the table. The prompt text (also stored "
        "in the table's `provenance`; a Python format template, `{{`/`}}` are literal braces, "
        "`object_lines` lists `- Name: words` per type):",
        "",
        "```text",
        "[system] " + str(prov.get("system_prompt", "")),
        "[user] " + str(prov.get("user_prompt", "")),
        "```",
        "",
        "To regenerate or extend the table with any OpenAI-compatible endpoint (the answers are "
        "parsed strictly and written atomically after each batch; a rerun resumes):",
        "",
        "```bash",
        "export OPENAI_API_KEY=...   # the variable's name is --api-key-env",
        "python scripts/query_relevance.py --base-url https://api.openai.com/v1 --model gpt-4o \\",
        "    --table data/relevance/my-table.json --targets hoz22 small",
        "```",
        "",
        "Pairs a table does not cover fall back to embedding similarity "
        f"(cosine >= {args.threshold} between `{args.model}` embeddings of the category words), "
        "with one logged warning per pair (`TableWithFallback`).",
        "",
        "## (a) Against co-location in the training scenes",
        f"Reference: on the {fig['n_train_scenes']} training scenes, a target t and an object type "
        "o != t are co-located when some instance of t has an o as parent receptacle or lies "
        f"within {args.radius} m of an o (from the centre of t's bounding box to o's bounding "
        f"box). Pairs: the {fig['n_targets']} table targets present in training scenes x the "
        f"{fig['n_object_types']} "
        "types present there, t != o; micro-averaged. "
        f"{fig['cooccurrence_base_rate']:.1%} of the pairs are co-located (the precision of "
        "marking everything relevant): the reference is a union over "
        f"{fig['n_train_scenes']} scenes of everything "
        'within a metre, much looser than the prompt\'s "usually", so recall is low for any '
        "selective source and precision is the figure that tells sources apart.",
        "",
        "| source | precision | recall | F1 | predicted | co-located | pairs |",
        "|---|---|---|---|---|---|---|",
        _pr_row("LLM table", a["table"]),
        _pr_row(f"embedding fallback (cos >= {args.threshold})", a["fallback"]),
        _pr_row("embedding fallback, as many pairs as the table", a["fallback_matched"]),
        _pr_row("LLM table (box-to-box distance)", a["table_box"]),
        _pr_row(f"embedding fallback (box-to-box, cos >= {args.threshold})", a["fallback_box"]),
        "",
        "By suite (centre-to-box reference):",
        "",
        "| suite | table precision | table recall | fallback precision | fallback recall |",
        "|---|---|---|---|---|",
    ]
    for s, d in suites.items():
        L.append(
            f"| {s} | {_f(d['table'].precision)} | {_f(d['table'].recall)} | "
            f"{_f(d['fallback'].precision)} | {_f(d['fallback'].recall)} |"
        )
    L += ["", "## (b) Agreement with Prompter's GPT collocation scores"]
    if b is None:
        L.append("Skipped: ../shared/data/prompter-gpt-collocation is not present.")
    else:
        t, f = b["table"], b["fallback"]
        L += [
            "Reference: Prompter's `mlmscore_gpt.csv` (GPT log-likelihood that an object is found "
            "at a receptacle; ../shared/data/prompter-gpt-collocation). For each of the "
            f"{t.n_objects} objects both cover, Prompter's top {t.k} of its {t.n_receptacles} "
            "receptacle types in the iTHOR vocabulary (the object itself excluded) against the "
            "receptacles the source marks relevant: F1 of the two sets (`agreement_prompter`), "
            "whether Prompter's top-1 is marked relevant, and the ROC AUC of Prompter's scores "
            "against the source's labels; averaged over objects.",
            "",
            f"| source | F1@{t.k} (agreement) | top-1 hit | AUC |",
            "|---|---|---|---|",
            f"| LLM table | {_f(t.f1_at_k)} | {_f(t.top1_hit)} | {_f(t.auc)} |",
            f"| embedding fallback (cos >= {args.threshold}) | {_f(f.f1_at_k)} | "
            f"{_f(f.top1_hit)} | {_f(f.auc)} |",
        ]
    L += [
        "",
        "## The embedding fallback at other thresholds",
        "The fallback's threshold was fixed at 0.5 before any measurement. For honesty, here is "
        "how it does at others (a threshold picked on these figures would be tuned on the "
        "evaluation data). Because "
        f"{fig['cooccurrence_base_rate']:.1%} of all pairs are co-located, F1 on (a) rewards marking "
        "many pairs: marking every pair relevant gets "
        f"P {_f(fig['everything_relevant']['precision'])}, R 1.000, "
        f"F1 {_f(fig['everything_relevant']['f1'])}, more than the table's F1; precision at a "
        "given number of pairs is the fair comparison.",
        "",
        "| threshold | (a) precision | (a) recall | (a) F1 | predicted | (b) F1@k |",
        "|---|---|---|---|---|---|",
        *[
            f"| {r['threshold']} | {_f(r['cooccurrence']['precision'])} | "
            f"{_f(r['cooccurrence']['recall'])} | {_f(r['cooccurrence']['f1'])} | "
            f"{r['cooccurrence']['n_predicted']} | {_f(r.get('agreement_prompter'))} |"
            for r in fig["fallback_threshold_sweep"]
        ],
        "",
        "## Verdict",
        f"- (a): the table {'beats' if fig['table_beats_fallback_cooccurrence'] else 'does NOT beat'}"
        " the embedding fallback (higher precision and recall than the fallback at its threshold, "
        "and higher precision than the fallback given as many pairs as the table).",
        "- (b): "
        + (
            "skipped."
            if b is None
            else f"the table {'beats' if fig['table_beats_fallback_prompter'] else 'does NOT beat'}"
            " the embedding fallback on agreement with Prompter (F1 of the top receptacles"
            " and top-1 hit; the AUC, which only ranks Prompter's scores within each "
            "source's own labels and skips objects the source marks nothing for, is "
            "about the same for both)."
        ),
        "",
        "Regenerate: `python scripts/relevance_report.py --json relevance_report.json`.",
        "",
    ]
    return "\n".join(L)


if __name__ == "__main__":
    sys.exit(main())
