"""The one progress display (topo_nao/progress.py) and its two users: a run's frame bar and
the sweep's run line."""

from __future__ import annotations

import io

import pytest

from topo_nao.app.progress import CompileNotice, ProgressBar, ProgressLine, bar, numba_cache_place
from topo_nao.sweep.outcomes import RunOutcome
from topo_nao.sweep.runner import SweepProgress


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_bar_fills_its_cells_by_the_fraction():
    assert bar(0.0, 4) == "[    ]"
    assert bar(0.5, 4) == "[##  ]"
    assert bar(0.99, 4) == "[### ]"
    assert bar(1.0, 4) == "[####]"


def test_line_is_throttled_unless_forced_and_ends_with_a_newline():
    clock, out = Clock(), io.StringIO()
    line = ProgressLine(out, interval=0.5, clear=True, clock=clock)
    line.draw("one")
    clock.now += 0.1
    line.draw("two")  # throttled
    line.draw("three", force=True)
    clock.now += 0.6
    line.draw("four", end=True)
    assert out.getvalue() == "\rone\033[K\rthree\033[K\rfour\033[K\n"


def test_run_bar_draws_frames_and_the_last_one_with_a_newline():
    out = io.StringIO()
    progress = ProgressBar("holding", stream=out)
    clock = Clock()
    progress.line.clock = clock
    progress.line.start = clock.now
    clock.now += 1.0
    progress(1, 4)  # drawn (the first)
    progress(2, 4)  # within 0.1 s: skipped
    clock.now += 1.0
    progress(4, 4)  # the last frame: always drawn, then a newline
    first, last = out.getvalue().split("\r")[1:]
    assert first == f"holding [{'#' * 7:<30}]  25.0%  eta    3 s"
    assert last == f"holding [{'#' * 30}] 100.0%  eta    0 s\n"


def test_sweep_line_on_a_terminal_and_lines_elsewhere():
    tty = io.StringIO()
    progress = SweepProgress(total=3, skipped=1, stream=tty, tty=True)
    progress.finished(RunOutcome(1, "ok", wall_s=2.0), "r1")
    progress.finished(RunOutcome(2, "failed", reason="diverged", wall_s=1.0), "r2")
    progress.close()
    text = tty.getvalue()
    assert text.endswith("\n") and text.count("\r") == 2 and text.count("\033[K") == 2
    assert text.split("\r")[-1].startswith(f"[{'#' * 24}] 3/3 runs, 1 failed, ")

    plain = io.StringIO()
    progress = SweepProgress(total=2, skipped=0, stream=plain, tty=False)
    progress.tick()  # no redrawn line off a terminal
    progress.finished(RunOutcome(0, "failed", reason="timeout", wall_s=1.5), "r0")
    progress.close()
    (line,) = plain.getvalue().splitlines()
    assert line.startswith("[1/2] r0: timeout (1.5 s); 1 failed, eta ")


def test_run_eta_is_not_blown_up_by_a_first_frame_that_compiled():
    """A first frame of 8 s (numba compiling) and then 10 ms frames: the time left is the
    recent frames' pace (~4 s for 400 frames), not 8 s x 400 (the old elapsed/fraction)."""
    out, clock = io.StringIO(), Clock()
    progress = ProgressBar("holding", stream=out, clock=clock)
    progress.line.start = clock.now
    clock.now += 8.0
    progress(1, 500)
    for done in range(2, 101):
        clock.now += 0.01
        progress(done, 500)
    assert progress.eta(100, 500) == pytest.approx(4.0, rel=1e-6)
    assert out.getvalue().rsplit("\r", 1)[-1].endswith("eta    4 s")


def test_compile_notice_says_when_numba_compiles_and_is_silent_on_a_cache_hit():
    import numba

    @numba.njit(cache=False)
    def kernel(x):  # a new function: its first call compiles
        return x + 1.0

    out = io.StringIO()
    with CompileNotice(stream=out) as notice:
        kernel(1.0)
    assert notice.kernels == 1
    lines = out.getvalue().replace("\033[K", "").split("\r")[1:]
    assert lines[0].startswith("compiling numba kernels (the first run after an install or an edit")
    assert lines[1].startswith("compiled 1 numba kernel(s) in ")
    out = io.StringIO()
    with CompileNotice(stream=out) as notice:
        kernel(2.0)  # compiled already: nothing to say
    assert notice.kernels == 0 and out.getvalue() == ""


