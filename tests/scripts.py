"""Loading the project's scripts (``scripts/NAME.py``, not a package) as modules in tests."""

from __future__ import annotations

import importlib.util
from types import ModuleType

from loat_graph.paths import REPO_ROOT


def load_script(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported under ``<name>_script``, so its ``main(argv)`` can run."""
    spec = importlib.util.spec_from_file_location(
        f"{name}_script", REPO_ROOT / "scripts" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
