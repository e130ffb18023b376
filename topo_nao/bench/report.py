"""The summary of the sections (ratios against targets) and the printed table."""

from __future__ import annotations

from topo_nao.bench.timing import PAPER_FRAME_MS, ratio

TARGETS = {
    "control_frame_ms": ("<=", 0.6),
    "paper_speedup": (">=", 20.0),
    "control_frame_vs_mink": ("<=", 1.0),
    "rrtconnect_replan_vs_frame": (">=", 20.0),
    "realtime_factor_without_recording": (">=", 12.0),
    "realtime_factor_with_recording": (">=", 10.0),
    "env_step_vs_run_step": ("<=", 1.3),
    "env_step_vs_frame": ("<=", 1.3),
    "controller_in_run_vs_replay": ("<=", 1.15),
    "observers_ms_per_frame": ("<=", 0.12),
    "recording_ms_per_frame": ("<=", 0.1),
    "cli_help_s": ("<=", 0.3),
    "validate_s": ("<=", 0.3),
    "first_run_compile_s": ("<=", 10.0),
    "tiny_run_s": ("<=", 1.2),
    "sweep_vs_process_per_run": (">=", 2.0),
}
"""What a user should see (the bench issue, the frame and realtime bounds raised by the
speed issue, #13; the Gymnasium step, #26, against the run's whole step and against the
control frame plus its physics; start-up and sweep throughput, #23: a sweep's reused
workers at least twice the runs per core-minute of a process per run; the controller in a
run against its replay, the observers' and the recording's cost per frame, #23); the
reaching ratio has no target."""


def _num(section: dict, *keys):
    """section[k1][k2]... if every step exists and the leaf is a number, else None."""
    x = section
    for k in keys:
        if not isinstance(x, dict) or k not in x:
            return None
        x = x[k]
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def _skip_reason(section: dict, default: str) -> str:
    if isinstance(section, dict):
        for key in ("skipped", "error"):
            if key in section:
                return str(section[key])
    return default


def _or_skipped(value, reason: str):
    return value if value is not None else {"skipped": reason}


