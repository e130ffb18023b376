"""Headless sweeps: a base scenario and its variations, run in parallel, summarised.

A sweep file (YAML, safe loader) names a base scenario and what to vary::

    name: sweep-holding        # default: the file's stem
    base: holding              # built-in name, or a path relative to the sweep file
    seed: 0                    # seed of the random draws
    timeout: 120               # per-run wall-clock limit [s] (default 600)
    retries: 2                 # Ray: retries of a task whose worker process died
    overrides: {duration: 3.0, recording: {enabled: false}}   # applied to every run
    grid:                      # cartesian product, first key slowest
      robots.b.x: [0.16, 0.17, 0.18]
      robots.b.yaw: [-0.2, 0.0, 0.2]
    random:                    # `samples` draws, uniform in [low, high]
      samples: 10
      ranges: {robots.b.y: [-0.02, 0.02]}

Field paths address the scenario's YAML mapping: dotted names with list indices
(``robots.b.x``, ``pairs[0].weight``, ``pairs[0].schedule[1].writhe``). A path must exist
in the base file or name a field the schema knows (``recording.enabled``,
``robots.b.joints.HeadYaw``). Overrides may be nested mappings (merged key by key) or
dotted paths. With both grid and random, every grid point is combined with every draw;
the draws are made once from ``numpy.random.default_rng(seed)``, sample by sample, ranges
in file order, so the same sweep file and seed give the same parameter sets.

Every run's scenario (base + overrides + its parameters) is validated before anything
runs; the problems of the sweep file and of the built scenarios are reported one line each
(``"<file>: <field path>: <what>"``) as a :class:`~topo_nao.errors.ScenarioError`.

Outputs in the sweep directory ``DIR``:

- ``sweep.json``: the plan (sweep file, seed, every run's index, name and parameters);
- ``runs/<index>-<short params>/``: ``params.json`` (index, parameters, the scenario data),
  the run's own outputs (``scenario.yaml``, ``timeseries.csv``, ``metrics.json``), ``run.log``
  (the worker's output), ``result.json`` (how the run ended, as the sweep saw it);
- ``summary.csv`` (one row per run), ``summary.json`` (success rate, failure counts,
  medians, wall time), ``success.png`` (success over the varied parameters).

A run is *done* iff its ``metrics.json`` exists, parses and does not say ``aborted``;
``resume`` skips done runs, and refuses a directory whose ``sweep.json`` differs from the
sweep in anything that changes a run (:data:`PLAN_KEYS`) or is not a plan. Every file is
written atomically (temporary file + rename).

Each run executes in a fresh process (``python -m topo_nao.batch_worker``), so a crash, a
hang (killed at the timeout) or a killed worker fails only that run. Failure reasons:
``criteria missed``, ``not judged`` (no criteria), ``diverged``, ``aborted``, ``crashed`` (signal or exit code),
``timeout``, ``invalid scenario``, ``error`` (an exception in the run); runs stopped by
Ctrl-C are ``interrupted`` and runs never started ``not run`` (neither counts in the
success rate).

Test hook: ``TOPO_NAO_BATCH_FAULT="2:crash,3:hang"`` injects a fault into the runs of those
indices: ``crash`` (SIGSEGV), ``kill`` (SIGKILL), ``exit`` (exit code 7), ``error`` (an
exception), ``hang``; with the Ray backend also ``die_once`` / ``die`` (the Ray worker
process exits on the first / every attempt, exercising the task retries).
"""

from __future__ import annotations

import copy
import csv
import io
import itertools
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from topo_nao.errors import OutputError, RunAborted, ScenarioError, TopoNaoError, one_line
from topo_nao.outputs import (check_out_dir, is_file, make_dir, plain_name, shown_path, sigint_deferred,
                              timestamped_dir, write_atomic, write_error_log)
from topo_nao.scenario import (
    CRITERIA,
    ConstraintConfig,
    ControllerConfig,
    CoordinateKeyframe,
    Disturbance,
    JointSine,
    PositionTarget,
    RecordingConfig,
    RobotConfig,
    Scenario,
    _Reader,
    _show,
    MAX_SEED,
    load_yaml,
    parse_scenario,
    resolve_scenario_path,
    scenario_dir,
)

EXIT_SUCCESS, EXIT_MISSED, EXIT_INVALID, EXIT_ABORTED = 0, 1, 2, 3
DEFAULT_TIMEOUT = 600.0
DEFAULT_RETRIES = 2
MAX_RUNS = 100_000
FAULT_ENV = "TOPO_NAO_BATCH_FAULT"
FAULTS = ("crash", "kill", "exit", "error", "hang", "die_once", "die")
RUN_OUTPUTS = ("scenario.yaml", "timeseries.csv", "joints.csv", "recording.rrd", "run.log", "error.json")
"""Files a run leaves besides params.json/result.json; metrics.json is handled last."""

Token = str | int
"""One step of a field path: a mapping key or a list index."""


class BatchError(TopoNaoError):
    """A sweep cannot start: its directory, backend or environment is unusable."""


# ----------------------------------------------------------------------------- field paths

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def parse_field_path(text: Any) -> tuple[Token, ...] | None:
    """``"pairs[0].schedule[1].writhe"`` → ``("pairs", 0, "schedule", 1, "writhe")``;
    None if ``text`` is not a field path."""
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
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def _names(cls, drop: tuple[str, ...] = ()) -> list[str]:
    return [f.name for f in fields(cls) if f.name not in drop]


TOP_KEYS = _names(Scenario, ("source",))


def _schema_keys(parent: tuple[Token, ...]) -> list[str] | None:
    """Keys the scenario schema allows below ``parent``; None: any key (checked later
    by the scenario's own validation); [] none known."""
    match parent:
        case ():
            return TOP_KEYS
        case ("robots", str()):
            return _names(RobotConfig, ("name",))
        case ("robots", str(), "joints") | ("partner_motion",):
            return None
        case ("constraints",):
            return _names(ConstraintConfig)
        case ("controller",):
            return _names(ControllerConfig)
        case ("recording",):
            return _names(RecordingConfig)
        case ("success",):
            return list(CRITERIA)
        case ("pairs", int()):
            return ["name", "paths", "weight", "schedule"]
        case ("pairs", int(), "schedule", int()):
            return _names(CoordinateKeyframe)
        case ("targets", int()):
            return _names(PositionTarget)
        case ("partner_motion", str(), int()):
            return _names(JointSine)
        case ("disturbances", int()):
            return _names(Disturbance)
    return []


