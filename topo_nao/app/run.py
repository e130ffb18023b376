"""One run from the command line or the API: build the simulation, run it with its
recorders, progress and viewer, run its peers and variants, write the run directory and
turn the outcome into an exit code; any failure after the directory exists is exit 3
with what was recorded kept (``metrics.json`` aborted, ``error.log``)."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING


from topo_nao.errors import RunAborted, one_line
from topo_nao.observe.records import FrameRecord, SceneInfo
from topo_nao.observe.results import replace_previous_run
from topo_nao.errors import EXIT_ABORTED, EXIT_MISSED, EXIT_SUCCESS
from topo_nao.app.outputs import check_run_out_dir, make_dir, timestamped_dir, write_error_log
from topo_nao.files import shown_path, write_atomic
from topo_nao.app.peers import frozen_comparison, peer_simulations, run_peers, run_variants, stopped_during
from topo_nao.app.progress import ProgressBar
from topo_nao.scenario import Scenario
from topo_nao.sim.simulation import Simulation
from topo_nao.sim.stop_signals import reason_of, stop_deferred

if TYPE_CHECKING:
    from topo_nao.observe.observer import FrameObservation, RunObserver
    from topo_nao.recording import RerunRecorder


@dataclass(frozen=True)
class RunResult:
    """Outcome of a run: its metrics (as written), exit code and run directory."""

    metrics: dict
    exit_code: int
    out_dir: Path


def default_run_dir(scenario: Scenario, root: Path = Path("runs")) -> Path:
    """Create ``runs/<scenario>-<YYYYmmdd-HHMMSS>`` (``-2``… if taken), exclusively."""
    return timestamped_dir(scenario.name, root)


def run_scenario(scenario: Scenario, out_dir: Path | None = None, *, recording: bool | None = None,
                 viewer: bool = False, progress: bool | None = None, log=print, drives=(),
                 out_name: str = "out_dir") -> RunResult:
    """Build, run and write out one scenario.

    Args:
        scenario: validated scenario.
        out_dir: run directory (default ``runs/<scenario>-<timestamp>``).
        recording: write recording.rrd (default: the scenario's recording.enabled); given,
            it becomes the run's ``recording.enabled``, so that its scenario.yaml says what
            was done (as ``topo-nao run --no-recording`` writes it).
        viewer: open the MuJoCo passive viewer (needs a display).
        progress: show a progress bar (default: when stderr is a terminal and the run is
            longer than a couple of seconds).
        log: where to print one-line notes (stderr-like callable).
        drives: robots' servos set from outside (:class:`~topo_nao.sim.simulation.Simulation`'s
            ``drives``; ``topo-nao dry-run`` replays trajectories with them).
        out_name: how messages about ``out_dir`` name it (the command line: ``--out``).

    Returns:
        RunResult; exit code 0 success, 1 criteria missed, 3 diverged or aborted.
    """
    if recording is not None and not isinstance(recording, bool):
        raise TypeError(f"recording: {recording!r}; True, False or None (the scenario's recording.enabled)")
    if out_dir is not None:
        check_run_out_dir(out_dir, out_name)  # an unusable --out fails before the scene is built
    if recording is not None:  # the run's scenario.yaml says what was done
        scenario = _with_recording(scenario, recording)
    sim = Simulation(scenario, drives=drives)  # invalid placements raise before anything is written
    variant_sims = [(v, Simulation(v.scenario)) for v in scenario.variants]  # invalid variants raise here too
    peer_sims = peer_simulations(scenario)  # and invalid peers
    if out_dir is not None:
        out_dir = make_dir(out_dir, out_name)
        removed = replace_previous_run(out_dir)
        if removed:
            log(f"topo-nao: {shown_path(out_dir)}: replaced the previous run's {', '.join(removed)}")
    else:
        out_dir = default_run_dir(scenario)
    try:
        return _run_in(sim, scenario, out_dir, variant_sims, peer_sims, viewer=viewer,
                       progress=progress, log=log)
    except KeyboardInterrupt as stop:  # Ctrl-C, SIGTERM or SIGHUP outside the frame loop (which stops by itself)
        _write_aborted(sim, out_dir, reason_of(stop))
        return RunResult(_read_metrics(out_dir), EXIT_ABORTED, out_dir)
    except Exception as exc:  # noqa: BLE001 - one place turns any failure of a run into exit 3
        logged = write_error_log(out_dir, exc) is not None
        reason = one_line(f"{type(exc).__name__}: {exc}")[:300]
        _write_aborted(sim, out_dir, f"internal error: {reason}")
        raise RunAborted(reason, out_dir, logged) from exc


def _with_recording(scenario: Scenario, enabled: bool) -> Scenario:
    """``scenario`` (its variants and peers too) with ``recording.enabled`` set (``run
    --no-recording`` passes False)."""
    if scenario.recording.enabled == enabled and all(v.scenario.recording.enabled == enabled
                                                     for v in (*scenario.variants, *scenario.peers)):
        return scenario

    def recorded(sc: Scenario) -> Scenario:
        return dataclasses.replace(sc, recording=sc.recording.model_copy(update={"enabled": enabled}))

    return dataclasses.replace(
        recorded(scenario),
        variants=tuple(dataclasses.replace(v, scenario=recorded(v.scenario)) for v in scenario.variants),
        peers=tuple(dataclasses.replace(p, scenario=recorded(p.scenario)) for p in scenario.peers))


def _read_metrics(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return {"status": "aborted", "success": False}


def _write_aborted(sim: Simulation, out_dir: Path, reason: str) -> None:
    """metrics.json (status aborted, the reason) and what was recorded, as far as possible."""
    try:
        with stop_deferred():
            sim.write_outputs(out_dir, sim.results("aborted", sim.loop_wall_s, reason=reason))
        return
    except BaseException:  # noqa: BLE001 - the outputs themselves may be what fails
        pass
    try:
        write_atomic(out_dir / "metrics.json", json.dumps(
            {"scenario": sim.scenario.name, "status": "aborted", "reason": reason, "success": False,
             "frames": sim.observer.frames}, indent=2) + "\n")
    except OSError:
        pass


def _run_in(sim: Simulation, scenario: Scenario, out_dir: Path, variant_sims: list, peer_sims: list, *, viewer,
            progress, log) -> RunResult:
    """run_scenario's body once the run directory exists."""
    recorders: list[_EveryNth] = []
    if scenario.recording.enabled:
        from topo_nao.recording import RerunRecorder
        recorders.append(_EveryNth(RerunRecorder(out_dir / "recording.rrd"), scenario.recording.every,
                                   sim.observer, sim.frames))  # frames 0 … sim.frames
    bar = None
    if progress or (progress is None and sys.stderr.isatty() and scenario.duration > 2.0):
        bar = ProgressBar(scenario.name)
    handle = None
    if viewer:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            log("topo-nao: --viewer: no display found (DISPLAY/WAYLAND_DISPLAY unset); running headless")
        else:
            import mujoco.viewer
            handle = mujoco.viewer.launch_passive(sim.model, sim.data)
    try:
        return _run_recorded(sim, scenario, out_dir, variant_sims, peer_sims, recorders, bar, handle, log)
    finally:  # the recording's file is complete once the run returns, whatever happened (idempotent)
        for r in recorders:
            r.finish()


