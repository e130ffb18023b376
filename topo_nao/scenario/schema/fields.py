"""The building blocks of the declared schema (``scenario/schema/``): the base of every
section, the field types and :func:`F`, which declares a field's default, description,
unit and range in one place.

How a section (a :class:`Declared` model) reads its part of a file:

- unknown keys are refused, naming the allowed ones;
- ``null`` given for a declared field means "not given": its default applies (or, for a
  required field, it is missing);
- numbers are strict (``"1.5"`` and ``true`` are not numbers), finite, and every number
  has a range; an integer may be written ``2.0``;
- :meth:`Declared.rules` (checks across the section's fields on the raw input, such as a
  keyframe's coordinates) run whatever else failed, so that every problem of a section is
  found in one pass;
- with the validation context ``{"tolerant": True}`` (the second reading of a file that has
  problems, see ``scenario/reader.py``) a section that fails is read again without its bad
  fields, or becomes None when a required or :attr:`Declared.essential` field is bad, so
  that the checks which need the robot models run on the parts that are valid.

pydantic (v2) was chosen over msgspec because it reports every problem of a file in one
pass (msgspec stops at the first) and generates the JSON Schema of the same declaration.
"""

from __future__ import annotations

import functools
import typing
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, Strict, TypeAdapter, ValidationError, WrapValidator,
                      model_validator)
from pydantic_core import InitErrorDetails, PydanticCustomError, PydanticUndefined
from pydantic_core.core_schema import ErrorType

# ----------------------------------------------------------------------------- field types


def _whole_number(value: Any) -> Any:
    """2.0 → 2 for an integer field (a sweep's draws are floats); anything else as given."""
    if isinstance(value, float) and value.is_integer() and abs(value) <= 2**53:
        return int(value)
    return value


Number = Annotated[float, Strict(), Field(allow_inf_nan=False)]
"""A finite number (an integer is one too); not a string, not true/false."""

Integer = Annotated[int, BeforeValidator(_whole_number), Strict()]
"""An integer (2.0 is read as 2)."""

Flag = Annotated[bool, Strict()]
"""true or false."""

Text = Annotated[str, Strict()]
"""A string."""


class Expect:
    """Field metadata: what a problem line says was expected (``expected <what>, got ...``)
    where the type alone does not say it well."""

    def __init__(self, what: str):
        self.what = what


class Quantity:
    """Field metadata for a number: what the quantity is, with its range, which a value out
    of range is told (``80 is out of range; allowed: ... (a share of the hold window's
    frames, 0–1)``)."""

    def __init__(self, what: str):
        self.what = what


class Explain:
    """Field metadata for a constrained string: the problem line when a value does not
    fit (``<value> <message>``)."""

    def __init__(self, message: str):
        self.message = message


def F(default: Any = PydanticUndefined, doc: str = "", *, unit: str | None = None, **constraints) -> Any:
    """A declared field: its default (none: required), a one-line description, its unit
    (``m``, ``rad``, ``s``, ``N``...) and its range (``ge``, ``gt``, ``le``, ``lt``) or
    length (``min_length``, ``max_length``)."""
    extra = {"unit": unit} if unit else None
    return Field(default, description=doc, json_schema_extra=extra, **constraints)


def entry_or_empty(value: Any) -> Any:
    """A name given with nothing under it (``a:`` → null) is the entry with every default."""
    return {} if value is None else value


def list_or_empty(value: Any) -> Any:
    """A name given with nothing under it (``b:`` → null) is an empty list."""
    return [] if value is None else value


def without_nulls(value: Any) -> Any:
    """A mapping of values (joint → value) with its null values left out (not given)."""
    return {k: v for k, v in value.items() if v is not None} if isinstance(value, dict) else value


def Entry(tp: Any) -> Any:
    """``tp`` as the entry of a mapping name → entry: null is the entry with nothing in it
    (every default; an empty list). The JSON Schema takes null only where that empty entry
    is valid: for a section with a required field (``variants.<name>`` needs ``robots``) the
    reader finds it missing, and so null is refused there too."""
    empty = list_or_empty if typing.get_origin(tp) is list else entry_or_empty
    needs_a_field = isinstance(tp, type) and issubclass(tp, BaseModel) and any(
        info.is_required() for info in tp.model_fields.values())
    return Annotated[tp, BeforeValidator(empty, json_schema_input_type=tp if needs_a_field else tp | None)]


def Values(key: Any, value: Any) -> Any:
    """A mapping key → value whose null values are not given (left out)."""
    return Annotated[dict[key, value], BeforeValidator(without_nulls, json_schema_input_type=dict[key, value | None])]