def check_field_path(tokens: tuple[Token, ...], base: Any, base_name: str) -> str | None:
    """Why ``tokens`` cannot address the scenario ``base`` (raw YAML data), or None.

    A path may end in, or pass through, keys the base file lacks if the schema knows them
    (they are created); list indices must exist in the base file.
    """
    node = base
    for k, tok in enumerate(tokens):
        here, parent = format_field_path(tokens[:k + 1]), tokens[:k]
        if isinstance(tok, int):
            if not isinstance(node, list):
                what = "absent" if node is None else f"not a list ({_show(node)})"
                return f"{format_field_path(parent)} is {what} in {base_name}; cannot index it"
            if tok >= len(node):
                return (f"index {tok} is out of range; {format_field_path(parent)} has {len(node)} "
                        f"entr{'y' if len(node) == 1 else 'ies'} in {base_name}")
            node = node[tok]
            continue
        if node is not None and not isinstance(node, Mapping):
            return f"{format_field_path(parent)} is {_show(node)} in {base_name}, not a mapping"
        if node is not None and tok in node:
            node = node[tok]
            continue
        if parent == ("robots",):
            robots = ", ".join(map(str, node)) if isinstance(node, Mapping) else "none"
            return f"unknown robot {tok!r} in {base_name}; robots: {robots}"
        allowed = _schema_keys(parent)
        if allowed is not None and tok not in allowed:
            where = format_field_path(parent) or "the top level"
            if allowed:
                return f"unknown field {tok!r} of {where}; fields: {', '.join(allowed)}"
            return f"{here} is not a field of the scenario schema ({where} has no fields)"
        node = None
    return None


def _deep_set(data: dict, tokens: Sequence[Token], value: Any) -> None:
    """Set ``data`` at ``tokens`` to a copy of ``value``, creating missing mappings."""
    node: Any = data
    for tok, nxt in zip(tokens, tokens[1:]):
        if isinstance(tok, int):
            node = node[tok]
        else:
            if node.get(tok) is None:
                node[tok] = [] if isinstance(nxt, int) else {}
            node = node[tok]
    node[tokens[-1]] = copy.deepcopy(value)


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
        short = ", ".join(f"{k}={_fmt(v)}" for k, v in self.params.items())
        return f"run {self.index}" + (f" ({short})" if short else "")


def resolve_sweep_path(arg: str | Path) -> Path:
    """An existing path as given, else a built-in sweep (``sweep-holding``)."""
    path = Path(arg)
    if is_file(path):
        return path
    stem = path.name[:-5] if path.name.endswith(".yaml") else path.name
    builtin = scenario_dir() / f"{stem}.yaml"
    if path.parent == Path(".") and is_file(builtin):
        return builtin
    names = sorted(p.stem for p in scenario_dir().glob("sweep*.yaml"))
    raise ScenarioError([f"{shown_path(arg)}: no such file, and not a built-in sweep; built-ins: {', '.join(names) or 'none'}"])


def load_sweep(arg: str | Path) -> Sweep:
    """Load and validate a sweep file (a path or a built-in name).

    Raises:
        ScenarioError: one line per problem of the sweep file or its base scenario.
    """
    path = resolve_sweep_path(arg)
    return parse_sweep(load_yaml(path), path)


NOT_A_FIELD_PATH = "not a field path; write names with optional [index], e.g. robots.b.x or pairs[0].weight"
"""The problem line for a sweep key that is not a scenario field path."""


def _flatten_overrides(r: _Reader, node: Mapping, prefix: tuple[Token, ...], where: str,
                       out: list[tuple[tuple[Token, ...], str, Any]]) -> None:
    for key, value in node.items():
        here = f"{where}.{key}"
        tokens = parse_field_path(key)
        if tokens is None:
            r.error(here, NOT_A_FIELD_PATH)
            continue
        tokens = prefix + tokens
        if isinstance(value, Mapping) and value:
            _flatten_overrides(r, value, tokens, here, out)
        else:
            out.append((tokens, here, value))


