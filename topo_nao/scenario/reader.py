"""Reading raw YAML data against the declared schema (``scenario/schema/``): every
problem one line, ``"<file>: <field path>: <what is wrong>"``, all of a file in one pass.

:func:`read` validates data as a declared section (a scenario or sweep file) and turns
pydantic's errors into those lines (:func:`describe`): the field path as the file writes
it (``pairs[0].schedule[1].writhe``), what was expected, the value given, and the allowed
values or range. When the data has problems, :func:`read` reads it a second time,
tolerantly, and returns what is valid (the bad fields as None), so that the checks which
need the robot models (``robot_config``, ``pair_config``, ``motion``, ``comparison``) run
in the same pass on those parts and report into the same :class:`Problems`.

Also here: field paths (:func:`parse_field_path`, :func:`format_field_path`,
:func:`set_field`, for sweep grids and peers' overrides), the declared type at a path
(:func:`declared_at`, :func:`declared_keys`) and :func:`show_value`, which shows a bad value
the same way in every message.
"""

from __future__ import annotations

import copy
import re
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from topo_nao.errors import did_you_mean
from topo_nao.scenario.schema.fields import Expect, Explain, Quantity, _field_adapter


class Problems:
    """The problem lines of one file, in the order found (``file`` prefixes each)."""

    def __init__(self, file: str):
        self.file = file
        self.lines: list[str] = []

    def error(self, path: str, message: str) -> None:
        line = f"{self.file}: {path}: {message}" if path else f"{self.file}: {message}"
        if line not in self.lines:
            self.lines.append(line)

    def __bool__(self) -> bool:
        return bool(self.lines)

    def by_section(self, sections: Sequence[str]) -> list[str]:
        """The lines grouped by the top-level section they are about, in the order of
        ``sections`` (a file's declared fields; lines about the file as a whole or about
        unknown keys first), found order within each."""
        head = f"{self.file}: "

        def section(line: str) -> int:
            path = line[len(head):].partition(": ")[0] if line.startswith(head) else ""
            top = re.split(r"[.\[]", path, maxsplit=1)[0]
            return sections.index(top) if top in sections else -1

        return sorted(self.lines, key=section)


# ----------------------------------------------------------------------------- reading