def compose(sections: dict) -> dict:
    """Top-level summary keys (control_frame_ms, parts_ms, ratios, rrtconnect,
    realtime_factor, targets) from the sections' dicts."""
    topo, frame = sections.get("topology", {}), sections.get("control_frame", {})
    mink, rrt, phys = sections.get("mink", {}), sections.get("rrtconnect", {}), sections.get("physics", {})
    frame_ms = _num(frame, "control_frame_ms", "median")
    out: dict = {
        "control_frame_ms": _or_skipped(
            {"median": frame_ms, "p95": _num(frame, "control_frame_ms", "p95")} if frame_ms is not None else None,
            _skip_reason(frame, "control frame not measured")),
        "paper_ms": PAPER_FRAME_MS,
        "parts_ms": _or_skipped(
            {k: {"median": _num(frame, "parts_ms", k, "median"), "p95": _num(frame, "parts_ms", k, "p95")}
             for k in frame.get("parts_ms", {})} if frame_ms is not None else None,
            _skip_reason(frame, "control frame not measured")),
    }
    mink_ms = _num(mink, "proxqp", "median")
    mink_daqp = _num(mink, "daqp", "median")
    topoly_us = _num(topo, "topoly", "median_us")
    reach, replan = rrt.get("reach", {}), rrt.get("replan", {})
    rrt_reason = _skip_reason(rrt, "RRT-Connect solved no trial within its budget")
    # against mink: the frames timed interleaved with mink's (same moments, same states),
    # else the two sections' medians
    vs_mink = _num(mink, "interleaved", "ratio_vs_proxqp")
    vs_daqp = _num(mink, "interleaved", "ratio_vs_daqp")
    out["ratios"] = {
        "control_frame_vs_mink": _or_skipped(vs_mink if vs_mink is not None else ratio(frame_ms, mink_ms),
                                             _skip_reason(mink.get("proxqp", mink), "mink not measured")),
        "control_frame_vs_mink_daqp": _or_skipped(vs_daqp if vs_daqp is not None else ratio(frame_ms, mink_daqp),
                                                  _skip_reason(mink.get("daqp", mink), "daqp not measured")),
        "paper_vs_control_frame": _or_skipped(ratio(PAPER_FRAME_MS, frame_ms, 2), "control frame not measured"),
        "rrtconnect_reach_vs_controller": _or_skipped(_num(reach, "ratio_rrtconnect_vs_controller"), rrt_reason),
        "rrtconnect_replan_vs_frame": _or_skipped(_num(replan, "ratio_rrtconnect_vs_frame"), rrt_reason),
        "rrtconnect_replan_topological_goal_vs_frame": _or_skipped(
            _num(replan, "topological_goal", "ratio_rrtconnect_vs_frame"), rrt_reason),
        "writhe_vs_topoly": _or_skipped(ratio(_num(topo, "writhe_numba", "median_us"), topoly_us),
                                        _skip_reason(topo.get("topoly", topo), "topoly not measured")),
    }
    if "skipped" in rrt or "error" in rrt:
        out["rrtconnect"] = {k: {"skipped": rrt_reason} for k in ("reach", "replan", "whole_body", "whole_body_constrained")}
    else:
        out["rrtconnect"] = {k: {"success_rate": _num(rrt, k, "success_rate"), "median_ms": _num(rrt, k, "median_ms")}
                             for k in ("reach", "replan", "whole_body", "whole_body_constrained",
                                       "whole_body_constrained_atlas", "upper_body")}
        for k, v in out["rrtconnect"].items():
            if v["median_ms"] is None:
                v["median_ms"] = {"skipped": "no trial solved within the budget"}
    out["realtime_factor"] = {k: _or_skipped(_num(phys, k, "realtime_factor"), _skip_reason(phys, "physics not measured"))
                              for k in ("with_recording", "without_recording")}
    values = {"control_frame_ms": frame_ms, "paper_speedup": ratio(PAPER_FRAME_MS, frame_ms, 2),
              "control_frame_vs_mink": _num(out["ratios"], "control_frame_vs_mink"),
              "rrtconnect_replan_vs_frame": _num(replan, "ratio_rrtconnect_vs_frame"),
              "realtime_factor_without_recording": _num(phys, "without_recording", "realtime_factor"),
              "realtime_factor_with_recording": _num(phys, "with_recording", "realtime_factor"),
              "env_step_vs_run_step": _num(sections.get("env", {}), "ratio_vs_run_step"),
              "env_step_vs_frame": _num(sections.get("env", {}), "ratio_vs_frame"),
              "controller_in_run_vs_replay": _num(frame, "in_run_vs_replay"),
              "observers_ms_per_frame": _num(sections.get("observers", {}), "per_frame_ms", "observe"),
              "recording_ms_per_frame": _num(phys, "recording_ms_per_frame"),
              "cli_help_s": _num(sections.get("startup", {}), "cli_help_s"),
              "validate_s": _num(sections.get("startup", {}), "validate_s"),
              "first_run_compile_s": _num(sections.get("startup", {}), "first_run_compile_s"),
              "tiny_run_s": _num(sections.get("startup", {}), "tiny_run_s"),
              "sweep_vs_process_per_run": _num(sections.get("sweep", {}), "vs_process_per_run")}
    out["targets"] = {}
    for name, (op, bound) in TARGETS.items():
        v = values[name]
        met = None if v is None else (v <= bound if op == "<=" else v >= bound)
        out["targets"][name] = {"target": f"{op} {bound:g}", "value": v, "met": met}
    return out


def _f(x, fmt: str = "{:.3g}", unit: str = "") -> str:
    if isinstance(x, dict) or x is None:
        return "skipped" if isinstance(x, dict) and "skipped" in x else "–"
    return fmt.format(x) + unit