def parse_sweep(data: Any, file: Path) -> Sweep:
    """Validate raw sweep YAML data (from ``file``, which locates a relative ``base``).

    Raises:
        ScenarioError: one line per problem.
    """
    label = file.name
    r = _Reader(label)
    node = r.mapping(data, "", ["name", "description", "base", "seed", "timeout", "retries",
                                "overrides", "grid", "random"], ("base",))
    if node is None:
        raise ScenarioError(r.problems)
    name = r.string(node, "name", "", plain_name(file.stem, "sweep"))
    if name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", name):
        r.error("name", f"{name!r} must be letters, digits, '.', '_' or '-' (it names the sweep directory)")
        name = file.stem
    r.string(node, "description", "", "")
    seed = r.number(node, "seed", "", 0, low=0, high=MAX_SEED, integer=True)
    timeout = r.number(node, "timeout", "", DEFAULT_TIMEOUT, low=0.0, low_open=True, high=7 * 86400.0)
    retries = r.number(node, "retries", "", DEFAULT_RETRIES, low=0, high=10, integer=True)
    base_arg = r.string(node, "base", "", None)

    base_path, base_data = None, None
    if base_arg is not None:
        candidate = file.parent / base_arg
        if is_file(candidate):
            base_path = candidate
        else:
            try:
                base_path = resolve_scenario_path(base_arg)
            except ScenarioError:
                r.error("base", f"{_show(base_arg)} is neither a file next to {label} nor a built-in scenario")
        if base_path is not None:
            try:
                base_data = load_yaml(base_path)
                parse_scenario(base_data, file=base_path.name)
            except ScenarioError as exc:
                r.problems.extend(exc.problems)
                base_data = None
    base_name = base_path.name if base_path else "the base scenario"

    used: dict[tuple[Token, ...], str] = {}
    varied_used: dict[tuple[Token, ...], str] = {}
    # The base with the overrides applied so far: grid and random paths are checked
    # against it, so an override that shrinks a list cannot leave an index dangling.
    effective = copy.deepcopy(base_data) if isinstance(base_data, dict) else None

    def check(tokens: tuple[Token, ...], where: str, varied: bool = True) -> bool:
        if tokens in used:
            r.error(where, f"{format_field_path(tokens)} is also set by {used[tokens]}")
            return False
        if varied:
            for other, other_where in used.items():
                inner, outer = (other, tokens) if len(other) > len(tokens) else (tokens, other)
                if inner[:len(outer)] == outer and (other in varied_used or outer == tokens):
                    r.error(where, f"{format_field_path(tokens)} overlaps {format_field_path(other)} "
                            f"({other_where}); one would replace the other")
                    return False
        used[tokens] = where
        if varied:
            varied_used[tokens] = where
        if effective is not None:
            touched = varied and any(tokens[:len(o)] == o for o in used if o not in varied_used)
            why = check_field_path(tokens, effective, base_name + (" with the overrides" if touched else ""))
            if why is not None:
                r.error(where, why)
                return False
        return True

    overrides: list[tuple[str, Any]] = []
    ov_node = node.get("overrides")
    flat: list[tuple[tuple[Token, ...], str, Any]] = []
    if ov_node is not None and not isinstance(ov_node, Mapping):
        r.error("overrides", f"expected a mapping field path → value, got {_show(ov_node)}")
    elif ov_node:
        _flatten_overrides(r, ov_node, (), "overrides", flat)
    for tokens, where, value in flat:
        if check(tokens, where, varied=False):
            overrides.append((format_field_path(tokens), value))
            if effective is not None:
                _deep_set(effective, tokens, value)

    grid: list[tuple[str, tuple]] = []
    grid_node = node.get("grid")
    if grid_node is not None:
        if not isinstance(grid_node, Mapping):
            r.error("grid", f"expected a mapping field path → list of values, got {_show(grid_node)}")
        else:
            for key, values in grid_node.items():
                where = f"grid.{key}"
                tokens = parse_field_path(key)
                if tokens is None:
                    r.error(where, NOT_A_FIELD_PATH)
                    continue
                if not isinstance(values, list) or not values:
                    r.error(where, f"expected a non-empty list of values, got {_show(values)}")
                    continue
                if len(values) > MAX_RUNS:
                    r.error(where, f"{len(values)} values; at most {MAX_RUNS} runs per sweep")
                    continue
                seen: set[str] = set()
                for v in values:  # linear: values compared by their JSON text (1 and 1.0 alike)
                    key = json.dumps(_comparable(v), sort_keys=True, default=repr)
                    if key in seen:
                        r.error(where, f"value {one_line(json.dumps(v, default=repr))[:80]} is listed twice")
                    seen.add(key)
                if check(tokens, where):
                    grid.append((format_field_path(tokens), tuple(values)))

    samples, ranges = 0, []
    rnd = r.mapping(node.get("random"), "random", ["samples", "ranges"],
                    ("samples", "ranges") if node.get("random") is not None else ())
    if rnd is not None and node.get("random") is not None:
        samples = r.number(rnd, "samples", "random", 0, low=1, high=MAX_RUNS, integer=True) or 0
        rnode = rnd.get("ranges")
        if "ranges" in rnd and (not isinstance(rnode, Mapping) or not rnode):
            r.error("random.ranges", f"expected a mapping field path → [low, high], got {_show(rnode)}")
        elif isinstance(rnode, Mapping):
            for key, bounds in rnode.items():
                where = f"random.ranges.{key}"
                tokens = parse_field_path(key)
                if tokens is None:
                    r.error(where, NOT_A_FIELD_PATH)
                    continue
                ok = (isinstance(bounds, list) and len(bounds) == 2
                      and all(isinstance(b, (int, float)) and not isinstance(b, bool) and math.isfinite(b)
                              for b in bounds))
                if not ok:
                    r.error(where, f"expected [low, high] (two finite numbers), got {_show(bounds)}")
                    continue
                if bounds[0] > bounds[1]:
                    r.error(where, f"low {bounds[0]} is above high {bounds[1]}")
                    continue
                if check(tokens, where):
                    ranges.append((format_field_path(tokens), float(bounds[0]), float(bounds[1])))

    total = math.prod(len(v) for _, v in grid) * max(samples, 1)
    if total > MAX_RUNS:
        r.error("grid" if grid else "random.samples", f"{total} runs; at most {MAX_RUNS} per sweep")
    if r.problems:
        raise ScenarioError(r.problems)
    return Sweep(name=name, file=file, base=base_path, base_data=base_data, seed=seed,
                 timeout=timeout, retries=retries, overrides=tuple(overrides), grid=tuple(grid),
                 samples=samples, ranges=tuple(ranges))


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


# ----------------------------------------------------------------------------- expansion


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return ",".join(_fmt(v) for v in value)
    return str(value)


def _short_keys(paths: Sequence[str]) -> dict[str, str]:
    """Short, unique names of field paths for folder names (``robots.b.x`` → ``b.x``)."""
    segments = {p: p.split(".") for p in paths}
    length = {p: 2 if len(s) >= 3 else 1 for p, s in segments.items()}
    while True:
        short = {p: ".".join(segments[p][-length[p]:]) for p in paths}
        counts = Counter(short.values())
        clashing = [p for p in paths if counts[short[p]] > 1 and length[p] < len(segments[p])]
        if not clashing:
            return short
        for p in clashing:
            length[p] += 1


def _run_name(index: int, width: int, params: Mapping[str, Any], short: Mapping[str, str]) -> str:
    text = "_".join(f"{short[k]}={_fmt(v)}" for k, v in params.items()) or "base"
    text = re.sub(r"[^A-Za-z0-9._=,+-]", "", text.replace("[", "").replace("]", ""))[:80]
    return f"{index:0{width}d}-{text}"


def expand_sweep(sweep: Sweep) -> list[RunSpec]:
    """Every run of the sweep, in index order, each scenario validated.

    Order: the grid's cartesian product (first key slowest), each point combined with
    every random draw. Draws: ``default_rng(seed).uniform(low, high)`` for each sample,
    ranges in file order.

    Raises:
        ScenarioError: a built scenario is invalid; one line per distinct problem,
            ``"<sweep file> (<runs>): <field path>: <what>"``.
    """
    import numpy as np

    rng = np.random.default_rng(sweep.seed)
    draws = [{p: float(rng.uniform(lo, hi)) for p, lo, hi in sweep.ranges} for _ in range(sweep.samples)]
    grid_points = [dict(zip([p for p, _ in sweep.grid], combo))
                   for combo in itertools.product(*[values for _, values in sweep.grid])]
    combos = [{**g, **d} for g in grid_points for d in (draws or [{}])]
    width = max(3, len(str(len(combos) - 1)))
    short = _short_keys(sweep.varied)

    base = copy.deepcopy(sweep.base_data)
    for path, value in sweep.overrides:
        _deep_set(base, parse_field_path(path), value)
    label = sweep.file.name
    try:
        parse_scenario(base, file="")
    except ScenarioError as exc:
        overridden = {path for path, _ in sweep.overrides}
        lines = []
        for line in exc.problems:
            path, _, what = line.removeprefix(": ").partition(": ")
            lines.append(f"{label}: overrides.{path}: {what}" if path in overridden
                         else f"{label}: {path}: {what} (base {sweep.base.name} with the overrides)")
        raise ScenarioError(lines) from None

    runs: list[RunSpec] = []
    problems: dict[str, list[int]] = {}
    for index, params in enumerate(combos):
        data = copy.deepcopy(base)
        for path, value in params.items():
            _deep_set(data, parse_field_path(path), value)
        try:
            parse_scenario(data, file="")
        except ScenarioError as exc:
            for line in exc.problems:
                problems.setdefault(line.removeprefix(": "), []).append(index)
        runs.append(RunSpec(index, _run_name(index, width, params, short), params, data))
    if problems:
        grid = {path for path, _ in sweep.grid}
        lines = []
        for problem, indices in problems.items():
            path, _, what = problem.partition(": ")
            which = f"run{'s' if len(indices) > 1 else ''} " + ", ".join(map(str, indices[:5])) + (
                f", … ({len(indices)} runs)" if len(indices) > 5 else "")
            if path in params:
                section = "grid" if path in grid else "random.ranges"
                lines.append(f"{label}: {section}.{path}: {what} ({which})")
            else:
                example = runs[indices[0]].label.partition(" (")[2].rstrip(")")
                lines.append(f"{label}: {path}: {what} ({which}{'; ' + example if example else ''})")
        raise ScenarioError(lines)
    return runs


