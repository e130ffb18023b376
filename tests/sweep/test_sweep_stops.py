"""Sweeps stopped or broken from outside: workers killed, failing or exiting, Ctrl-C, and
SIGTERM/SIGHUP passed on to the workers with --resume finishing the rest (the quick sweep
of quick_sweeps.py; faults through the TOPO_NAO_BATCH_FAULT test hook)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest

from topo_nao.sweep import FAULT_ENV, load_sweep, run_sweep

from quick_sweeps import CLI, QUICK, batch_here, rows_of, worker_pids, write  # noqa: E402


@pytest.mark.slow
def test_killed_failing_and_exiting_workers(tmp_path, monkeypatch):
    sweep = load_sweep(write(tmp_path / "quick.yaml", QUICK.format(timeout=30)))
    monkeypatch.setenv(FAULT_ENV, "0:kill,1:error,2:exit,3:die")
    result = run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    assert result.exit_code == 1
    assert [(r["reason"], r["detail"]) for r in rows_of(tmp_path / "out")] == [
        ("crashed", "SIGKILL"),
        ("error", "RuntimeError: injected fault (TOPO_NAO_BATCH_FAULT)"),
        ("crashed", "exit code 7"),
        ("crashed", "SIGKILL"),  # no Ray worker locally: the run's process dies
    ]
    assert result.summary["success_rate"] == 0.0 and result.summary["failures"] == {"crashed": 3, "error": 1}
    assert "RuntimeError: injected fault" in next((tmp_path / "out" / "runs").glob("001-*")).joinpath("run.log").read_text()


def _ctrl_c_reaches_it() -> None:
    """SIGINT as in a terminal's foreground job: a suite started in the background by a shell
    (`pytest &`) ignores SIGINT, and its children would inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_stops_cleanly(tmp_path):
    sweep = write(tmp_path / "quick.yaml", QUICK.format(timeout=60))
    out = tmp_path / "out"
    env = {**os.environ, FAULT_ENV: "0:hang,1:hang"}
    proc = subprocess.Popen([*CLI, "batch", str(sweep), "--workers", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_ctrl_c_reaches_it)
    deadline = time.monotonic() + 60
    while len(worker_pids(str(out))) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(worker_pids(str(out))) == 2
    proc.send_signal(signal.SIGINT)
    # ~4 s here at load 6 (most of it the summary's plot); generous for a loaded CI machine
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 3, stderr
    assert not worker_pids(str(out))
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["complete"], summary["interrupted"], summary["not_run"], summary["finished"]) == (False, 2, 2, 0)
    assert [r["status"] for r in rows_of(out)] == ["interrupted", "interrupted", "not run", "not run"]
    assert "2 interrupted, 2 not run" in stdout
    # exit 3's one line on stderr (there was none: the interruption was only in the summary on stdout)
    assert (f"topo-nao: sweep interrupted: 2 run(s) interrupted, 2 not run; `topo-nao batch {sweep} --resume --out "
            f"{out}` goes on") in stderr.splitlines(), stderr


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_scheduler_stop_reaches_the_workers_and_resume_finishes(tmp_path, signum):
    """A sweep stopped by SIGTERM or SIGHUP passes SIGTERM on to its workers (they exit by
    themselves, 3, saying why, instead of being killed), writes its summary (exit 3), and
    ``--resume`` then runs what was left (after SIGTERM)."""
    sweep = write(tmp_path / "quick.yaml", QUICK.format(timeout=60))
    out = tmp_path / "out"
    env = {**os.environ, FAULT_ENV: "0:hang,1:hang"}
    proc = subprocess.Popen([*CLI, "batch", str(sweep), "--workers", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 60
    while len(worker_pids(str(out))) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(worker_pids(str(out))) == 2
    logs = [next((out / "runs").glob(f"00{i}-*")) / "run.log" for i in (0, 1)]
    while not all("hanging" in log.read_text() for log in logs) and time.monotonic() < deadline:
        time.sleep(0.1)  # the workers are past their imports, in the injected hang
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    name = signal.Signals(signum).name
    assert proc.returncode == 3, stderr
    assert not worker_pids(str(out))
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["complete"], summary["interrupted"], summary["not_run"]) == (False, 2, 2)
    assert [r["status"] for r in rows_of(out)] == ["interrupted", "interrupted", "not run", "not run"]
    for log in logs:
        assert "topo-nao: stopped by SIGTERM" in log.read_text()  # the worker's own exit, not a SIGKILL
    assert all(r["detail"] == f"stopped by {name}" for r in rows_of(out)[:2])
    if signum != signal.SIGTERM:
        return  # the stop is the same either way from here: resumed once, after SIGTERM
    # resumed on one worker (one process start fewer; what is left is run either way), through
    # cli.main in this process (the runs are in a worker process as always)
    resumed = batch_here(str(sweep), "--workers", "1", "--out", str(out), "--resume")
    summary = json.loads((out / "summary.json").read_text())
    assert resumed.returncode == 1 and summary["complete"] and summary["finished"] == 4, resumed.stderr


_MARK = "TOPO_NAO_TEST_RAY_MARK"


def _ray_run_logs(mark: str) -> list:
    """The run.log files the sweep workers started under Ray with ``_MARK=mark`` in their
    environment write to now (their stderr: the run's temporary folder on the node)."""
    from pathlib import Path

    logs = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if b"topo_nao.sweep.worker" not in (proc / "cmdline").read_bytes():
                continue
            if f"{_MARK}={mark}".encode() not in (proc / "environ").read_bytes().split(b"\0"):
                continue
            target = os.readlink(proc / "fd" / "2")
        except OSError:
            continue
        if target.endswith("/run.log"):
            logs.append(Path(target))
    return logs


@pytest.mark.slow
def test_a_ray_sweep_stopped_by_sigterm_says_so(tmp_path):
    """Ray's waits turn the interrupt a SIGTERM raises into a plain KeyboardInterrupt; the
    interrupted runs still say ``stopped by SIGTERM``, not Ctrl-C, and keep their outputs."""
    pytest.importorskip("ray")
    text = QUICK.format(timeout=60).split("grid:")[0] + "grid:\n  robots.b.x: [0.16, 0.18]\n"
    sweep = write(tmp_path / "two.yaml", text)
    out = tmp_path / "out"
    env = {key: value for key, value in os.environ.items() if key != "RAY_ADDRESS"}
    env[FAULT_ENV] = "0:hang,1:hang"
    env[_MARK] = str(tmp_path)  # inherited by Ray's workers and their run processes: finds them
    proc = subprocess.Popen([*CLI, "batch", str(sweep), "--backend", "ray", "--workers", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stderr.readline()  # "ray: local instance, ...": Ray is up, the runs are sent next
    assert line.startswith("ray: local instance"), line
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:  # both runs past their imports, in the injected hang
        logs = _ray_run_logs(str(tmp_path))
        if len(logs) == 2 and all("hanging" in log.read_text() for log in logs):
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 3, stderr
    assert [(r["status"], r["detail"]) for r in rows_of(out)] == [("interrupted", "stopped by SIGTERM")] * 2
    # the tasks were cancelled gently: each stopped its run as a local worker does and sent its
    # outputs back (a forced cancel lost them: no run.log)
    for i in (0, 1):
        log = next((out / "runs").glob(f"00{i}-*")) / "run.log"
        assert "topo-nao: stopped by SIGTERM" in log.read_text()


@pytest.mark.slow
def test_a_stop_during_rays_shutdown_still_writes_the_summary(tmp_path, monkeypatch):
    """ray.init installed Ray's own SIGTERM handler (sys.exit(15)): a SIGTERM as the sweep's
    last run had ended (during ray.shutdown) ended the process with status 15, no summary and
    no word. The stop handlers stay the process's own; the stop waits for the shutdown, the
    summary is written, and a line says the stop came late."""
    pytest.importorskip("ray")
    from topo_nao.sweep.ray_backend import RayBackend

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    before = signal.getsignal(signal.SIGTERM)
    real_close = RayBackend.close

    def close_and_stop(self):
        assert signal.getsignal(signal.SIGTERM) is not None
        real_close(self)
        os.kill(os.getpid(), signal.SIGTERM)  # as if it came during the shutdown

    monkeypatch.setattr(RayBackend, "close", close_and_stop)
    said = []
    sweep = load_sweep(write(tmp_path / "one.yaml", QUICK.format(timeout=120).split("grid:")[0]))
    from topo_nao.sim.stop_signals import stops_as_interrupt

    with stops_as_interrupt():  # as the command line runs a sweep
        result = run_sweep(sweep, tmp_path / "out", backend="ray", workers=1, progress=False, log=said.append)
    assert result.summary["complete"] and result.summary["ok"] == 1 and result.exit_code == 0
    assert (tmp_path / "out" / "summary.json").is_file()
    assert "topo-nao: stopped by SIGTERM after the sweep's last run had ended (every run is done)" in said
    assert signal.getsignal(signal.SIGTERM) == before
