"""A run's results: ``metrics.json`` made from its :class:`~topo_nao.observe.observer.RunSummary`
(judged by the scenario's success criteria), the warnings, and the run directory's files
(``scenario.yaml``, ``timeseries.csv``, ``joints.csv``, ``metrics.json``, written
atomically, metrics.json last) and what clears an earlier run's files from it."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from topo_nao import __version__
from topo_nao.errors import one_line
from topo_nao.control.diagnosis import FAMILY_WORDS, STALLED_TREND
from topo_nao.observe.criteria import (MIN_WINDOW_FRAMES, PUSHES_COVER_WINDOW, SHORT_WINDOW_NOTE, evaluate_criteria,
                                      missed_hold_criteria, not_judged)
from topo_nao.observe.meters import REACH_SHARE
from topo_nao.observe.observer import RunSummary
# RUN_OUTPUTS, DERIVED_OUTPUTS and replace_previous_run live in topo_nao.files (a sweep's parent clears a
# run's folder with them before the run starts, without the simulator's imports); kept importable from here
from topo_nao.files import DERIVED_OUTPUTS, RUN_OUTPUTS, jsonable, replace_previous_run, shown_path, write_atomic  # noqa: F401
from topo_nao.observe.series import csv_text
from topo_nao.robots.index import robot_pair_key
from topo_nao.control.solver_build import proxsuite_build

if TYPE_CHECKING:
    from topo_nao.scenario import Scenario

STATE_RESET_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
"""MuJoCo warnings after which MuJoCo resets the state to qpos0 and goes on: the run
has diverged (the reset would otherwise pass silently as a completed run)."""

FALLBACK_WARNING_FRACTION = 0.5
"""A run whose QP fell back on more than this fraction of its frames is flagged
(``warnings`` in metrics.json and the status line), whatever its criteria say."""


def versions() -> dict[str, str]:
    """Versions of topo-nao and the libraries that shape its results."""
    return {"topo_nao": __version__, "proxsuite_build": proxsuite_build(), **_installed_versions()}


@lru_cache(maxsize=1)
def _installed_versions() -> dict[str, str]:
    """The installed distributions' versions, read once per process (~70 ms of package
    metadata: a sweep's worker runs many runs)."""
    out = {}
    for key, dist in (("mujoco", "mujoco"), ("proxsuite", "proxsuite"), ("mink", "mink"),
                      ("rerun", "rerun-sdk"), ("numpy", "numpy"), ("numba", "numba")):
        try:
            out[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[key] = "not installed"
    return out


def run_metrics(scenario: Scenario, summary: RunSummary, *, status: str, wall_s: float, physics_steps: int,
                contact_keys: Sequence[str] = (), comparison: dict | None = None, variants: dict | None = None,
                reason: str | None = None, mujoco_warnings: Mapping[str, int] | None = None,
                mujoco_messages: Sequence[str] = (), scenario_warnings: Sequence[str] = (),
                diagnosis: Mapping[str, dict] | None = None, later_iterations: dict | None = None) -> dict:
    """metrics.json content (the keys docs/design.md lists, and more) of a run's summary.

    ``comparison`` (the peer runs' entries) is included and judged when given, and so are
    ``variants`` (name → the variant's own outcome: one criterion ``variant <name>`` each,
    met when the variant completed and met its criteria); ``reason`` is set when status is
    not completed; success is decided here, once, over every criterion; ``contact_keys`` are the robot pairs ``"a-b"``
    whose contact the contact criteria judge. ``success`` is None when the scenario sets no
    criterion (nothing was judged); ``warnings`` lists what went wrong whether or not a
    criterion asks (a robot fell, the QP fell back on most frames, no criteria, MuJoCo
    warnings), after ``scenario_warnings`` (what the scenario's times mean: parts starting
    after the end, a hold window too short to judge).

    Every pair gets ``not_judged``: the parts of its hold (writhe, center, density, contact)
    that no criterion judges. When a hold criterion (one of the window's, about the pairs)
    is missed, each pair also gets its ``diagnosis`` (``diagnosis``: pair name → the
    :meth:`~topo_nao.control.diagnosis.StallDiagnosis.summary` entry). ``later_iterations``
    (a kinematic run's solves after each frame's first,
    :meth:`~topo_nao.observe.history.LaterIterations.as_dict`) goes into ``qp`` before the
    criteria are judged."""
    sc = scenario
    simulated = max(0, summary.frames - 1) * sc.control_dt
    t0, t1 = summary.hold_window
    metrics = {
        "scenario": sc.name,
        "mode": sc.mode,
        "seed": sc.seed,
        "status": status,
        "success": False,
        "criteria": {},
        "duration_s": simulated,
        "frames": summary.frames,
        "physics_steps": physics_steps,
        "pairs": [p.as_dict() for p in summary.pairs],
        "max_penetration_m": summary.max_penetration_m,
        "penetration_frames": summary.penetration_frames,
        "robots": {name: r.as_dict() for name, r in summary.robots.items()},
        "timing_ms": {part: stats.as_dict() for part, stats in summary.timing_ms.items()},
        "qp": summary.qp.as_dict(),
        "wall_s": wall_s,
        "realtime_factor": simulated / wall_s if wall_s > 0 else None,
        "versions": versions(),
        "max_tangle_jump": summary.max_tangle_jump,
        "pass_through_frames": summary.pass_through_frames,
        "hold_window_s": [t0, t1],
        "hold_window_frames": summary.hold_window_frames,
        "contact": {pair: contact.as_dict() for pair, contact in summary.contact.items()},
    }
    if later_iterations is not None:
        metrics["qp"]["later_iterations"] = later_iterations
    if comparison is not None:
        metrics["comparison"] = comparison
    criteria = evaluate_criteria(sc.success, metrics, summary, contact_keys=contact_keys,
                                 window_frames=summary.hold_window_frames)
    metrics["criteria"] = criteria
    metrics["judged"] = bool(criteria)
    order = [r.name for r in sc.robots]
    missed_hold = bool(missed_hold_criteria(criteria))  # a hold judged and missed
    for pair, entry in zip(sc.pairs, metrics["pairs"]):
        robots = sorted({pair.paths[0].robot, pair.paths[1].robot}, key=order.index)
        entry["not_judged"] = not_judged(sc.success, robot_pair_key(*robots) if len(robots) == 2 else "", contact_keys)
        if missed_hold and diagnosis and pair.name in diagnosis:
            entry["diagnosis"] = diagnosis[pair.name]
    metrics["success"] = (status == "completed" and all(c["passed"] for c in criteria.values())) if criteria else None
    if status != "completed":
        metrics["reason"] = one_line(reason or status)
    metrics["mujoco_warnings"] = dict(mujoco_warnings or {})
    metrics["mujoco_messages"] = [one_line(m) for m in mujoco_messages]
    metrics["warnings"] = run_warnings(metrics, scenario_warnings)
    if variants is not None:
        metrics["variants"] = variants
        for name, v in variants.items():
            passed = bool(v["success"]) and v["status"] == "completed"
            criteria[f"variant {name}"] = {"value": passed, "threshold": True, "passed": passed}
        metrics["success"] = bool(metrics["success"]) and all(
            c["passed"] for n, c in criteria.items() if n.startswith("variant "))
    return metrics


def run_warnings(metrics: Mapping, scenario_warnings: Sequence[str] = ()) -> list[str]:
    """One line per thing that went wrong in a run, whether or not a criterion asks, after
    the scenario's own (``scenario_warnings``: parts that start after the end, a hold
    window too short to judge)."""
    out = list(scenario_warnings)
    not_judged = {name: c.get("note", "") for name, c in metrics["criteria"].items() if c.get("judged") is False}
    short = [name for name, note in not_judged.items() if note.startswith(SHORT_WINDOW_NOTE)]
    if short and not any("hold window" in w for w in out):  # the window of a run stopped early
        t0, t1 = metrics["hold_window_s"]
        out.append(f"the hold window {t0:g}-{t1:g} s holds {metrics['hold_window_frames']} recorded frame(s), "
                   f"fewer than {MIN_WINDOW_FRAMES}: {', '.join(short)} not judged")
    covered = [name for name, note in not_judged.items() if note == PUSHES_COVER_WINDOW.note]
    if covered:
        out.append(f"{', '.join(covered)} not judged: every frame of the hold window lies within a push or the "
                   "0.5 s after it (leave the hold time after the pushes, or the criteria out)")
    out += [f"{name} {note.removeprefix('not judged (').removesuffix(')').join(('not judged: ', ''))}"
            for name, note in not_judged.items() if name not in short and name not in covered
            and not any(f"success.{name} " in w for w in out)]  # said by the scenario's warnings already
    for name, robot in metrics["robots"].items():
        if robot.get("fell"):
            out.append(f"robot {name} fell")
    frames = max(1, metrics["frames"])
    fallback = metrics["qp"]["fallback"]
    if fallback > FALLBACK_WARNING_FRACTION * frames:
        out.append(f"the QP fell back on {fallback} of {metrics['frames']} frames ({100 * fallback / frames:.0f}%): "
                   "the controller mostly did not move")
    for name, n in metrics["mujoco_warnings"].items():
        if name not in STATE_RESET_WARNINGS:
            out.append(f"MuJoCo {name} raised {n} time(s)")
    if not metrics["criteria"]:
        out.append("no success criteria: nothing was judged (success: null, exit code 1)")
    out += stall_warnings(metrics)
    return out


def stall_warnings(metrics: Mapping) -> list[str]:
    """When a hold missed its target (:func:`~topo_nao.observe.criteria.missed_hold_criteria`),
    one line per pair: what held it back, from the pair's ``diagnosis`` (its writhe, the row
    families at their bounds, whether the objective's own step was blocked by the partner's
    body) and, for a holder with a contact block, its ``robots.<holder>.reach_limits`` (the
    limits active on at least :data:`~topo_nao.observe.meters.REACH_SHARE` of the frames)
    and whether it stayed upright. The one text of both (the terminal prints it as a
    warning)."""
    missed = [f"{k} {c['value']:.3g} (allowed {c['threshold']})" if isinstance(c["value"], float) else k
              for k in missed_hold_criteria(metrics["criteria"]) for c in [metrics["criteria"][k]]]
    if not missed:
        return []
    out, told = [], set()
    for pair in metrics["pairs"]:
        diagnosis = pair.get("diagnosis")
        if diagnosis is None:
            continue
        holder = diagnosis["holder"]
        if metrics["robots"].get(holder, {}).get("controlled") is False:  # driven from outside, or still
            out.append(f"pair {pair['name']} missed {'; '.join(missed)}: its holder {holder} is not topology-"
                       "controlled (driven from outside, or still): the controller's rows did not move it")
            told.add(holder)
            continue
        line = f"pair {pair['name']} missed {'; '.join(missed)}: {stall_words(diagnosis)}"
        if holder not in told and metrics["robots"].get(holder, {}).get("reach_limits") is not None:
            told.add(holder)
            line += f"; {reach_words(holder, metrics['robots'][holder])}"
        out.append(line + sign_hint(diagnosis))
    for name, robot in metrics["robots"].items():  # a holder whose pairs have no diagnosis (none solved)
        if name not in told and robot.get("reach_limits") is not None:
            out.append(f"the hold missed {'; '.join(missed)}: {reach_words(name, robot)}")
    return out


def stall_words(diagnosis: Mapping) -> str:
    """A pair's diagnosis (its metrics.json entry) in words, e.g. ``writhe stalled at +0.01
    (target +0.30): self distance rows active on 100 %, ... of the window's frames; the
    objective's own step would reduce the error on 100 %, blocked by b's body on 0 %``.
    Not stalled, the words say how the error |w − w*| moves (``writhe at +0.18 (target
    +0.30), its error growing by 0.18/s``): the trend is the error's, not the writhe's."""
    w, target = diagnosis["writhe"], diagnosis["target_writhe"]
    if w is None:
        return "no frame in the hold window to diagnose"
    trend = diagnosis["writhe_error_trend_per_s"]  # of |w − w*|: the error's direction, not the writhe's
    at = f"at {w:+.2f} (target {target:+.2f})"
    how = (f"stalled {at}" if trend is None or abs(trend) < STALLED_TREND else
           f"{at}, its error {'still shrinking' if trend < 0 else 'growing'} by {abs(trend):.2f}/s")
    shares = sorted(((s, f) for f, s in diagnosis["active_share"].items() if s > 0), key=lambda x: -x[0])
    rows = ", ".join(f"{FAMILY_WORDS[f]} {'on' if f == 'contact' else 'rows active on'} {100 * s:.0f} %"
                     for s, f in shares[:3]) or "no hard row active on any"
    frames, unsolved = diagnosis.get("frames") or 0, diagnosis.get("unsolved_frames") or 0
    if frames and unsolved >= 0.5 * frames:  # the rows say nothing of frames the QP did not solve
        return (f"writhe {how}: the QP failed on {unsolved} of the window's "
                f"{frames} frames (each fell back to Δq = 0: the controller did not move the robots there)")
    words = f"writhe {how}: {rows} of the window's frames"
    if diagnosis["held_back"]:
        words += (f"; the objective's own step would reduce the error on {100 * diagnosis['held_back_share']:.0f} %, "
                  f"blocked by {diagnosis['partner']}'s body on {100 * diagnosis['blocked_share']:.0f} %")
    return words


def sign_hint(diagnosis: Mapping) -> str:
    """`` — the target sign may be reversed ...`` when the objective's own step was held back
    on most sampled frames with the writhe near zero or on the other side of its target."""
    w, target = diagnosis["writhe"], diagnosis["target_writhe"]
    if w is None or not diagnosis["held_back"] or diagnosis["held_back_share"] < 0.5:
        return ""
    if w * target <= 0 or abs(w) < 0.25 * abs(target):
        return " — the target sign may be reversed for these path directions"
    return ""


def reach_words(name: str, robot: Mapping) -> str:
    """What bounded a holder's reach over the hold window (its ``reach_limits`` active on at
    least :data:`~topo_nao.observe.meters.REACH_SHARE` of the frames), and whether it stayed
    upright."""
    limits = robot["reach_limits"]
    why = [f"{joint} at the end of its range on {100 * share:.0f} % of the frames"
           for joint, share in sorted(limits["arm_joints_at_range"].items(), key=lambda kv: -kv[1])
           if share >= REACH_SHARE]
    for key, words in (("torso_at_tilt_bound", "its torso at the holder's tilt bound"),
                       ("com_at_margin", "its CoM at the support polygon's margin"),
                       ("hold_yielding", "the hold yielding to balance"),
                       ("squeeze_at_max_depth", "its squeeze at contact.max_depth (the force band beyond it)")):
        if (limits.get(key) or 0.0) >= REACH_SHARE:  # None: not applicable (no tilt rows)
            why.append(f"{words} on {100 * limits[key]:.0f} %")
    stance = "stayed upright" if not robot.get("fell") else "fell"
    return (f"what limited {name}'s reach: "
            f"{', '.join(why) or 'no arm joint at the end of its range, no tilt or balance bound'}; "
            f"{name} {stance}")


def write_run_dir(out_dir: Path, scenario: Scenario, series: tuple[list[str], np.ndarray],
                  joints: tuple[list[str], np.ndarray], metrics: Mapping) -> None:
    """scenario.yaml, timeseries.csv, joints.csv (each when it has rows), metrics.json
    (written last) into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_atomic(out_dir / "scenario.yaml", scenario.to_yaml())
    columns, rows = series
    if len(rows):  # CSV lines end in \r\n (the csv module's excel dialect, as before)
        write_atomic(out_dir / "timeseries.csv", csv_text(columns, rows, newline="\r\n"))
    columns, rows = joints
    if len(rows):
        write_atomic(out_dir / "joints.csv", csv_text(columns, rows))
    write_atomic(out_dir / "metrics.json", json.dumps(jsonable(metrics), indent=2) + "\n")