def plan_of(sweep: Sweep, runs: Sequence[RunSpec]) -> dict:
    """The content of ``sweep.json``: what a resumed sweep must match (PLAN_KEYS)."""
    import hashlib

    base_text = json.dumps(sweep.base_data, sort_keys=True, default=repr)
    return json.loads(json.dumps({
        "name": sweep.name,
        "sweep": str(sweep.file.resolve()),
        "base": str(sweep.base.resolve()),
        "base_sha256": hashlib.sha256(base_text.encode()).hexdigest(),
        "seed": sweep.seed,
        "timeout": sweep.timeout,
        "overrides": [[p, v] for p, v in sweep.overrides],
        "varied": sweep.varied,
        "grid": [p for p, _ in sweep.grid],
        "runs": [{"index": r.index, "name": r.name, "params": r.params} for r in runs],
    }, default=repr))


PLAN_KEYS = {
    "base_sha256": "the base scenario's content differs",
    "overrides": "the overrides differ",
    "timeout": "the per-run timeout differs",
    "seed": "the seed of the random draws differs",
    "varied": "the varied fields differ",
    "runs": "the runs differ",
}
"""What a resumed sweep must share with the one in its directory (everything that
changes a run), with the words that name a difference."""


def plan_difference(old: Any, new: dict, plan_file: Path) -> str | None:
    """Why the plan in ``plan_file`` (``old``, parsed JSON) is not ``new``; None if equal
    in every PLAN_KEYS entry."""
    if not isinstance(old, dict) or not isinstance(old.get("runs"), list):
        return f"{plan_file}: not a sweep plan (corrupt or not written by topo-nao batch)"
    for key, words in PLAN_KEYS.items():
        if key not in old:
            return (f"{plan_file}: has no {key!r} (written by an older topo-nao); cannot tell whether it is "
                    "the same sweep; choose another --out")
        if old[key] == new[key]:
            continue
        detail = ""
        if key == "runs":
            if len(old[key]) != len(new[key]):
                detail = f": {len(old[key])} runs there, {len(new[key])} now"
            else:
                k = next(i for i, (a, b) in enumerate(zip(old[key], new[key])) if a != b)
                was = old[key][k].get("params") if isinstance(old[key][k], dict) else old[key][k]
                detail = f": run {k} is {json.dumps(was)[:120]} there, {json.dumps(new[key][k]['params'])[:120]} now"
        elif key == "overrides":
            detail = f": {json.dumps(old[key])[:160]} there, {json.dumps(new[key])[:160]} now"
        elif key != "base_sha256":
            detail = f": {json.dumps(old[key])[:120]} there, {json.dumps(new[key])[:120]} now"
        else:
            detail = f" ({old.get('base', '?')} there, {new['base']} now)"
        return one_line(f"{plan_file}: holds a different sweep: {words}{detail}; choose another --out")
    return None


# ----------------------------------------------------------------------------- faults


def parse_faults(text: str | None) -> dict[int, str]:
    """``"2:crash,3:hang"`` → ``{2: "crash", 3: "hang"}`` (the TOPO_NAO_BATCH_FAULT hook)."""
    out: dict[int, str] = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        index, _, fault = item.partition(":")
        if not index.strip().isdigit() or fault.strip() not in FAULTS:
            raise BatchError(f"{FAULT_ENV}: {item!r}: expected '<run index>:<fault>' with a fault of {', '.join(FAULTS)}")
        out[int(index)] = fault.strip()
    return out


# ----------------------------------------------------------------------------- outcomes


@dataclass(frozen=True)
class RunOutcome:
    """How one run ended, as the sweep saw it.

    Attributes:
        index: the run's index.
        status: ``ok``, ``failed``, ``interrupted`` (stopped by Ctrl-C) or ``not run``.
        reason: failure category ("" when ok): ``criteria missed``, ``diverged``,
            ``aborted``, ``crashed``, ``timeout``, ``invalid scenario``, ``error``.
        detail: the specifics (missed criteria, signal, exception, ...).
        exit_code: the worker process's exit status (negative: killed by that signal).
        wall_s: wall time of the run's process [s].
        resumed: taken from an earlier invocation (``--resume``), not run now.
    """

    index: int
    status: str
    reason: str = ""
    detail: str = ""
    exit_code: int | None = None
    wall_s: float | None = None
    resumed: bool = False

    @property
    def failure(self) -> str:
        """``reason: detail`` (or ``reason``), "" when ok."""
        return f"{self.reason}: {self.detail}" if self.reason and self.detail else self.reason


def read_metrics(run_dir: Path) -> dict | None:
    """The run's metrics.json if it exists and parses (a finished run), else None."""
    try:
        metrics = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    return metrics if isinstance(metrics, dict) and isinstance(metrics.get("status"), str) else None


def is_done(run_dir: Path) -> bool:
    """Whether a run finished in an earlier invocation (``--resume`` skips it)."""
    metrics = read_metrics(run_dir)
    return metrics is not None and metrics.get("status") != "aborted"


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def classify(index: int, run_dir: Path, exit_code: int | None, *, timed_out: bool = False,
             timeout: float = 0.0, wall_s: float | None = None, resumed: bool = False) -> RunOutcome:
    """The outcome of a run from what it left in ``run_dir`` and its process's exit."""
    metrics = read_metrics(run_dir)
    common = dict(exit_code=exit_code, wall_s=wall_s, resumed=resumed)
    if metrics is not None:
        if metrics.get("success"):
            return RunOutcome(index, "ok", **common)
        status = metrics.get("status")
        if status == "completed" and metrics.get("success") is None:
            return RunOutcome(index, "failed", "not judged", "the scenario sets no success criteria", **common)
        if status == "completed":
            criteria = metrics.get("criteria")
            missed = [str(k) for k, c in (criteria.items() if isinstance(criteria, dict) else ())
                      if not (isinstance(c, dict) and c.get("passed"))]
            return RunOutcome(index, "failed", "criteria missed", ",".join(missed), **common)
        return RunOutcome(index, "failed", str(status or "aborted"), one_line(str(metrics.get("reason") or ""))[:200],
                          **common)
    if timed_out:
        return RunOutcome(index, "failed", "timeout", f"after {timeout:g} s", **common)
    try:
        err = json.loads((run_dir / "error.json").read_text())
        return RunOutcome(index, "failed", err["reason"], err.get("detail", ""), **common)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if exit_code is not None and exit_code < 0:
        return RunOutcome(index, "failed", "crashed", _signal_name(-exit_code), **common)
    return RunOutcome(index, "failed", "crashed", f"exit code {exit_code}", **common)


