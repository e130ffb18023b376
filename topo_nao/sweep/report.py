"""What a sweep reports: one typed row per run (:class:`SummaryRow`, read from the run's
``metrics.json`` and its :class:`~topo_nao.sweep.outcomes.RunOutcome`), ``summary.csv``,
``summary.json``, ``success.png`` and the lines ``topo-nao batch`` prints.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from topo_nao.files import write_atomic, write_json
from topo_nao.sweep.outcomes import RunOutcome, read_metrics

MEDIAN_METRICS = ("writhe_error_max", "max_penetration_m", "max_foot_slip_m", "control_ms_median",
                  "realtime_factor", "wall_s")
"""Columns whose median over the completed runs summary.json reports (a diverged or aborted
run's figures, e.g. a foot slip of hundreds of metres, and a crashed one's are left out)."""


@dataclass(frozen=True)
class KeyMetrics:
    """The summary columns of one finished run, from its ``metrics.json`` (a field a corrupt
    or short file lacks is None).

    Attributes:
        sim_status: the run's ``status`` (``completed``, ``diverged``, ``aborted``).
        writhe_error_max: largest writhe error over the hold window, the largest of the
            pairs' ``window.writhe_error_max`` (what the criterion of that name judges; None
            without window figures). The final frame's errors are in ``pairs``.
        max_penetration_m: deepest penetration [m]; max_foot_slip_m: largest foot slip over the robots [m].
        fell: the robots that fell, comma-separated ("" none): the main run's by name, a
            variant's as ``<variant>:<robot>`` (``tips:a``; a run succeeds only if its variants do).
        main_fell: the robots that fell in the main run alone (what its frozen peer is compared with).
        qp_fallback: frames whose QP fell back; control_ms_median: median control time [ms].
        realtime_factor: simulated over wall time.
        pairs: (pair name, final writhe, writhe error) of each pair, in file order.
        frozen_fell: whether a robot fell in the run's frozen peer (None: no frozen peer).
        p95_force_n, frame_peak_force_n: the largest over the robot pairs of the contact
            entries' p95 and largest per-frame mean normal force [N] (None: no contact entry).
        window_warning: the run's warning that its hold window was too short to judge its
            criteria ("" when it was long enough); such a run's window figures are no hold's.
    """

    sim_status: str
    writhe_error_max: float | None = None
    max_penetration_m: float | None = None
    max_foot_slip_m: float | None = None
    fell: str = ""
    main_fell: str = ""
    qp_fallback: Any = None
    control_ms_median: float | None = None
    realtime_factor: float | None = None
    pairs: tuple[tuple[str, Any, Any], ...] = ()
    frozen_fell: bool | None = None
    p95_force_n: float | None = None
    frame_peak_force_n: float | None = None
    window_warning: str = ""

    @property
    def controller_caused_fall(self) -> bool | None:
        """A robot fell in the run while its frozen peer stayed up (None: no frozen peer)."""
        return None if self.frozen_fell is None else bool(self.main_fell) and not self.frozen_fell

    @classmethod
    def read(cls, metrics: dict) -> KeyMetrics:
        """From parsed ``metrics.json`` data."""
        pairs = [p for p in metrics.get("pairs") or [] if isinstance(p, dict)] if isinstance(metrics.get("pairs"), list) else []
        robots = {k: r for k, r in metrics.get("robots").items() if isinstance(r, dict)} \
            if isinstance(metrics.get("robots"), dict) else {}
        windows = [p["window"] for p in pairs if isinstance(p.get("window"), dict)]
        errors = [w["writhe_error_max"] for w in windows if isinstance(w.get("writhe_error_max"), (int, float))]
        frozen = _get(metrics, "comparison", "frozen")
        contact = metrics.get("contact") if isinstance(metrics.get("contact"), dict) else {}
        forces = {k: [c.get(k) for c in contact.values() if isinstance(c, dict) and isinstance(c.get(k), (int, float))]
                  for k in ("p95_force_n", "frame_peak_force_n")}
        slips = [r.get("max_foot_slip_m") for r in robots.values() if r.get("max_foot_slip_m") is not None]
        criteria = metrics.get("criteria") if isinstance(metrics.get("criteria"), dict) else {}
        short = any(isinstance(c, dict) and c.get("judged") is False for c in criteria.values())
        warnings = [str(w) for w in metrics.get("warnings") or [] if "hold window" in str(w)] \
            if isinstance(metrics.get("warnings"), list) else []
        main_fell = [name for name, r in robots.items() if r.get("fell")]
        variants = metrics.get("variants") if isinstance(metrics.get("variants"), dict) else {}
        variant_fell = [f"{v}:{name}" for v, entry in variants.items() if isinstance(entry, dict)
                        and isinstance(entry.get("robots"), dict)
                        for name, r in entry["robots"].items() if isinstance(r, dict) and r.get("fell")]
        return cls(
            sim_status=metrics.get("status", ""),
            writhe_error_max=max(errors) if errors else None,
            max_penetration_m=metrics.get("max_penetration_m"),
            max_foot_slip_m=max(slips) if slips else None,
            fell=",".join(main_fell + variant_fell),
            main_fell=",".join(main_fell),
            qp_fallback=_get(metrics, "qp", "fallback"),
            control_ms_median=_get(metrics, "timing_ms", "control", "median"),
            realtime_factor=metrics.get("realtime_factor"),
            pairs=tuple((str(p.get("name")), (p.get("final") if isinstance(p.get("final"), dict) else {}).get("writhe"),
                         p.get("writhe_error")) for p in pairs),
            frozen_fell=bool(frozen.get("fell")) if isinstance(frozen, dict) else None,
            p95_force_n=max(forces["p95_force_n"]) if forces["p95_force_n"] else None,
            frame_peak_force_n=max(forces["frame_peak_force_n"]) if forces["frame_peak_force_n"] else None,
            window_warning=(warnings[0] if warnings else "the hold window was too short to judge") if short else "",
        )


def _get(data: Any, *keys: str) -> Any:
    """``data[k1][k2]...`` or None where a level is missing or not a mapping (a corrupt file)."""
    for key in keys:
        if not isinstance(data, dict):
            return None
        data = data.get(key)
    return data


@dataclass(frozen=True)
class SummaryRow:
    """One run of a sweep as summary.csv shows it.

    Attributes:
        index, name: the run's index and folder name; params: its varied field paths → values.
        status: ``ok``, ``failed``, ``not judged``, ``invalid``, ``interrupted`` or ``not run``; reason, detail, exit_code,
            wall_s [s]: as :class:`~topo_nao.sweep.outcomes.RunOutcome`.
        metrics: from the run's metrics.json; None where it has none (crash, timeout, not run).
        resumed: finished in an earlier invocation (``--resume``).
    """

    index: int
    name: str
    params: dict[str, Any]
    status: str
    reason: str = ""
    detail: str = ""
    exit_code: int | None = None
    wall_s: float | None = None
    metrics: KeyMetrics | None = None
    resumed: bool = False

    @property
    def finished(self) -> bool:
        """Whether the run counts in the success rate (ok or failed; a run not judged does not)."""
        return self.status in ("ok", "failed")

    @property
    def ran(self) -> bool:
        """Whether the run ran to an outcome: ok, failed or not judged."""
        return self.finished or self.status == "not judged"

    @property
    def success(self) -> bool | None:
        """True ok, False failed, None neither (not judged, invalid, interrupted, not run)."""
        return (self.status == "ok") if self.finished else None

    @property
    def completed(self) -> bool:
        """Whether the run's simulation completed (metrics.json ``status: completed``)."""
        return self.metrics is not None and self.metrics.sim_status == "completed"

    @property
    def measured(self) -> bool:
        """Whether the run's figures go into the summary's medians and contact forces: it
        completed, and its hold window was long enough to judge."""
        return self.completed and not self.metrics.window_warning

    def value(self, column: str) -> Any:
        """A metric column of :data:`MEDIAN_METRICS` (None where the run has no metrics)."""
        if column == "wall_s":
            return self.wall_s
        return getattr(self.metrics, column) if self.metrics is not None else None

    def columns(self) -> dict[str, Any]:
        """The row of summary.csv, column → value, in column order: index, name, the varied
        parameters, the outcome, then the key metrics and each pair's writhe and error."""
        out: dict[str, Any] = {"index": self.index, "name": self.name, **self.params, "status": self.status,
                               "success": self.success, "reason": self.reason, "detail": self.detail,
                               "exit_code": self.exit_code, "sim_status": "", "wall_s": self.wall_s}
        m = self.metrics
        if m is None:
            return out
        out.update({"sim_status": m.sim_status, "writhe_error_max": m.writhe_error_max,
                    "max_penetration_m": m.max_penetration_m, "max_foot_slip_m": m.max_foot_slip_m,
                    "fell": m.fell, "frozen_fell": m.frozen_fell, "controller_caused_fall": m.controller_caused_fall,
                    "p95_force_n": m.p95_force_n, "frame_peak_force_n": m.frame_peak_force_n,
                    "qp_fallback": m.qp_fallback, "control_ms_median": m.control_ms_median,
                    "realtime_factor": m.realtime_factor})
        for name, writhe, error in m.pairs:
            out[f"{name}.writhe"] = writhe
            out[f"{name}.writhe_error"] = error
        return out


