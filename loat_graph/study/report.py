"""docs/results.md and its learning-curve figure, from the study's results.json document."""

from __future__ import annotations

from pathlib import Path

from loat_graph.io import atomic_write_text
from loat_graph.study.methods import ORDER

LABELS = {
    "random": "random actions",
    "random_zone": "random zone",
    "nearest_unvisited": "nearest unvisited zone",
    "llm_greedy": "LLM-greedy zone (no learning)",
    "llm_greedy_weighted": "LLM-greedy zone, weighted score (no learning)",
    "potential": "supervised potential (PONI-style, no RL)",
    "potential_lookahead": "supervised potential + expected-cost lookahead",
    "potential_pose": "supervised potential, pose-model belief (no RL)",
    "potential_searched": "pose-model belief updated on search (no RL)",
    "savn": "SAVN low-level (non-adaptive)",
    "hoz_lowlevel": "HOZ low-level (sub-goal zone)",
    "hoz": "HOZ zone policy (no affinity)",
    "hoz_ea": "HOZ + E.A.",
    "hoz_ga": "HOZ + G.A.",
    "loat": "HOZ + LOAT (two stages)",
    "oracle_zone": "oracle zone (privileged)",
    "oracle": "shortest-path oracle",
}


def _cell(b: dict, key: str, sd: bool = True) -> str:
    """``mean [ci]`` in %, ``±`` the per-seed standard deviation after it when ``sd`` and there
    are several seeds."""
    if not b or not b.get("n"):
        return "-"
    ci = b.get(f"{key}_ci")
    seed_sd = b.get(f"{key}_seed_sd", 0.0)
    seeds = b.get("seeds", 1)
    return (
        f"{100 * b[key]:.1f}"
        + (f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]" if ci else "")
        + (f" ±{100 * seed_sd:.1f}" if sd and seeds > 1 else "")
    )