def _write_json(path: Path, data: Any) -> None:
    write_atomic(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(x: Any):
    if hasattr(x, "item"):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _outcome_dict(o: RunOutcome) -> dict:
    return {"index": o.index, "status": o.status, "reason": o.reason, "detail": o.detail,
            "exit_code": o.exit_code, "wall_s": o.wall_s}


# ----------------------------------------------------------------------------- workers


def _worker_env() -> dict[str, str]:
    """The worker's environment: one thread per math library (runs already run in parallel)."""
    env = dict(os.environ)
    for key in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env.setdefault(key, "1")
    return env


def _start_worker(run_dir: Path, fault: str | None) -> subprocess.Popen:
    """Start ``python -m topo_nao.batch_worker run_dir`` in its own session (Ctrl-C in
    the terminal reaches only the sweep, which then stops its workers), output to run.log."""
    cmd = [sys.executable, "-m", "topo_nao.batch_worker", str(run_dir)]
    if fault in ("crash", "kill", "exit", "error", "hang"):
        cmd += ["--fault", fault]
    elif fault in ("die", "die_once"):  # no Ray worker here: the process dies instead
        cmd += ["--fault", "kill"]
    with open(run_dir / "run.log", "wb") as log:
        return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env=_worker_env())


def _kill(process: subprocess.Popen) -> None:
    """Kill the worker and anything it started (its process group)."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass


def _prepare_run_dir(run_dir: Path, spec: RunSpec, label: str) -> None:
    """A clean folder holding only params.json (a rerun starts from nothing)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    for name in (*RUN_OUTPUTS, "metrics.json", "result.json", ".ray-fault-died"):
        (run_dir / name).unlink(missing_ok=True)
    for tmp in run_dir.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    _write_json(run_dir / "params.json", {"index": spec.index, "name": spec.name,
                                          "label": f"{label} ({spec.label})",
                                          "params": spec.params, "scenario": spec.data})


@dataclass
class _Task:
    spec: RunSpec
    run_dir: Path
    fault: str | None
    label: str

    def prepare(self) -> None:
        """Clear the run's folder and write its params.json (just before it starts)."""
        _prepare_run_dir(self.run_dir, self.spec, self.label)


class LocalBackend:
    """Up to ``workers`` runs at a time, each in a fresh process; a run past ``timeout``
    seconds is killed."""

    name = "local"

    def __init__(self, workers: int, timeout: float, poll: float = 0.05):
        self.workers, self.timeout, self.poll = workers, timeout, poll
        self.running: dict[int, tuple[subprocess.Popen, float, _Task]] = {}

    def run(self, tasks: Iterable[_Task], done: Callable[[RunOutcome], None],
            tick: Callable[[], None] = lambda: None) -> None:
        pending = list(tasks)[::-1]
        while pending or self.running:
            while pending and len(self.running) < self.workers:
                task = pending.pop()
                task.prepare()
                self.running[task.spec.index] = (_start_worker(task.run_dir, task.fault), time.monotonic(), task)
            for index, (process, start, task) in list(self.running.items()):
                code = process.poll()
                elapsed = time.monotonic() - start
                if code is None and elapsed <= self.timeout:
                    continue
                timed_out = code is None
                if timed_out:
                    _kill(process)
                    code = process.returncode
                del self.running[index]
                done(classify(index, task.run_dir, code, timed_out=timed_out, timeout=self.timeout,
                              wall_s=elapsed))
            tick()
            time.sleep(self.poll)

    def stop(self) -> list[int]:
        """Kill the running workers; their indices."""
        stopped = list(self.running)
        for process, _, _ in self.running.values():
            _kill(process)
        self.running.clear()
        return stopped


def _ray_task(params: dict, timeout: float, fault: str | None, marker: str) -> dict:
    """One run inside a Ray task: in a temporary folder on the worker's node, in a
    subprocess (so the timeout can kill it); returns the outputs' bytes."""
    if fault in ("die", "die_once"):
        flag = Path(marker)
        if fault == "die" or not flag.exists():
            flag.parent.mkdir(parents=True, exist_ok=True)
            flag.write_text("died\n")
            os._exit(1)  # the Ray worker process dies: Ray retries the task
        fault = None
    with tempfile.TemporaryDirectory(prefix="topo-nao-run-") as tmp:
        run_dir = Path(tmp)
        _write_json(run_dir / "params.json", params)
        start = time.monotonic()
        process = _start_worker(run_dir, fault)
        timed_out = False
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            _kill(process)
        wall = time.monotonic() - start
        files = {name: (run_dir / name).read_bytes()
                 for name in (*RUN_OUTPUTS, "metrics.json") if (run_dir / name).is_file()}
    return {"exit_code": process.returncode, "timed_out": timed_out, "wall_s": wall, "files": files,
            "node": os.uname().nodename}


class RayBackend:
    """Runs as Ray tasks (``max_retries`` after a worker process died), at most
    ``workers`` in flight (default: the cluster's CPUs)."""

    name = "ray"

    def __init__(self, workers: int | None, timeout: float, retries: int, address: str | None,
                 log: Callable[[str], None] = lambda s: None):
        try:
            import ray
        except ImportError:
            raise BatchError("--backend ray: ray is not installed; install topo-nao[ray] "
                             "(pip install 'topo-nao[ray]')") from None
        self.ray = ray
        self.timeout, self.retries = timeout, retries
        address = address or os.environ.get("RAY_ADDRESS") or None
        kwargs: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False,
                                      configure_logging=False)
        if address is None and workers:
            kwargs["num_cpus"] = workers
        try:
            ray.init(address=address, **kwargs)
        except Exception as exc:  # noqa: BLE001 - Ray raises several kinds
            raise BatchError(f"--ray-address/RAY_ADDRESS: cannot connect to Ray at {address}: {exc}") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = workers or cpus
        log(f"ray: {'connected to ' + address if address else 'local instance'}, {cpus} CPUs, "
            f"{self.workers} runs in flight")
        self.task = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False)(_ray_task)
        self.inflight: dict[Any, tuple[_Task, float]] = {}

    def _receive(self, task: _Task, start: float, ref) -> RunOutcome:
        index = task.spec.index
        try:
            out = self.ray.get(ref)
        except self.ray.exceptions.WorkerCrashedError:
            return RunOutcome(index, "failed", "crashed", f"Ray worker died ({self.retries} retries)",
                              wall_s=time.monotonic() - start)
        except self.ray.exceptions.RayError as exc:
            return RunOutcome(index, "failed", "error", f"{type(exc).__name__}: {str(exc).splitlines()[0]}",
                              wall_s=time.monotonic() - start)
        files = out["files"]
        for name in RUN_OUTPUTS:
            if name in files:
                write_atomic(task.run_dir / name, files[name])
        if "metrics.json" in files:
            write_atomic(task.run_dir / "metrics.json", files["metrics.json"])
        return classify(index, task.run_dir, out["exit_code"], timed_out=out["timed_out"],
                        timeout=self.timeout, wall_s=out["wall_s"])

    def run(self, tasks: Iterable[_Task], done: Callable[[RunOutcome], None],
            tick: Callable[[], None] = lambda: None) -> None:
        pending = list(tasks)[::-1]
        # A task waits at most for all its attempts to time out, plus start-up slack.
        deadline = self.timeout * (self.retries + 1) + 120.0
        while pending or self.inflight:
            while pending and len(self.inflight) < self.workers:
                task = pending.pop()
                task.prepare()
                params = json.loads((task.run_dir / "params.json").read_text())
                ref = self.task.remote(params, self.timeout, task.fault, str(task.run_dir / ".ray-fault-died"))
                self.inflight[ref] = (task, time.monotonic())
            ready, _ = self.ray.wait(list(self.inflight), num_returns=1, timeout=0.2)
            for ref in ready:
                task, start = self.inflight.pop(ref)
                done(self._receive(task, start, ref))
            now = time.monotonic()
            for ref, (task, start) in list(self.inflight.items()):
                if now - start > deadline:
                    self.ray.cancel(ref, force=True)
                    del self.inflight[ref]
                    done(RunOutcome(task.spec.index, "failed", "timeout",
                                    f"after {now - start:.0f} s (Ray task never returned)", wall_s=now - start))
            tick()

    def stop(self) -> list[int]:
        stopped = [task.spec.index for task, _ in self.inflight.values()]
        for ref in self.inflight:
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - already finished or gone
                pass
        self.inflight.clear()
        return stopped

    def close(self) -> None:
        self.ray.shutdown()


