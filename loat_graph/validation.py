"""Checks of typed settings by type and by range, each error naming the full key.

A setting's type comes from its dataclass annotation (``int``, ``float`` (an int is accepted),
``bool``, ``str``, ``tuple[str, ...]``, ``X | None``; nested dataclasses check themselves);
its range from a rule (:func:`at_least`, :func:`between`, :func:`one_of`, ...). Errors are
:class:`SettingError`, a ``ValueError`` whose message is ``<key>: <reason>``, e.g.
``algo.lr: must be > 0, got -1.0`` or ``algo.workers: expected an integer, got 'abc'``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

#: A range rule: the reason a (well-typed) value is refused, or None when it is fine.
Rule = Callable[[Any], "str | None"]


class SettingError(ValueError):
    """A bad setting; ``str(error)`` is ``<key>: <reason>``."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key, self.reason = key, reason


def greater_than(low: float) -> Rule:
    return lambda v: None if v > low else f"must be > {low}, got {v!r}"


def at_least(low: float) -> Rule:
    return lambda v: None if v >= low else f"must be >= {low}, got {v!r}"


def between(low: float, high: float, low_open: bool = False, high_open: bool = False) -> Rule:
    """``low <= v <= high``, either end open on request (``(0, 1]`` is ``low_open=True``)."""
    text = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"

    def rule(v: Any) -> str | None:
        ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
        return None if ok else f"must be in {text}, got {v!r}"

    return rule


def one_of(choices: tuple) -> Rule:
    return lambda v: None if v in choices else f"expected one of {choices}, got {v!r}"


def non_empty(v: Any) -> str | None:
    return None if len(v) else f"must not be empty, got {v!r}"


def type_error(hint: Any, value: Any) -> str | None:
    """Why ``value`` does not have the annotated type ``hint``, or None when it does."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        reasons = [type_error(a, value) for a in others]
        if any(r is None for r in reasons):
            return None
        return reasons[0] if len(others) == 1 else f"expected one of {others}, got {value!r}"
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, tuple | list):
            return f"expected a list, got {value!r}"
        variadic = len(args) == 2 and args[1] is Ellipsis
        if not variadic and len(value) != len(args):
            return f"expected a list of {len(args)} items, got {value!r}"
        for i, item in enumerate(value):
            reason = type_error(args[0] if variadic else args[i], item)
            if reason is not None:
                return f"item {i}: {reason}"
        return None
    if dataclasses.is_dataclass(hint):
        return None if isinstance(value, hint) else f"expected {hint.__name__}, got {value!r}"
    if hint is bool:
        return None if isinstance(value, bool) else f"expected true or false, got {value!r}"
    if hint is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        return None if ok else f"expected an integer, got {value!r}"
    if hint is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if ok and math.isfinite(value):
            return None
        return f"expected a finite number, got {value!r}"
    if hint is str:
        return None if isinstance(value, str) else f"expected a string, got {value!r}"
    if hint is Any:
        return None
    raise TypeError(f"validation: no type check for annotation {hint!r}")


def check_value(key: str, value: Any, hint: Any, *rules: Rule) -> None:
    """Raise :class:`SettingError` naming ``key`` unless ``value`` has type ``hint`` and passes
    every rule (rules are not applied to None)."""
    reason = type_error(hint, value)
    if reason is None and value is not None:
        reason = next((r for r in (rule(value) for rule in rules) if r is not None), None)
    if reason is not None:
        raise SettingError(key, reason)


def _takes_float(hint: Any) -> bool:
    return hint is float or (
        typing.get_origin(hint) in (typing.Union, types.UnionType)
        and float in typing.get_args(hint)
    )


def check_fields(obj: Any, prefix: str, rules: Mapping[str, Rule | tuple[Rule, ...]] = ()) -> None:
    """Check every field of the dataclass instance ``obj`` against its annotation, then
    ``rules[name]``; errors name ``prefix + name`` (``prefix`` such as ``"algo."``). An integer
    given for a ``float`` field is stored as a float (``lr=1`` is ``lr=1.0``)."""
    cls = type(obj)
    hints = typing.get_type_hints(cls)
    rules = dict(rules)
    for f in dataclasses.fields(obj):
        value, hint = getattr(obj, f.name), hints[f.name]
        if _takes_float(hint) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
            object.__setattr__(obj, f.name, value)  # frozen dataclasses too, as in __post_init__
        rule = rules.get(f.name, ())
        check_value(prefix + f.name, value, hint, *(rule if isinstance(rule, tuple) else (rule,)))


def check_call(cls: type, kwargs: Mapping[str, Any], prefix: str) -> None:
    """Check the keyword settings ``kwargs`` given to ``cls(...)`` (an agent's ``__init__``)
    against their annotations; errors name ``prefix + keyword`` (``agent.search_cost``). Nested
    settings (a dataclass, or one in a union) are composed from their own node and skipped."""
    hints = typing.get_type_hints(cls.__init__)
    for name, value in kwargs.items():
        hint = hints.get(name)
        if hint is None or any(dataclasses.is_dataclass(t) for t in (hint, *typing.get_args(hint))):
            continue
        check_value(prefix + name, value, hint)