def summary_rows(plan: dict, runs_dir: Path, outcomes: Mapping[int, RunOutcome],
                 resumed: Iterable[int] = ()) -> list[SummaryRow]:
    """One row per run of the plan: parameters, outcome (``not run`` where ``outcomes``
    has none) and key metrics; ``resumed``: indices taken from an earlier invocation."""
    resumed = set(resumed)
    rows = []
    for run in plan["runs"]:
        o = outcomes.get(run["index"]) or RunOutcome(run["index"], "not run")
        metrics = read_metrics(runs_dir / run["name"])
        rows.append(SummaryRow(run["index"], run["name"], run["params"], o.status, o.reason, o.detail,
                               o.exit_code, o.wall_s, KeyMetrics.read(metrics) if metrics is not None else None,
                               run["index"] in resumed))
    return rows


def _median(values: Iterable[Any]) -> float | None:
    xs = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
          and math.isfinite(v)]
    return statistics.median(xs) if xs else None


def runs_per_core_minute(finished: int, wall_s: float, workers: int) -> float | None:
    """The sweep's throughput: runs finished in this invocation (ok or failed; resumed ones
    left out) per minute of wall time per worker that ran (``workers``: the worker processes
    the sweep used, not those asked for); None without wall time or workers."""
    if wall_s <= 0 or workers < 1:
        return None
    return finished / (wall_s / 60.0) / workers


