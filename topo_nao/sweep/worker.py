"""The runs of a sweep, in processes of their own.

``python -m topo_nao.sweep.worker --serve TAG`` runs many runs, one after another, in one
process (the sweep's backends start one per core and reuse it: the imports, the compiled
kernels and the loaded models are paid once): each line on stdin is a task,
``{"run_dir": ..., "fault": ...}``; the run's output (stdout and stderr, C libraries'
included) goes to ``RUN_DIR/run.log`` after a first line naming the process and the
run's number in it, and one line ``{"run_dir": ..., "exit_code": ...}``
on stdout answers it. It ends at the end of stdin, or after a run stopped by SIGTERM,
SIGHUP or SIGINT (the sweep stops its workers so). ``TAG`` (the sweep's runs folder) only
names the process. A run that crashes, hangs or exits the process takes the worker with it:
the backend records that run as failed and starts another worker for the next.

``python -m topo_nao.sweep.worker RUN_DIR [--fault FAULT]`` runs one run and exits. Each run reads ``RUN_DIR/params.json``
(written by :mod:`topo_nao.sweep.local_backend`: the run's index, label, varied parameters and raw
scenario data), validates and runs the scenario, and writes the run's outputs into RUN_DIR
(``scenario.yaml``, ``timeseries.csv``, ``metrics.json`` last, each atomically). A problem
that stops the run before it has metrics is written to ``RUN_DIR/error.json``
(``{"reason": "invalid scenario" | "error", "detail": ...}``).

Exit status (one run; with ``--serve`` each answer's ``exit_code``): the run's (0 success, 1 criteria missed or none set, 3 diverged or aborted —
SIGTERM, SIGHUP or SIGINT stop it as Ctrl-C stops ``topo-nao run``, outputs kept —, also by
an internal error once the run had started: its metrics.json says why and
``error.log`` holds the traceback), 2 invalid scenario, 4 any other exception. The process exits by itself when its parent dies, so a
killed sweep leaves no orphaned runs.

Bad arguments: argparse's usage message on stderr, exit 2.

``--fault`` is a test hook (see ``TOPO_NAO_BATCH_FAULT`` in :mod:`topo_nao.sweep`): ``crash``
(SIGSEGV), ``kill`` (SIGKILL), ``exit`` (``os._exit(7)``), ``error`` (an exception),
``hang`` (sleeps forever) — all before the scenario runs.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

from topo_nao.errors import EXIT_ABORTED, EXIT_ERROR, EXIT_INVALID, EXIT_SUCCESS, exit_without_teardown

FAULTS = ("crash", "kill", "exit", "error", "hang")


def _exit_with_parent(parent: int, period: float = 0.5) -> None:
    """Exit at once when the process that started this one is gone (re-parented)."""

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(70)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _inject(fault: str | None) -> None:
    if fault == "crash":
        os.kill(os.getpid(), signal.SIGSEGV)
    elif fault == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    elif fault == "exit":
        os._exit(7)
    elif fault == "error":
        raise RuntimeError("injected fault (TOPO_NAO_BATCH_FAULT)")
    elif fault == "hang":
        print("injected fault: hanging", file=sys.stderr, flush=True)
        while True:
            time.sleep(60)


def _write_error(run_dir: Path, reason: str, detail: str) -> None:
    from topo_nao.files import write_atomic

    write_atomic(run_dir / "error.json", json.dumps({"reason": reason, "detail": detail}) + "\n")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m topo_nao.sweep.worker",
                                     description="The runs of a sweep, in processes of their own.")
    parser.add_argument("run_dir", metavar="RUN_DIR", type=Path, nargs="?",
                        help="the run's folder, holding params.json (one run, then exit)")
    parser.add_argument("--fault", choices=FAULTS, help="test hook: fail this way before the run")
    parser.add_argument("--serve", metavar="TAG", type=Path,
                        help="run the tasks read from stdin one after another (TAG names the process)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the run in RUN_DIR, or serve tasks (``--serve``); the exit status (module docstring)."""
    parser = _parser()
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else argv)
        if (args.run_dir is None) == (args.serve is None) or (args.serve is not None and args.fault):
            parser.error("give either RUN_DIR [--fault FAULT] or --serve TAG")
    except SystemExit as exc:  # bad arguments (argparse printed why) or --help
        return EXIT_INVALID if exc.code else EXIT_SUCCESS
    _exit_with_parent(os.getppid())
    if args.serve is not None:
        return _serve()
    return _one_run(args.run_dir, args.fault)[0]