# ----------------------------------------------------------------------------- progress


class SweepProgress:
    """Runs done, failed and the ETA on stderr: one redrawn line on a terminal, else one
    line per finished run."""

    def __init__(self, total: int, skipped: int, stream=sys.stderr, tty: bool | None = None):
        self.total, self.skipped, self.stream = total, skipped, stream
        self.tty = stream.isatty() if tty is None else tty
        self.start = time.monotonic()
        self.done = self.failed = 0
        self.last = 0.0

    def _line(self) -> str:
        finished = self.skipped + self.done
        frac = finished / max(self.total, 1)
        elapsed = time.monotonic() - self.start
        remaining = self.total - finished
        eta = f"{elapsed / self.done * remaining:.0f} s" if self.done else "?"
        bar = "#" * int(24 * frac)
        return (f"[{bar:<24}] {finished}/{self.total} runs, {self.failed} failed, "
                f"{elapsed:.0f} s elapsed, eta {eta}")

    def finished(self, outcome: RunOutcome, name: str) -> None:
        self.done += 1
        self.failed += outcome.status != "ok"
        if self.tty:
            self.tick(force=True)
        else:
            what = "ok" if outcome.status == "ok" else outcome.failure
            finished = self.skipped + self.done
            elapsed = time.monotonic() - self.start
            eta = elapsed / self.done * (self.total - finished)
            self.stream.write(f"[{finished}/{self.total}] {name}: {what} ({outcome.wall_s or 0:.1f} s); "
                              f"{self.failed} failed, eta {eta:.0f} s\n")
            self.stream.flush()

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.tty and (force or now - self.last > 0.5):
            self.last = now
            self.stream.write("\r" + self._line() + "\033[K")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


# ----------------------------------------------------------------------------- summary

KEY_METRICS = ("writhe_error_max", "max_penetration_m", "max_foot_slip_m", "fell", "qp_fallback",
               "control_ms_median", "realtime_factor", "wall_s")
"""Per-run metrics in summary.csv besides each pair's final writhe and writhe error."""

MEDIAN_METRICS = ("writhe_error_max", "max_penetration_m", "max_foot_slip_m", "control_ms_median",
                  "realtime_factor", "wall_s")


def key_metrics(metrics: dict | None, wall_s: float | None) -> dict[str, Any]:
    """The summary columns of one run from its metrics.json (None: no metrics)."""
    out: dict[str, Any] = {"sim_status": "", "wall_s": wall_s}
    if metrics is None:
        return out
    pairs = [p for p in metrics.get("pairs") or [] if isinstance(p, dict)] if isinstance(metrics.get("pairs"), list) else []
    robots = {k: r for k, r in metrics.get("robots").items() if isinstance(r, dict)} \
        if isinstance(metrics.get("robots"), dict) else {}
    errors = [p.get("writhe_error") for p in pairs if p.get("writhe_error") is not None]
    slips = [r.get("max_foot_slip_m") for r in robots.values() if r.get("max_foot_slip_m") is not None]
    out.update({
        "sim_status": metrics.get("status", ""),
        "writhe_error_max": max(errors) if errors else None,
        "max_penetration_m": metrics.get("max_penetration_m"),
        "max_foot_slip_m": max(slips) if slips else None,
        "fell": ",".join(name for name, r in robots.items() if r.get("fell")),
        "qp_fallback": _get(metrics, "qp", "fallback"),
        "control_ms_median": _get(metrics, "timing_ms", "control", "median"),
        "realtime_factor": metrics.get("realtime_factor"),
    })
    for p in pairs:
        final = p.get("final") if isinstance(p.get("final"), dict) else {}
        out[f"{p.get('name')}.writhe"] = final.get("writhe")
        out[f"{p.get('name')}.writhe_error"] = p.get("writhe_error")
    return out


def _get(data: Any, *keys: str) -> Any:
    """``data[k1][k2]...`` or None where a level is missing or not a mapping (a corrupt file)."""
    for key in keys:
        if not isinstance(data, dict):
            return None
        data = data.get(key)
    return data


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return value


def summary_rows(plan: dict, runs_dir: Path, outcomes: Mapping[int, RunOutcome]) -> list[dict]:
    """One row per run of the plan: parameters, outcome and key metrics."""
    rows = []
    for run in plan["runs"]:
        o = outcomes.get(run["index"]) or RunOutcome(run["index"], "not run")
        row: dict[str, Any] = {"index": run["index"], "name": run["name"], **run["params"],
                               "status": o.status,
                               "success": (o.status == "ok") if o.status in ("ok", "failed") else None,
                               "reason": o.reason, "detail": o.detail, "exit_code": o.exit_code}
        row.update(key_metrics(read_metrics(runs_dir / run["name"]), o.wall_s))
        rows.append(row)
    return rows


def _median(values: Iterable[Any]) -> float | None:
    xs = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
          and math.isfinite(v)]
    return statistics.median(xs) if xs else None


