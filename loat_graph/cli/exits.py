"""How a ``loat-*`` command refuses a bad input: one line on stderr, exit status 2."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

Config = TypeVar("Config")


def run_or_exit(prog: str, run: Callable[[Config], object], cfg: Config) -> None:
    """``run(cfg)``; a ``FileNotFoundError`` or ``ValueError`` it raises (a missing file, a bad
    setting) is the line ``prog: <message>`` on stderr and exit status 2."""
    try:
        run(cfg)
    except (FileNotFoundError, ValueError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        sys.exit(2)
