"""Target suites: which categories are targets, and which of them are never trained on (unseen)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from loat_graph.paths import conf_dir


@dataclass(frozen=True)
class Suite:
    name: str
    targets: tuple[str, ...]
    unseen: tuple[str, ...] = ()

    @property
    def seen(self) -> tuple[str, ...]:
        return tuple(t for t in self.targets if t not in self.unseen)

    def targets_for(self, split: str) -> tuple[str, ...]:
        """Training and validation use seen targets only; test uses all of them."""
        return self.targets if split == "test" else self.seen


def suite_dir() -> Path:
    return conf_dir() / "suite"


def load_suite(name_or_path: str | Path) -> Suite:
    """Load ``conf/suite/<name>.yaml`` or a user's YAML file with keys name, targets, unseen."""
    path = Path(name_or_path)
    if not path.suffix:
        path = suite_dir() / f"{name_or_path}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in suite_dir().glob("*.yaml"))
        raise FileNotFoundError(f"no suite {name_or_path!r} ({path}); known suites: {known}")
    doc = yaml.safe_load(path.read_text())
    try:
        targets, unseen = tuple(doc["targets"]), tuple(doc.get("unseen") or ())
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: a suite needs a 'targets' list ({exc})") from None
    bad = [u for u in unseen if u not in targets]
    if bad:
        raise ValueError(f"{path}: unseen categories {bad} are not in 'targets'")
    return Suite(name=str(doc.get("name", path.stem)), targets=targets, unseen=unseen)
