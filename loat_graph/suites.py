"""Target suites: which categories are targets, and which of them are never trained on (unseen).

A suite comes from one of three places (docs/episodes.md, "Target suites"):

* the package's ``conf/suite/<name>.yaml`` (``hoz22``, ``small``, ``study``);
* a user's YAML file (``load_suite("/path/my_suite.yaml")``; ``loat-train suite=/path/x.yaml``);
* a config group file on Hydra's search path (``hydra.searchpath=[file:///my/conf]`` with
  ``/my/conf/suite/X.yaml``, then ``suite=X``): the CLIs build the :class:`Suite` from the
  composed ``cfg.suite`` with :func:`suite_from_config`, which also *registers* it, so that
  ``load_suite(name)`` finds it for the rest of the process (the trainer looks suites up by name).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from loat_graph.paths import conf_dir

#: Suites built from composed configs or files in this process, by name (see module docstring).
_REGISTERED: dict[str, Suite] = {}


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

    def content(self) -> dict[str, Any]:
        return {"name": self.name, "targets": list(self.targets), "unseen": list(self.unseen)}

    def digest(self) -> str:
        """A hash of the suite's name, targets and unseen targets (in their order)."""
        doc = json.dumps(self.content(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(doc.encode()).hexdigest()[:16]


def suite_dir() -> Path:
    return conf_dir() / "suite"


def suite_from_mapping(doc: Any, where: str, default_name: str | None = None) -> Suite:
    """A :class:`Suite` from a mapping with keys ``name`` (default ``default_name``),
    ``targets`` and ``unseen``; errors name ``where`` (the file or the config key)."""
    if not isinstance(doc, Mapping):
        raise ValueError(
            f"{where}: a suite is a mapping with keys name, targets, unseen; got "
            f"{type(doc).__name__}"
        )
    targets, unseen = doc.get("targets"), doc.get("unseen") or ()
    if isinstance(targets, str) or not isinstance(targets, list | tuple) or not targets:
        raise ValueError(f"{where}: a suite needs a non-empty 'targets' list of categories")
    if isinstance(unseen, str) or not isinstance(unseen, list | tuple):
        raise ValueError(f"{where}: 'unseen' must be a list of categories (or absent)")
    bad_type = [t for t in (*targets, *unseen) if not isinstance(t, str) or not t]
    if bad_type:
        raise ValueError(f"{where}: categories must be non-empty strings, got {bad_type[:3]}")
    dup = sorted({t for t in targets if list(targets).count(t) > 1})
    if dup:
        raise ValueError(f"{where}: targets {dup} are listed more than once")
    bad = [u for u in unseen if u not in targets]
    if bad:
        raise ValueError(f"{where}: unseen categories {bad} are not in 'targets'")
    name = doc.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{where}: a suite needs a non-empty 'name'")
    return Suite(name=name, targets=tuple(targets), unseen=tuple(unseen))


def read_suite_file(path: str | Path) -> Suite:
    """A suite YAML file (keys name, targets, unseen; ``name`` defaults to the file's stem)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"suite file {path} not found")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None
    return suite_from_mapping(doc, str(path), default_name=path.stem)


def shipped_suite(name: str) -> Suite | None:
    """The package's ``conf/suite/<name>.yaml``, or None when there is no such file."""
    path = suite_dir() / f"{name}.yaml"
    return read_suite_file(path) if "/" not in name and path.is_file() else None


def is_shipped(suite: Suite) -> bool:
    """True when ``suite`` is, content and all, one of the package's ``conf/suite`` files."""
    return shipped_suite(suite.name) == suite


def register_suite(suite: Suite) -> Suite:
    """Make ``load_suite(suite.name)`` return ``suite`` for the rest of the process."""
    _REGISTERED[suite.name] = suite
    return suite


def registered_suites() -> tuple[Suite, ...]:
    """The suites :func:`register_suite` made known to this process (a user's ``suite=FILE``)."""
    return tuple(_REGISTERED.values())


def suite_from_config(node: Any, key: str = "suite") -> Suite:
    """The suite of a composed config (``cfg.suite``: a shipped file, a user's file given as
    ``suite=FILE.yaml``, or a config group file on ``hydra.searchpath``), checked and registered."""
    from omegaconf import OmegaConf

    if OmegaConf.is_config(node):
        node = OmegaConf.to_container(node, resolve=True)
    return register_suite(suite_from_mapping(node, key))


def load_suite(name_or_path: str | Path) -> Suite:
    """A suite by name (registered in this process, else ``conf/suite/<name>.yaml``) or a user's
    YAML file with keys name, targets, unseen."""
    key = str(name_or_path)
    if key in _REGISTERED:
        return _REGISTERED[key]
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.is_file():
        return read_suite_file(path)
    found = shipped_suite(key)
    if found is None:
        known = sorted({p.stem for p in suite_dir().glob("*.yaml")} | set(_REGISTERED))
        raise FileNotFoundError(
            f"no suite {key!r} ({suite_dir() / f'{key}.yaml'}); known suites: {known}; "
            "a suite of your own: a YAML file path, or suite/<name>.yaml on hydra.searchpath"
        )
    return found