def _one_run(run_dir: Path, fault: str | None) -> tuple[int, bool]:
    """The run in ``run_dir``: its exit status, and whether a stop signal ended it before
    its frames (or while its results were written)."""
    from topo_nao.sim.stop_signals import reason_of, stops_as_interrupt

    try:
        with stops_as_interrupt():  # the sweep passes its stop on as SIGTERM: outputs kept, exit 3
            return _run(run_dir, fault), False
    except KeyboardInterrupt as stop:
        print(f"topo-nao: {reason_of(stop)}", file=sys.stderr)
        return EXIT_ABORTED, True


class _OutputTo:
    """File descriptors 1 and 2 (Python's and C libraries' output) into ``path`` within the
    block, back to where they pointed after it."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        sys.stdout.flush()
        sys.stderr.flush()
        self.saved = (os.dup(1), os.dup(2))
        log = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(log, 1)
        os.dup2(log, 2)
        os.close(log)
        return self

    def __exit__(self, *exc) -> None:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, saved in zip((1, 2), self.saved):
            os.dup2(saved, fd)
            os.close(saved)


def _serve() -> int:
    """Run the tasks of stdin one after another (module docstring); exit status 0 at the end
    of stdin, 3 when stopped."""
    from topo_nao.sim.stop_signals import stops_as_interrupt

    answers = os.fdopen(os.dup(1), "w", buffering=1)  # the backend reads the answers here
    quiet = os.open(os.devnull, os.O_WRONLY)
    os.dup2(quiet, 1)  # between runs nothing is printed to the answers' pipe
    os.close(quiet)
    runs = 0
    try:
        with stops_as_interrupt():  # idle and stopped: exit 3
            while True:
                line = sys.stdin.readline()
                if not line:
                    return EXIT_SUCCESS
                task = json.loads(line)
                run_dir = Path(task["run_dir"])
                runs += 1
                with _OutputTo(run_dir / "run.log"):
                    print(f"worker: process {os.getpid()}, run {runs} in this process", file=sys.stderr, flush=True)
                    code, stopped = _one_run(run_dir, task.get("fault"))
                answers.write(json.dumps({"run_dir": str(run_dir), "exit_code": code}) + "\n")
                if stopped:
                    return EXIT_ABORTED
    except KeyboardInterrupt:
        return EXIT_ABORTED


def _run(run_dir: Path, fault: str | None) -> int:
    from topo_nao.errors import RunAborted, ScenarioError, TopoNaoError
    from topo_nao.scenario import parse_scenario
    from topo_nao.app.run import run_scenario

    try:
        spec = json.loads((run_dir / "params.json").read_text())
        _inject(fault)
        scenario = parse_scenario(spec["scenario"], file=spec["label"])
        result = run_scenario(scenario, run_dir, progress=False,
                              log=lambda *a: print(*a, file=sys.stderr))
    except ScenarioError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        _write_error(run_dir, "invalid scenario", exc.problems[0] if exc.problems else str(exc))
        return EXIT_INVALID
    except RunAborted as exc:  # metrics.json (aborted, with the reason) and error.log are written
        print(f"topo-nao: {exc}", file=sys.stderr)
        traceback.print_exception(exc.__cause__ or exc)
        return EXIT_ABORTED
    except TopoNaoError as exc:
        print(f"topo-nao: {exc}", file=sys.stderr)
        _write_error(run_dir, "invalid scenario", str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        return EXIT_INVALID
    except Exception as exc:  # noqa: BLE001 - any failure of the run is recorded, not raised
        traceback.print_exc()
        _write_error(run_dir, "error", f"{type(exc).__name__}: {exc}".splitlines()[0])
        return EXIT_ERROR
    print(f"{spec['label']}: {result.metrics['status']}, success {result.metrics['success']}", file=sys.stderr)
    return result.exit_code


if __name__ == "__main__":
    exit_without_teardown(main())  # the imports' teardown is ~0.5 s a worker, and the sweep waits for it
