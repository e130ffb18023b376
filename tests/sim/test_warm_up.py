"""The run's numba warm-up (topo_nao/sim/warm_up.py): on a cold cache a second process
compiles the helper's units and this one loads them from numba's cache; without the helper
(``TOPO_NAO_COMPILE_HELPER=0``) this process compiles them itself; a warm cache starts no
helper; a run on the helper's kernels gives the same bits. Each case runs in a fresh process on a numba cache seeded with every topo_nao kernel
but those of the probe's module and of the head limit (a helper unit): seconds, not the
~20 s of a cold cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from topo_nao.sim import warm_up

from numba_cache import seed_cache_without  # noqa: E402 - tests/ is on the path once the session runs

LEFT_OUT = ("series", "head_limit")
"""The modules whose kernels the seeded cache lacks: the probe's (observe/series.py) and one
helper unit's (control/head_limit.py)."""

PROBE_RUN = r"""
import json, sys
from numba.core import event
from topo_nao.sim import warm_up
compiled, helper = [], []
class Compiles(event.Listener):
    def on_start(self, ev): compiled.append(ev.data["dispatcher"].py_func.__module__)
    def on_end(self, ev): pass
class Helper(event.Listener):
    def on_start(self, ev): pass
    def on_end(self, ev): helper.append(ev.data["kernels"])
event.register("numba:compile", Compiles())
event.register(warm_up.HELPER_EVENT, Helper())
warm_up.warm_up_run_kernels()
print(json.dumps({"compiled": sorted(set(compiled)), "helper": helper}))
"""


def _warm_up_in_a_process(cache: Path, **env: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE_RUN], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(cache), **env})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def in_tree_cache() -> None:
    """Every kernel a run uses in numba's in-tree cache (what the seeded caches copy)."""
    warm_up.warm_up_run_kernels()


def _short_run(out: Path, **env: str) -> tuple[bytes, list[str]]:
    """joints.csv and timeseries.csv less its wall-clock column of a 0.4 s holding run in a
    fresh process."""
    proc = subprocess.run([sys.executable, "-m", "topo_nao.app.cli", "run", "holding", "--duration", "0.4",
                           "--no-recording", "--quiet", "--out", str(out)], capture_output=True, text=True,
                           timeout=300, env={**os.environ, **env})
    assert proc.returncode in (0, 1), proc.stderr[-2000:]  # 1: too short a run to judge the hold
    header, *rows = (out / "timeseries.csv").read_text().splitlines()
    wall = header.split(",").index("control_ms")
    series = [",".join(v for i, v in enumerate(line.split(",")) if i != wall) for line in [header, *rows]]
    return (out / "joints.csv").read_bytes(), series


@pytest.fixture(scope="module")
def reference_run(in_tree_cache, tmp_path_factory) -> tuple[bytes, list[str]]:
    """The short run on numba's in-tree cache, its kernels compiled in one process."""
    return _short_run(tmp_path_factory.mktemp("reference") / "run")


@pytest.mark.parametrize("helper", [True, False])
def test_a_cold_probe_hands_the_helper_units_to_a_second_process(helper, reference_run, tmp_path):
    if helper and not warm_up._helper_allowed():
        pytest.skip("fewer than two cores: no helper process is started")
    seed_cache_without(tmp_path, LEFT_OUT)
    out = _warm_up_in_a_process(tmp_path, **({} if helper else {warm_up.HELPER_ENV: "0"}))
    assert "topo_nao.observe.series" in out["compiled"]  # the probe: compiled here either way
    if helper:  # the head limit compiled in the helper, loaded here from the cache it filled
        assert len(out["helper"]) == 1 and any(n.startswith("topo_nao.control.head_limit.") for n in out["helper"][0])
        assert "topo_nao.control.head_limit" not in out["compiled"]
    else:
        assert out["helper"] == [] and "topo_nao.control.head_limit" in out["compiled"]
    # what either way filled: a second process compiles nothing and starts no helper, and a
    # run on those kernels gives the bits of one on kernels compiled in a single process
    assert _warm_up_in_a_process(tmp_path) == {"compiled": [], "helper": []}
    assert _short_run(tmp_path / "run", NUMBA_CACHE_DIR=str(tmp_path)) == reference_run


def test_the_helper_process_names_an_unknown_unit_and_exits_2():
    proc = subprocess.run([sys.executable, "-m", "topo_nao.sim.warm_up", "distance", "nonsense"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "unknown warm-up unit(s): nonsense" in proc.stderr


def test_every_unit_has_its_function_and_the_probe_runs_first_in_this_process():
    assert set(warm_up.unit_functions()) == set(warm_up.UNITS)
    assert warm_up.PROBE == warm_up.UNITS[0] and warm_up.PROBE not in warm_up.HELPER_UNITS
    assert set(warm_up.HELPER_UNITS) < set(warm_up.UNITS)


def test_a_switch_that_is_neither_0_nor_1_is_one_line_and_exit_2_with_nothing_written(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "topo_nao.app.cli", "run", "holding", "--duration", "0.1",
                           "--no-recording", "--out", str(out)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, warm_up.HELPER_ENV: "off"})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and not out.exists()
    assert proc.stderr.strip().splitlines()[-1] == (
        "topo-nao: TOPO_NAO_COMPILE_HELPER: 'off' is neither 0 (no compile helper) nor 1 (the default)")


NOTICE_RUN = r"""
import json, os, subprocess, sys
from numba.core import event
from topo_nao.app.progress import CompileNotice
from topo_nao.sim import warm_up
here, depth = set(), [0]
class Compiles(event.Listener):
    def on_start(self, ev):
        if depth[0] == 0:
            d = ev.data["dispatcher"]; here.add(d.py_func.__module__ + "." + d.py_func.__qualname__)
        depth[0] += 1
    def on_end(self, ev): depth[0] -= 1
event.register("numba:compile", Compiles())
def helper_elsewhere():  # its kernels go to a cache this process does not read: compiled here again
    return subprocess.Popen([sys.executable, "-m", "topo_nao.sim.warm_up", *warm_up.HELPER_UNITS],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env={**os.environ, "NUMBA_CACHE_DIR": sys.argv[1]})
warm_up._start_helper = helper_elsewhere
with CompileNotice(stream=open(os.devnull, "w"), helper_event=warm_up.HELPER_EVENT) as notice:
    warm_up.warm_up_run_kernels()
print(json.dumps({"kernels": notice.kernels, "helper": notice.helper_kernels, "here": sorted(here)}))
"""


def test_a_kernel_compiled_in_the_helper_and_here_again_counts_once(in_tree_cache, tmp_path):
    """The compile notice added the helper's count to this process's: a helper unit's kernel
    that this process compiled again (the helper's not in the cache it reads) counted twice,
    '11 of them in a second process' on top of the same 11 compiled here. Counted by name now:
    once, and not as the helper's."""
    if not warm_up._helper_allowed():
        pytest.skip("fewer than two cores: no helper process is started")
    mine, elsewhere = tmp_path / "mine", tmp_path / "elsewhere"
    seed_cache_without(mine, LEFT_OUT)
    seed_cache_without(elsewhere, LEFT_OUT)
    proc = subprocess.run([sys.executable, "-c", NOTICE_RUN, str(elsewhere)], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "NUMBA_CACHE_DIR": str(mine)})
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert any(n.startswith("topo_nao.control.head_limit.") for n in out["here"]), out  # compiled here again
    assert (out["kernels"], out["helper"]) == (len(out["here"]), 0), out