def read(model: type[BaseModel], data: Any, problems: Problems) -> Any:
    """``data`` validated as ``model``, its problems added to ``problems``.

    Returns:
        the model instance if ``data`` is valid; else a namespace of ``model``'s fields
        holding each valid field's value (sections read tolerantly: without their bad
        fields, or None), None for a field given but invalid and the default for one not
        given; None if ``data`` is not even a mapping.
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        for path, message in describe(exc, model):
            problems.error(path, message)
    if not isinstance(data, Mapping):
        return None
    values = {}
    for name, info in model.model_fields.items():
        if data.get(name) is None:
            values[name] = None if info.is_required() else info.get_default(call_default_factory=True)
            continue
        try:
            values[name] = _field_adapter(model, name).validate_python(data[name], context={"tolerant": True})
        except ValidationError:
            values[name] = None
    return types.SimpleNamespace(**values)


# ----------------------------------------------------------------------------- problems


def describe(exc: ValidationError, root: type) -> list[tuple[str, str]]:
    """(field path, problem) of each of pydantic's errors, in the words of this project;
    duplicates (a list too short, seen from each missing entry) once."""
    out: list[tuple[str, str]] = []
    for error in exc.errors():
        item = _describe(error, root)
        if item not in out:
            out.append(item)
    return out


def _describe(error: dict, root: type) -> tuple[str, str]:
    kind, loc, value = error["type"], tuple(error["loc"]), error.get("input")
    steps = _walk(root, loc)
    path = format_steps(steps)
    last = steps[-1] if steps else _Step(None, "root", root, [], None)
    if kind == "missing" and len(steps) >= 2 and _is_fixed_tuple(steps[-2].type):
        return format_steps(steps[:-1]), f"expected {_expected(steps[-2])}, got {show_value(value)}"
    if kind == "too_long" and _is_fixed_tuple(last.type):
        return path, f"expected {_expected(last)}, got {show_value(value)}"
    if kind == "missing":
        return path, "missing (required)"
    if kind == "extra_forbidden":
        parent = steps[-2].type if len(steps) >= 2 else root
        allowed = declared_keys(parent) or []
        return path, f"unknown key; allowed: {', '.join(allowed)}{did_you_mean(loc[-1] if loc else None, allowed)}"
    if last.kind == "key":
        return _describe_key(kind, last, value, path)
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        low, low_open, high, high_open = _bounds(last.meta)
        allowed = " and ".join(s for s in ((f"> {low}" if low_open else f">= {low}") if low is not None else "",
                                           (f"< {high}" if high_open else f"<= {high}") if high is not None else "") if s)
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**53:
            return path, f"{_show_int(value)} is too large; allowed: {allowed}"
        what = next((m.what for m in last.meta if isinstance(m, Quantity)), None)
        return path, f"{value} is out of range; allowed: {allowed}" + (f" ({what})" if what else "")
    if kind == "finite_number":
        return path, f"expected a finite number, got {value}"
    if kind == "literal_error":
        return path, f"{value!r} is not allowed; allowed: {', '.join(map(str, _literal_args(last)))}"
    if kind in ("string_pattern_mismatch", "string_too_long"):
        return path, f"{show_value(value)} {_explain(last)}"
    if kind == "too_short":
        n = error["ctx"].get("min_length", 1)
        return path, f"needs at least {n} entr{'y' if n == 1 else 'ies'}"
    if kind == "too_long":
        actual = error["ctx"].get("actual_length")
        if actual is None and hasattr(value, "__len__"):
            actual = len(value)  # pydantic leaves it out for a mapping
        return path, f"{actual} entries; at most {error['ctx']['max_length']}"
    if kind.endswith("_type") or kind in ("model_attributes_type", "dataclass_type", "int_from_float"):
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**53 and _is_number(last):
            return path, f"{_show_int(value)} is too large; allowed: a number of at most 15 digits"
        return path, f"expected {_expected(last)}, got {show_value(value)}"
    message = error["msg"]
    if kind in ("value_error", "assertion_error"):
        message = message.split(", ", 1)[-1]
    return path, message


def _describe_key(kind: str, step: "_Step", key: Any, path: str) -> tuple[str, str]:
    """A problem with a mapping's key (a robot name, a proportion's part)."""
    if kind == "literal_error":
        allowed = [str(a) for a in _literal_args(step)]
        return path, f"unknown key; allowed: {', '.join(allowed)}{did_you_mean(key, allowed)}"
    if kind in ("string_pattern_mismatch", "string_too_long"):
        return path, f"{show_value(key)} {_explain(step)}"
    return path, f"expected {_expected(step)} as a key, got {show_value(key)}"


# ----------------------------------------------------------------------------- the declaration


class _Step(typing.NamedTuple):
    """One step of a field path through the declaration: its token, what it is (``field``,
    ``index``, ``entry``, ``key``), the declared type there, its metadata (constraints,
    markers) and the raw value (when known)."""

    token: Any
    kind: str
    type: Any
    meta: list
    value: Any


def _unwrap(tp: Any, meta: list | None = None) -> tuple[Any, list]:
    """``tp`` without its Annotated layers and ``| None``, and the metadata they held."""
    meta = list(meta or [])
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            args = typing.get_args(tp)
            tp = args[0]
            meta.extend(args[1:])
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp, meta
            tp = args[0]
        else:
            return tp, meta


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _walk(root: type, loc: tuple) -> list[_Step]:
    """The steps of pydantic's error location ``loc`` through the declaration from ``root``."""
    steps: list[_Step] = []
    tp, meta = _unwrap(root)
    for i, token in enumerate(loc):
        origin = typing.get_origin(tp)
        if origin is dict and loc[i + 1:i + 2] == ("[key]",):
            key_type, key_meta = _unwrap(typing.get_args(tp)[0])
            steps.append(_Step(token, "key", key_type, key_meta, token))
            break
        if _is_model(tp):
            info = tp.model_fields.get(token) if isinstance(token, str) else None
            if info is None:
                tp, meta = None, []
            else:
                tp, meta = _unwrap(info.annotation, info.metadata)
            steps.append(_Step(token, "field", tp, meta, None))
        elif origin in (list, tuple) and isinstance(token, int):
            args = typing.get_args(tp)
            item = args[0] if origin is list or (len(args) == 2 and args[1] is Ellipsis) else (
                args[token] if token < len(args) else None)
            tp, meta = _unwrap(item) if item is not None else (None, [])
            steps.append(_Step(token, "index", tp, meta, None))
        elif origin is dict:
            tp, meta = _unwrap(typing.get_args(tp)[1])
            steps.append(_Step(token, "entry", tp, meta, None))
        else:
            tp, meta = None, []
            steps.append(_Step(token, "entry" if isinstance(token, str) else "index", None, [], None))
    return steps