def summarise(plan: dict, rows: Sequence[dict], *, wall_s: float, backend: str, workers: int,
              interrupted: bool) -> dict:
    """The content of summary.json."""
    counts = Counter(r["status"] for r in rows)
    finished = counts["ok"] + counts["failed"]
    by_parameter = {}
    for p in plan["grid"]:
        stats: dict[str, dict] = {}
        for r in rows:
            if r["status"] in ("ok", "failed"):
                s = stats.setdefault(json.dumps(r[p]), {"value": r[p], "runs": 0, "ok": 0})
                s["runs"] += 1
                s["ok"] += r["status"] == "ok"
        by_parameter[p] = [{**s, "success_rate": s["ok"] / s["runs"]} for s in stats.values()]
    return {
        "name": plan["name"],
        "sweep": plan["sweep"],
        "base": plan["base"],
        "seed": plan["seed"],
        "varied": plan["varied"],
        "runs": len(rows),
        "finished": finished,
        "ok": counts["ok"],
        "failed": counts["failed"],
        "interrupted": counts["interrupted"],
        "not_run": counts["not run"],
        "resumed": sum(1 for r in rows if r.get("_resumed")),
        "success_rate": counts["ok"] / finished if finished else None,
        "failures": dict(Counter(r["reason"] for r in rows if r["status"] == "failed").most_common()),
        "medians": {m: _median(r.get(m) for r in rows if r["status"] in ("ok", "failed"))
                    for m in MEDIAN_METRICS},
        "by_parameter": by_parameter,
        "wall_s": wall_s,
        "backend": backend,
        "workers": workers,
        "complete": not interrupted and counts["not run"] == 0 and counts["interrupted"] == 0,
        "plot": "success.png",
    }


def write_summary(out_dir: Path, plan: dict, rows: Sequence[dict], summary: dict) -> None:
    """summary.csv, summary.json and success.png (atomically; a failed plot is noted in
    summary.json, never fatal)."""
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns and not k.startswith("_")]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _cell(r.get(k)) for k in columns})
    write_atomic(out_dir / "summary.csv", buf.getvalue())
    try:
        png = plot_success(plan, rows)
        write_atomic(out_dir / "success.png", png)
    except Exception as exc:  # noqa: BLE001 - the plot is a convenience
        summary = {**summary, "plot": None, "plot_error": f"{type(exc).__name__}: {exc}"}
    _write_json(out_dir / "summary.json", summary)


_COLOURS = {"ok": "#2ca02c", "criteria missed": "#ff7f0e", "failed": "#d62728", "other": "#7f7f7f"}


def _outcome_colour(row: dict) -> str:
    if row["status"] == "ok":
        return _COLOURS["ok"]
    if row["status"] != "failed":
        return _COLOURS["other"]
    return _COLOURS["criteria missed"] if row["reason"] == "criteria missed" else _COLOURS["failed"]


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def plot_success(plan: dict, rows: Sequence[dict]) -> bytes:
    """A PNG: the outcome of every run over the first two varied parameters, and the
    success rate over each varied parameter (per value, or in 8 bins for many values)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    varied = list(plan["varied"])[:6]
    finished = [r for r in rows if r["status"] in ("ok", "failed")]
    panels = (["scatter"] if len(varied) >= 2 else []) + varied
    if not panels:
        panels = ["overall"]
    ncols = min(3, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.4 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, panel in zip(axes.flat, panels):
        if panel == "overall":
            rate = sum(r["status"] == "ok" for r in finished) / max(len(finished), 1)
            ax.bar(["success"], [rate], color=_COLOURS["ok"])
            ax.set_ylim(0, 1)
            ax.set_ylabel("success rate")
        elif panel == "scatter":
            px, py = varied[0], varied[1]
            pts = [r for r in rows if _numeric([r[px], r[py]])]
            ax.scatter([r[px] for r in pts], [r[py] for r in pts], c=[_outcome_colour(r) for r in pts],
                       s=60, alpha=0.8, edgecolors="k", linewidths=0.5)
            ax.set_xlabel(px)
            ax.set_ylabel(py)
            ax.set_title("outcome of each run")
            ax.margins(0.12)
            fig.legend(handles=[Line2D([], [], marker="o", ls="", color=c, label=k)
                                for k, c in (("ok", _COLOURS["ok"]), ("criteria missed", _COLOURS["criteria missed"]),
                                             ("crashed/timeout/error", _COLOURS["failed"]),
                                             ("not run / interrupted", _COLOURS["other"]))],
                       fontsize=8, loc="lower center", ncol=4, frameon=False)
        else:
            values = [r[panel] for r in finished]
            distinct = sorted({json.dumps(v) for v in values}, key=lambda s: json.loads(s)
                              if _numeric([json.loads(s)]) else 0)
            if _numeric(values) and len(distinct) > 8:
                lo, hi = min(values), max(values)
                edges = [lo + (hi - lo) * k / 8 for k in range(9)]
                xs, rates, ns = [], [], []
                for a, b in zip(edges, edges[1:]):
                    inside = [r for r in finished if a <= r[panel] <= b and (r[panel] < b or b == hi)]
                    if inside:
                        xs.append((a + b) / 2)
                        rates.append(sum(r["status"] == "ok" for r in inside) / len(inside))
                        ns.append(len(inside))
            else:
                groups = [[r for r in finished if json.dumps(r[panel]) == d] for d in distinct]
                xs = [json.loads(d) if _numeric([json.loads(d)]) else str(json.loads(d)) for d in distinct]
                rates = [sum(r["status"] == "ok" for r in g) / len(g) for g in groups]
                ns = [len(g) for g in groups]
            ax.plot(xs, rates, "o-", color=_COLOURS["ok"])
            for x, y, n in zip(xs, rates, ns):
                ax.annotate(f"n={n}", (x, y), textcoords="offset points", xytext=(0, 6),
                            ha="center", fontsize=7)
            ax.set_ylim(-0.05, 1.12)
            ax.margins(x=0.08)
            ax.set_xlabel(panel)
            ax.set_ylabel("success rate")
        ax.grid(alpha=0.3)
    ok = sum(r["status"] == "ok" for r in finished)
    fig.suptitle(f"{plan['name']}: {ok}/{len(finished)} runs succeeded", fontsize=11)
    fig.tight_layout(rect=(0, 0.07 if "scatter" in panels else 0, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


# ----------------------------------------------------------------------------- the sweep


@dataclass(frozen=True)
class SweepResult:
    """Outcome of a sweep: summary.json's content, the exit code, the sweep directory."""

    summary: dict
    exit_code: int
    out_dir: Path