def _run_recorded(sim: Simulation, scenario: Scenario, out_dir: Path, variant_sims: list, peer_sims: list,
                  recorders: list, bar, handle, log) -> RunResult:
    """The run, its peers and variants and its results; the recorders' files are finished
    after the results are written (their writers encode meanwhile), and by the caller
    whatever happens."""
    try:
        status, wall = sim.run(recorders, bar, handle)
    finally:
        if handle is not None:
            handle.close()
    metrics = sim.results(status, wall)
    comparison = None
    if status == "completed" and (scenario.peers or scenario.frozen is not None):
        comparison = {}
        if scenario.peers:
            comparison |= run_peers(scenario, sim, metrics, peer_sims)
        if scenario.frozen is not None:
            comparison |= frozen_comparison(scenario, sim)
        stopped = stopped_during(comparison, "comparison peer")
        if stopped:  # a stop signal during a peer
            status, sim.stop_reason = "aborted", stopped
    variants = None
    if variant_sims and status == "completed":
        variants = run_variants(variant_sims, out_dir / "variants")
        stopped = stopped_during(variants, "variant")
        if stopped:  # a stop signal during a variant: the run is aborted, the variants after it not run
            status, sim.stop_reason = "aborted", stopped
    if comparison is not None or variants is not None:  # judged with the peers and variants, once
        metrics = sim.results(status, wall, comparison=comparison, variants=variants)
    try:
        with stop_deferred():  # a stop signal now waits until every result file is written
            sim.write_outputs(out_dir, metrics)
            for r in recorders:  # the recording's writer has encoded meanwhile: its wait is what is left
                r.finish()
    except KeyboardInterrupt as stop:  # it came while they were written: they are whole, and kept
        log(f"topo-nao: {reason_of(stop)} after the run's results were written (they are complete)")
    if status != "completed":
        code = EXIT_ABORTED
    else:
        code = EXIT_SUCCESS if metrics["success"] else EXIT_MISSED
    return RunResult(metrics, code, out_dir)


class _EveryNth:
    """Forwards every n-th frame (and always the last) to a recorder. Its ``close`` (at the
    end of the frame loop) sends what is buffered without waiting for the file's writer;
    ``finish`` (once the run's results are written) waits and completes the file.

    The simulation asks :meth:`wants` before it makes a frame's record: a frame off the
    grid gets none, only its poses are kept (:meth:`skip`), so that the record of a run's
    last frame can still be made at the close when the run stopped off the grid (aborted,
    diverged); ``last_frame``, the run's last frame if it completes, is always wanted."""

    def __init__(self, recorder: RerunRecorder, every: int, observer: RunObserver | None = None,
                 last_frame: int | None = None):
        self.recorder = recorder
        self.every = max(1, every)
        self.observer = observer
        self.last_frame = last_frame
        self._last: FrameRecord | None = None
        self._skipped: tuple | None = None

    def start(self, scene: SceneInfo) -> None:
        self.recorder.start(scene)

    def wants(self, frame: int) -> bool:
        """Whether the frame is logged (a record is made for it): every n-th and the last."""
        return self.observer is None or frame % self.every == 0 or frame == self.last_frame

    def skip(self, observation: FrameObservation, poses: tuple) -> None:
        """A frame not wanted: its observation and poses, should it be the run's last."""
        self._skipped, self._last = (observation, poses), None

    def log_frame(self, frame: FrameRecord) -> None:
        self._skipped = None
        if frame.frame % self.every == 0 or frame.frame == self.last_frame:
            self.recorder.log_frame(frame)
            self._last = None
        else:
            self._last = frame

    def close(self) -> None:
        if self._skipped is not None:  # the run stopped off the grid: its last frame's record, now
            self._last = self.observer.frame_record(*self._skipped)
            self._skipped = None
        if self._last is not None:
            self.recorder.log_frame(self._last)
            self._last = None
        self.recorder.close(wait=False)

    def finish(self) -> None:
        self.recorder.close()