def _valid_entries(value: Any, handler, info) -> Any:
    """A mapping of entries (robots, peers, variants, a sweep's grid); read tolerantly
    (module docstring), the entries whose name or value is bad are left out instead of the
    whole mapping."""
    try:
        return handler(value)
    except ValidationError as exc:
        if not (info.context and info.context.get("tolerant")) or not isinstance(value, dict):
            raise
        bad = {e["loc"][0] for e in exc.errors() if e["loc"]}
        if not bad:
            raise
        return handler({k: v for k, v in value.items() if k not in bad})


NamedEntries = WrapValidator(_valid_entries)
"""Metadata of a mapping name → entry: see :func:`_valid_entries`."""


def band(message: str | None):
    """A check of a [low, high] pair (an ``AfterValidator``): low ≤ high (``message`` says
    it; None: "low L is above high H")."""
    def check(pair: tuple[float, float]) -> tuple[float, float]:
        low, high = pair
        if low > high:
            text = f"[{low}, {high}]: {message}" if message else f"low {low} is above high {high}"
            raise PydanticCustomError("rule", text)
        return pair
    return check


# ----------------------------------------------------------------------------- sections

_PYDANTIC_ERRORS = frozenset(typing.get_args(ErrorType))


def rule(loc: tuple, message: str, value: Any = None) -> InitErrorDetails:
    """A problem found by a section's :meth:`Declared.rules`, at ``loc`` below the section."""
    return InitErrorDetails(type=PydanticCustomError("rule", message), loc=loc, input=value)


def _details(error: dict) -> InitErrorDetails:
    """An error of ``ValidationError.errors()`` as it is raised again."""
    if error["type"] in _PYDANTIC_ERRORS:
        return InitErrorDetails(type=error["type"], loc=error["loc"], input=error["input"], ctx=error.get("ctx") or {})
    return InitErrorDetails(type=PydanticCustomError(error["type"], error["msg"]), loc=error["loc"],
                            input=error["input"])


def number_or_none(value: Any) -> float | None:
    """``value`` if it is a finite number (what :data:`Number` accepts), else None: rules
    compare only the numbers that are valid (the others are reported by their fields)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        value = float(value)
    except OverflowError:
        return None
    return value if value == value and abs(value) != float("inf") else None


class Declared(BaseModel):
    """Base of every declared section (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)

    partial: ClassVar[bool] = False
    """True: a tolerant reading keeps this section with a bad required field as None (its
    checks read what is valid); False: the section becomes None."""

    essential: ClassVar[tuple[str, ...]] = ()
    """Fields without which the section means nothing to the model checks (a robot's
    ``model``): when one is bad, a tolerant reading gives None rather than the default."""

    @classmethod
    def rules(cls, raw: dict) -> list[InitErrorDetails]:
        """Checks across this section's fields on the raw input (only null values of
        declared fields removed); each problem with its field below the section."""
        return []

    @model_validator(mode="wrap")
    @classmethod
    def _read(cls, value: Any, handler, info):
        if isinstance(value, BaseModel):
            return handler(value)
        broken: list[InitErrorDetails] = []
        if isinstance(value, Mapping):
            value = {k: v for k, v in value.items() if v is not None or k not in cls.model_fields}
            broken = cls.rules(value)
        tolerant = bool(info.context and info.context.get("tolerant"))
        try:
            out = handler(value)
        except ValidationError as exc:
            if tolerant:
                return cls._without_bad_fields(value, [e["loc"] for e in exc.errors()] + [b["loc"] for b in broken],
                                               handler)
            if not broken:
                raise
            raise ValidationError.from_exception_data(cls.__name__, [_details(e) for e in exc.errors()] + broken) from None
        if broken:
            if tolerant:
                return cls._without_bad_fields(value, [b["loc"] for b in broken], handler)
            raise ValidationError.from_exception_data(cls.__name__, broken)
        return out

    @classmethod
    def _without_bad_fields(cls, value: Any, locs: list[tuple], handler):
        """The section read again without the fields that had problems (their defaults
        apply), or None if it cannot be (module docstring: tolerant reading)."""
        if not isinstance(value, dict):
            return None
        bad = {loc[0] for loc in locs if loc}
        if bad & set(cls.essential) or not bad or () in locs:
            return None
        kept = {k: v for k, v in value.items() if k not in bad}
        if cls.rules(kept):
            return None
        try:
            return handler(kept)
        except ValidationError:
            if not cls.partial:
                return None
        values = {}
        for name, info in cls.model_fields.items():
            if name in kept:
                try:
                    values[name] = _field_adapter(cls, name).validate_python(kept[name], context={"tolerant": True})
                except ValidationError:
                    values[name] = None
            else:
                values[name] = None if info.is_required() else info.get_default(call_default_factory=True)
        return cls.model_construct(**values)


@functools.lru_cache(maxsize=None)
def _field_adapter(model: type[BaseModel], name: str) -> TypeAdapter:
    """Validates one declared field of ``model`` on its own."""
    return TypeAdapter(model.model_fields[name].rebuild_annotation())
