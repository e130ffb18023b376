"""The local process pool of a sweep (:class:`LocalBackend`) and what every backend hands
its runs to: a run's task and folder (:class:`RunTask`) and the reused worker processes
(:class:`WorkerProcess`, ``python -m topo_nao.sweep.worker --serve``): many runs per
process, one at a time; a run that crashes, hangs (killed at the timeout) or exits its
process fails alone, and the next run gets a fresh worker.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from topo_nao.files import replace_previous_run, write_json
from topo_nao.sweep.outcomes import RunOutcome, classify
from topo_nao.sweep.schema import RunSpec

RUN_OUTPUTS = ("scenario.yaml", "timeseries.csv", "joints.csv", "recording.rrd", "run.log", "error.json")
"""Files a run leaves besides params.json/result.json; metrics.json is handled last."""
WORKER_MODULE = "topo_nao.sweep.worker"
"""What each run executes (``python -m``)."""

STOP_GRACE_S = 20.0
"""How long [s] a stopped sweep waits for its workers to write their outputs before killing them."""


def _worker_env() -> dict[str, str]:
    """The worker's environment: one thread per math library (runs already run in parallel),
    no OpenGL (a run of a sweep shows and films nothing; MUJOCO_GL as set is kept)."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "disable")
    for key in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env.setdefault(key, "1")
    return env


RUNS_PER_WORKER = 200
"""A worker process is replaced after this many runs (a bound on whatever a long sweep
might accumulate in one process; the start-up it costs is then under 1 %)."""


def _worker_fault(fault: str | None) -> str | None:
    """The worker's fault for a sweep's (``die``/``die_once`` kill the Ray worker; with no Ray
    worker around, the run's process dies instead)."""
    return "kill" if fault in ("die", "die_once") else fault


