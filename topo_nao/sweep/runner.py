"""Running a sweep: :func:`run_sweep` makes or checks the sweep directory, starts the
backend, shows progress, stops cleanly on Ctrl-C, SIGTERM or SIGHUP and writes the summary.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

from topo_nao.errors import BatchError, OutputError, RunAborted, one_line
from topo_nao.errors import EXIT_ABORTED, EXIT_MISSED, EXIT_SUCCESS
from topo_nao.app.outputs import check_out_dir, holds_run, make_dir, timestamped_dir, write_error_log
from topo_nao.files import write_json
from topo_nao.app.progress import ProgressLine, bar
from topo_nao.sim.stop_signals import STOP_SIGNALS, reason_of, stop_deferred, stops_as_interrupt
from topo_nao.sweep.local_backend import LocalBackend, RunTask
from topo_nao.sweep.outcomes import FAULT_ENV, RunOutcome, classify, is_done, parse_faults
from topo_nao.sweep.ray_backend import RayBackend
from topo_nao.sweep.expansion import expand_sweep, plan_difference, plan_of
from topo_nao.sweep.report import SweepResult, summarise, summary_rows, write_summary
from topo_nao.sweep.schema import RunSpec, Sweep


# ----------------------------------------------------------------------------- progress


class SweepProgress:
    """Runs done, failed and the ETA on stderr: one redrawn line on a terminal
    (:class:`~topo_nao.app.progress.ProgressLine`, at most every 0.5 s), else one line per
    finished run."""

    def __init__(self, total: int, skipped: int, stream=sys.stderr, tty: bool | None = None):
        self.total, self.skipped, self.stream = total, skipped, stream
        self.tty = stream.isatty() if tty is None else tty
        self.line = ProgressLine(stream, interval=0.5, clear=True)
        self.done = self.failed = 0

    def _line(self) -> str:
        finished = self.skipped + self.done
        frac = finished / max(self.total, 1)
        elapsed = time.monotonic() - self.line.start
        remaining = self.total - finished
        eta = f"{elapsed / self.done * remaining:.0f} s" if self.done else "?"
        return (f"{bar(frac, 24)} {finished}/{self.total} runs, {self.failed} failed, "
                f"{elapsed:.0f} s elapsed, eta {eta}")

    def finished(self, outcome: RunOutcome, name: str) -> None:
        self.done += 1
        self.failed += outcome.status == "failed"
        if self.tty:
            self.tick(force=True)
        else:
            what = "ok" if outcome.status == "ok" else (
                f"invalid draw ({outcome.failure})" if outcome.status == "invalid" else
                f"not judged ({outcome.failure})" if outcome.status == "not judged" else outcome.failure)
            finished = self.skipped + self.done
            elapsed = time.monotonic() - self.line.start
            eta = elapsed / self.done * (self.total - finished)
            self.stream.write(f"[{finished}/{self.total}] {name}: {what} ({outcome.wall_s or 0:.1f} s); "
                              f"{self.failed} failed, eta {eta:.0f} s\n")
            self.stream.flush()

    def tick(self, force: bool = False) -> None:
        if self.tty and (force or self.line.due()):
            self.line.draw(self._line(), force=True)

    def close(self) -> None:
        if self.tty:
            self.line.close()


# ----------------------------------------------------------------------------- the sweep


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
        SweepResult; exit code 0 every counted run succeeded (invalid draws are not
        counted), 1 some run failed, was not judged or none counted, 3 interrupted.

    Raises:
        ScenarioError: a built scenario is invalid (nothing has run).
        BatchError: the directory holds another sweep, another process runs a sweep there
            (its lock, :data:`LOCK_FILE`, held), ``resume`` without ``out_dir`` or into
            a directory that holds no sweep (no ``sweep.json``), a Ray
            address without the Ray backend, the backend is unavailable, or the fault hook is
            malformed.
    """
    if resume and out_dir is None:
        raise BatchError("--resume: needs --out, the sweep's directory to finish")
    if ray_address is not None and backend != "ray":
        raise BatchError(f"--ray-address: {ray_address}: needs --backend ray (the {backend} backend has no address)")
    start = time.monotonic()
    runs = expand_sweep(sweep)
    faults = parse_faults(os.environ.get(FAULT_ENV))
    plan = plan_of(sweep, runs)
    if out_dir is not None:
        out_dir = Path(out_dir)
        check_out_dir(out_dir)
        running = _running_there(out_dir)
        if running is not None:
            raise BatchError(running)
        _check_plan(out_dir, plan, resume)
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
    try:  # one sweep at a time in a directory: held until this returns (or the process ends)
        lock = _lock(out_dir)
        _check_plan(out_dir, plan, resume)  # again, under the lock: another may have begun meanwhile
    except BaseException:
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
    finally:
        os.close(lock)


LOCK_FILE = ".lock"
"""In a sweep's directory: an exclusive ``flock`` on it, held by the process running the
sweep (its id written in it); the system releases it when that process ends, crashed or not."""


