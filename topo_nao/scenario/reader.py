"""Reading raw YAML data: :class:`_Reader` converts fields and collects one line per
problem, ``"<file>: <field path>: <what is wrong>"``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from topo_nao.outputs import is_plain_name
from topo_nao.scenario.schema import MAX_LIST


# ----------------------------------------------------------------------------- reading


_MISSING = object()


def _fallback(default: Any) -> Any:
    """What a field reads as after a problem: its default, or None for a required field."""
    return None if default is _MISSING else default


class _Reader:
    """Walks raw YAML data, converting fields and collecting one line per problem."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[str] = []

    def error(self, path: str, message: str) -> None:
        self.problems.append(f"{self.file}: {path}: {message}" if path else f"{self.file}: {message}")

    def mapping(self, node: Any, path: str, allowed: list[str], required: tuple[str, ...] = ()):
        """``node`` as a dict restricted to ``allowed`` keys, or None after an error."""
        if node is None:
            node = {}
        if not isinstance(node, Mapping):
            self.error(path, f"expected a mapping with keys {allowed}, got {_show(node)}")
            return None
        for key in node:
            if key not in allowed:
                self.error(_join(path, key), f"unknown key; allowed: {', '.join(allowed)}")
        for key in required:
            if key not in node:
                self.error(_join(path, key), "missing (required)")
        return node

    def number(self, node: Mapping, key: str, path: str, default: Any = _MISSING, *,
               low: float | None = None, high: float | None = None,
               low_open: bool = False, integer: bool = False, allow_none: bool = False):
        """A finite number within [low, high] (``low_open``: strictly above low)."""
        where = _join(path, key)
        if key not in node:
            if default is _MISSING:
                self.error(where, "missing (required)")
            return default
        value = node[key]
        if value is None and allow_none:
            return None
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.error(where, f"expected {kind}, got {_show(value)}")
            return _fallback(default)
        if isinstance(value, int) and abs(value) > 2**53:
            self.error(where, f"{_show_int(value)} is too large; allowed: "
                       f"{'at most ' + format(high, 'g') if high is not None else 'a number of at most 15 digits'}")
            return _fallback(default)
        if integer and not float(value).is_integer():
            self.error(where, f"expected {kind}, got {_show(value)}")
            return _fallback(default)
        if not math.isfinite(value):
            self.error(where, f"expected a finite number, got {value}")
            return _fallback(default)
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and value > high
        if too_low or too_high:
            lo = "" if low is None else (f"> {low}" if low_open else f">= {low}")
            hi = "" if high is None else f"<= {high}"
            self.error(where, f"{value} is out of range; allowed: {' and '.join(s for s in (lo, hi) if s)}")
            return _fallback(default)
        return int(value) if integer else float(value)

    def boolean(self, node: Mapping, key: str, path: str, default: bool) -> bool:
        if key not in node:
            return default
        value = node[key]
        if not isinstance(value, bool):
            self.error(_join(path, key), f"expected true or false, got {_show(value)}")
            return default
        return value

    def string(self, node: Mapping, key: str, path: str, default: Any = _MISSING,
               choices: tuple[str, ...] | None = None) -> Any:
        where = _join(path, key)
        if key not in node:
            if default is _MISSING:
                self.error(where, "missing (required)")
            return default
        value = node[key]
        if not isinstance(value, str):
            self.error(where, f"expected a string, got {_show(value)}")
            return _fallback(default)
        if choices is not None and value not in choices:
            self.error(where, f"{value!r} is not allowed; allowed: {', '.join(choices)}")
            return _fallback(default)
        return value

    def plain_name(self, node: Mapping, key: str, path: str, default: Any = _MISSING) -> Any:
        """A string usable as a file or directory name (outputs.PLAIN_NAME: letters, digits,
        '.', '_', '-', no path separator, no '..', at most 64 characters)."""
        value = self.string(node, key, path, default)
        if isinstance(value, str) and key in node and not is_plain_name(value):
            self.error(_join(path, key), f"{_show(value)} is not a plain name: use letters, digits, "
                       "'.', '_' or '-' (starting with a letter or digit, at most 64 characters)")
            return _fallback(default)
        return value

    def vector(self, node: Mapping, key: str, path: str, length: int, default: Any = _MISSING,
               low: float | None = None, high: float | None = None):
        where = _join(path, key)
        if key not in node:
            if default is _MISSING:
                self.error(where, "missing (required)")
            return default
        value = node[key]
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.error(where, f"expected a list of {length} numbers, got {_show(value)}")
            return None
        items = {i: v for i, v in enumerate(value)}
        out = [self.number(items, i, where, None, low=low, high=high) for i in range(length)]
        return None if any(v is None for v in out) else tuple(out)

    def sequence(self, node: Mapping, key: str, path: str, max_len: int = MAX_LIST) -> list:
        """A list of at most ``max_len`` entries (longer: one problem, nothing read)."""
        value = node.get(key, [])
        if value is None:
            return []
        if not isinstance(value, list):
            self.error(_join(path, key), f"expected a list, got {_show(value)}")
            return []
        if len(value) > max_len:
            self.error(_join(path, key), f"{len(value)} entries; at most {max_len}")
            return []
        return value


def _join(path: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _show_int(value: int) -> str:
    try:
        digits = len(str(abs(value)))
    except ValueError:  # more digits than Python converts (4300)
        return "an integer of more than 4300 digits"
    return f"an integer of {digits} digits" if digits > 20 else str(value)


def _show(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**20:
        return _show_int(value)
    if isinstance(value, str):
        return repr(value) if len(value) <= 80 else repr(value[:77]) + "..."
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if value is None:
        return "nothing (null)"
    return f"{type(value).__name__} {value!r}"


def _keys(cls) -> list[str]:
    return [f.name for f in fields(cls)]
