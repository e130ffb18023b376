"""Shared fixtures: each built-in scenario is run once per test session (as a user runs it,
through the CLI's ``main``, at full duration; once for all xdist workers) and its run directory
is shared by every test that judges it; the ``slow`` marker tags the tests that run whole
scenarios, sweeps or the bench, or a run in a process of its own (``pytest -m "not slow"``
for a quick loop)."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

if os.environ.get("PYTHONDONTWRITEBYTECODE"):
    # No .pyc beside the sources, as asked, but not none at all: the suite starts well over a
    # hundred Python processes (xdist workers, every `topo-nao` and sweep worker it runs), and
    # each would compile every topo_nao module from source again (half of a run's start-up).
    # They keep their bytecode in one cache outside the tree instead (read from here on by
    # this process too, and inherited by the workers and everything they start).
    del os.environ["PYTHONDONTWRITEBYTECODE"]
    os.environ.setdefault("PYTHONPYCACHEPREFIX", str(Path(tempfile.gettempdir()) / f"topo-nao-pycache-{os.getuid()}"))
    sys.dont_write_bytecode = False
    sys.pycache_prefix = os.environ["PYTHONPYCACHEPREFIX"]

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    # before any test module imports mujoco (it reads MUJOCO_GL once): the rendering tests of
    # a worker draw offscreen whichever file imported mujoco first
    os.environ.setdefault("MUJOCO_GL", "egl")

CLI = [sys.executable, "-m", "topo_nao.app.cli"]


@dataclass(frozen=True)
class BuiltinRun:
    """One CLI run of a built-in scenario: its process result, run directory and metrics."""

    name: str
    proc: subprocess.CompletedProcess
    out: Path
    metrics: dict


@pytest.fixture(scope="session")
def builtin_run(tmp_path_factory):
    """``builtin_run(name)``: the session's one run of built-in ``name``
    (``topo-nao run NAME --no-recording --out DIR``), shared by every xdist worker: the first
    worker to ask runs it under a lock in the session's common folder, the others wait and
    read it (the tests only read a built-in's run directory). It runs in that worker's
    process (``cli.main``: the exit code, stdout and stderr of a process, without an
    interpreter's start-up); the determinism test runs it again in a fresh process."""
    from cli_inputs import call  # noqa: PLC0415 - tests/ is on the path once the session runs

    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "builtin-runs"
    shared.mkdir(exist_ok=True)
    cache: dict[str, BuiltinRun] = {}

    def run(name: str) -> BuiltinRun:
        if name not in cache:
            out, done = shared / name, shared / f"{name}.proc.json"
            with open(shared / f"{name}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
                if not done.is_file():
                    args = ["run", name, "--no-recording", "--out", str(out)]
                    code, stdout, stderr = call(*args)
                    done.write_text(json.dumps({"args": ["topo-nao", *args], "returncode": code,
                                                "stdout": stdout, "stderr": stderr}))
                saved = json.loads(done.read_text())
            proc = subprocess.CompletedProcess(saved["args"], saved["returncode"], saved["stdout"], saved["stderr"])
            metrics = json.loads((out / "metrics.json").read_text())
            cache[name] = BuiltinRun(name, proc, out, metrics)
        return cache[name]

    return run


@pytest.fixture(scope="session")
def offscreen_gl():
    """Skip (with the reason) where no OpenGL context can be made for offscreen rendering,
    except in CI, which must render (.ci/run sets MUJOCO_GL=egl; a failure there fails)."""
    gl = os.environ.get("MUJOCO_GL", "egl")
    probe = subprocess.run([sys.executable, "-c", "import mujoco; m = mujoco.MjModel.from_xml_string("
                            "'<mujoco><worldbody><geom size=\".1\"/></worldbody></mujoco>'); "
                            "mujoco.Renderer(m, 16, 16).render()"],
                           capture_output=True, text=True, timeout=120, env={**os.environ, "MUJOCO_GL": gl})
    if probe.returncode != 0:
        reason = (probe.stderr.strip().splitlines() or ["?"])[-1]
        if os.environ.get("CI"):
            pytest.fail(f"CI must render offscreen (MUJOCO_GL={gl}): {reason}")
        pytest.skip(f"no OpenGL context for offscreen rendering (MUJOCO_GL={gl}): {reason}")


LONGEST_FIRST = ("tests/bench/test_bench.py", "tests/app/test_runs.py", "tests/sweep/test_robust_sweeps.py",
                 "tests/sweep/test_sweep_stops.py", "tests/sweep/test_sweep_workers.py", "tests/sweep/test_sweep.py",
                 "tests/experiments/test_paper.py", "tests/scenario/test_schema.py",
                 "tests/test_module_boundaries.py", "tests/naoqi/test_serve.py", "tests/envs/test_topology_env.py",
                 "tests/test_examples.py")
"""The files that take longest (``--durations=0``), in that order: xdist hands out files in the
order they are collected, so these start first and the short files fill in around them
instead of one long file running alone at the end."""


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    root = Path(config.rootpath)
    items.sort(key=lambda item: rank.get(Path(item.path).relative_to(root).as_posix(), len(rank)))