def _running_there(out_dir: Path) -> str | None:
    """Why no sweep may start in ``out_dir`` now (another process holds its lock), or
    None; creates nothing."""
    try:
        fd = os.open(out_dir / LOCK_FILE, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return _running_line(out_dir, fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _running_line(out_dir: Path, fd: int) -> str:
    try:
        pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        pid = ""
    who = f"process {pid}" if pid.isdigit() else "another process"
    return f"{out_dir}: a sweep is running there ({who}); wait for it to end, or choose another --out"


def _lock(out_dir: Path) -> int:
    """Take the lock of the sweep directory ``out_dir`` (:data:`LOCK_FILE`): its descriptor.

    Raises:
        BatchError: another process holds it. OutputError: it cannot be opened.
    """
    try:
        fd = os.open(out_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise OutputError(one_line(f"{out_dir / LOCK_FILE}: cannot open the sweep's lock: {exc.strerror or exc}")) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        line = _running_line(out_dir, fd)
        os.close(fd)
        raise BatchError(line) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _check_plan(out_dir: Path, plan: dict, resume: bool) -> None:
    """That ``out_dir`` may take the sweep of ``plan``: it holds no run's outputs, and a
    sweep there (its ``sweep.json``) is this one, resumed, or none, not resumed.

    Raises:
        BatchError: it may not.
    """
    if holds_run(out_dir):
        raise BatchError(f"{out_dir}: holds a run's outputs (metrics.json, scenario.yaml); choose another --out "
                         "for the sweep")
    plan_file = out_dir / "sweep.json"
    if resume and not (plan_file.exists() or plan_file.is_symlink()):
        why = "no sweep.json" if out_dir.is_dir() else "no such directory"
        raise BatchError(f"{out_dir}: no sweep to resume there ({why}); without --resume the sweep starts afresh")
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


def _run_sweep_in(sweep: Sweep, runs: list[RunSpec], plan: dict, out_dir: Path, engine, faults: dict[int, str],
                  resume: bool, progress, log, start: float) -> SweepResult:
    """run_sweep's body once the sweep directory exists."""
    plan_file = out_dir / "sweep.json"
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    write_json(plan_file, plan)
    shutil.copyfile(sweep.file, out_dir / ".sweep.yaml.tmp")
    os.replace(out_dir / ".sweep.yaml.tmp", out_dir / "sweep.yaml")

    outcomes: dict[int, RunOutcome] = {}
    resumed: set[int] = set()
    tasks: list[RunTask] = []
    for spec in runs:
        run_dir = runs_dir / spec.name
        if resume and is_done(run_dir):
            previous = _read_result(run_dir)
            outcomes[spec.index] = classify(spec.index, run_dir, previous.get("exit_code"),
                                            wall_s=previous.get("wall_s"), resumed=True)
            resumed.add(spec.index)
        else:
            tasks.append(RunTask(spec, run_dir, faults.get(spec.index), sweep.file.name))
    if resumed:
        log(f"{sweep.name}: resuming; {len(resumed)} of {len(runs)} runs already done")

    bar = progress if isinstance(progress, SweepProgress) else (
        SweepProgress(len(runs), len(resumed)) if progress is not False else None)

    def done(outcome: RunOutcome) -> None:
        spec = runs[outcome.index]
        outcomes[outcome.index] = outcome
        write_json(runs_dir / spec.name / "result.json", {**outcome.as_dict(), "backend": engine.name})
        if bar is not None:
            bar.finished(outcome, spec.name)

    interrupted = False
    try:
        with stops_as_interrupt():
            engine.run(tasks, done, bar.tick if bar is not None else (lambda: None))
    except KeyboardInterrupt as stop:  # Ctrl-C, SIGTERM or SIGHUP: the workers get SIGTERM and keep their outputs
        interrupted = True
        previous = {signum: signal.signal(signum, signal.SIG_IGN) for signum in STOP_SIGNALS}
        try:
            for index in engine.stop():
                outcomes[index] = RunOutcome(index, "interrupted", detail=reason_of(stop))
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
        if all(spec.index in outcomes and outcomes[spec.index].status != "interrupted" for spec in runs):
            # it came as the last run had ended (the idle workers being released): nothing was stopped
            interrupted = False
            log(f"topo-nao: {reason_of(stop)} after the sweep's last run had ended (every run is done)")
    finally:
        if bar is not None:
            bar.close()
        if isinstance(engine, RayBackend):
            try:
                with stop_deferred():  # a stop during Ray's shutdown waits for it
                    engine.close()
            except KeyboardInterrupt as stop:  # the runs are over by now: the summary is still written
                if not interrupted:
                    log(f"topo-nao: {reason_of(stop)} after the sweep's last run had ended (every run is done)")
    wall = time.monotonic() - start

    rows = summary_rows(plan, runs_dir, outcomes, resumed)
    summary = summarise(plan, rows, wall_s=wall, backend=engine.name, workers=engine.used,
                        workers_requested=engine.workers, interrupted=interrupted)
    try:
        with stop_deferred():  # a stop signal now waits until the summary is written
            write_summary(out_dir, plan, rows, summary)
    except KeyboardInterrupt as stop:  # it came while the summary was written: whole, kept, and printed
        log(f"topo-nao: {reason_of(stop)} after the sweep's summary was written (it is complete)")
    if interrupted:
        code = EXIT_ABORTED
    else:
        counted = summary["judged"]
        code = EXIT_SUCCESS if (counted and summary["ok"] == counted and summary["complete"]
                                and not summary["not_judged"]) else EXIT_MISSED
    return SweepResult(summary, code, out_dir)


def _read_result(run_dir: Path) -> dict:
    try:
        data = json.loads((run_dir / "result.json").read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}

