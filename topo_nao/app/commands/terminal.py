"""What several commands tell the terminal: a run's summary (:func:`result_lines`) and an
unexpected exception in one line (:func:`internal_error`; the traceback too with
``TOPO_NAO_TRACEBACK=1``).
"""

from __future__ import annotations

import os
import sys
import traceback

from topo_nao.errors import one_line

TRACEBACK_ENV = "TOPO_NAO_TRACEBACK"

def aborted_line(command: str, metrics: dict | None, out_dir) -> str:
    """The one stderr line of exit 3 for a run that started and stopped early (diverged,
    stopped by a signal): ``topo-nao: run aborted: stopped by SIGTERM; what was recorded is
    kept in DIR`` (``command``: ``run``, ``serve``)."""
    metrics = metrics or {}
    reason = metrics.get("reason") or "aborted"
    return one_line(f"topo-nao: {command} {metrics.get('status', 'aborted')}: {reason}; what was recorded is kept "
                    f"in {out_dir}")


def summary_lines(metrics: dict) -> list[str]:
    success = "none (no criteria)" if metrics["success"] is None else metrics["success"]
    lines = [f"status {metrics['status']}, success {success}, "
             f"{metrics['duration_s']:.2f} s simulated in {metrics['wall_s']:.1f} s "
             f"(realtime x{metrics['realtime_factor'] or 0:.1f})"]
    for p in metrics["pairs"]:
        if p.get("not_judged") and metrics["criteria"]:
            lines.append(f"  pair {p['name']}: not judged: {not_judged_words(p['not_judged'], metrics.get('mode'))}")
    if metrics.get("reason"):
        lines.append(f"  reason: {metrics['reason']}")
    for warning in metrics.get("warnings", []):
        lines.append(f"  warning: {warning}")
    for p in metrics["pairs"]:
        if "final" in p:
            f, t = p["final"], p["target"]
            lines.append(f"  pair {p['name']}: w {f['writhe']:+.3f} (target {t['writhe']:+.3f}), "
                         f"c ({f['center'][0]:.2f}, {f['center'][1]:.2f}), d {f['density']:+.2f}")
    later = metrics["qp"].get("later_iterations")  # kinematic, controller.iterations > 1
    extra = "" if not later else f" (and {later['fallback']} of the {later['solved'] + later['fallback']} later iterations)"
    per = "" if not later else " (a frame's first solve)"
    rest = "" if not later else f", its later solves {later['control_ms']['median']:.2f} ms"
    lines.append(f"  max penetration {metrics['max_penetration_m'] * 1e3:.1f} mm, QP fallbacks {metrics['qp']['fallback']}"
                 f"{extra}, control frame median{per} "
                 f"{metrics['timing_ms'].get('control', {}).get('median', float('nan')):.2f} ms{rest}")
    window = metrics.get("hold_window_s")
    for key, c in (metrics.get("contact") or {}).items():
        if c.get("fraction"):
            lines.append(f"  contact {key} over the hold window {window[0]:g}-{window[1]:g} s: "
                         f"{100 * c['fraction']:.0f} % of frames, mean {c['mean_force_n']:.2f} N")
    for side, c in (metrics.get("comparison") or {}).items():
        if "max_writhe_error" in c:  # the frozen peer and the run beside it
            lines.append(f"  {side} from {c['from_s']:g} s: max writhe error {c['max_writhe_error']:.3f}, "
                         f"fell {c['fell']}")
    from topo_nao.observe.criteria import REGISTRY

    for name, c in metrics["criteria"].items():
        mark = "ok  " if c["passed"] else "MISS"
        criterion = REGISTRY.get(name)
        if c.get("note"):
            shown = c["note"]
        elif criterion is not None:
            shown = criterion.shown(c["value"], c["threshold"])
        else:  # a variant's own outcome: which of its criteria it missed, or why it did not complete
            variant = (metrics.get("variants") or {}).get(name.removeprefix("variant "), {})
            missed = [k for k, v in (variant.get("criteria") or {}).items() if not v.get("passed", True)]
            status = variant.get("status", "completed")
            shown = ("met its criteria" if c["passed"] else
                     f"{status}: {variant.get('reason') or status}" if status != "completed" else
                     f"missed {', '.join(missed)}" if missed else "missed its criteria")
        if name == "max_foot_slip_m":  # a stepping Nao's slip is not from where its feet began
            stepping = [r for r, entry in (metrics.get("robots") or {}).items() if entry.get("footholds")]
            if stepping:
                shown += (f" (of {', '.join(stepping)} from the planned footholds: "
                          f"{'it steps' if len(stepping) == 1 else 'they step'})")
        lines.append(f"  [{mark}] {name}: {shown}")
    return lines


def not_judged_words(aspects: list[str], mode: str | None) -> str:
    """What of a pair's hold nothing judged, and why: no criterion sets them, or (a kinematic
    run: the contact) the mode has nothing to judge them by. ``--mode kinematic`` takes a
    file's contact criteria out: the line said 'contact (no criterion sets them)' although
    the file set one."""
    unjudgeable = ["contact"] if mode == "kinematic" and "contact" in aspects else []
    unset = [a for a in aspects if a not in unjudgeable]
    parts = [f"{', '.join(unset)} (no criterion sets them)"] if unset else []
    if unjudgeable:
        parts.append("contact (a kinematic run has no contact forces to judge it by)")
    return "; ".join(parts)


def result_lines(metrics: dict) -> list[str]:
    try:
        return summary_lines(metrics)
    except (KeyError, TypeError, ValueError):  # the short metrics of a run stopped early
        return [f"status {metrics.get('status')}, success {metrics.get('success')}"] + (
            [f"  reason: {metrics['reason']}"] if metrics.get("reason") else [])


def internal_error(exc: BaseException, prefix: str = "topo-nao: ") -> None:
    """One line on stderr for an unexpected exception (the traceback only with
    TOPO_NAO_TRACEBACK=1; a run or sweep writes it to its error.log)."""
    text = one_line(f"{type(exc).__name__}: {exc}")[:300]
    hint = "" if os.environ.get(TRACEBACK_ENV) else f" (set {TRACEBACK_ENV}=1 for the traceback)"
    print(f"{prefix}internal error: {text}{hint}", file=sys.stderr)
    if os.environ.get(TRACEBACK_ENV):
        traceback.print_exception(exc, file=sys.stderr)
