"""The robustness sweeps of the holds (issue 20: the four, and the neck hold's reach
envelope) and the partner's control (b alone), and the approach sweep and its control, each run as a 2-run (the approach sweeps: 3-run) version: the same sweep
file with 2 runs and a shorter duration, through the same runner; what summary.json and summary.csv then say about falls, their
cause, invalid draws and contact forces. The full sweeps are for the docs (docs/holding.md)
and whoever checks them."""

from __future__ import annotations

import csv
import json

import pytest
import yaml

from topo_nao.scenario import builtin_scenarios
from topo_nao.sweep import load_sweep, run_sweep
from topo_nao.sweep.schema import resolve_sweep_path

SHORTER = {"sweep-robust-partner": 6.0, "sweep-robust-partner-alone": 6.0, "sweep-robust-holding": 6.0,
           "sweep-robust-mutual-hold": 6.0, "sweep-robust-neck-hold": 11.0, "sweep-robust-neck-reach": 11.0,
           "sweep-robust-partner-steps": 16.0, "sweep-robust-partner-steps-control": 16.0,
           "sweep-robust-partner-approach": 16.0}
"""Each sweep's duration in its short version [s]: the hold window and the push kept in (partner-approach: the
steps, the freeze at 12 s and a window from 14.5 s)."""

RUNS = {"sweep-robust-partner-steps": 3, "sweep-robust-partner-steps-control": 3, "sweep-robust-partner-approach": 3}
"""The runs of a short version (else 2)."""

FROZEN_PEERS = ("sweep-robust-partner", "sweep-robust-partner-steps", "sweep-robust-partner-steps-control",
                "sweep-robust-partner-approach")
"""The sweeps whose every run has its frozen peer."""


def _two_runs(name: str, tmp_path):
    data = yaml.safe_load(resolve_sweep_path(name).read_text())
    data["base"] = str(builtin_scenarios()[data["base"]])
    data["random"]["samples"] = RUNS.get(name, 2) if "grid" not in data else 1  # mutual-hold: 1 draw × 2 robots
    data["overrides"]["duration"] = SHORTER[name]
    path = tmp_path / f"{name}-2.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    # one worker: both runs in one process, one start-up (the suite's other worker has the other core)
    return run_sweep(load_sweep(path), tmp_path / "out", workers=1, progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHORTER))
def test_a_two_run_robust_sweep_reports_falls_causes_and_forces(name, tmp_path):
    result = _two_runs(name, tmp_path)
    s = result.summary
    assert s["runs"] == RUNS.get(name, 2)
    assert s["finished"] + s["invalid"] == s["runs"] and s["not_run"] == 0
    rows = list(csv.DictReader((result.out_dir / "summary.csv").open()))
    counted = [r for r in rows if r["status"] in ("ok", "failed")]
    fallen = [r["name"] for r in counted if r["fell"]]
    assert s["falls"] == len(fallen) and s["fallen_runs"] == fallen  # the runs that fell, named
    assert s["invalid"] == sum(r["status"] == "invalid" for r in rows)
    assert s["success_rate"] == (s["ok"] / s["judged"] if s["judged"] else None)
    if name in FROZEN_PEERS:  # every run has its frozen peer: falls it did not cause are told apart
        assert all(r["frozen_fell"] in ("true", "false") for r in counted)
        caused = sum(r["controller_caused_fall"] == "true" for r in counted)
        assert s["controller_caused_falls"] == caused <= s["falls"]
        metrics = [json.loads((result.out_dir / "runs" / r["name"] / "metrics.json").read_text()) for r in counted]
        assert all("frozen_min_writhe_error" not in m["criteria"] for m in metrics)  # removed by the sweep
        xs = [float(r["robots.b.x"]) for r in counted]
        if name in ("sweep-robust-partner-steps", "sweep-robust-partner-approach"):  # each run's steps sized to its own b (a at the origin, facing +x)
            for x, m in zip(xs, metrics):
                approach = m["robots"]["a"]["approach"]
                g = x - approach["distance_m"]
                assert approach["distance_m"] == 0.17 and approach["gap_m"] == pytest.approx(g, abs=1e-9)
                expected = [] if g <= 0.002 else [("right", round(g, 6)), ("left", round(g, 6))]
                assert [(st["foot"], st["forward_m"]) for st in approach["steps"]] == expected
            # some draw steps (seed 0: the steps sweep's 19.3, 17.1, 17.3 cm; the approach sweep's 18.65 cm, two invalid)
            assert any(m["robots"]["a"]["approach"]["steps"] for m in metrics)
        elif name == "sweep-robust-partner-steps-control":  # the approach removed (robots.a.approach: null)
            assert all("approach" not in m["robots"]["a"] and not m["robots"]["a"].get("footholds") for m in metrics)
    else:
        assert s["controller_caused_falls"] is None  # no frozen comparison in the base
    forces = [float(r["p95_force_n"]) for r in counted]
    assert s["contact_forces"]["p95_force_n"]["max"] == pytest.approx(max(forces)) if forces else True
    peaks = [float(r["frame_peak_force_n"]) for r in counted]
    assert all(p >= q for p, q in zip(peaks, forces))


