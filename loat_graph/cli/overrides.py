"""Command-line overrides Hydra cannot take as they are: ``suite=/path/my_suite.yaml``.

``suite`` is a config group, so Hydra looks ``suite=X`` up as ``suite/X.yaml`` on its search path
and refuses a file path. :func:`rewrite_overrides` reads such a file (``*.yaml`` / ``*.yml``),
stores its content in Hydra's ConfigStore as the option ``file_<stem>_<digest>`` of the ``suite``
group and replaces the override with ``suite=<that option>``. The suite then composes exactly
like a shipped one (``cfg.suite`` holds ``name``, ``targets``, ``unseen``); its ``name`` is the
file's ``name`` key, else the file's stem. A suite on ``hydra.searchpath`` needs no rewrite.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Sequence
from functools import wraps
from pathlib import Path

from hydra.core.config_store import ConfigStore

from loat_graph.suites import read_suite_file

_GROUP_FILE = re.compile(r"^(?P<key>\+{0,2}suite)=(?P<value>.+\.ya?ml)$")


def store_suite_file(value: str) -> str:
    """Store the suite file ``value`` in the ConfigStore; return its option name."""
    path = Path(value).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"suite={value}: no such suite file (a suite is a shipped name, e.g. suite=small, "
            "a YAML file, or suite/<name>.yaml on hydra.searchpath)"
        )
    suite = read_suite_file(path)
    stem = re.sub(r"[^A-Za-z0-9_]", "_", path.stem)
    option = f"file_{stem}_{suite.digest()[:8]}"
    ConfigStore.instance().store(group="suite", name=option, node=suite.content())
    return option


def rewrite_overrides(overrides: Sequence[str]) -> list[str]:
    """``suite=FILE.yaml`` -> ``suite=<ConfigStore option>``; every other override unchanged."""
    out = []
    for item in overrides:
        m = _GROUP_FILE.match(item)
        out.append(f"{m['key']}={store_suite_file(m['value'])}" if m else item)
    return out


def accepts_suite_files(prog: str) -> Callable[[Callable[[], None]], Callable[[], None]]:
    """Wrap a ``@hydra.main`` function so that ``suite=FILE.yaml`` on the command line works;
    a missing or malformed suite file is one line on stderr (``prog: ...``) and exit 2."""

    def wrap(main: Callable[[], None]) -> Callable[[], None]:
        @wraps(main)
        def run() -> None:
            try:
                sys.argv[1:] = rewrite_overrides(sys.argv[1:])
            except (FileNotFoundError, ValueError) as exc:
                print(f"{prog}: {exc}", file=sys.stderr)
                sys.exit(2)
            main()

        return run

    return wrap