def format_steps(steps: Sequence[_Step]) -> str:
    out = ""
    for s in steps:
        if s.kind == "index":
            out += f"[{s.token}]"
        else:
            out += f".{s.token}" if out else str(s.token)
    return out


def declared_at(root: type, tokens: Sequence[Token]) -> tuple[bool, Any]:
    """(known, type): whether the field path ``tokens`` (a sweep's or a peer's key) names
    something the declaration below ``root`` knows, and the declared type there (None:
    any value, an open mapping's entry)."""
    tp, _ = _unwrap(root)
    for token in tokens:
        origin = typing.get_origin(tp)
        if _is_model(tp):
            if token not in tp.model_fields:
                return False, None
            tp, _ = _unwrap(tp.model_fields[token].annotation)
        elif origin in (list, tuple):
            args = typing.get_args(tp)
            if not isinstance(token, int):
                return False, None
            item = args[0] if origin is list or (len(args) == 2 and args[1] is Ellipsis) else (
                args[token] if token < len(args) else None)
            if item is None:
                return False, None
            tp, _ = _unwrap(item)
        elif origin is dict:
            key_type, value_type = (_unwrap(a)[0] for a in typing.get_args(tp))
            if typing.get_origin(key_type) is Literal and token not in typing.get_args(key_type):
                return False, None
            tp, _ = _unwrap(value_type)
        elif tp is Any or tp is None:
            return True, None
        else:
            return False, None
    return True, tp


def declared_keys(tp: Any) -> list[str] | None:
    """The keys a declared mapping type allows (a section's fields, a Literal key type's
    values); None for an open mapping (any key: names of robots, joints, peers)."""
    tp, _ = _unwrap(tp)
    if _is_model(tp):
        return list(tp.model_fields)
    if typing.get_origin(tp) is dict:
        key_type, _ = _unwrap(typing.get_args(tp)[0])
        if typing.get_origin(key_type) is Literal:
            return [str(a) for a in typing.get_args(key_type)]
        return None
    return []


def _is_fixed_tuple(tp: Any) -> bool:
    args = typing.get_args(tp)
    return typing.get_origin(tp) is tuple and not (len(args) == 2 and args[1] is Ellipsis)


def _is_number(step: _Step) -> bool:
    return step.type in (float, int)


def _literal_args(step: _Step) -> tuple:
    return typing.get_args(step.type) if typing.get_origin(step.type) is Literal else ()


def _explain(step: _Step) -> str:
    return next((m.message for m in step.meta if isinstance(m, Explain)), "does not have the expected form")


def _constraints(meta: list) -> list:
    """Every constraint object in ``meta``, also those inside a nested FieldInfo."""
    out = []
    for m in meta:
        if isinstance(m, FieldInfo):
            out.extend(m.metadata)
        else:
            out.append(m)
    return out


def _bounds(meta: list) -> tuple[Any, bool, Any, bool]:
    low = high = None
    low_open = high_open = False
    for c in _constraints(meta):
        for name, is_low, is_open in (("ge", True, False), ("gt", True, True), ("le", False, False), ("lt", False, True)):
            bound = getattr(c, name, None)
            if bound is not None and is_low:
                low, low_open = bound, is_open
            elif bound is not None:
                high, high_open = bound, is_open
    return low, low_open, high, high_open


def _expected(step: _Step) -> str:
    """What a field of this declared type expects, as a problem line says it."""
    marker = next((m.what for m in step.meta if isinstance(m, Expect)), None)
    if marker:
        return marker
    return describe_type(step.type)


def describe_type(tp: Any) -> str:
    """A declared type in words (``a number``, ``a list of 2 numbers``, ...)."""
    tp, meta = _unwrap(tp)
    marker = next((m.what for m in meta if isinstance(m, Expect)), None)
    if marker:
        return marker
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    if tp is Any or tp is None:
        return "a value"
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        return "one of " + ", ".join(map(str, args))
    if _is_model(tp) or origin is dict:
        keys = declared_keys(tp)
        return f"a mapping with keys {keys}" if keys else "a mapping"
    if origin is tuple:
        if _is_fixed_tuple(tp):
            inner = {describe_type(a) for a in args}
            return f"a list of {len(args)} numbers" if inner <= {"a number", "a number or null"} else \
                f"a list of {len(args)} values"
        return "a list of names" if _unwrap(args[0])[0] is str else "a list"
    if origin is list:
        return "a list"
    if origin in (Union, types.UnionType):
        return " or ".join(describe_type(a) for a in args).replace("nothing", "null")
    if tp is type(None):
        return "nothing"
    return getattr(tp, "__name__", str(tp))


