"""A sweep's runs as Ray tasks (:class:`RayBackend`), locally or on a cluster: each task
runs in the reused worker process of its Ray worker (:class:`~topo_nao.sweep.local_backend.WorkerProcess`,
so that the timeout can kill it) and sends the run's outputs back as bytes.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from topo_nao.errors import BatchError, one_line
from topo_nao.files import write_atomic, write_json
from topo_nao.sim.stop_signals import STOP_SIGNALS, stops_named
from topo_nao.sweep.local_backend import RUN_OUTPUTS, RUNS_PER_WORKER, STOP_GRACE_S, RunTask, WorkerProcess
from topo_nao.sweep.outcomes import RunOutcome, classify

_RAY_WORKER: list[WorkerProcess] = []
"""The worker process of this Ray worker process (Ray reuses its workers for later tasks,
and so this one for later runs)."""


CONNECT_TIMEOUT_S = 5.0
"""How long [s] :func:`_unreachable` waits for a Ray head's port to answer."""

HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"
"""What a gRPC client sends first (HTTP/2's preface and an empty SETTINGS frame); a gRPC
server, as Ray's GCS and client server are, answers with a SETTINGS frame (type 4)."""


def _unreachable(address: str | None) -> str | None:
    """Why Ray does not answer at an address of the form ``host:port`` or ``ray://host:port``
    (a TCP connection, then a gRPC server's first answer, each awaited for
    :data:`CONNECT_TIMEOUT_S`; without TLS, ``RAY_USE_TLS``), or None when it does, or for
    ``auto``, ``local``, None and other ``scheme://`` addresses, which Ray resolves itself.
    Ray's own connect retries for minutes, printing its logs, where nobody listens and where
    something else (a web server) does."""
    if not address or address in ("auto", "local") or ("://" in address and not address.startswith("ray://")):
        return None  # Ray's own kinds of address
    import socket  # noqa: PLC0415

    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        return "expected host:port, ray://host:port, auto or local"
    try:
        connection = socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S)
    except OSError as exc:
        return f"nothing answers there ({exc.strerror or type(exc).__name__})"
    if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
        connection.close()
        return None  # a TLS handshake first: Ray's connect tells
    with connection:
        try:
            connection.sendall(HTTP2_PREFACE)
            head = connection.recv(9)
        except OSError as exc:
            head = f"{exc.strerror or type(exc).__name__}".encode()
    if len(head) >= 4 and head[3] == 4:
        return None
    return "something answers there, but not as Ray does (no gRPC server)"


def _stop_handlers() -> dict:
    """The process's handlers of the stop signals (main thread only; else empty)."""
    import threading  # noqa: PLC0415

    if threading.current_thread() is not threading.main_thread():
        return {}
    return {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}


def _restore(handlers: dict) -> None:
    for signum, handler in handlers.items():
        if handler is not None:
            signal.signal(signum, handler)


def _first_line(exc: Exception) -> str:
    """``Type: first line of the message`` of one of Ray's exceptions (theirs run to many lines)."""
    lines = str(exc).strip().splitlines()
    return one_line(f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__)


def _run_files(run_dir: Path) -> dict[str, bytes]:
    """The outputs in ``run_dir`` (the run's, :data:`topo_nao.observe.results.RUN_OUTPUTS`,
    and the worker's) as bytes by their paths in it: a folder's (``variants``) files each."""
    from topo_nao.observe import results  # noqa: PLC0415 - the simulator's imports, in the Ray worker only

    files = {}
    for name in dict.fromkeys((*results.RUN_OUTPUTS, *RUN_OUTPUTS)):
        path = run_dir / name
        if path.is_dir():
            paths = sorted(p for p in path.rglob("*") if p.is_file())
        else:
            paths = [path] if path.is_file() else []
        files.update((p.relative_to(run_dir).as_posix(), p.read_bytes()) for p in paths)
    return files


def _ray_task(params: dict, timeout: float, fault: str | None, marker: str) -> dict:
    """One run inside a Ray task: in a temporary folder on the worker's node, in the reused
    worker process of this Ray worker (so the timeout can kill it); returns the outputs' bytes."""
    if fault in ("die", "die_once"):
        flag = Path(marker)
        if fault == "die" or not flag.exists():
            flag.parent.mkdir(parents=True, exist_ok=True)
            flag.write_text("died\n")
            os._exit(1)  # the Ray worker process dies: Ray retries the task
        fault = None
    with tempfile.TemporaryDirectory(prefix="topo-nao-run-") as tmp:
        run_dir = Path(tmp)
        write_json(run_dir / "params.json", params)
        start = time.monotonic()
        worker = _RAY_WORKER.pop() if _RAY_WORKER else None
        if worker is None or worker.exit_code() is not None or not worker.start(run_dir, fault):
            if worker is not None:
                worker.kill()
            worker = WorkerProcess(run_dir.parent)
            worker.start(run_dir, fault)
        stopped = False
        try:
            code, timed_out = _await_run(worker, start, timeout)
        except KeyboardInterrupt:  # ray.cancel(force=False), the sweep stopped: the run ends its
            stopped = True         # frame and writes its outputs (status aborted), as locally
            code, timed_out = _stop_run(worker), False
        if worker.exit_code() is None and not (timed_out or stopped) and worker.runs < RUNS_PER_WORKER:
            _RAY_WORKER.append(worker)
        else:
            worker.kill()
        wall = time.monotonic() - start
        files = _run_files(run_dir)
    return {"exit_code": code, "timed_out": timed_out, "wall_s": wall, "files": files,
            "node": os.uname().nodename, "stopped": stopped}