def summarise(plan: dict, rows: Sequence[SummaryRow], *, wall_s: float, backend: str, workers: int,
              interrupted: bool, workers_requested: int | None = None) -> dict:
    """The content of summary.json. ``workers``: the worker processes that ran (at most one
    per run to run); ``workers_requested``: what ``--workers`` asked for (default ``workers``)."""
    counts = Counter(r.status for r in rows)
    judged = counts["ok"] + counts["failed"]  # the success rate's runs
    finished = judged + counts["not judged"]  # the runs that ran to an outcome, judged or not
    by_parameter = {}
    for p in plan["grid"]:
        stats: dict[str, dict] = {}
        for r in rows:
            if r.finished:
                s = stats.setdefault(json.dumps(r.params[p]), {"value": r.params[p], "runs": 0, "ok": 0})
                s["runs"] += 1
                s["ok"] += r.status == "ok"
        by_parameter[p] = [{**s, "success_rate": s["ok"] / s["runs"]} for s in stats.values()]
    ran = [r for r in rows if r.ran]
    completed = [r for r in ran if r.measured]
    measured = [r.metrics for r in completed]
    fallen = [r for r in ran if r.metrics is not None and r.metrics.fell]
    with_peer = [r for r in ran if r.metrics is not None and r.metrics.frozen_fell is not None]
    short = [r for r in ran if r.completed and r.metrics.window_warning]
    return {
        "name": plan["name"],
        "sweep": plan["sweep"],
        "base": plan["base"],
        "seed": plan["seed"],
        "varied": plan["varied"],
        "runs": len(rows),
        "finished": finished,
        "judged": judged,
        "ok": counts["ok"],
        "failed": counts["failed"],
        "invalid": counts["invalid"],
        "interrupted": counts["interrupted"],
        "not_run": counts["not run"],
        "not_judged": counts["not judged"],
        "not_judged_reasons": dict(Counter(r.reason for r in rows if r.status == "not judged").most_common()),
        "hold_window_warning": {"runs": [r.name for r in short], "warning": short[0].metrics.window_warning}
        if short else None,
        "falls": len(fallen),
        "fallen_runs": [r.name for r in fallen],
        "controller_caused_falls": sum(bool(r.metrics.controller_caused_fall) for r in with_peer) if with_peer else None,
        "controller_caused_runs": [r.name for r in with_peer if r.metrics.controller_caused_fall] if with_peer else None,
        "contact_forces": {key: {"median": _median(getattr(m, key) for m in measured),
                                 "max": max((getattr(m, key) for m in measured if getattr(m, key) is not None),
                                            default=None)}
                           for key in ("p95_force_n", "frame_peak_force_n")},
        "contact_forces_runs": sum(1 for m in measured if m.p95_force_n is not None),
        "resumed": sum(1 for r in rows if r.resumed),
        "success_rate": counts["ok"] / judged if judged else None,
        "failures": dict(Counter(r.reason for r in rows if r.status == "failed").most_common()),
        "invalid_draws": {r.name: r.detail for r in rows if r.status == "invalid"},
        "medians": {m: _median(r.value(m) for r in completed) for m in MEDIAN_METRICS},
        "medians_runs": len(completed),
        "medians_left_out": len(ran) - len(completed),
        "medians_left_out_why": {"not completed": sum(not r.completed for r in ran), "hold window too short": len(short)},
        "by_parameter": by_parameter,
        "wall_s": wall_s,
        "backend": backend,
        "workers": workers,
        "workers_requested": workers if workers_requested is None else workers_requested,
        "runs_per_core_minute": runs_per_core_minute(sum(1 for r in rows if r.ran and not r.resumed),
                                                     wall_s, workers),
        "complete": not interrupted and counts["not run"] == 0 and counts["interrupted"] == 0,
        "plot": "success.png",
    }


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


