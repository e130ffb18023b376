"""The Rerun recorder: :class:`RerunRecorder` implements :class:`topo_nao.observe.records.Recorder`
(see the package docstring for what is written where)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from topo_nao.observe.records import FrameRecord, SceneInfo
from topo_nao.recording.blueprint import build_blueprint
from topo_nao.recording.columns import FrameWindow, sim_time_ns
from topo_nao.recording.geometry import log_geoms, log_styles, log_world
from topo_nao.recording.paths import entity_path

_PUSH_M_PER_N = 0.01  # drawn arrow length per newton [m/N]
_PUSH_COLOR = (230, 40, 40)


class RerunRecorder:
    """Writes a run to a Rerun ``.rrd`` file (see the package docstring for what and where).

    Args:
        path: the ``.rrd`` file to write (its folder must exist).
        application_id: Rerun application id (the viewer keeps one blueprint per id).
        recording_id: Rerun recording id; None: a random one.
        flush_every: frames sent to the file at a time (≥ 1): a window of them is sent once
            ``flush_every // 8`` more frames are in (those start the next window), so that
            a run's last frames, fewer than that, go with the window before them (each
            window costs one ``send_columns`` per entity whatever its length: a run of
            200·k + 1 frames would otherwise send its last frame alone).

    The file is opened by :meth:`start` (``rec.save`` with the default blueprint of the
    scene) and completed by :meth:`close`, which sends what is buffered and writes the
    footer (``close(wait=False)`` first: send, and wait for the file's writer later); call
    it in a ``finally`` (or use the recorder as a context manager) so that an
    interrupted run keeps everything logged so far. Frames flushed before a crash that
    skips :meth:`close` stay readable too (the file then lacks its footer).
    """

    def __init__(
        self,
        path: Path,
        *,
        application_id: str = "topo-nao",
        recording_id: str | None = None,
        flush_every: int = 200,
    ):
        if int(flush_every) < 1:
            raise ValueError(f"flush_every must be >= 1 frames, got {flush_every!r}")
        self.path = Path(path)
        self.flush_every = int(flush_every)
        self._slack = self.flush_every // 8
        """Frames a full window waits for before it is sent (they stay for the next one)."""
        self._rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self._started = False
        self._closed = False
        self._finished = False
        self._scene: SceneInfo | None = None
        self._window: FrameWindow | None = None
        self._pushing: set[int] = set()

    # -- Recorder protocol -------------------------------------------------------------

    def start(self, scene: SceneInfo) -> None:
        """Open the file with the scene's default blueprint and log the static geometry."""
        if self._started:
            raise RuntimeError("RerunRecorder.start() was already called")
        if self._closed:
            raise RuntimeError("RerunRecorder.start() after close()")
        self._scene = scene
        self._rec.save(self.path, default_blueprint=build_blueprint(scene))
        self._started = True
        model = scene.model
        self._bodies: list[tuple[str, int]] = []  # (entity, body id) of every robot body
        self._robots = frozenset(scene.robots)
        for body in range(1, model.nbody):
            robot, rest = self._owner(model.body(body).name)
            if robot is not None:
                self._bodies.append((entity_path("world", robot, rest), body))
        log_world(self._rec)
        body_entity = {body: entity for entity, body in self._bodies}
        self.geom_entities: list[str] = log_geoms(self._rec, model, body_entity, self._owner)
        log_styles(self._rec, scene)

    def log_frame(self, frame: FrameRecord) -> None:
        """Copy the frame into the buffers; send the first ``flush_every`` of them once the
        ``flush_every // 8`` frames after them are in too."""
        if not self._started or self._closed:
            raise RuntimeError("RerunRecorder.log_frame() needs start() first and no close()")
        if self._window is None:
            self._window = FrameWindow(self._scene, self._bodies, frame, self.flush_every + self._slack)
        self._window.add(frame)
        if frame.disturbances:
            self._log_disturbances(frame)
        if self._window.full:  # flush_every frames and the slack after them: send the former
            self.flush(self.flush_every)

    def _log_disturbances(self, frame: FrameRecord) -> None:
        """Arrows of the active pushes (rare: logged directly, not buffered); an arrow is
        cleared in the first frame its push is off."""
        rec = self._rec
        for k, body, origin, force in frame.disturbances:
            active = bool(np.any(force))
            if not active and k not in self._pushing:
                continue
            rec.set_time("sim_time", duration=sim_time_ns(frame.time))
            rec.set_time("frame", sequence=frame.frame)
            entity = entity_path("world", "disturbances", str(k))
            if active:
                rec.log(entity, rr.Arrows3D(origins=[origin], vectors=[np.asarray(force) * _PUSH_M_PER_N],
                                            colors=[_PUSH_COLOR], radii=[0.004],
                                            labels=[f"{body}: {np.linalg.norm(force):.1f} N"]))
                self._pushing.add(k)
            else:
                rec.log(entity, rr.Clear(recursive=False))
                self._pushing.discard(k)

    def close(self, *, wait: bool = True) -> None:
        """Send what is buffered, write the file's footer and close it. Idempotent.

        ``wait=False`` only sends what is buffered and returns: the SDK's file writer (its own
        thread) goes on encoding the chunks, ~13 ms for a 4 s run's window, most of a short
        run's recording cost, while the caller does other work (the run writes its results
        meanwhile); the file is complete only once ``close()`` (``wait=True``, the default)
        has been called, which then waits for the writer and writes the footer. Logging
        after either is refused."""
        if not self._closed:
            try:
                if not self._started:
                    self._rec.save(self.path)  # never started: still leave a valid (empty) file
                else:
                    self.flush()
            except BaseException:
                self._closed = True
                self._finish()
                raise
            self._closed = True
        if wait:
            self._finish()

    def _finish(self) -> None:
        """Wait for the file writer, write the footer and close the file (once)."""
        if self._finished:
            return
        self._finished = True
        try:
            self._rec.flush()
        finally:
            self._rec.disconnect()

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- helpers -----------------------------------------------------------------------

    def _owner(self, name: str) -> tuple[str | None, str]:
        """(robot, name without its prefix) of a body/geom name, (None, name) if no robot's."""
        robot, sep, rest = name.partition("/")
        if sep and robot in self._robots and rest:
            return robot, rest
        return None, name

    def flush(self, count: int | None = None) -> None:
        """Send the buffered frames (the first ``count``; default all), one ``send_columns``
        chunk per entity, tensors included.

        What is sent is built first (no side effect: an interrupt there leaves the window
        to close()), then the window is emptied, then it is sent; an interrupt during the
        sending loses the rest of that window rather than sending rows twice. Every array
        handed to the SDK is a fresh copy: arrow wraps numpy memory without copying and the
        SDK encodes it later on its own thread, after the buffers are reused.
        """
        window = self._window
        if window is None or window.count == 0:
            return
        sends = window.sends(count)
        window.drop(window.count if count is None else count)
        for send in sends:
            send.send(self._rec)
