"""Run logging: TensorBoard scalars and a CSV of the same values."""

from __future__ import annotations

import csv
import io
import logging
from pathlib import Path

from loat_graph.io import atomic_write_text

log = logging.getLogger(__name__)


class RunLogger:
    """Writes ``scalars.csv`` (one row per log call) and TensorBoard event files under
    ``out_dir/tb``.

    ``start_decisions`` is the decision count the run starts from (a resumed checkpoint's, or 0):
    rows of ``scalars.csv`` logged after it (by a run killed after its last checkpoint) are
    dropped, with a half-written last row, and TensorBoard hides the events after it, so the
    log's decisions never go backwards. None keeps the file as it is and appends.
    """

    FIELDS = (
        "decisions",
        "episodes",
        "updates",
        "wall_s",
        "decisions_per_s",
        "loss",
        "policy_loss",
        "value_loss",
        "entropy",
        "gamma",
        "train_sr",
        "train_spl",
        "val_sr",
        "val_spl",
        "val_sr_long",
        "val_spl_long",
    )

    def __init__(
        self, out_dir: Path, tensorboard: bool = True, start_decisions: int | None = None
    ) -> None:
        self.path = out_dir / "scalars.csv"
        if start_decisions is not None:
            truncate_scalars(self.path, start_decisions, self.FIELDS)
        new = not self.path.exists()
        self.file = open(self.path, "a", newline="")
        self.csv = csv.DictWriter(self.file, fieldnames=self.FIELDS, extrasaction="ignore")
        if new:
            self.csv.writeheader()
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            purge = None if start_decisions is None else start_decisions + 1
            self.tb = SummaryWriter(str(out_dir / "tb"), purge_step=purge)

    def log(self, row: dict) -> None:
        self.csv.writerow({k: row.get(k, "") for k in self.FIELDS})
        self.file.flush()
        if self.tb is not None:
            for k, v in row.items():
                if k != "decisions" and isinstance(v, (int, float)):
                    self.tb.add_scalar(k, v, row["decisions"])
            self.tb.flush()

    def close(self) -> None:
        self.file.close()
        if self.tb is not None:
            self.tb.close()


def truncate_scalars(path: Path, decisions: int, fields: tuple[str, ...] = RunLogger.FIELDS) -> int:
    """Keep the rows of ``scalars.csv`` whose ``decisions`` is at most ``decisions`` (rewritten
    atomically with the header ``fields``); a row cut short by a kill, or one whose decisions
    do not parse, is dropped too. Returns how many rows were dropped."""
    if not path.exists():
        return 0
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):  # a row the kill cut off
        lines = lines[:-1]
    reader = csv.DictReader(io.StringIO("".join(lines)))
    kept, dropped = [], 0
    for row in reader:
        try:
            ok = None not in row and None not in row.values() and int(row["decisions"]) <= decisions
        except (KeyError, TypeError, ValueError):
            ok = False
        if ok:
            kept.append(row)
        else:
            dropped += 1
    dropped += len(text.splitlines()) - len(lines)
    if not dropped and tuple(reader.fieldnames or ()) == tuple(fields):
        return 0
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=fields, extrasaction="ignore", lineterminator="\r\n")
    writer.writeheader()
    writer.writerows({k: row.get(k, "") for k in fields} for row in kept)
    atomic_write_text(path, out.getvalue())
    if dropped:
        log.info("%s: dropped %d rows logged after decision %d", path, dropped, decisions)
    return dropped