def _table(columns: list[str], rows: list[list[object]]) -> str:
    """A Markdown table: the header, its rule, a line per row (cells as given)."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(map(str, row)) + " |" for row in rows]
    return "\n".join(lines)


def _methods(summary: dict) -> list[str]:
    return [m for m in ORDER if m in summary] + sorted(set(summary) - set(ORDER))


def _n_sr_spl(b: dict) -> list[object]:
    return [b["n"], _cell(b, "sr"), _cell(b, "spl")]


def _suite_table(summary: dict, suite: str) -> str:
    rows = [
        [
            LABELS.get(m, m),
            *_n_sr_spl(summary[m][suite]["all"]),
            *_n_sr_spl(summary[m][suite]["long"]),
        ]
        for m in _methods(summary)
    ]
    return _table(["method", "n", "SR", "SPL", "n (L>=5)", "SR (L>=5)", "SPL (L>=5)"], rows)


def _headline(summary: dict) -> str:
    cols = [(key, group) for key in ("spl", "sr") for group in ("seen", "unseen")]
    rows = [
        [LABELS.get(m, m)]
        + [_cell(summary[m]["small"]["per_seen"][group]["long"], key) for key, group in cols]
        for m in _methods(summary)
    ]
    return _table(["method"] + [f"{key.upper()} {group} (L>=5)" for key, group in cols], rows)


def _rooms(summary: dict, suite: str) -> str:
    rooms = sorted(next(iter(summary.values()))[suite]["per_room"])
    rows = []
    for m in _methods(summary):
        pr = summary[m][suite]["per_room"]
        rows.append([LABELS.get(m, m)] + [_cell(pr[r]["long"], "spl") for r in rooms])
    return _table(["method"] + [f"{r} SPL (L>=5)" for r in rooms], rows)


def _diffs(diffs: dict) -> str:
    rows = []
    for name, by_suite in diffs.items():
        for suite, blocks in by_suite.items():
            for subset, b in blocks.items():
                sr = (
                    f"{100 * b['sr']:+.1f} [{100 * b['sr_ci'][0]:+.1f}, {100 * b['sr_ci'][1]:+.1f}]"
                )
                spl = (
                    f"{100 * b['spl']:+.1f} [{100 * b['spl_ci'][0]:+.1f}, "
                    f"{100 * b['spl_ci'][1]:+.1f}]"
                )
                rows.append([name.replace("-", " − "), suite, subset, b["n"], sr, spl])
    return _table(["difference", "suite", "subset", "n", "SR", "SPL"], rows)


def _lowlevel_budget(doc: dict) -> str:
    """The low-level baselines' budget: actions with the batched trainer (``--lowlevel-actions``)
    or, in results written before it, A3C minutes."""
    if doc.get("lowlevel_actions") is None:
        return f"{doc.get('lowlevel_minutes')} minutes of A3C"
    text = f"{doc['lowlevel_actions']:,} actions of `algo={doc.get('lowlevel_algo')}`"
    if doc.get("lowlevel_minutes") is not None:
        text += f" (at most {doc['lowlevel_minutes']} minutes)"
    return text


def _seeds(doc: dict, method: str) -> list[int]:
    """The seeds ``method`` was trained with (``--lowlevel-seeds`` may give the low-level
    baselines fewer; results written before it used ``seeds`` for all)."""
    return doc.get("seeds_by_method", {}).get(method, doc["seeds"])


def _budget(doc: dict) -> str:
    rows = [
        [LABELS.get(m, m), seed, st["experiment"], f"{st['decisions']:,}"]
        + [f"{st['train_seconds']:.0f}", f"{100 * st['best_val_spl']:.1f}"]
        for m, seeds in doc["budget"].items()
        for seed, stages in zip(_seeds(doc, m), seeds, strict=True)
        for st in stages
    ]
    return _table(
        [
            "method",
            "seed",
            "stage",
            "decisions (zone) / actions (low-level)",
            "train s",
            "best val SPL",
        ],
        rows,
    )


def _released(doc: dict) -> str:
    rows = [
        [LABELS.get(m, m), r["seed"], f"`{r['file']}`", f"{r['bytes'] / 1e6:.2f} MB"]
        + [f"{100 * r['test'][suite]['long']['spl']:.2f}" for suite in ("hoz22", "small")]
        for m, r in doc["released"].items()
    ]
    return _table(
        ["method", "seed", "file", "size", "hoz22 test SPL (L>=5)", "small test SPL (L>=5)"], rows
    )


def plot_curves(doc: dict, path: Path) -> None:
    """Val SPL against training decisions (actions for the low-level baselines, on their own
    panel), each line a seed; the untrained policies and the rules drawn as horizontal lines
    (``docs/val_references.json``, the same val episodes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_low) = plt.subplots(
        1, 2, figsize=(11, 4.2), dpi=110, gridspec_kw={"width_ratios": [2, 1]}
    )
    for i, (m, seeds) in enumerate(doc["budget"].items()):
        target = ax_low if m in ("savn", "hoz_lowlevel") else ax
        for j, stages in enumerate(seeds):
            xs, ys, offset = [], [], 0
            for st in stages:  # LOAT's stage 2 continues where stage 1 stopped
                for h in st["history"]:
                    xs.append((offset + h["decisions"]) / 1e6)
                    ys.append(100 * h["val_spl"])
                offset += st["decisions"]
            target.plot(
                xs,
                ys,
                color=f"C{i}",
                alpha=0.8,
                marker=".",
                label=LABELS.get(m, m) if j == 0 else None,
            )
    refs = doc.get("val_references") or {}
    styles = {
        "llm_greedy_weighted": ("k", "--"),
        "potential_lookahead": ("grey", "-."),
        "potential_searched": ("C7", "--"),
        "oracle_zone": ("k", ":"),
    }
    for name, (color, ls) in styles.items():
        if name in refs.get("rules", {}):
            ax.axhline(
                100 * refs["rules"][name]["spl"],
                color=color,
                ls=ls,
                lw=1,
                label=f"{LABELS.get(name, name)} (rule)",
            )
    untrained = refs.get("untrained", {}).get("none", {})
    if untrained:
        mean = sum(v["spl"] for v in untrained.values()) / len(untrained)
        ax.axhline(100 * mean, color="C3", ls=":", lw=1, label="untrained policy (mean of seeds)")
    ax.set_xlabel("training decisions (millions)")
    ax.set_ylabel("val SPL (%)")
    ax.set_title("Zone policies: val SPL during training (each line a seed)")
    ax.legend(fontsize=6, loc="lower right")
    ax.grid(alpha=0.3)
    ax_low.set_xlabel("training actions (millions)")
    ax_low.set_title("Low-level baselines", fontsize=9)
    ax_low.legend(fontsize=6)
    ax_low.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def _reference_settings(doc: dict) -> str:
    """The val references' own settings as ``scripts/val_references.py`` arguments."""
    refs = doc.get("val_references") or {}
    prior, walk = refs.get("target_prior", "room"), refs.get("walk_goal", "anchor")
    out = "" if prior == "room" else f" --target-prior {prior}"
    out += "" if walk == "anchor" else f" --walk-goal {walk}"
    for flag, key in (("--zones", "zones"), ("--policy", "policy")):
        out += f" {flag} {' '.join(refs[key])}" if refs.get(key) else ""
    return out