def _metrics(fell: tuple[str, ...], frozen_fell: bool | None, p95: float, peak: float) -> dict:
    """A metrics.json's entries the sweep summary reads: robots a and b, the frozen peer (None: none)."""
    data = {"status": "completed", "robots": {r: {"fell": r in fell, "max_foot_slip_m": 0.001} for r in "ab"},
            "contact": {"a-b": {"p95_force_n": p95, "frame_peak_force_n": peak}}, "pairs": []}
    if frozen_fell is not None:
        data["comparison"] = {"frozen": {"fell": frozen_fell}}
    return data


def test_the_summary_counts_falls_and_tells_apart_those_the_controller_caused(tmp_path):
    """The 2-run sweeps above end with nobody falling, so this checks the bookkeeping with
    falls: from metrics.json entries (KeyMetrics.read, as summary_rows reads them) a run that
    fell while its frozen peer stood is controller-caused, one whose peer fell too is a fall
    but not caused, an invalid draw is neither; without frozen peers the cause is None; the
    terminal summary names the runs that fell."""
    from topo_nao.sweep.report import KeyMetrics, SummaryRow, SweepResult, summarise, summary_lines

    plan = {"name": "s", "sweep": "s.yaml", "base": "partner-moves", "seed": 0, "varied": ["robots.b.x"], "grid": []}
    cases = [("000-a", "failed", _metrics(("b",), False, 3.0, 9.0)),
             ("001-b", "failed", _metrics(("a", "b"), True, 4.5, 7.0)),
             ("002-c", "ok", _metrics((), False, 2.0, 3.0)), ("003-d", "invalid", None)]
    rows = [SummaryRow(k, name, {"robots.b.x": 0.17}, status, metrics=None if m is None else KeyMetrics.read(m))
            for k, (name, status, m) in enumerate(cases)]
    s = summarise(plan, rows, wall_s=10.0, backend="local", workers=2, interrupted=False)
    assert (s["falls"], s["fallen_runs"], s["controller_caused_falls"], s["invalid"]) == (2, ["000-a", "001-b"], 1, 1)
    assert s["contact_forces"]["p95_force_n"] == {"median": 3.0, "max": 4.5}
    assert s["contact_forces"]["frame_peak_force_n"]["max"] == 9.0
    assert [(r.columns()["fell"], r.columns()["controller_caused_fall"]) for r in rows[:3]] == [
        ("b", True), ("a,b", False), ("", False)]
    line = next(x for x in summary_lines(SweepResult(s, 1, tmp_path)) if x.startswith("  falls"))
    # the runs that fell, then apart the controller-caused ones (not read as the controller-caused ones)
    assert line == "  falls: 2 (runs that fell: 000-a, 001-b); controller-caused (the frozen peer stayed up): 1 (000-a)"
    assert s["controller_caused_runs"] == ["000-a"]
    alone = [SummaryRow(0, "000-a", {"robots.b.x": 0.17}, "failed",
                        metrics=KeyMetrics.read(_metrics(("b",), None, 0.0, 0.0)))]
    s = summarise(plan, alone, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert (s["falls"], s["controller_caused_falls"], s["controller_caused_runs"]) == (1, None, None)
    line = next(x for x in summary_lines(SweepResult(s, 1, tmp_path)) if x.startswith("  falls"))
    assert line == "  falls: 1 (runs that fell: 000-a)"


def _write_runs(tmp_path, runs: dict[str, dict | None]):
    """A sweep directory's plan and runs/<name>/metrics.json from ``runs`` (name → metrics, None:
    no metrics.json), each classified as the runner classifies it: the rows summary.csv gets."""
    from topo_nao.sweep.outcomes import classify
    from topo_nao.sweep.report import summary_rows

    plan = {"name": "s", "sweep": "s.yaml", "base": "holding", "seed": 0, "varied": ["robots.b.x"], "grid": [],
            "runs": [{"index": k, "name": name, "params": {"robots.b.x": 0.17}} for k, name in enumerate(runs)]}
    outcomes = {}
    for k, (name, metrics) in enumerate(runs.items()):
        run_dir = tmp_path / "runs" / name
        run_dir.mkdir(parents=True)
        if metrics is not None:
            (run_dir / "metrics.json").write_text(json.dumps(metrics))
        outcomes[k] = classify(k, run_dir, 1 if metrics is None or not metrics.get("success") else 0)
    return plan, summary_rows(plan, tmp_path / "runs", outcomes)


def test_a_run_whose_variant_fell_is_a_fall_named_with_its_variant(tmp_path):
    """A run succeeds only if its variants do: one whose variant's robot fell (metrics.json
    variants.<name>.robots.<r>.fell, as variants/<name>/metrics.json has it) is counted in falls,
    named in fallen_runs, and summary.csv's fell says which (``tips:a``); controller_caused_falls
    still compares the main run with its frozen peer (a variant's fall is not the controller's
    against that peer)."""
    from topo_nao.sweep.report import summarise, write_summary

    def with_variant(fell: tuple[str, ...], variant_fell: tuple[str, ...]) -> dict:
        m = _metrics(fell, False, 3.0, 4.0)
        m["success"] = False
        m["criteria"] = {"variant tips": {"value": False, "threshold": True, "passed": False}}
        m["variants"] = {"tips": {"status": "completed", "success": False,
                                  "robots": {r: {"fell": r in variant_fell} for r in "ab"}}}
        return m

    plan, rows = _write_runs(tmp_path, {"000-tips": with_variant((), ("a",)), "001-both": with_variant(("b",), ("a",)),
                                        "002-none": with_variant((), ())})
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert (s["falls"], s["fallen_runs"]) == (2, ["000-tips", "001-both"])
    assert s["controller_caused_falls"] == 1  # 001-both: its main run fell, its frozen peer stood
    write_summary(tmp_path, plan, rows, s)
    table = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert [(r["fell"], r["controller_caused_fall"]) for r in table] == [
        ("tips:a", "false"), ("b,tips:a", "true"), ("", "false")]


def test_the_medians_leave_out_runs_that_did_not_complete(tmp_path):
    """A diverged run's figures (a foot slip of 377 m, forces of its exploding state) are not a
    hold's: the medians and contact_forces are over the completed runs alone, and summary.json
    and the terminal say how many were left out. A crashed run (no metrics.json) is left out
    too."""
    from topo_nao.sweep.report import SweepResult, summarise, summary_lines

    def run(slip: float, p95: float, status: str = "completed") -> dict:
        m = _metrics((), None, p95, p95 + 1.0)
        m["robots"]["a"]["max_foot_slip_m"] = slip
        m.update(status=status, success=False, criteria={"upright": {"value": True, "threshold": True, "passed": True},
                                                         "max_foot_slip_m": {"value": slip, "passed": slip < 0.01}})
        return m

    plan, rows = _write_runs(tmp_path, {"000-a": run(0.001, 3.0), "001-b": run(377.0, 900.0, "diverged"),
                                        "002-c": run(0.003, 4.0), "003-d": None})
    assert [(r.status, r.reason) for r in rows] == [("failed", "criteria missed"), ("failed", "diverged"),
                                                    ("failed", "criteria missed"), ("failed", "crashed")]
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert s["medians"]["max_foot_slip_m"] == pytest.approx(0.002)
    assert s["contact_forces"]["p95_force_n"] == {"median": 3.5, "max": 4.0}
    assert (s["medians_runs"], s["medians_left_out"]) == (2, 2)
    lines = summary_lines(SweepResult(s, 1, tmp_path))
    assert "  medians and contact forces leave out 2 runs: 2 that did not complete (diverged, aborted, crashed, " \
           "timed out)" in lines


SHORT_WINDOW = ("the hold window 4-4.4 s holds 21 control frame(s), fewer than 25 (0.5 s): its hold criteria are "
                "not judged and the run cannot succeed (lengthen the run, or set success.hold_window)")


def _judged(p95: float, window_frames: int | None = None, success: bool | None = True) -> dict:
    """A completed run's metrics.json: its criteria passed (success True), one missed (False),
    none set (None); with ``window_frames`` a hold window too short to judge its window criteria."""
    m = _metrics((), None, p95, p95 + 1.0)
    m.update(success=success, judged=success is not None, hold_window_frames=window_frames or 51, warnings=[],
             criteria={} if success is None else {
                 "upright": {"value": True, "threshold": True, "passed": True},
                 "max_foot_slip_m": {"value": 0.001, "threshold": 0.01, "passed": bool(success)}})
    if window_frames is not None:
        m["success"] = False
        m["warnings"] = [SHORT_WINDOW]
        m["criteria"]["writhe_error_max"] = {"value": None, "threshold": 0.1, "passed": False, "judged": False,
                                             "note": f"not judged (window of {window_frames} frames)"}
    return m


def test_finished_counts_the_runs_that_completed_unjudged(tmp_path):
    """summary.json `finished` (the runs that ran to an outcome, failed ones included, as
    runs_per_core_minute counts them) was ok + failed: 0 for a sweep whose every run
    completed with no criteria. It counts them now; `judged` is the success rate's runs."""
    from topo_nao.sweep.report import summarise, summary_lines, SweepResult

    unjudged = _judged(3.0, success=None)
    plan, rows = _write_runs(tmp_path, {"000-a": unjudged, "001-b": unjudged})
    assert [(r.status, r.reason) for r in rows] == [("not judged", "no success criteria")] * 2
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert (s["runs"], s["finished"], s["not_judged"], s["success_rate"]) == (2, 2, 2, None)
    assert s["judged"] == 0
    assert summary_lines(SweepResult(s, 1, tmp_path))[0].startswith(f"{plan['name']}: 0/0 runs succeeded (success "
                                                                     "rate n/a), 0 failed, 2 not judged")


def test_a_run_whose_hold_window_is_too_short_is_not_judged_not_missed(tmp_path):
    """A run whose window criteria could not be judged ('not judged (window of 21 frames)', with
    its warning) has not missed them: it is 'not judged' (reason 'hold window too short'),
    outside the success rate, its window figures outside the contact forces and medians, and
    the terminal gives its warning once for all such runs. A run that missed a judged criterion
    as well is 'criteria missed', naming only the judged ones it missed."""
    from topo_nao.sweep.report import SweepResult, summarise, summary_lines, write_summary

    missed_too = _judged(5.0, window_frames=21, success=False)
    plan, rows = _write_runs(tmp_path, {"000-short": _judged(50.0, window_frames=21),
                                        "001-short": _judged(60.0, window_frames=21),
                                        "002-ok": _judged(3.0), "003-missed": _judged(4.0, success=False),
                                        "004-both": missed_too})
    assert [(r.status, r.reason, r.detail, r.success) for r in rows] == [
        ("not judged", "hold window too short", "window of 21 frames: writhe_error_max", None),
        ("not judged", "hold window too short", "window of 21 frames: writhe_error_max", None),
        ("ok", "", "", True), ("failed", "criteria missed", "max_foot_slip_m", False),
        ("failed", "criteria missed", "max_foot_slip_m", False)]
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert (s["finished"], s["judged"], s["ok"], s["failed"], s["not_judged"]) == (5, 3, 1, 2, 2)
    assert s["success_rate"] == pytest.approx(1 / 3)
    assert s["failures"] == {"criteria missed": 2} and s["not_judged_reasons"] == {"hold window too short": 2}
    assert s["contact_forces"]["p95_force_n"] == {"median": 3.5, "max": 4.0}  # the judged windows' only
    assert s["medians_left_out_why"] == {"not completed": 0, "hold window too short": 3}
    write_summary(tmp_path, plan, rows, s)
    table = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert [(r["status"], r["success"], r["reason"]) for r in table[:3]] == [
        ("not judged", "", "hold window too short"), ("not judged", "", "hold window too short"), ("ok", "true", "")]
    lines = summary_lines(SweepResult(s, 1, tmp_path))
    assert lines[0].startswith("s: 1/3 runs succeeded (success rate 33%), 2 failed, 2 not judged (not counted); ")
    assert "  not judged (hold window too short): 2" in lines
    warnings = [line for line in lines if SHORT_WINDOW in line]
    assert warnings == [f"  warning (3 runs: 000-short, 001-short, 004-both): {SHORT_WINDOW}"]


def test_a_sweep_that_judges_nothing_has_no_success_rate(tmp_path):
    """Runs without criteria (``overrides: {success: null}``: success null, judged false) are
    not judged, not failed: success null in summary.csv, the success rate null (n/a)."""
    from topo_nao.sweep.report import SweepResult, summarise, summary_lines, write_summary

    plan, rows = _write_runs(tmp_path, {"000-a": _judged(3.0, success=None), "001-b": _judged(4.0, success=None)})
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert s["success_rate"] is None and (s["ok"], s["failed"], s["not_judged"]) == (0, 0, 2)
    assert s["not_judged_reasons"] == {"no success criteria": 2} and s["failures"] == {}
    assert s["contact_forces"]["p95_force_n"] == {"median": 3.5, "max": 4.0}  # measured, only not judged
    write_summary(tmp_path, plan, rows, s)
    assert [(r["status"], r["success"]) for r in csv.DictReader((tmp_path / "summary.csv").open())] == [
        ("not judged", ""), ("not judged", "")]
    line = summary_lines(SweepResult(s, 1, tmp_path))[0]
    assert line.startswith("s: 0/0 runs succeeded (success rate n/a), 0 failed, 2 not judged (not counted); "), line


def test_writhe_error_max_is_the_hold_windows_largest_over_the_pairs(tmp_path):
    """summary.csv's and the medians' writhe_error_max is what the criterion of that name
    judges: the largest of the pairs' ``window.writhe_error_max`` (the hold window's), not the
    final frame's error (``<pair>.writhe_error``); a run without window figures has none."""
    from topo_nao.sweep.report import summarise, write_summary

    def with_pairs(*pairs: tuple[str, float, float | None]) -> dict:
        m = _judged(3.0)
        m["pairs"] = [{"name": name, "final": {"writhe": -0.4}, "writhe_error": final,
                       "window": {} if window is None else {"writhe_error_max": window}}
                      for name, final, window in pairs]
        return m

    plan, rows = _write_runs(tmp_path, {"000-a": with_pairs(("hold", 0.017, 0.0295), ("other", 0.02, 0.025)),
                                        "001-b": with_pairs(("hold", 0.01, 0.04), ("other", 0.03, 0.01)),
                                        "002-c": with_pairs(("hold", 0.01, None), ("other", 0.03, None))})
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert s["medians"]["writhe_error_max"] == pytest.approx((0.0295 + 0.04) / 2)
    write_summary(tmp_path, plan, rows, s)
    table = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert [r["writhe_error_max"] for r in table] == ["0.0295", "0.04", ""]
    assert [(r["hold.writhe_error"], r["other.writhe_error"]) for r in table] == [
        ("0.017", "0.02"), ("0.01", "0.03"), ("0.01", "0.03")]


def test_contact_forces_count_only_the_runs_that_measured_them(tmp_path):
    """A kinematic run's contact figures are null (not measured): the sweep's contact_forces
    are over the dynamic runs alone, ``contact_forces_runs`` and the terminal say how many; an
    all-kinematic sweep prints no contact-force medians (no 0 N)."""
    from topo_nao.sweep.report import SweepResult, summarise, summary_lines

    def kinematic() -> dict:
        m = _judged(3.0)
        m["contact"]["a-b"] = dict.fromkeys(("fraction", "mean_force_n", "p95_force_n", "frame_peak_force_n",
                                             "max_force_n"))
        return m

    plan, rows = _write_runs(tmp_path / "mixed", {"000-dyn": _judged(3.0), "001-kin": kinematic()})
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert s["contact_forces"]["p95_force_n"] == {"median": 3.0, "max": 3.0}
    assert (s["contact_forces_runs"], s["medians_runs"]) == (1, 2)
    lines = summary_lines(SweepResult(s, 1, tmp_path))
    assert any(x.startswith("  contact force over 1 of 2 runs (the others measured none: kinematic, or no contact "
                            "entry): p95_force_n median 3.00 N") for x in lines), lines
    plan, rows = _write_runs(tmp_path / "kin", {"000-kin": kinematic(), "001-kin": kinematic()})
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    assert s["contact_forces"]["p95_force_n"] == {"median": None, "max": None} and s["contact_forces_runs"] == 0
    assert not any("contact force over" in x for x in summary_lines(SweepResult(s, 1, tmp_path)))


def test_a_sweep_of_only_invalid_draws_says_so(tmp_path):
    """Every draw invalid: the terminal said '0/0 runs succeeded' and no why; a line now says
    no run was counted because every draw was invalid."""
    from topo_nao.sweep.report import SummaryRow, SweepResult, summarise, summary_lines

    plan = {"name": "s", "sweep": "s.yaml", "base": "holding", "seed": 0, "varied": ["robots.b.x"], "grid": []}
    rows = [SummaryRow(k, f"00{k}", {"robots.b.x": 0.1}, "invalid", metrics=None) for k in range(3)]
    s = summarise(plan, rows, wall_s=1.0, backend="local", workers=1, interrupted=False)
    lines = summary_lines(SweepResult(s, 1, tmp_path))
    assert lines[0].startswith("s: 0/0 runs succeeded") and "3 invalid draws not counted" in lines[0]
    assert "  no run was counted: all 3 draws were invalid (summary.csv says why, per run)" in lines


def test_a_run_whose_criteria_could_not_be_judged_on_a_long_window_is_not_called_too_short(tmp_path):
    """A completed run that met every judged criterion and could not judge others on a full
    window (pushes covering it: the banded force criteria) was classified 'hold window too
    short'; it is 'nothing to judge'."""
    import json

    from topo_nao.sweep import classify

    metrics = {"status": "completed", "success": False, "hold_window_frames": 31,
               "criteria": {"upright": {"passed": True},
                            "contact_p95_force_max": {"passed": False, "judged": False, "note": "not judged (...)"}}}
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    outcome = classify(0, tmp_path, 1)
    assert (outcome.status, outcome.reason, outcome.detail) == ("not judged", "nothing to judge", "contact_p95_force_max")
    metrics["hold_window_frames"] = 3
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    assert classify(0, tmp_path, 1).reason == "hold window too short"
