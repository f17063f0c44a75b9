"""The registered trainable methods: the only names a run config, and so a checkpoint, may give
as ``method``. A checkpoint is data: the name it carries is looked up in this fixed table, never
imported as a module path."""

from __future__ import annotations

from loat_graph.validation import SettingError

#: Short name -> (module, class) of the method. Only these are ever imported.
METHODS: dict[str, tuple[str, str]] = {
    "zone": ("loat_graph.a3c.zone_method", "ZoneMethod"),
    "lowlevel": ("loat_graph.lowlevel.method", "LowLevelMethod"),
}
#: The module paths that checkpoints released before the table carry, read as their short names.
ALIASES: dict[str, str] = {
    "loat_graph.a3c.zone_method.ZoneMethod": "zone",
    "loat_graph.lowlevel.method.LowLevelMethod": "lowlevel",
}


def method_name(name: object, key: str = "method") -> str:
    """The registered short name for ``name`` (a short name or a legacy alias); anything else
    is refused with :class:`SettingError` naming ``key`` and the known names."""
    if isinstance(name, str) and name in METHODS:
        return name
    if isinstance(name, str) and name in ALIASES:
        return ALIASES[name]
    raise SettingError(key, f"unknown method {name!r}; known methods: {', '.join(METHODS)}")
