"""Sweep files: field paths into a scenario's YAML mapping, the validated sweep
(:class:`Sweep`) and one of its runs (:class:`RunSpec`). The file format is in
:mod:`topo_nao.sweep`.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from topo_nao.errors import ScenarioError, did_you_mean, one_line
from topo_nao.files import is_file, not_a_file, run_name, shown_path
from topo_nao.scenario import (
    MAX_RUNS,
    Problems,
    ScenarioFile,
    SweepFile,
    Token,
    declared_at,
    declared_keys,
    format_field_path,
    parse_field_path,
    parse_scenario,
    read,
    set_field,
    show_value,
)
from topo_nao.scenario.files import (builtin_scenario_path, builtin_scenarios, builtin_sweeps, is_sweep_data, load_yaml,
                                     shown_name)

DEFAULT_TIMEOUT = SweepFile.model_fields["timeout"].default
DEFAULT_RETRIES = SweepFile.model_fields["retries"].default


# ----------------------------------------------------------------------------- field names


def check_field_path(tokens: tuple[Token, ...], base: Any, base_name: str) -> str | None:
    """Why ``tokens`` cannot address the scenario ``base`` (raw YAML data), or None.

    A path may end in, or pass through, keys the base file lacks if the declared schema
    knows them (they are created); list indices must exist in the base file.
    """
    node = base
    for k, tok in enumerate(tokens):
        here, parent = format_field_path(tokens[:k + 1]), tokens[:k]
        if isinstance(tok, int):
            if not isinstance(node, list):
                what = "absent" if node is None else f"not a list ({show_value(node)})"
                hint = "" if "with the overrides" in base_name else " (the overrides may set it)"
                return f"{format_field_path(parent)} is {what} in {base_name}; cannot index it{hint}"
            if tok >= len(node):
                return (f"index {tok} is out of range; {format_field_path(parent)} has {len(node)} "
                        f"entr{'y' if len(node) == 1 else 'ies'} in {base_name}")
            node = node[tok]
            continue
        if node is not None and not isinstance(node, Mapping):
            return f"{format_field_path(parent)} is {show_value(node)} in {base_name}, not a mapping"
        if node is not None and tok in node:
            node = node[tok]
            continue
        if parent == ("robots",):
            robots = ", ".join(map(str, node)) if isinstance(node, Mapping) else "none"
            return f"unknown robot {tok!r} in {base_name}; robots: {robots}"
        known, declared = declared_at(ScenarioFile, parent)
        allowed = declared_keys(declared) if known else []
        if allowed is not None and tok not in allowed:
            where = format_field_path(parent) or "the top level"
            if allowed:
                return f"unknown field {tok!r} of {where}; fields: {', '.join(allowed)}{did_you_mean(tok, allowed)}"
            return f"{here} is not a field of the scenario schema ({where} has no fields)"
        node = None
    return None


# ----------------------------------------------------------------------------- sweep files


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file.

    Attributes:
        name: label of the sweep (default directory name).
        file: the sweep file; base: the base scenario file; base_data: its raw YAML data.
        seed: seed of the random draws; timeout: per-run wall-clock limit [s];
        retries: Ray task retries after a worker process died.
        overrides: (field path, value) applied to every run, in file order.
        grid: (field path, values) of the cartesian product, first slowest.
        samples: number of random draws (0: none); ranges: (field path, low, high).
    """

    name: str
    file: Path
    base: Path
    base_data: dict
    seed: int = 0
    timeout: float = DEFAULT_TIMEOUT
    retries: int = DEFAULT_RETRIES
    overrides: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple], ...] = ()
    samples: int = 0
    ranges: tuple[tuple[str, float, float], ...] = ()
    label: str = ""
    """The sweep file as the user named it (problem lines start with it)."""

    @property
    def varied(self) -> list[str]:
        """Field paths varied across runs, in column order."""
        return [p for p, _ in self.grid] + [p for p, *_ in self.ranges]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: ``index`` (from 0), folder ``name``, varied ``params``
    (field path → value) and the raw scenario ``data`` it runs."""

    index: int
    name: str
    params: dict[str, Any]
    data: dict = field(repr=False)

    @property
    def label(self) -> str:
        short = ", ".join(f"{k}={format_value(v)}" for k, v in self.params.items())
        return f"run {self.index}" + (f" ({short})" if short else "")


def resolve_sweep_path(arg: str | Path) -> Path:
    """An existing path as given, else a built-in sweep (``sweep-holding``).

    Raises:
        ScenarioError: neither (a built-in scenario's name says so; a directory is named as
            one); lists the built-in sweeps.
    """
    path = Path(arg)
    if is_file(path):
        return path
    stem = path.name[:-5] if path.name.endswith(".yaml") else path.name
    sweeps = builtin_sweeps()
    if path.parent == Path(".") and stem in sweeps:
        return sweeps[stem]
    if not_a_file(path, "sweep file") != "missing":
        raise ScenarioError([f"{shown_path(arg)}: {not_a_file(path, 'sweep file')}"])
    if path.parent == Path(".") and stem in builtin_scenarios():
        raise ScenarioError([f"{shown_path(arg)}: a built-in scenario, not a sweep; run it with topo-nao run "
                             f"{shown_path(arg)}"])
    raise ScenarioError([f"{shown_path(arg)}: no such file, and not a built-in sweep; built-ins: "
                         f"{', '.join(sweeps) or 'none'}{did_you_mean(stem, sweeps) if path.parent == Path('.') else ''}"])


def load_sweep(arg: str | Path) -> Sweep:
    """Load and validate a sweep file (a path or a built-in name).

    Raises:
        ScenarioError: one line per problem of the sweep file or its base scenario; one
            line if the file is a scenario.
    """
    path = resolve_sweep_path(arg)
    label = shown_name(arg, path)
    data = load_yaml(path, label)
    if isinstance(data, Mapping) and not is_sweep_data(data) and ("robots" in data or "duration" in data):
        raise ScenarioError([f"{label}: a scenario, not a sweep (a sweep names its base scenario: base: <scenario>); "
                             f"run it with topo-nao run {shown_path(arg)}"])
    return parse_sweep(data, path, label)


NOT_A_FIELD_PATH = "not a field path; write names with optional [index], e.g. robots.b.x or pairs[0].weight"
"""The problem line for a sweep key that is not a scenario field path."""


def _path_of(problems: Problems, key: Any, where: str) -> tuple[Token, ...] | None:
    """The sweep key ``key`` as a field path; None, reported at ``where``, if it is not one."""
    tokens = parse_field_path(key)
    if tokens is None:
        problems.error(where, NOT_A_FIELD_PATH)
    return tokens


def _flatten_overrides(problems: Problems, node: Mapping, prefix: tuple[Token, ...], where: str,
                       out: list[tuple[tuple[Token, ...], str, Any, bool]]) -> None:
    """The overrides' fields, each (path, where, value, whether a mapping given holds it):
    a mapping's entries each a field (``robots.b.place: {distance: 0.17}`` sets
    ``robots.b.place.distance``)."""
    for key, value in node.items():
        here = f"{where}.{key}"
        tokens = _path_of(problems, key, here)
        if tokens is None:
            continue
        tokens = prefix + tokens
        if isinstance(value, Mapping) and value:
            _flatten_overrides(problems, value, tokens, here, out)
        else:
            out.append((tokens, here, value, bool(prefix)))


def _base(problems: Problems, base_arg: str, file: Path, label: str) -> tuple[Path | None, Any, str]:
    """The base scenario (path, raw data, its name in messages): a file next to the sweep
    file, else a built-in; its problems reported under its path as found from here (a
    built-in's file name), with the sweep it is the base of. A sweep named as the base is
    one line of the sweep's ``base``."""
    candidate = file.parent / base_arg
    if is_file(candidate):
        path, name = candidate, base_arg
        shown = shown_path(candidate)
    else:  # a built-in, never a path from the current directory: the sweep file means one thing wherever it runs
        path = builtin_scenario_path(base_arg)
        if path is None:
            if Path(base_arg).parent == Path(".") and Path(base_arg).name.removesuffix(".yaml") in builtin_sweeps():
                problems.error("base", f"{show_value(base_arg)} is a built-in sweep, not a scenario; a sweep's base is "
                               "a scenario file or a built-in name")
            else:
                problems.error("base", f"{show_value(base_arg)} is neither a file next to the sweep file nor a "
                               f"built-in scenario; built-ins: {', '.join(builtin_scenarios())}")
            return None, None, "the base scenario"
        name = path.name
        shown = shown_name(base_arg, path)
    where = f"{shown} (base of {label})"
    try:
        data = load_yaml(path, where)
        if is_sweep_data(data):
            problems.error("base", f"{shown} is a sweep, not a scenario; a sweep's base is a scenario file or a "
                           "built-in name")
            return path, None, name
        parse_scenario(data, file=where)
    except ScenarioError as exc:
        problems.lines.extend(exc.problems)
        return path, None, name
    return path, data, name


def parse_sweep(data: Any, file: Path, label: str | None = None) -> Sweep:
    """Validate raw sweep YAML data (from ``file``, which locates a relative ``base``;
    ``label`` names it in messages, default the path).

    Raises:
        ScenarioError: one line per problem.
    """
    label = str(file) if label is None else label
    problems = Problems(label)
    doc = read(SweepFile, data, problems)
    if doc is None:
        raise ScenarioError(problems.lines)
    base_path, base_data, base_name = (None, None, "the base scenario") if doc.base is None else \
        _base(problems, doc.base, file, label)

    used: dict[tuple[Token, ...], str] = {}
    varied_used: dict[tuple[Token, ...], str] = {}
    # fields an override sets inside a mapping it gives (robots.b.place: {relative_to: a,
    # distance: 0.17}): as for a list it gives, a grid or range may vary one of them
    in_mapping: set[tuple[Token, ...]] = set()
    # The base with the overrides applied so far: grid and random paths are checked
    # against it, so an override that shrinks a list cannot leave an index dangling.
    effective = copy.deepcopy(base_data) if isinstance(base_data, dict) else None

    def check(tokens: tuple[Token, ...], where: str, varied: bool = True) -> bool:
        if tokens in used and not (varied and tokens in in_mapping and tokens not in varied_used):
            problems.error(where, f"{format_field_path(tokens)} is also set by {used[tokens]}")
            return False
        if varied:
            for other, other_where in used.items():
                inner, outer = (other, tokens) if len(other) > len(tokens) else (tokens, other)
                if other == tokens and tokens in in_mapping and other not in varied_used:
                    continue  # the override gives the mapping, the varied value replaces one field of it
                if inner[:len(outer)] == outer and (other in varied_used or outer == tokens):
                    problems.error(where, f"{format_field_path(tokens)} overlaps {format_field_path(other)} "
                                   f"({other_where}); one would replace the other")
                    return False
        used[tokens] = where
        if varied:
            varied_used[tokens] = where
        if effective is not None:
            touched = varied and any(tokens[:len(o)] == o for o in used if o not in varied_used)
            why = check_field_path(tokens, effective, base_name + (" with the overrides" if touched else ""))
            if why is not None:
                problems.error(where, why)
                return False
        return True

    overrides: list[tuple[str, Any]] = []
    flat: list[tuple[tuple[Token, ...], str, Any, bool]] = []
    _flatten_overrides(problems, doc.overrides or {}, (), "overrides", flat)
    for tokens, where, value, nested in flat:
        if nested:
            in_mapping.add(tokens)
        if check(tokens, where, varied=False):
            overrides.append((format_field_path(tokens), value))
            if effective is not None:
                set_field(effective, tokens, value)

    grid: list[tuple[str, tuple]] = []
    for key, values in (doc.grid or {}).items():
        where = f"grid.{key}"
        tokens = _path_of(problems, key, where)
        if tokens is None or values is None:
            continue
        seen: set[str] = set()
        for v in values:  # linear: values compared by their JSON text (1 and 1.0 alike)
            text = json.dumps(_comparable(v), sort_keys=True, default=repr)
            if text in seen:
                problems.error(where, f"value {one_line(json.dumps(v, default=repr))[:80]} is listed twice")
            seen.add(text)
        if check(tokens, where):
            grid.append((format_field_path(tokens), tuple(values)))

    samples, ranges = 0, []
    if doc.random is not None:
        samples = doc.random.samples or 0
        for key, (low, high) in (doc.random.ranges or {}).items():
            where = f"random.ranges.{key}"
            tokens = _path_of(problems, key, where)
            if tokens is not None and check(tokens, where):
                ranges.append((format_field_path(tokens), low, high))

    points = math.prod(len(v) for _, v in grid)
    total = points * max(samples, 1)
    if total > MAX_RUNS:
        if grid and samples:  # neither alone: the samples are drawn for every grid point
            problems.error("grid × random.samples", f"{total} runs ({points} grid points × {samples} samples); "
                                                     f"at most {MAX_RUNS} per sweep")
        else:
            problems.error("grid" if grid else "random.samples", f"{total} runs; at most {MAX_RUNS} per sweep")
    if problems:
        raise ScenarioError(problems.by_section(list(SweepFile.model_fields)))
    return Sweep(name=doc.name or run_name(file.stem, "sweep"), file=file, base=base_path, base_data=base_data,
                 seed=doc.seed, timeout=doc.timeout, retries=doc.retries, overrides=tuple(overrides),
                 grid=tuple(grid), samples=samples, ranges=tuple(ranges), label=label)


def _comparable(value: Any) -> Any:
    """``value`` with every number as a float (so that 1 and 1.0 compare equal as text)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:
            return str(value)
    if isinstance(value, Mapping):
        return {str(k): _comparable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_comparable(v) for v in value]
    return repr(value)



def format_value(value: Any) -> str:
    """A parameter value as run labels and folder names show it (``0.16``, ``true``, ``1,2``)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return ",".join(format_value(v) for v in value)
    return str(value)
