"""A scenario's options as a typed list: name, type, default, unit, meaning; text values parsed.

The declaration is the scenario's ``Params`` dataclass itself: each field's type and
default, and the line its Google-style docstring gives it under ``Attributes:``
(``name: meaning [unit] ...``, the unit the first bracket), searched along the
dataclass's bases, so an option is documented once, where it is defined.
:func:`parse_value` turns a ``--set key=value`` text into the field's type.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import types
import typing
from collections.abc import Mapping
from typing import Any, NamedTuple

from workbench.errors import ScenarioError

_ATTR = re.compile(r"^\s{4}(\w+):\s*(.*)$")
_UNIT = re.compile(r"\[([^\]]+)\]")
_NONE = ("none", "null", "")
_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


class Option(NamedTuple):
    """One scenario option.

    Attributes:
        name: the keyword (a field of the scenario's ``Params``).
        type: its type as text (``float``, ``tuple[float, float]``, ``float | None``).
        default: the scenario's default.
        unit: the unit from the docstring's first bracket, ``""`` where none.
        meaning: the docstring's first sentence about it.
    """

    name: str
    type: str
    default: Any
    unit: str
    meaning: str


def _docs(params: type) -> dict[str, str]:
    """Field name -> its text in the ``Attributes:`` sections of ``params`` and its bases."""
    out: dict[str, str] = {}
    for cls in params.__mro__:
        doc = inspect.cleandoc(cls.__doc__) if cls.__doc__ else ""
        if "Attributes:" not in doc:
            continue
        own: dict[str, str] = {}
        name = ""
        for line in doc.split("Attributes:", 1)[1].splitlines():
            m = _ATTR.match(line)
            if m:
                name = m.group(1)
                own[name] = m.group(2)
            elif name and line.startswith(" " * 8):
                own[name] += " " + line.strip()
            elif line.strip():
                break
        for key, text in own.items():
            out.setdefault(key, text)
    return out


def _type_name(tp: Any) -> str:
    return tp.__name__ if isinstance(tp, type) else str(tp).replace("typing.", "")


def _meaning(text: str, limit: int = 110) -> str:
    """The first sentence as plain text without the unit bracket, cut at ``limit`` characters."""
    first = re.split(r"(?<=[a-z0-9)`])\. ", _UNIT.sub("", text, count=1).strip(), maxsplit=1)[0]
    first = re.sub(r"\s+([,;:)])", r"\1", re.sub(r"\s+", " ", first)).strip(" ,;:.")
    first = re.sub(r":\w+:`([^`]*)`", r"\1", first).replace("``", "")  # reST to text
    return first if len(first) <= limit else first[: first.rfind(" ", 0, limit)] + " ..."


def _plain(value: Any) -> Any:
    """numpy scalars (also inside tuples) as Python numbers."""
    if isinstance(value, tuple):
        return tuple(_plain(v) for v in value)
    return value.item() if hasattr(value, "item") else value


def options(params: type, defaults: Mapping[str, Any] | None = None) -> list[Option]:
    """The options of a ``Params`` dataclass, in field order.

    Args:
        params: the dataclass.
        defaults: the scenario's own defaults over the dataclass's.
    """
    hints = typing.get_type_hints(params)
    docs = _docs(params)
    defaults = defaults or {}
    out = []
    for f in dataclasses.fields(params):
        text = docs.get(f.name, "")
        unit = _UNIT.search(text)
        default = _plain(defaults.get(f.name, f.default))
        out.append(Option(f.name, _type_name(hints[f.name]), default,
                          unit.group(1) if unit else "", _meaning(text)))
    return out


def _parse(text: str, tp: Any, name: str) -> Any:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        if type(None) in args and text.strip().lower() in _NONE:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _parse(text, arg, name)
            except ScenarioError as e:
                errors.append(str(e))
        raise ScenarioError(errors[0] if errors else f"option {name}: bad value {text!r}")
    if origin is tuple:
        parts = [p for p in text.replace("(", "").replace(")", "").split(",") if p.strip()]
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_parse(p, args[0], name) for p in parts)
        if len(parts) != len(args):
            raise ScenarioError(
                f"option {name} takes {len(args)} comma-separated values, got {len(parts)} "
                f"({text!r})"
            )
        return tuple(_parse(p, a, name) for p, a in zip(parts, args, strict=True))
    value = text.strip()
    if tp is bool:
        if value.lower() in _TRUE + _FALSE:
            return value.lower() in _TRUE
        raise ScenarioError(f"option {name} takes true or false, got {text!r}")
    if tp in (int, float):
        try:
            return tp(value)
        except ValueError:
            article = "an" if tp is int else "a"
            raise ScenarioError(
                f"option {name} takes {article} {tp.__name__}, got {text!r}"
            ) from None
    if tp is str:
        return value
    raise ScenarioError(f"option {name} of type {_type_name(tp)} cannot be set from text")


def parse_value(params: type, name: str, text: str) -> Any:
    """``text`` as the value of option ``name`` of ``params`` (a ``--set name=text``).

    Booleans take true/false/yes/no/1/0, optional options ``none``, tuples comma-separated
    values.

    Raises:
        ScenarioError: an unknown name (the message lists the valid ones) or a value
            that is not of the option's type.
    """
    hints = typing.get_type_hints(params)
    fields = [f.name for f in dataclasses.fields(params)]
    if name not in fields:
        raise ScenarioError(f"unknown option {name!r}; valid options: {', '.join(fields)}")
    return _parse(text, hints[name], name)


def parse_assignments(params: type, pairs: list[str]) -> dict[str, Any]:
    """``["key=value", ...]`` as typed options of ``params`` (:func:`parse_value`).

    Raises:
        ScenarioError: a pair without ``=``, an unknown option or a value of another type.
    """
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ScenarioError(f"--set takes key=value, got {pair!r}")
        out[key.strip()] = parse_value(params, key.strip(), value)
    return out
