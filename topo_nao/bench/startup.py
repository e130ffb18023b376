"""Start-up: the command line's answer to ``--help``, ``list`` and ``validate``, the first run on an empty
numba cache (its compile time) and a tiny warm run, each in a fresh process, beside the
interpreter's own start (``python -c pass``) measured in the same loop. The processes read
the modules' bytecode as an installed package's are read (:func:`bytecode_env`)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

CLI = (sys.executable, "-m", "topo_nao.app.cli")
"""The command line, as ``topo-nao`` runs it."""

TINY_RUN = ("run", "holding", "--duration", "0.1", "--no-recording")
"""The tiny run: 0.1 s (two control frames) of holding, no recording."""

VALIDATE = ("validate", "holding")
"""A file checked without building its scene (no MuJoCo, mink or numba)."""

COMPILED = re.compile(r"compiled (\d+) numba kernel\(s\) in ([0-9.]+) s")
"""The line `topo-nao run` prints after compiling (app/progress.py, CompileNotice)."""


PRIME = ("-c", "import topo_nao.app.cli, topo_nao.app.run, topo_nao.sim.warm_up")
"""What the commands measured import, imported once before anything is measured, so that
its bytecode is written (:func:`bytecode_env`)."""


def bytecode_env(env: dict | None = None) -> dict:
    """The environment (default ``os.environ``) of the processes measured: where
    ``PYTHONDONTWRITEBYTECODE`` is set (a host may set it), without it, and the bytecode
    written to ``PYTHONPYCACHEPREFIX`` (the test suite's cache outside the tree,
    ``<tmp>/topo-nao-pycache-<uid>``, unless one is set) rather than beside the sources:
    otherwise a checkout is never compiled and every process compiled the ~95 modules of
    topo-nao a run imports from source again (~0.1 s of CPU), which no installed package
    does (pip writes the bytecode). Elsewhere the environment is unchanged."""
    env = dict(os.environ if env is None else env)
    if env.get("PYTHONDONTWRITEBYTECODE"):
        del env["PYTHONDONTWRITEBYTECODE"]
        env.setdefault("PYTHONPYCACHEPREFIX", str(Path(tempfile.gettempdir()) / f"topo-nao-pycache-{os.getuid()}"))
    return env


def wall_s(argv: Sequence[str], env: dict | None = None) -> tuple[float, subprocess.CompletedProcess]:
    """Wall time [s] of one process from start to exit, and its result."""
    t0 = time.perf_counter()
    proc = subprocess.run(list(argv), capture_output=True, text=True, env=env, timeout=900)
    return time.perf_counter() - t0, proc


def _median(samples: Sequence[float]) -> float:
    return round(float(np.median(samples)), 4)


def bench_startup(quick: bool = False, *, repeats: int | None = None,
                  seed_cache: Callable[[Path], None] | None = None) -> dict:
    """Start-up times [s], medians of fresh processes.

    ``python_start_s`` (the interpreter alone), ``cli_help_s`` (``topo-nao --help``),
    ``list_s`` (``topo-nao list``) and ``validate_s`` (:data:`VALIDATE`) are measured in
    turns, ``repeats`` each. Then the tiny run
    (:data:`TINY_RUN`) once with ``NUMBA_CACHE_DIR`` an empty folder: ``first_run_compile_s``
    is the compile time its CompileNotice reports (every kernel the run uses, compiled and
    cached), ``first_run_wall_s`` the whole process; then ``tiny_run_s``, the same run warm
    (the cache just filled), ``repeats`` times (default 5; 3 with ``quick``).

    ``seed_cache(folder)``, if given, fills the cold run's ``NUMBA_CACHE_DIR`` before it
    starts (the test suite leaves a single kernel out: the same measurement and keys, one
    kernel's compile instead of every one's).

    Every process runs in :func:`bytecode_env`, whose bytecode an unmeasured import of what
    the commands import (:data:`PRIME`) writes first where it is missing (the cold run writes
    the rest: the modules numba imports when it first loads or compiles a kernel).
    """
    repeats = repeats or (3 if quick else 5)
    base = bytecode_env()
    wall_s([sys.executable, *PRIME], env=base)
    python, help_, list_, validate = [], [], [], []
    for _ in range(repeats):  # in turns: a change of machine load hits all four
        python.append(wall_s([sys.executable, "-c", "pass"], env=base)[0])
        help_.append(wall_s([*CLI, "--help"], env=base)[0])
        list_.append(wall_s([*CLI, "list"], env=base)[0])
        validate.append(wall_s([*CLI, *VALIDATE], env=base)[0])
    out: dict = {"python_start_s": _median(python), "cli_help_s": _median(help_), "list_s": _median(list_),
                 "validate_s": _median(validate), "repeats": repeats,
                 "pycache_prefix": base.get("PYTHONPYCACHEPREFIX")}
    out["cli_help_vs_python_start"] = round(out["cli_help_s"] / out["python_start_s"], 2)
    with tempfile.TemporaryDirectory(prefix="topo-nao-bench-startup-") as tmp:
        cache = Path(tmp) / "numba-cache"
        if seed_cache is not None:
            seed_cache(cache)
        env = {**base, "NUMBA_CACHE_DIR": str(cache)}
        cold_s, proc = wall_s([*CLI, *TINY_RUN, "--out", str(Path(tmp) / "cold")], env=env)
        found = COMPILED.search(proc.stderr)
        if proc.returncode not in (0, 1):
            return {**out, "error": f"the tiny run exited {proc.returncode}: {proc.stderr.strip()[-300:]}"}
        out["first_run_wall_s"] = round(cold_s, 3)
        out["first_run_kernels"] = int(found.group(1)) if found else 0
        out["first_run_compile_s"] = float(found.group(2)) if found else 0.0
        warm = [wall_s([*CLI, *TINY_RUN, "--quiet", "--out", str(Path(tmp) / f"warm-{i}")], env=env)[0]
                for i in range(repeats)]
    out["tiny_run_s"] = _median(warm)
    return out