def default_sweep_dir(sweep: Sweep, root: Path = Path("runs")) -> Path:
    """Create ``runs/<sweep>-<YYYYmmdd-HHMMSS>`` (``-2``… if taken), exclusively."""
    return timestamped_dir(sweep.name, root)


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def run_sweep(sweep: Sweep, out_dir: Path | None = None, *, backend: str = "local",
              workers: int | None = None, ray_address: str | None = None, resume: bool = False,
              progress: SweepProgress | bool | None = None,
              log: Callable[[str], None] = lambda s: print(s, file=sys.stderr)) -> SweepResult:
    """Run every run of ``sweep`` not yet done, then write the summary.

    Args:
        sweep: a validated sweep.
        out_dir: the sweep directory (default ``runs/<sweep>-<timestamp>``).
        backend: ``local`` (process pool) or ``ray``.
        workers: runs at a time (default: the cores here; Ray: the cluster's CPUs).
        ray_address: Ray cluster address (default ``$RAY_ADDRESS``; neither: a local instance).
        resume: finish a sweep in ``out_dir``, skipping its done runs.
        progress: a progress display (default one on stderr; False: none).
        log: where one-line notes go.

    Returns:
        SweepResult; exit code 0 every run succeeded, 1 some run failed, 3 interrupted.

    Raises:
        ScenarioError: a built scenario is invalid (nothing has run).
        BatchError: the directory holds another sweep, the backend is unavailable, or
            the fault hook is malformed.
    """
    start = time.monotonic()
    runs = expand_sweep(sweep)
    faults = parse_faults(os.environ.get(FAULT_ENV))
    plan = plan_of(sweep, runs)
    if out_dir is not None:
        out_dir = Path(out_dir)
        check_out_dir(out_dir)
        plan_file = out_dir / "sweep.json"
        if plan_file.exists() or plan_file.is_symlink():
            if not resume:
                raise BatchError(f"{out_dir}: already holds a sweep; pass --resume to finish it, or choose another --out")
            try:
                old = json.loads(plan_file.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise BatchError(one_line(f"{plan_file}: cannot be read as a sweep plan ({type(exc).__name__}: "
                                          f"{str(exc)[:100]}); choose another --out")) from None
            why = plan_difference(old, plan, plan_file)
            if why is not None:
                raise BatchError(why)
    if backend == "ray":  # before anything is written: a failure here leaves no directory behind
        engine: LocalBackend | RayBackend = RayBackend(workers, sweep.timeout, sweep.retries, ray_address, log)
    elif backend == "local":
        engine = LocalBackend(workers or default_workers(), sweep.timeout)
    else:
        raise BatchError(f"--backend: {backend!r} is not a backend; backends: local, ray")
    try:
        out_dir = make_dir(out_dir) if out_dir is not None else default_sweep_dir(sweep)
    except OutputError:
        if isinstance(engine, RayBackend):
            engine.close()
        raise
    try:
        return _run_sweep_in(sweep, runs, plan, out_dir, engine, faults, resume, progress, log, start)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure once the directory exists: exit 3, traceback kept
        logged = write_error_log(out_dir, exc) is not None
        raise RunAborted(one_line(f"{type(exc).__name__}: {exc}")[:300], out_dir, logged) from exc


def _run_sweep_in(sweep: Sweep, runs: list[RunSpec], plan: dict, out_dir: Path, engine, faults: dict[int, str],
                  resume: bool, progress, log, start: float) -> SweepResult:
    """run_sweep's body once the sweep directory exists."""
    plan_file = out_dir / "sweep.json"
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    _write_json(plan_file, plan)
    shutil.copyfile(sweep.file, out_dir / ".sweep.yaml.tmp")
    os.replace(out_dir / ".sweep.yaml.tmp", out_dir / "sweep.yaml")

    outcomes: dict[int, RunOutcome] = {}
    resumed: set[int] = set()
    tasks: list[_Task] = []
    for spec in runs:
        run_dir = runs_dir / spec.name
        if resume and is_done(run_dir):
            previous = _read_result(run_dir)
            outcomes[spec.index] = classify(spec.index, run_dir, previous.get("exit_code"),
                                            wall_s=previous.get("wall_s"), resumed=True)
            resumed.add(spec.index)
        else:
            tasks.append(_Task(spec, run_dir, faults.get(spec.index), sweep.file.name))
    if resumed:
        log(f"{sweep.name}: resuming; {len(resumed)} of {len(runs)} runs already done")

    bar = progress if isinstance(progress, SweepProgress) else (
        SweepProgress(len(runs), len(resumed)) if progress is not False else None)

    def done(outcome: RunOutcome) -> None:
        spec = runs[outcome.index]
        outcomes[outcome.index] = outcome
        _write_json(runs_dir / spec.name / "result.json", {**_outcome_dict(outcome), "backend": engine.name})
        if bar is not None:
            bar.finished(outcome, spec.name)

    interrupted = False
    sigterm = _term_as_interrupt()
    try:
        engine.run(tasks, done, bar.tick if bar is not None else (lambda: None))
    except KeyboardInterrupt:
        interrupted = True
        previous_handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            for index in engine.stop():
                outcomes[index] = RunOutcome(index, "interrupted", detail="stopped by Ctrl-C")
        finally:
            signal.signal(signal.SIGINT, previous_handler)
    finally:
        if sigterm is not None:
            signal.signal(signal.SIGTERM, sigterm)
        if bar is not None:
            bar.close()
        if isinstance(engine, RayBackend):
            engine.close()
    wall = time.monotonic() - start

    rows = summary_rows(plan, runs_dir, outcomes)
    for row in rows:
        row["_resumed"] = row["index"] in resumed
    summary = summarise(plan, rows, wall_s=wall, backend=engine.name, workers=engine.workers,
                        interrupted=interrupted)
    with sigint_deferred():  # a Ctrl-C now waits until the summary is written
        write_summary(out_dir, plan, rows, summary)
    if interrupted:
        code = EXIT_ABORTED
    else:
        code = EXIT_SUCCESS if summary["ok"] == summary["runs"] else EXIT_MISSED
    return SweepResult(summary, code, out_dir)


def _term_as_interrupt():
    """Make SIGTERM stop the sweep like Ctrl-C (main thread only); the previous handler."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        return None


def _read_result(run_dir: Path) -> dict:
    try:
        data = json.loads((run_dir / "result.json").read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def summary_lines(result: SweepResult) -> list[str]:
    """What ``topo-nao batch`` prints at the end."""
    s = result.summary
    rate = "n/a" if s["success_rate"] is None else f"{100 * s['success_rate']:.0f}%"
    lines = [f"{s['name']}: {s['ok']}/{s['finished']} runs succeeded (success rate {rate}), "
             f"{s['failed']} failed"
             + (f", {s['interrupted']} interrupted, {s['not_run']} not run" if not s["complete"] else "")
             + (f", {s['resumed']} from an earlier invocation" if s["resumed"] else "")
             + f"; wall {s['wall_s']:.1f} s ({s['backend']}, {s['workers']} workers)"]
    for reason, n in s["failures"].items():
        lines.append(f"  {reason}: {n}")
    lines.append(f"sweep directory: {result.out_dir} (summary.csv, summary.json, success.png)")
    return lines