def write_summary(out_dir: Path, plan: dict, rows: Sequence[SummaryRow], summary: dict) -> None:
    """summary.csv, summary.json and success.png (atomically; a failed plot is noted in
    summary.json, never fatal)."""
    table = [r.columns() for r in rows]
    columns: list[str] = []
    for r in table:
        columns += [k for k in r if k not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in table:
        writer.writerow({k: _cell(r.get(k)) for k in columns})
    write_atomic(out_dir / "summary.csv", buf.getvalue())
    try:
        png = plot_success(plan, table)
        write_atomic(out_dir / "success.png", png)
    except Exception as exc:  # noqa: BLE001 - the plot is a convenience
        summary = {**summary, "plot": None, "plot_error": f"{type(exc).__name__}: {exc}"}
    write_json(out_dir / "summary.json", summary)


_COLOURS = {"ok": "#2ca02c", "criteria missed": "#ff7f0e", "failed": "#d62728", "other": "#7f7f7f"}


def _outcome_colour(row: Mapping[str, Any]) -> str:
    if row["status"] == "ok":
        return _COLOURS["ok"]
    if row["status"] != "failed":
        return _COLOURS["other"]
    return _COLOURS["criteria missed"] if row["reason"] == "criteria missed" else _COLOURS["failed"]


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def plot_success(plan: dict, rows: Sequence[Mapping[str, Any]]) -> bytes:
    """A PNG: the outcome of every run over the first two varied parameters, and the
    success rate over each varied parameter (per value, or in 8 bins for many values).

    Args:
        plan: ``sweep.json``'s content (``name``, ``varied``).
        rows: each run's summary.csv columns (:meth:`SummaryRow.columns`): ``status``,
            ``reason`` and every varied field path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from topo_nao.app.plotting import field_words, panel as style_panel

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
            ax.bar(["all runs"], [rate], color=_COLOURS["ok"])
            ax.set_ylim(0, 1)
            style_panel(ax, "success rate of the runs (share)", xlabel="", ylabel="success rate (share of runs)")
        elif panel == "scatter":
            px, py = varied[0], varied[1]
            pts = [r for r in rows if _numeric([r[px], r[py]])]
            ax.scatter([r[px] for r in pts], [r[py] for r in pts], c=[_outcome_colour(r) for r in pts],
                       s=60, alpha=0.8, edgecolors="k", linewidths=0.5)
            style_panel(ax, "outcome of each run", xlabel=field_words(px), ylabel=field_words(py))
            ax.margins(0.12)
            fig.legend(handles=[Line2D([], [], marker="o", ls="", color=c, label=k)
                                for k, c in (("ok", _COLOURS["ok"]), ("criteria missed", _COLOURS["criteria missed"]),
                                             ("crashed/timeout/error", _COLOURS["failed"]),
                                             ("not judged / invalid draw / not run", _COLOURS["other"]))],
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
            style_panel(ax, f"success rate over {field_words(panel)}", xlabel=field_words(panel),
                        ylabel="success rate (share of runs)")
    ok = sum(r["status"] == "ok" for r in finished)
    fig.suptitle(f"{plan['name']}: {ok}/{len(finished)} runs succeeded", fontsize=11)
    fig.tight_layout(rect=(0, 0.07 if "scatter" in panels else 0, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


@dataclass(frozen=True)
class SweepResult:
    """Outcome of a sweep: summary.json's content, the exit code, the sweep directory."""

    summary: dict
    exit_code: int
    out_dir: Path


def _fmt(value: Any) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def summary_lines(result: SweepResult) -> list[str]:
    """What ``topo-nao batch`` prints at the end."""
    s = result.summary
    rate = "n/a" if s["success_rate"] is None else f"{100 * s['success_rate']:.0f}%"
    lines = [f"{s['name']}: {s['ok']}/{s['judged']} runs succeeded (success rate {rate}), "
             f"{s['failed']} failed"
             + (f", {s['not_judged']} not judged (not counted)" if s.get("not_judged") else "")
             + (f", {s['invalid']} invalid draws not counted" if s.get("invalid") else "")
             + (f", {s['interrupted']} interrupted, {s['not_run']} not run" if not s["complete"] else "")
             + (f", {s['resumed']} from an earlier invocation" if s["resumed"] else "")
             + f"; wall {s['wall_s']:.1f} s ({s['backend']}, {s['workers']} worker{'s' if s['workers'] != 1 else ''}"
             + (f" of {s['workers_requested']} allowed" if s.get("workers_requested", s["workers"]) != s["workers"]
                else "")
             + (f", {s['runs_per_core_minute']:.1f} runs per core-minute)" if s.get("runs_per_core_minute") else ")")]
    if not s["finished"] and s.get("invalid") and s["invalid"] == s["runs"]:
        lines.append(f"  no run was counted: all {s['invalid']} draws were invalid (summary.csv says why, per run)")
    for reason, n in s["failures"].items():
        lines.append(f"  {reason}: {n}")
    for reason, n in (s.get("not_judged_reasons") or {}).items():
        lines.append(f"  not judged ({reason}): {n}")
    window = s.get("hold_window_warning")
    if window:
        names = window["runs"]
        lines.append(f"  warning ({len(names)} run{'s' if len(names) != 1 else ''}: {', '.join(names[:5])}"
                     f"{', …' if len(names) > 5 else ''}): {window['warning']}")
    caused = s.get("controller_caused_falls")
    caused_runs = s.get("controller_caused_runs") or []
    lines.append(f"  falls: {s.get('falls', 0)}"
                 + (f" (runs that fell: {', '.join(s['fallen_runs'])})" if s.get("fallen_runs") else "")
                 + ("" if caused is None else f"; controller-caused (the frozen peer stayed up): {caused}"
                    + (f" ({', '.join(caused_runs)})" if caused_runs else "")))
    forces = s.get("contact_forces") or {}
    left_out = s.get("medians_left_out") or 0
    if any(v.get("max") is not None for v in forces.values()):
        n, of = s.get("contact_forces_runs", s.get("medians_runs")), s.get("medians_runs")
        over = (f"{n} run{'s' if n != 1 else ''}" if n == of
                else f"{n} of {of} runs (the others measured none: kinematic, or no contact entry)")
        lines.append(f"  contact force over {over}: " + "; ".join(
            f"{key} median {_fmt(v['median'])} N, largest {_fmt(v['max'])} N" for key, v in forces.items()))
    if left_out:
        why = s.get("medians_left_out_why") or {}
        parts = [f"{n} that did not complete (diverged, aborted, crashed, timed out)" if k == "not completed"
                 else f"{n} whose hold window was too short to judge" for k, n in why.items() if n]
        lines.append(f"  medians and contact forces leave out {left_out} run{'s' if left_out != 1 else ''}: "
                     + ", ".join(parts))
    lines.append(f"sweep directory: {result.out_dir} (summary.csv, summary.json, success.png)")
    return lines
