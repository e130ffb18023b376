"""The runs of a sweep (:func:`expand_sweep`: grid × random draws, each scenario
validated), the plan written to ``sweep.json`` and what a resumed sweep must share with it.
"""

from __future__ import annotations

import itertools
import json
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from topo_nao.errors import ScenarioError, one_line
from topo_nao.scenario import parse_scenario
from topo_nao.scenario.reader import with_fields
from topo_nao.sweep.schema import RunSpec, Sweep, format_value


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
    text = "_".join(f"{short[k]}={format_value(v)}" for k, v in params.items()) or "base"
    text = re.sub(r"[^A-Za-z0-9._=,+-]", "", text.replace("[", "").replace("]", ""))[:80]
    return f"{index:0{width}d}-{text}"


def expand_sweep(sweep: Sweep, warnings: dict[str, list[int]] | None = None) -> list[RunSpec]:
    """Every run of the sweep, in index order, each scenario validated; with ``warnings``,
    each run's timing warnings (:func:`~topo_nao.scenario.timing.timing_warnings`) added
    to it, warning → the indices of the runs that have it.

    Order: the grid's cartesian product (first key slowest), each point combined with
    every random draw. Draws: ``default_rng(seed).uniform(low, high)`` for each sample,
    ranges in file order.

    Raises:
        ScenarioError: a built scenario is invalid; one line per distinct problem: one the
            base with the overrides has, as theirs (``overrides.<path>: <what>``); one a
            varied field causes, naming its key and the runs that have it
            (``grid.physics_dt: control_dt: <what> (runs 2, 3)``).
    """
    import numpy as np

    rng = np.random.default_rng(sweep.seed)
    draws = [{p: float(rng.uniform(lo, hi)) for p, lo, hi in sweep.ranges} for _ in range(sweep.samples)]
    grid_points = [dict(zip([p for p, _ in sweep.grid], combo))
                   for combo in itertools.product(*[values for _, values in sweep.grid])]
    combos = [{**g, **d} for g in grid_points for d in (draws or [{}])]
    width = max(3, len(str(len(combos) - 1)))
    short = _short_keys(sweep.varied)

    base = with_fields(sweep.base_data, sweep.overrides)
    label = sweep.label or str(sweep.file)
    # A problem the base with the overrides alone has, and the first run too, is the
    # overrides' (or the base's): reported once, as theirs. Any other problem of a run
    # comes from its varied values: reported with the runs that have it, naming the grid
    # or random key whose values cause it.
    alone = set(_problems(base))
    overridden = {path for path, _ in sweep.overrides}
    lines = []
    for problem in _problems(with_fields(base, combos[0].items())):
        path, _, what = problem.partition(": ")
        if _under(path, combos[0]) or problem not in alone:
            continue
        lines.append(f"{label}: overrides.{path}: {what}" if _under(path, overridden)
                     else f"{label}: {path}: {what} (base {sweep.base.name} with the overrides)")
    if lines:
        raise ScenarioError(lines) from None

    runs: list[RunSpec] = []
    problems: dict[str, list[int]] = {}
    ranged = {path for path, _, _ in sweep.ranges}
    for index, params in enumerate(combos):
        data = with_fields(base, params.items())
        try:
            scenario = parse_scenario(data, file="")
            if warnings is not None:
                from topo_nao.scenario.timing import timing_warnings

                for warning in timing_warnings(scenario):
                    warnings.setdefault(warning, []).append(index)
        except ScenarioError as exc:
            for line in exc.problems:
                problem = line.removeprefix(": ")
                path, _, what = problem.partition(": ")
                drawn = _REAL_DRAW.match(what) if path in ranged else None
                if drawn:  # the same for every draw but for the value: one line for the range
                    problem = f"{path}: {_RANGE_TYPE}{drawn.group(1)}"
                problems.setdefault(problem, []).append(index)
        runs.append(RunSpec(index, _run_name(index, width, params, short), params, data))
    if problems:
        raise ScenarioError(_problem_lines(sweep, label, base, alone, combos, runs, problems))
    return runs