def _await_run(worker: WorkerProcess, start: float, timeout: float) -> tuple[int | None, bool]:
    """The worker's run awaited: its exit status and whether it was killed at ``timeout`` [s]
    from ``start`` (monotonic)."""
    code = worker.finished()
    while code is None:
        if worker.exit_code() is not None:
            code = worker.finished()
            return (worker.exit_code() if code is None else code), False
        if time.monotonic() - start > timeout:
            worker.kill()
            return worker.exit_code(), True
        time.sleep(0.02)
        code = worker.finished()
    return code, False


def _stop_run(worker: WorkerProcess) -> int | None:
    """Stop the worker's run as a stopped local sweep does (SIGTERM, killed after
    :data:`STOP_GRACE_S`); its exit status."""
    worker.signal(signal.SIGTERM)
    worker.close()
    if not worker.wait(STOP_GRACE_S):
        worker.kill()
    code = worker.finished()
    return worker.exit_code() if code is None else code


def _write_files(run_dir: Path, files: dict[str, bytes]) -> None:
    """A task's returned outputs written into the run's folder, ``metrics.json`` last."""
    for name, data in sorted(files.items(), key=lambda item: item[0] == "metrics.json"):
        path = run_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, data)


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
        address = address or os.environ.get("RAY_ADDRESS") or "local"
        local = address == "local"  # a new local instance, not one already running here (ray.init's None)
        kwargs: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False,
                                      configure_logging=False)
        if local and workers:
            kwargs["num_cpus"] = workers
        unreachable = _unreachable(address)
        if unreachable is not None:
            raise BatchError(f"--ray-address/RAY_ADDRESS: cannot connect to Ray at {address}: {unreachable}")
        handlers = _stop_handlers()
        try:
            ray.init(address=address, **kwargs)
        except Exception as exc:  # noqa: BLE001 - Ray raises several kinds
            what = ("--backend ray: cannot start a local Ray instance" if local
                    else f"--ray-address/RAY_ADDRESS: cannot connect to Ray at {address}")
            raise BatchError(f"{what}: {_first_line(exc)}") from None
        finally:  # ray.init installs its own SIGTERM handler (sys.exit(15): no summary, no word): ours stay
            _restore(handlers)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.cpus = max(cpus, 1)
        self.workers = workers or cpus
        log(f"ray: {'local instance' if local else 'connected to ' + address}, {cpus} CPUs, "
            f"{self.workers} runs in flight")
        self.task = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False)(_ray_task)
        self.inflight: dict[Any, tuple[RunTask, float]] = {}
        self.peak = 0

    @property
    def used(self) -> int:
        """The most runs that ran at once: the tasks in flight, at most one per CPU of the
        cluster (Ray queues the others)."""
        return min(self.peak, self.cpus)

    def _receive(self, task: RunTask, start: float, ref) -> RunOutcome:
        index = task.spec.index
        try:
            out = self.ray.get(ref)
        except self.ray.exceptions.WorkerCrashedError:
            return RunOutcome(index, "failed", "crashed", f"Ray worker died ({self.retries} retries)",
                              wall_s=time.monotonic() - start)
        except self.ray.exceptions.RayError as exc:
            return RunOutcome(index, "failed", "error", _first_line(exc),
                              wall_s=time.monotonic() - start)
        _write_files(task.run_dir, out["files"])
        return classify(index, task.run_dir, out["exit_code"], timed_out=out["timed_out"],
                        timeout=self.timeout, wall_s=out["wall_s"])

    def run(self, tasks: Iterable[RunTask], done: Callable[[RunOutcome], None],
            tick: Callable[[], None] = lambda: None) -> None:
        pending = list(tasks)[::-1]
        # A task waits at most for all its attempts to time out, plus start-up slack.
        deadline = self.timeout * (self.retries + 1) + 120.0
        with stops_named():  # Ray's waits raise a SIGTERM as a plain KeyboardInterrupt
            while pending or self.inflight:
                while pending and len(self.inflight) < self.workers:
                    task = pending.pop()
                    task.prepare()  # an earlier run's variants, error.log: gone (replace_previous_run)
                    params = json.loads((task.run_dir / "params.json").read_text())
                    ref = self.task.remote(params, self.timeout, task.fault, str(task.run_dir / ".ray-fault-died"))
                    self.inflight[ref] = (task, time.monotonic())
                self.peak = max(self.peak, len(self.inflight))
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

    def stop(self, grace: float = STOP_GRACE_S) -> list[int]:
        """Stop the runs in flight; their indices. Each task is cancelled gently (Ray raises
        KeyboardInterrupt in it): it stops its run as a stopped local sweep does and returns
        the outputs, ``status: aborted``, which are written into the run's folder; a task not
        back within ``grace`` seconds and some slack is cancelled by force (its outputs lost)."""
        stopped = [task.spec.index for task, _ in self.inflight.values()]
        for ref in self.inflight:
            try:
                self.ray.cancel(ref, force=False)
            except Exception:  # noqa: BLE001 - already finished or gone
                pass
        deadline = time.monotonic() + grace + 10.0
        while self.inflight and time.monotonic() < deadline:
            ready, _ = self.ray.wait(list(self.inflight), num_returns=1, timeout=0.2)
            for ref in ready:
                task, _ = self.inflight.pop(ref)
                try:
                    out = self.ray.get(ref)
                except self.ray.exceptions.RayError:  # cancelled before it started, or its worker died
                    continue
                _write_files(task.run_dir, out["files"])
        for ref in self.inflight:
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - already finished or gone
                pass
        self.inflight.clear()
        return stopped

    def close(self) -> None:
        handlers = _stop_handlers()
        try:
            self.ray.shutdown()
        finally:  # ray.shutdown puts back the handlers it saw at its start (SIGTERM: the default, a kill)
            _restore(handlers)
