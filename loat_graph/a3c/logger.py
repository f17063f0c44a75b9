"""Run logging: TensorBoard scalars and a CSV of the same values."""

from __future__ import annotations

import csv
from pathlib import Path


class RunLogger:
    """Writes ``scalars.csv`` (one row per log call, append-safe across resumes) and TensorBoard
    event files under ``out_dir/tb``."""

    FIELDS = ("decisions", "episodes", "updates", "wall_s", "decisions_per_s", "loss",
              "policy_loss", "value_loss", "entropy", "gamma", "train_sr", "train_spl",
              "val_sr", "val_spl", "val_sr_long", "val_spl_long")

    def __init__(self, out_dir: Path, tensorboard: bool = True) -> None:
        self.path = out_dir / "scalars.csv"
        new = not self.path.exists()
        self.file = open(self.path, "a", newline="")
        self.csv = csv.DictWriter(self.file, fieldnames=self.FIELDS, extrasaction="ignore")
        if new:
            self.csv.writeheader()
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(out_dir / "tb"))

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