class WorkerProcess:
    """One ``python -m topo_nao.sweep.worker --serve TAG`` process, in its own session
    (Ctrl-C in the terminal reaches only the sweep, which then stops its workers): it is
    handed one run at a time (:meth:`start`) and answers when the run is over
    (:meth:`finished`); :meth:`exit_code` is set once the process has died."""

    def __init__(self, tag: Path):
        self.process = subprocess.Popen([sys.executable, "-m", WORKER_MODULE, "--serve", str(tag)],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                        start_new_session=True, env=_worker_env())
        os.set_blocking(self.process.stdout.fileno(), False)
        self._pending = b""
        self.runs = 0
        self.started = 0.0
        """When the current run was handed over (time.monotonic) [s]."""

    def start(self, run_dir: Path, fault: str | None) -> bool:
        """Hand over a run; False if the worker is gone (the run was not started)."""
        task = json.dumps({"run_dir": str(run_dir), "fault": _worker_fault(fault)}) + "\n"
        try:
            self.process.stdin.write(task.encode())
            self.process.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            return False
        self.runs += 1
        self.started = time.monotonic()
        return True

    def finished(self) -> int | None:
        """The current run's exit status once the worker has answered, else None."""
        try:
            chunk = os.read(self.process.stdout.fileno(), 65536)
        except BlockingIOError:
            chunk = None
        except OSError:
            chunk = b""
        if chunk:
            self._pending += chunk
        line, newline, rest = self._pending.partition(b"\n")
        if not newline:
            return None
        self._pending = rest
        try:
            return int(json.loads(line)["exit_code"])
        except (ValueError, KeyError, TypeError):
            return None

    def exit_code(self) -> int | None:
        """The process's exit status once it has ended (negative: the signal), else None."""
        return self.process.poll()

    def signal(self, signum: int) -> None:
        """Send ``signum`` to the worker's process group."""
        try:
            os.killpg(self.process.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass

    def close(self) -> None:
        """No more runs: the worker exits at the end of its stdin."""
        try:
            self.process.stdin.close()
        except OSError:
            pass

    def kill(self) -> None:
        """Kill the worker and anything it started."""
        self.close()
        _kill(self.process)

    def wait(self, timeout: float) -> bool:
        """Whether the worker has exited within ``timeout`` seconds."""
        try:
            self.process.wait(timeout=max(0.0, timeout))
        except subprocess.TimeoutExpired:
            return False
        return True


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
    """A clean folder holding only params.json and an empty run.log (a rerun starts from nothing:
    an earlier invocation's ``variants/``, ``error.log``, figure … go too, here, before the
    run starts, not when its worker starts it — a run that crashes or is refused before then
    kept them beside its own failure)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    replace_previous_run(run_dir)
    for name in (*RUN_OUTPUTS, "metrics.json", "result.json", ".ray-fault-died"):
        (run_dir / name).unlink(missing_ok=True)
    for tmp in run_dir.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    write_json(run_dir / "params.json", {"index": spec.index, "name": spec.name,
                                          "label": f"{label} ({spec.label})",
                                          "params": spec.params, "scenario": spec.data})
    (run_dir / "run.log").touch()  # the worker appends the run's output to it


@dataclass
class RunTask:
    """One run for a backend: its spec, its folder, the fault to inject (test hook) and
    the sweep file's name (the label of its scenario)."""

    spec: RunSpec
    run_dir: Path
    fault: str | None
    label: str

    def prepare(self) -> None:
        """Clear the run's folder and write its params.json (just before it starts)."""
        _prepare_run_dir(self.run_dir, self.spec, self.label)


class LocalBackend:
    """Up to ``workers`` runs at a time, in as many reused worker processes; a run past
    ``timeout`` seconds is killed with its worker."""

    name = "local"

    def __init__(self, workers: int, timeout: float, poll: float = 0.02, runs_per_worker: int = RUNS_PER_WORKER):
        self.workers, self.timeout, self.poll, self.runs_per_worker = workers, timeout, poll, runs_per_worker
        self.running: dict[int, tuple[WorkerProcess, RunTask]] = {}
        self.idle: list[WorkerProcess] = []
        self.retired: list[WorkerProcess] = []
        self.started = 0
        """Worker processes started so far."""
        self.used = 0
        """The most runs that ran at once: the worker processes the sweep really used
        (``workers`` or, with fewer runs than that, one per run; a replaced worker is not one more)."""

    def _hand_over(self, task: RunTask) -> WorkerProcess:
        """A worker running ``task``: an idle one, else a new one."""
        while self.idle:
            worker = self.idle.pop()
            if worker.exit_code() is None and worker.start(task.run_dir, task.fault):
                return worker
            worker.kill()
        worker = WorkerProcess(task.run_dir.parent)
        self.started += 1
        if not worker.start(task.run_dir, task.fault):  # cannot write to a process just started
            worker.started = time.monotonic()
        return worker

    def run(self, tasks: Iterable[RunTask], done: Callable[[RunOutcome], None],
            tick: Callable[[], None] = lambda: None) -> None:
        pending = list(tasks)[::-1]
        try:
            while pending or self.running:
                while pending and len(self.running) < self.workers:
                    task = pending.pop()
                    task.prepare()
                    self.running[task.spec.index] = (self._hand_over(task), task)
                self.used = max(self.used, len(self.running))
                for index, (worker, task) in list(self.running.items()):
                    code = worker.finished()
                    elapsed = time.monotonic() - worker.started
                    timed_out = False
                    if code is not None:  # the run is over and its worker free
                        if worker.runs < self.runs_per_worker:
                            self.idle.append(worker)
                        else:
                            worker.close()
                            self.retired.append(worker)
                    else:
                        died = worker.exit_code()
                        if died is None and elapsed <= self.timeout:
                            continue
                        code = worker.finished()  # an answer written just before it exited
                        if code is None:  # the run took its worker with it, or hangs: killed
                            timed_out = died is None
                            worker.kill()
                            code = worker.exit_code()
                        else:
                            worker.kill()
                    del self.running[index]
                    done(classify(index, task.run_dir, code, timed_out=timed_out, timeout=self.timeout,
                                  wall_s=elapsed))
                tick()
                time.sleep(self.poll)
        finally:
            self._release_idle()

    def _release_idle(self, grace: float = 10.0) -> None:
        """Let the idle workers exit (end of stdin); kill those that do not."""
        for worker in self.idle:
            worker.close()
        deadline = time.monotonic() + grace
        for worker in self.idle + self.retired:
            if not worker.wait(deadline - time.monotonic()):
                worker.kill()
        self.idle.clear()
        self.retired.clear()

    def stop(self, grace: float = STOP_GRACE_S) -> list[int]:
        """Stop the running workers; their runs' indices. Each is sent SIGTERM (a run then ends its
        frame and writes its outputs, ``status: aborted``, as ``topo-nao run`` does) and
        killed if it has not exited within ``grace`` seconds."""
        stopped = list(self.running)
        workers = [worker for worker, _ in self.running.values()] + self.idle
        for worker in workers:
            worker.signal(signal.SIGTERM)
            worker.close()
        deadline = time.monotonic() + grace
        for worker in workers:
            if not worker.wait(deadline - time.monotonic()):
                worker.kill()
        self.running.clear()
        self.idle.clear()
        self._release_idle()
        return stopped