def _references(doc: dict) -> str:
    refs = doc.get("val_references")
    if not refs:
        return "(not measured: run `scripts/val_references.py --out docs/val_references.json`)"
    agents = [
        (f"untrained policy, affinity {aff}, seed {seed}", r)
        for aff, seeds in refs.get("untrained", {}).items()
        for seed, r in seeds.items()
    ] + [(LABELS.get(name, name), r) for name, r in refs.get("rules", {}).items()]
    rows = [[a] + [f"{100 * r[k]:.1f}" for k in ("sr", "spl", "spl_long")] for a, r in agents]
    return _table(["agent", "val SR", "val SPL", "val SPL (L>=5)"], rows)


def _robustness(docs: Path) -> str:
    path = docs / "robustness.md"
    if not path.exists():
        return (
            "(not measured yet: `scripts/robustness.py ... --doc docs/robustness.md`, then "
            "`scripts/study.py --report-only`)"
        )
    body = path.read_text().split("\n", 1)[-1].strip()  # without its own title
    return body.replace("\n## ", "\n### ")


def _zone_settings(doc: dict) -> str:
    zs = doc.get("zone_settings") or []
    return f" (`{' '.join(zs)}`)" if zs else ""


def write_report(doc: dict, docs: Path) -> Path:
    s, diffs = doc["summary"], doc["differences"]
    notes = "\n".join(f"- {n}" for n in doc.get("notes", [])) or "- none"
    plot_curves(doc, docs / "img" / "results" / "curves.png")
    text = f"""# Results

Written by `{doc["command"]}` (through `scripts/study.sh`), an invocation of
{doc["study_seconds"] / 60:.0f} minutes on this project's 2-core CPU machine (a study does not train
again the runs it finds finished; the notes give the whole study's time). Every zone policy (HOZ,
E.A., G.A., LOAT) was trained with seeds {", ".join(map(str, doc["seeds"]))}, `algo={doc.get("algo")}`{_zone_settings(doc)} with the same hyper-parameters and
the same budget of **{doc.get("decisions_per_run", 0):,} decisions per seed** (LOAT's two stages share
it, 3/4 and 1/4); the low-level baselines got {_lowlevel_budget(doc)} per seed (seeds
{", ".join(map(str, _seeds(doc, "savn")))}), their
budget in actions in the table "Budget actually used". All trained on the train scenes with the
`study` targets (HOZ's 22 classes and the seen classes of `small`; the 12 unseen classes of
`small` are never trained on). Checkpoints were selected on the val episodes of `hoz22` and
`small` ({doc.get("val_episodes")} spread over both), never on test. Test episodes: the committed
`loat_graph/data/episodes/{{hoz22,small}}_test.json.gz`, 1000 each.

Cells: mean over seeds in %, [95% clustered-bootstrap interval of the seed-averaged per-episode
values], ±standard deviation of the per-seed means. Training-free agents that do not use
randomness are run once. Differences are paired on the same episodes.

## Methods

- Training-free (`loat-eval agent=...`, `conf/agent/`): `random` (uniform over the six actions,
  strict Done), `random_zone`, `nearest_unvisited` (by anchor distance), `llm_greedy` (the unvisited
  zone whose recorded objects the LLM relevance table rates most relevant, zones recording the
  target first; `llm_greedy_weighted` weights the score by object frequency, chosen on val).
- Learned low-level (six actions, `loat_graph/lowlevel/`): `savn` (SAVN's non-adaptive A3C on
  detections, the target embedding and the previous action, with an LSTM) and `hoz_lowlevel`
  (HOZ's own design: the same plus the sub-goal zone from Dijkstra on the room-type prior graph).
- Learned zone-subgoal policies (`loat_graph/policy/`, docs/training.md): `hoz` (no affinity),
  `hoz_ea` (E.A. only), `hoz_ga` (G.A. only), `loat` (stage 1 E.A., stage 2 fusion only).
- References: `oracle_zone` (privileged: knows where the target is seen from and picks zones with a
  two-decision lookahead) and `oracle` (the shortest path).

The unseen-target analysis of the affinities is in [unseen.md](unseen.md); example episodes,
affinity maps and gamma along an episode of the released LOAT checkpoint are in
[img/examples](img/examples) (`scripts/render_examples.py`).

## Headline: `small`, test, long trials (L >= 5), seen and unseen targets

{_headline(s)}

## `small`, test, all targets

{_suite_table(s, "small")}

## `hoz22`, test

{_suite_table(s, "hoz22")}

## Per room type, long trials

`small`:

{_rooms(s, "small")}

`hoz22`:

{_rooms(s, "hoz22")}

## Differences (paired, seed-averaged per episode): against HOZ, and every learned zone policy against the non-privileged rules

{_diffs(diffs)}

## Budget actually used

{_budget(doc)}

![learning curves](img/results/curves.png)

The references drawn in the figure, on the same val episodes (`docs/val_references.json`, by
`scripts/val_references.py --out docs/val_references.json --val-episodes {doc.get("val_episodes")}{_reference_settings(doc)}`):

{_references(doc)}

## Robustness to the detector (`small`, test)

From [robustness.md](robustness.md): every method at the exact, realistic and harsh detectors
(docs/detectors.md), with and without re-perception, the released checkpoints for the learned
policies.

{_robustness(docs)}

## Notes

{notes}

## Released checkpoints

The best seed (by val SPL) of each learned method, without optimizer state. `scripts/demo.sh`
evaluates them; `loat-eval checkpoint=FILE suite=S split=test` reproduces these rows exactly.

{_released(doc)}
"""
    path = docs / "results.md"
    atomic_write_text(path, text)
    return path


#: The README's rows: the study's order without the weaker rules and the shortest-path oracle.
HEADLINE = tuple(m for m in ORDER if m not in ("nearest_unvisited", "llm_greedy", "oracle"))


def readme_headline(doc: dict) -> str:
    """The README's headline table (`small` long trials seen / unseen SPL, `hoz22` long-trial SR
    and SPL) from a results.json: ``python -m loat_graph.study.report docs/results.json``."""
    s = doc["summary"]
    rows = [
        [LABELS.get(m, m)]
        + [_cell(s[m]["small"]["per_seen"][g]["long"], "spl", sd=False) for g in ("seen", "unseen")]
        + [_cell(s[m]["hoz22"]["long"], k, sd=False) for k in ("sr", "spl")]
        for m in HEADLINE
        if m in s
    ]
    columns = ["`small` L>=5 SPL, seen", "`small` L>=5 SPL, unseen", "`hoz22` L>=5 SR"]
    return _table(["method", *columns, "`hoz22` L>=5 SPL"], rows)


if __name__ == "__main__":
    import sys

    from loat_graph.io import read_json

    print(readme_headline(read_json(sys.argv[1] if len(sys.argv) > 1 else "docs/results.json")))