def format_table(result: dict) -> str:
    """The bench result as a Markdown table (as printed and as in the README)."""
    s = result["sections"]
    topo, frame, mink = s.get("topology", {}), s.get("control_frame", {}), s.get("mink", {})
    rrt, phys, ratios, tg = s.get("rrtconnect", {}), s.get("physics", {}), result["ratios"], result["targets"]

    def met(name):
        t = tg.get(name)
        if t is None:  # a result stored before this target existed
            return f"{TARGETS[name][0]} {TARGETS[name][1]:g} (–)"
        return f"{t['target']} ({'met' if t['met'] else 'missed' if t['met'] is not None else '–'})"

    def rrt_cell(entry):
        if not isinstance(entry, dict) or "success_rate" not in entry:
            return _skip_reason(entry, "skipped")
        med = entry.get("median_ms")
        return (f"{_f(med, '{:.1f}', ' ms') if med is not None else 'no solution'} "
                f"({entry['success_rate'] * 100:.0f}% of {entry['trials']} in {entry['budget_s']:g} s)")

    rows = [("Measured item", "topo-nao", "peer", "ratio", "target")]
    rows.append(("Writhe matrix 19×19, two 20-point polylines",
                 _f(_num(topo, "writhe_numba", "median_us"), "{:.1f}", " µs"),
                 f"topoly.gln (total only): {_f(_num(topo, 'topoly', 'median_us'), '{:.1f}', ' µs')}",
                 _f(ratios["writhe_vs_topoly"], "{:.3f}"), "–"))
    rows.append(("Writhe matrix + gradient, same chains",
                 _f(_num(topo, "writhe_gradient_numba", "median_us"), "{:.1f}", " µs"), "–", "–", "–"))
    fm = result["control_frame_ms"]
    rows.append(("Control frame, holding (median / p95)",
                 f"{_f(_num(fm, 'median'), '{:.2f}')} / {_f(_num(fm, 'p95'), '{:.2f}')} ms",
                 f"paper: {PAPER_FRAME_MS:g} ms", f"{_f(ratios['paper_vs_control_frame'], '{:.1f}')}× faster",
                 f"{met('control_frame_ms')}; {met('paper_speedup')}"))
    parts = result["parts_ms"]
    if "skipped" not in parts:
        rows.append(("… skeleton / topology (GLI, coordinates) / QP (medians)",
                     " / ".join(_f(parts[k]["median"], "{:.3f}") for k in ("skeleton", "topology", "qp")) + " ms",
                     "–", "–", "–"))
        if "qp_build" in parts and "qp_solve" in parts:
            rows.append(("… QP: building the rows / ProxQP solve (medians)",
                         f"{_f(parts['qp_build']['median'], '{:.3f}')} / {_f(parts['qp_solve']['median'], '{:.3f}')} ms",
                         "–", "–", "–"))
    rows.append(("… whole 4 s run's frames (median, start-up included)",
                 _f(_num(frame, "run_ms", "median"), "{:.2f}", " ms"), "–", "–", "–"))
    rows.append(("… the same 50 frames solved in the run (median) vs their replay above",
                 _f(_num(frame, "in_run_ms", "median"), "{:.2f}", " ms"),
                 f"replay: {_f(_num(fm, 'median'), '{:.2f}', ' ms')}",
                 _f(_num(frame, "in_run_vs_replay"), "{:.2f}"), met("controller_in_run_vs_replay")))
    rows.append(("Plain IK frame (feet, CoM, posture, limits; no topology; interleaved)", "–",
                 f"mink solve_ik proxqp: {_f(_num(mink, 'proxqp', 'median'), '{:.2f}', ' ms')}; "
                 f"daqp: {_f(_num(mink, 'daqp', 'median'), '{:.2f}', ' ms')}",
                 f"{_f(ratios['control_frame_vs_mink'], '{:.2f}')} (daqp {_f(ratios['control_frame_vs_mink_daqp'], '{:.2f}')})",
                 met("control_frame_vs_mink")))
    reach = rrt.get("reach", {})
    rows.append(("a. Reaching, a's 8 arm joints: stand → hold",
                 f"{_f(_num(reach, 'controller', 'reach_ms'), '{:.0f}', ' ms')} ({_f(_num(reach, 'controller', 'frames'), '{:.0f}')} frames)",
                 f"RRT-Connect: {rrt_cell(reach)}", _f(ratios["rrtconnect_reach_vs_controller"], "{:.3f}"), "none"))
    replan = rrt.get("replan", {})
    rows.append(("b. Re-plan, partner-moves, every 0.25 s (goal: controller's posture)",
                 f"1 frame: {_f(_num(replan, 'controller', 'frame_ms', 'median'), '{:.2f}', ' ms')}",
                 f"RRT-Connect: {rrt_cell(replan)}", _f(ratios["rrtconnect_replan_vs_frame"], "{:.1f}"),
                 met("rrtconnect_replan_vs_frame")))
    rows.append(("… same events, goal only topological (abs(w) ≥ 0.4)", "1 frame",
                 f"RRT-Connect: {rrt_cell(replan.get('topological_goal', {}))}",
                 _f(ratios["rrtconnect_replan_topological_goal_vs_frame"], "{:.1f}"), "–"))
    for key, label in (("whole_body", "c. Whole body, 25 joints, balance, goal abs(w) ≥ 0.4"),
                       ("whole_body_constrained", "… same, feet-planted manifold + floating base (OMPL projected)"),
                       ("whole_body_constrained_atlas", "… same, OMPL atlas"),
                       ("upper_body", "… upper body only, 14 joints (legs fixed)")):
        e = rrt.get(key, {})
        c = e.get("controller", {}) if isinstance(e, dict) else {}
        ctrl = (f"{c.get('success_rate', 0) * 100:.0f}% (deterministic), {_f(c.get('time_ms'), '{:.0f}', ' ms')}"
                if c else "–")
        rows.append((label, ctrl, f"RRT-Connect: {rrt_cell(e)}", "–", "–"))
    rows.append(("mj_step, two-robot scene with contacts",
                 f"{_f(_num(phys, 'mj_step_per_s'), '{:,.0f}')} steps/s ({_f(_num(phys, 'contacts'), '{:.0f}')} contacts)",
                 "–", "–", "–"))
    rows.append(("Dynamic holding run, realtime factor",
                 f"{_f(_num(phys, 'without_recording', 'realtime_factor'), '{:.1f}')}× without recording, "
                 f"{_f(_num(phys, 'with_recording', 'realtime_factor'), '{:.1f}')}× with",
                 "–", "–", f"{met('realtime_factor_without_recording')}; {met('realtime_factor_with_recording')}"))
    whole = _num(phys, "recording_whole_ms_per_frame")  # absent from benches before it was measured
    rows.append(("… the recording per control frame (each recorded run over the unrecorded one before it)",
                 _f(_num(phys, "recording_ms_per_frame"), "{:.3f}", " ms")
                 + ("" if whole is None else f"; {_f(whole, '{:.3f}', ' ms')} with its start (static geometry)"),
                 "–", "–", met("recording_ms_per_frame")))
    ob = s.get("observers", {})
    if "per_frame_ms" in ob:
        pf = ob["per_frame_ms"]
        rows.append(("Per frame outside the controller: observers / physics (holding run)",
                     f"{_f(pf.get('observe'), '{:.3f}')} / {_f(pf.get('physics'), '{:.3f}')} ms "
                     f"(controller {_f(pf.get('controller'), '{:.3f}')} ms)", "–",
                     _f(ratio(pf.get("observe"), pf.get("physics")), "{:.2f}"), met("observers_ms_per_frame")))
        ph = ob.get("physics_in_run_vs_alone") or {}
        if ph:
            rows.append(("… physics of every 5th frame: in the run / replayed alone (after an 8 MB cache sweep) "
                         "/ mj_step only",
                         f"{_f(ph.get('in_run_ms'), '{:.3f}')} ms",
                         f"alone {_f(ph.get('alone_hot_ms'), '{:.3f}')} "
                         f"({_f(ph.get('alone_after_cache_sweep_ms'), '{:.3f}')}) / "
                         f"mj_step only {_f(ph.get('alone_mj_step_only_ms'), '{:.3f}')} ms",
                         f"{_f(ph.get('in_run_over_alone_hot'), '{:.2f}')} "
                         f"({_f(ph.get('in_run_over_mj_step_only'), '{:.2f}')})", "–"))
        if ob.get("diagnosis_fraction_of_control") is not None:
            rows.append(("Stall diagnosis per hold-window frame (holding run) vs the controller's frame",
                         f"{_f(ob.get('diagnosis_ms_per_window_frame'), '{:.3f}')} ms",
                         f"controller {_f(pf.get('controller'), '{:.3f}')} ms",
                         f"{_f(100 * ob['diagnosis_fraction_of_control'], '{:.2f}')} %", "≤ 2 %"))
    ev = s.get("env", {})
    if "env_step_ms" in ev:
        rows.append(("Gymnasium step, holding (the controller's action) vs the run's frame (interleaved)",
                     f"{_f(_num(ev, 'env_step_ms', 'median'), '{:.2f}')} ms",
                     f"Simulation.step: {_f(_num(ev, 'run_step_ms', 'median'), '{:.2f}')} ms (its solve + physics: "
                     f"{_f(_num(ev, 'frame_ms', 'median'), '{:.2f}')} ms)",
                     f"{_f(_num(ev, 'ratio_vs_run_step'), '{:.2f}')} ({_f(_num(ev, 'ratio_vs_frame'), '{:.2f}')} vs solve + physics)",
                     f"{met('env_step_vs_run_step')}; {met('env_step_vs_frame')}"))
    elif ev:
        rows.append(("Gymnasium step, holding", _skip_reason(ev, "skipped"), "–", "–", met("env_step_vs_run_step")))
    sc = s.get("scaling", {})
    if "exponent" in sc:
        seg = "/".join(_f(v["control_frame_ms"]["median"], "{:.2f}") for v in sc["segments"])
        prs = "/".join(_f(v["control_frame_ms"]["median"], "{:.2f}") for v in sc["pairs"])
        b = sc["exponent"]
        rows.append(("Scaling: frame vs segments per path ×1/×2/×4; vs pairs 1/2/4",
                     f"{seg} ms (∝ n^{_f(b['segments'], '{:.2f}')}); {prs} ms (∝ n^{_f(b['pairs'], '{:.2f}')})",
                     "–", "–", "–"))
    st = s.get("startup", {})
    if "cli_help_s" in st:
        rows.append(("Start-up: `topo-nao --help` / `list` (fresh processes; median)",
                     f"{_f(_num(st, 'cli_help_s'), '{:.2f}')} / {_f(_num(st, 'list_s'), '{:.2f}')} s",
                     f"python -c pass: {_f(_num(st, 'python_start_s'), '{:.2f}')} s",
                     _f(_num(st, "cli_help_vs_python_start"), "{:.1f}"), met("cli_help_s")))
        if "validate_s" in st:  # (bench results stored before it was measured lack it)
            rows.append(("Start-up: `topo-nao validate holding` (no scene built; median)",
                         _f(_num(st, "validate_s"), "{:.2f}", " s"), "–", "–", met("validate_s")))
        rows.append(("First run on an empty numba cache: compile (kernels) / whole process",
                     f"{_f(_num(st, 'first_run_compile_s'), '{:.1f}')} s ({_f(_num(st, 'first_run_kernels'), '{:.0f}')}) / "
                     f"{_f(_num(st, 'first_run_wall_s'), '{:.1f}')} s", "–", "–", met("first_run_compile_s")))
        rows.append(("Tiny run, 0.1 s of holding, warm cache (whole process)",
                     _f(_num(st, "tiny_run_s"), "{:.2f}", " s"), "–", "–", met("tiny_run_s")))
    elif st:
        rows.append(("Start-up", _skip_reason(st, "skipped"), "–", "–", met("cli_help_s")))
    sw = s.get("sweep", {})
    if "runs_per_core_minute" in sw:
        alone = sw.get("process_per_run", {})
        rows.append((f"Sweep of {sw.get('runs')} holding runs of {sw.get('run_duration_s'):g} s, 1 worker: runs per core-minute",
                     _f(_num(sw, "runs_per_core_minute"), "{:.1f}"),
                     f"a process per run (`topo-nao run`): {_f(_num(alone, 'runs_per_core_minute'), '{:.1f}')}",
                     _f(_num(sw, "vs_process_per_run"), "{:.2f}"), met("sweep_vs_process_per_run")))
    elif sw:
        rows.append(("Sweep throughput", _skip_reason(sw, "skipped"), "–", "–", met("sweep_vs_process_per_run")))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = []
    for k, r in enumerate(rows):
        lines.append("| " + " | ".join(c.ljust(widths[i]) for i, c in enumerate(r)) + " |")
        if k == 0:
            lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return "\n".join(lines)
