"""Print the validation curves of training runs (their ``scalars.csv``) as a markdown table.

    .venv/bin/python scripts/val_curves.py runs/sweep/s1_mem runs/study/hoz/seed1/hoz \\
        --json /tmp/curves.json

Each row is a run: val SPL at every validation, its best and the decisions where it was best,
and the train SR / SPL of the last 10% of its decisions (the stochastic policy on training
episodes), so the gap between training and validation is in the same table. ``--every K`` shows
only the validations nearest the multiples of K decisions (the best is still over all of them);
``--mean-from D`` adds the mean val SPL of the validations at D decisions or more (a run's
plateau, less lifted by the selection of one best point among many).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.io import atomic_write_json  # noqa: E402


def curve(run: Path) -> dict:
    """Validation points and late training figures of one run folder."""
    path = run / "scalars.csv"
    if not path.is_file():
        raise SystemExit(f"val_curves: {path} does not exist (not a loat-train out_dir?)")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    val: dict[int, tuple[float, float]] = {}
    for r in rows:
        if r.get("val_spl"):
            val[int(r["decisions"])] = (float(r["val_sr"]), float(r["val_spl"]))
    train = [r for r in rows if r.get("train_spl")]
    if not val or not train:
        raise SystemExit(f"val_curves: {path} has no validation or training rows yet")
    last = int(train[-1]["decisions"])
    late = [r for r in train if int(r["decisions"]) >= 0.9 * last]
    best = max(val, key=lambda d: val[d][1])
    return {
        "run": str(run),
        "val": {str(d): {"sr": sr, "spl": spl} for d, (sr, spl) in sorted(val.items())},
        "best_spl": val[best][1],
        "best_at": best,
        "train_sr_late": sum(float(r["train_sr"]) for r in late) / len(late),
        "train_spl_late": sum(float(r["train_spl"]) for r in late) / len(late),
    }


def near_multiple(d: int, every: int | None) -> bool:
    """Whether ``d`` decisions lie within 5% of ``every`` of a multiple of it (None: all)."""
    return every is None or (
        round(d / every) > 0 and abs(d - round(d / every) * every) < every / 20
    )


def plateau(c: dict, start: int) -> float:
    """Mean val SPL of a curve's validations at ``start`` decisions or more."""
    spl = [v["spl"] for d, v in c["val"].items() if int(d) >= start]
    if not spl:
        raise SystemExit(f"val_curves: {c['run']} has no validation at {start} decisions or more")
    return sum(spl) / len(spl)


def table(curves: list[dict], every: int | None = None, mean_from: int | None = None) -> str:
    points = sorted({int(d) for c in curves for d in c["val"] if near_multiple(int(d), every)})
    head = ["run", *(f"{round(d / 1000)}k" for d in points), "best (at)"]
    if mean_from is not None:
        head.append(f"mean (>= {round(mean_from / 1000)}k)")
    head.append("train SR / SPL, late")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in curves:
        cells = [c["run"]]
        for d in points:
            v = c["val"].get(str(d))
            cells.append("" if v is None else f"{v['spl']:.3f}")
        cells.append(f"{c['best_spl']:.3f} ({round(c['best_at'] / 1000)}k)")
        if mean_from is not None:
            cells.append(f"{plateau(c, mean_from):.3f}")
        cells.append(f"{c['train_sr_late']:.3f} / {c['train_spl_late']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="loat-train out_dir folders")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--every", type=int, default=None, help="columns near multiples of K")
    ap.add_argument("--mean-from", type=int, default=None, help="plateau mean from D on")
    args = ap.parse_args(argv)
    curves = [curve(r) for r in args.runs]
    print(table(curves, args.every, args.mean_from))
    if args.json is not None:
        atomic_write_json(args.json, curves)
    return 0


if __name__ == "__main__":
    sys.exit(main())