def _problems(data: dict) -> list[str]:
    """The problems (``"<field path>: <what>"``) of a scenario's raw data, in order; none if valid."""
    try:
        parse_scenario(data, file="")
    except ScenarioError as exc:
        return list(dict.fromkeys(line.removeprefix(": ") for line in exc.problems))
    return []


_NUMBER = re.compile(r"(?<![\[\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
"""A number in a problem or warning (not an index, not part of a name)."""


def warning_lines(warnings: dict[str, list[int]], runs: int) -> list[str]:
    """The runs' warnings (:func:`expand_sweep`'s ``warnings``), each distinct one once with
    how many of the ``runs`` it applies to; those that differ by their numbers alone (a
    duration drawn from a range) are one line, shown as its first run has it."""
    grouped: dict[str, tuple[str, set[str], list[int]]] = {}
    for text, indices in warnings.items():
        entry = grouped.setdefault(_NUMBER.sub("#", text), (text, set(), []))
        entry[1].add(text)
        entry[2].extend(indices)
    lines = []
    for text, texts, indices in grouped.values():
        indices = sorted(indices)
        shown = ", ".join(map(str, indices[:5])) + (", …" if len(indices) > 5 else "")
        which = (f"all {runs} runs" if len(indices) == runs and runs > 1 else
                 "the run" if runs == 1 else f"{len(indices)} of {runs} runs: {shown}")
        lines.append(f"{text} ({which}{f'; as run {indices[0]} has it' if len(texts) > 1 else ''})")
    return lines


def _problem_lines(sweep: Sweep, label: str, base: dict, alone: set[str], combos: list[dict],
                   runs: list[RunSpec], problems: dict[str, list[int]]) -> list[str]:
    """The lines of the runs' problems: one per problem and the grid or random key(s) that
    cause it (a problem of a random key's draws that differs only by the drawn numbers is
    one line), with the runs that have it."""
    grid = {path for path, _ in sweep.grid}
    ranged = {path for path, _, _ in sweep.ranges}
    section = {p: ("grid" if p in grid else "random.ranges") for p in sweep.varied}
    cache: dict[tuple[str, str], list[str]] = {}

    def alone_with(key: str, value: Any) -> list[str]:
        """The problems of the base with the overrides and ``key`` set to ``value`` alone."""
        text = json.dumps(value, sort_keys=True, default=repr)
        if (key, text) not in cache:
            try:
                cache[key, text] = _problems(with_fields(base, [(key, value)]))
            except Exception:  # noqa: BLE001 - a path only the other keys make valid: not this key alone
                cache[key, text] = []
        return cache[key, text]

    grouped: dict[tuple, tuple[str, list[int], str, str]] = {}  # key → line, runs, said before and after them
    for problem, indices in problems.items():
        path, _, what = problem.partition(": ")
        params = combos[indices[0]]
        if what.startswith(_RANGE_TYPE):
            text = (f"random.ranges.{path}: a range draws real numbers; this field takes "
                    f"{what.removeprefix(_RANGE_TYPE)} (use grid)")
            grouped.setdefault((text,), (text, [], "", ""))[1].extend(indices)
            continue
        varied = _under(path, params)
        if varied is not None:
            keys, text = [varied], f"{section[varied]}.{path}: {what}"
        elif problem in alone:  # the base with the overrides has it too: the varied values leave it
            example = runs[indices[0]].label.partition(" (")[2].rstrip(")")
            text = f"{path}: {what}"
            grouped.setdefault((text,), (text, [], f"base {sweep.base.name} with the overrides; ",
                                         f"; {example}" if example else ""))[1].extend(indices)
            continue
        else:
            keys = [k for k in params if problem in alone_with(k, params[k])] if len(params) > 1 else list(params)
            keys = keys or list(params)  # none alone: their combination
            text = f"{' and '.join(f'{section[k]}.{k}' for k in keys)}: {path}: {what}"
        random_only = all(k in ranged for k in keys)  # drawn numbers differ from run to run
        group = (tuple(keys), path, _NUMBER.sub("#", what) if random_only else what)
        grouped.setdefault(group, (text, [], "", ""))[1].extend(indices)

    lines = []
    for text, indices, before, after in grouped.values():
        indices = sorted(set(indices))
        which = "every run" if len(indices) == len(combos) and len(indices) > 1 else \
            f"run{'s' if len(indices) > 1 else ''} " + ", ".join(map(str, indices[:5])) + (
                f", … ({len(indices)} runs)" if len(indices) > 5 else "")
        lines.append(f"{label}: {text} ({before}{which}{after})")
    return lines


_REAL_DRAW = re.compile(r"expected (.+?), got float [-+0-9.eE]+$")
"""A drawn real number where the field takes another type (``expected an integer, got float 2.27``)."""
_RANGE_TYPE = "\0range draws reals; takes "
"""Marks the grouped problem of a range whose draws the field's type refuses."""


def _under(path: str, roots) -> str | None:
    """The field path of ``roots`` that ``path`` is or lies below (``disturbances[0].body``
    below ``disturbances``), or None."""
    for root in roots:
        if path == root or path.startswith((root + ".", root + "[")):
            return root
    return None


def plan_of(sweep: Sweep, runs: Sequence[RunSpec]) -> dict:
    """The content of ``sweep.json``: what a resumed sweep must match (PLAN_KEYS)."""
    import hashlib

    base_text = json.dumps(sweep.base_data, sort_keys=True, default=repr)
    return json.loads(json.dumps({
        "name": sweep.name,
        "sweep": str(sweep.file.resolve()),
        "base": str(sweep.base.resolve()),
        "base_sha256": hashlib.sha256(base_text.encode()).hexdigest(),
        "base_data": sweep.base_data,  # a resume names the field of the base that differs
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


BASE_NOTES = ("description",)
"""Fields of the base scenario that change no run: a resume over a base edited in these alone goes on."""


def _base_difference(old: Any, new: Any) -> str | None:
    """The first field in which the base data of two plans differ (BASE_NOTES aside), as
    ``robots.b.x is 0.17 there, 0.2 now``; "" where they differ in BASE_NOTES alone; None
    where the old plan holds no copy of its base (an older topo-nao)."""
    if not isinstance(old, dict) or not isinstance(new, dict):
        return None

    def first(a: Any, b: Any, path: str) -> str | None:
        if a == b:
            return None
        if isinstance(a, dict) and isinstance(b, dict):
            for key in [*a, *(k for k in b if k not in a)]:
                if not path and key in BASE_NOTES:
                    continue
                here = first(a.get(key, _ABSENT), b.get(key, _ABSENT), f"{path}.{key}" if path else str(key))
                if here is not None:
                    return here
            return None
        if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            for k, (x, y) in enumerate(zip(a, b)):
                here = first(x, y, f"{path}[{k}]")
                if here is not None:
                    return here
            return None
        shown = ["absent" if v is _ABSENT else json.dumps(v)[:80] for v in (a, b)]
        return f"{path or 'the whole file'} is {shown[0]} there, {shown[1]} now"

    return first(old, new, "") or ""


_ABSENT = object()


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
        if key == "base_sha256":
            field = _base_difference(old.get("base_data"), new.get("base_data"))
            if field == "":  # the bases differ in their description alone: no run changes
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
            where = new["base"] if old.get("base") == new["base"] else f"{old.get('base', '?')} there, {new['base']} now"
            detail = (f": {field} ({where})" if field is not None else
                      f" ({where}; this sweep.json predates the copy of the base that would name the field)")
        return one_line(f"{plan_file}: holds a different sweep: {words}{detail}; choose another --out")
    return None

