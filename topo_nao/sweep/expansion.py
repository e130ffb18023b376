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

    base = with_fields(sweep.base_data, sweep.overrides)
    label = sweep.label or str(sweep.file)
    # the base with the overrides, as the first run sees it: a problem of the overrides is
    # reported once, as theirs; one of a varied field, below with the runs that have it
    first = with_fields(base, combos[0].items())
    try:
        parse_scenario(first, file="")
    except ScenarioError as exc:
        overridden = {path for path, _ in sweep.overrides}
        lines = []
        for line in exc.problems:
            path, _, what = line.removeprefix(": ").partition(": ")
            if _under(path, combos[0]):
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
            parse_scenario(data, file="")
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
        grid = {path for path, _ in sweep.grid}
        lines = []
        for problem, indices in problems.items():
            path, _, what = problem.partition(": ")
            which = "every run" if len(indices) == len(combos) and len(indices) > 1 else \
                f"run{'s' if len(indices) > 1 else ''} " + ", ".join(map(str, indices[:5])) + (
                    f", … ({len(indices)} runs)" if len(indices) > 5 else "")
            if what.startswith(_RANGE_TYPE):
                lines.append(f"{label}: random.ranges.{path}: a range draws real numbers; this field takes "
                             f"{what.removeprefix(_RANGE_TYPE)} (use grid) ({which})")
                continue
            varied = _under(path, params)
            if varied is not None:
                section = "grid" if varied in grid else "random.ranges"
                lines.append(f"{label}: {section}.{path}: {what} ({which})")
            else:
                example = runs[indices[0]].label.partition(" (")[2].rstrip(")")
                lines.append(f"{label}: {path}: {what} ({which}{'; ' + example if example else ''})")
        raise ScenarioError(lines)
    return runs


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