def test_compile_notice_names_the_cache_numba_writes_to(monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/tmp/kernels")
    assert numba_cache_place() == "/tmp/kernels"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    assert numba_cache_place() == "__pycache__"
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/tmp/kernels")
    import numba

    @numba.njit(cache=False)
    def kernel(x):
        return x - 1.0

    out = io.StringIO()
    with CompileNotice(stream=out):
        kernel(1.0)
    assert "cached in /tmp/kernels for later runs" in out.getvalue()


class _Event:
    def __init__(self, data=None) -> None:
        self.data = data


def _kernel_event(name: str) -> _Event:
    """A numba:compile event of a kernel named ``name`` (its dispatcher's function)."""
    import types

    return _Event({"dispatcher": types.SimpleNamespace(py_func=types.SimpleNamespace(__module__="m", __qualname__=name))})


def test_compile_notice_counts_a_helper_s_kernels_and_the_wall_time_of_the_spans_together():
    """A compile (1 s), then the helper's span (9 s) with a compile inside it: 1 + 1 + the
    helper's 3 kernels, in 10 s (the union of the spans, not their sum), said once."""
    clock, out = Clock(), io.StringIO()
    notice = CompileNotice(stream=out, clock=clock, helper_event="test:helper")
    notice.on_start(_kernel_event("k1"))
    clock.now += 1.0
    notice.on_end(_kernel_event("k1"))
    helper = _Event({"kernels": []})
    notice.on_helper_start(helper)
    clock.now += 1.0
    notice.on_start(_kernel_event("k2"))
    notice.on_start(_kernel_event("callee"))  # a callee, compiled inside its caller: not a kernel of its own
    clock.now += 2.0
    notice.on_end(_kernel_event("callee"))
    notice.on_end(_kernel_event("k2"))
    clock.now += 6.0
    helper.data["kernels"] = ["m.h1", "m.h2", "m.h3"]
    notice.on_helper_end(helper)
    notice.__exit__(None, None, None)
    assert (notice.kernels, notice.helper_kernels, notice.seconds) == (5, 3, 10.0)
    lines = out.getvalue().replace("\033[K", "").split("\r")[1:]
    assert len(lines) == 2 and lines[0].startswith("compiling numba kernels")
    assert lines[1] == "compiled 5 numba kernel(s) in 10.0 s, 3 of them in a second process\n"


def test_a_compile_a_stop_breaks_off_is_not_counted():
    """Ctrl-C in the middle of a kernel's compile: the notice counted it at its start, so
    'compiled 1 numba kernel(s) … before the stop' named a kernel that never compiled (and
    the next run compiles). It counts finished compiles: 0 here, and says the stop."""
    import numba
    from numba.core import event

    @numba.njit(cache=False)
    def kernel(x):
        return x + 3.0

    class Stop(event.Listener):  # the stop lands as the compile starts
        def on_start(self, ev):
            raise KeyboardInterrupt

        def on_end(self, ev):
            pass

    out, stop = io.StringIO(), Stop()
    with pytest.raises(KeyboardInterrupt):
        with CompileNotice(stream=out) as notice:
            event.register("numba:compile", stop)
            try:
                kernel(1.0)
            finally:
                event.unregister("numba:compile", stop)
    assert notice.kernels == 0
    last = out.getvalue().replace("\033[K", "").split("\r")[-1]
    assert last.startswith("compiled 0 numba kernel(s) in ") and "before the stop" in last, out.getvalue()
    out = io.StringIO()
    with CompileNotice(stream=out) as notice:
        kernel(1.0)  # not compiled before: compiled now, once
    assert notice.kernels == 1


def test_a_compile_stopped_by_ctrl_c_says_the_rest_compile_later():
    """Ctrl-C during a first run's compile: 'compiled 1 numba kernel(s)' read as if the
    compile had finished; it says the others compile at the next run."""
    import numba

    @numba.njit(cache=False)
    def kernel(x):
        return x + 2.0

    out = io.StringIO()
    with pytest.raises(KeyboardInterrupt):
        with CompileNotice(stream=out):
            kernel(1.0)
            raise KeyboardInterrupt
    last = out.getvalue().replace("\033[K", "").split("\r")[-1]
    assert last.startswith("compiled 1 numba kernel(s) in ") and "before the stop (the others compile at the next run)" in last


def test_run_says_the_compile_phase_alone(tmp_path, monkeypatch):
    """`topo-nao run` held the compile notice over the whole run: a run stopped by Ctrl-C
    (which ends it with its outputs, exit 3, no exception) that compiled a kernel after the
    stop got 'compiled 1 numba kernel(s)', not a warm-up's compile and not said as stopped.
    The notice covers the warm-up only now."""
    import numba

    import topo_nao.app.run as app_run
    from cli_inputs import call
    from topo_nao.app import progress

    @numba.njit(cache=False)
    def late(x):
        return x * 2.0

    def stopped_run(scenario, out_dir, **kwargs):
        late(1.0)  # compiled after the (pretend) stop, while the outputs are written
        out_dir.mkdir(parents=True, exist_ok=True)
        return app_run.RunResult({"status": "aborted", "reason": "interrupted (Ctrl-C)", "success": False}, 3,
                                 out_dir)

    said = io.StringIO()

    class Notice(CompileNotice):
        def __init__(self, **kwargs):
            super().__init__(stream=said, **kwargs)

    monkeypatch.setattr(app_run, "run_scenario", stopped_run)
    monkeypatch.setattr(progress, "CompileNotice", Notice)
    code, _, err = call("run", "holding", "--duration", "0.2", "--out", tmp_path / "r")
    assert code == 3, err
    assert "compiled 1 numba kernel" not in said.getvalue(), said.getvalue()