# ----------------------------------------------------------------------------- values


def _show_int(value: int) -> str:
    try:
        digits = len(str(abs(value)))
    except ValueError:  # more digits than Python converts (4300)
        return "an integer of more than 4300 digits"
    return f"an integer of {digits} digits" if digits > 20 else str(value)


def show_value(value: Any) -> str:
    """A bad value as messages show it: short strings quoted, long ones and huge integers
    abbreviated, mappings and lists by kind (``a mapping``, ``a list of 3``)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**20:
        return _show_int(value)
    if isinstance(value, str):
        return repr(value) if len(value) <= 80 else repr(value[:77]) + "..."
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    if value is None:
        return "nothing (null)"
    return f"{type(value).__name__} {value!r}"


# ----------------------------------------------------------------------------- field paths

Token = str | int
"""One step of a field path: a key or a list index."""

_SEGMENT = re.compile(r"^((?!\d+(?:\[|$))[A-Za-z0-9_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")
"""One part of a field path: a name as the file's keys are written (letters, digits, ``_``,
``-``: a variant ``b-small``, ``2x``; not digits alone, a list entry is written ``[k]``),
then any ``[k]``. A name with a ``.`` in it (a variant may have one) cannot be one part:
set that entry as a whole (``variants: {...}``)."""


def parse_field_path(text: Any) -> tuple[Token, ...] | None:
    """``"pairs[0].schedule[1].writhe"`` → ``("pairs", 0, "schedule", 1, "writhe")``;
    None if ``text`` is not a field path (sweep grids, peers' overrides)."""
    if not isinstance(text, str) or not text:
        return None
    tokens: list[Token] = []
    for segment in text.split("."):
        m = _SEGMENT.match(segment)
        if m is None:
            return None
        tokens.append(m.group(1))
        tokens.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return tuple(tokens)


def format_field_path(tokens: Sequence[Token]) -> str:
    """The text of a field path (the inverse of :func:`parse_field_path`)."""
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def set_field(data: dict, tokens: Sequence[Token], value: Any) -> None:
    """Set raw data at a field path to a copy of ``value``, a mapping (or list, before an
    index) made where the path meets nothing or a scalar; list indices must exist
    (IndexError otherwise). ``None`` at a name removes it: a field is then not given, a
    named entry (``variants.b-small``, ``robots.b``) is gone; in a list it stays a value."""
    node: Any = data
    for tok, nxt in zip(tokens, tokens[1:]):
        here = node[tok] if isinstance(tok, int) else node.get(tok)
        if not isinstance(here, (dict, list)):
            node[tok] = [] if isinstance(nxt, int) else {}
        node = node[tok]
    if value is None and isinstance(node, dict):
        node.pop(tokens[-1], None)
        return
    node[tokens[-1]] = copy.deepcopy(value)


class FieldPathError(Exception):
    """A field path that raw data cannot take (a list index past the list's end, a name where
    a list takes an index); ``path`` is the path as written, ``reason`` what is wrong with it
    when it is not a field path at all (None: it is one, and the data cannot take it)."""

    def __init__(self, path: str, reason: str | None = None):
        super().__init__(path)
        self.path = path
        self.reason = reason


MALFORMED_PATH = "not a field path: names joined by '.', a list entry written [k] with k ≥ 0 (pairs[0].weight)"
"""FieldPathError's reason for a key that looks like a path (a '.' or a '[') and is not one."""


def with_fields(data: Mapping, fields: Iterable[tuple[str, Any]]) -> dict:
    """A deep copy of raw data with each ``(field path, value)`` set (:func:`set_field`), as a
    sweep's overrides, a peer's overrides and :func:`load_scenario`'s set them; a key that is
    no field path is set as a top-level key, for the validation to name.

    Raises:
        FieldPathError: the first path the data cannot take.
    """
    out = copy.deepcopy(dict(data))
    for text, value in fields:
        tokens = parse_field_path(text)
        if tokens is None:
            if isinstance(text, str) and ("." in text or "[" in text or not text.strip()):  # meant as a path
                raise FieldPathError(text, MALFORMED_PATH)
            out[text] = copy.deepcopy(value)
            continue
        try:
            set_field(out, tokens, value)
        except (IndexError, KeyError, TypeError, AttributeError):
            raise FieldPathError(text) from None
    return out
