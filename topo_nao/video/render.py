"""`topo-nao render RUN_DIR`: a finished run filmed from its ``joints.csv`` in MuJoCo's
offscreen renderer and written as MP4, WebM or GIF.

Frame k of a video at ``fps`` shows the control frame nearest t = k / fps [s], from t = 0
to the run's last frame: ``floor(t_end · fps) + 1`` frames (a part of a served run, whose
times start later, from its first frame). The camera is fixed for the
whole video: a named one (:data:`~topo_nao.video.offscreen.CAMERAS`) or a free one
(azimuth, elevation, distance), aimed at the middle of the box that holds both robots over
the whole run and, unless a distance is given, just far enough for that box to fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from topo_nao.video.offscreen import (CAMERAS, View, fit_view, free_camera, open_renderer,  # first: the GL backend
                                     robot_bounds, tinted_model)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from topo_nao.errors import TopoNaoError, one_line  # noqa: E402
from topo_nao.video.encode import VideoWriter, check_video_path  # noqa: E402
from topo_nao.video.replay import RunReplay  # noqa: E402

DEFAULT_SIZE = (640, 480)
DEFAULT_FPS = 25.0
MAX_SIDE = 3840


@dataclass(frozen=True)
class Rendered:
    """A video written: its path, frame count, (width, height) [px], fps, size [bytes] and
    the camera it was filmed with (distance and target fitted)."""

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    bytes: int
    view: View


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` → (width, height) [px].

    Raises:
        ValueError: not two positive integers (each ≤ 3840) joined by x.
    """
    w, sep, h = text.lower().partition("x")
    if not sep or not w.strip().isdigit() or not h.strip().isdigit():
        raise ValueError(f"expected WIDTHxHEIGHT in pixels (e.g. 640x480), got {text!r}")
    size = int(w), int(h)
    if not all(16 <= s <= MAX_SIDE for s in size):
        raise ValueError(f"each side must be 16 to {MAX_SIDE} px, got {text!r}")
    return size


def camera_view(camera: str | None = None, azimuth: float | None = None, elevation: float | None = None,
                distance: float | None = None) -> View:
    """The requested camera: a named one, or the ``front`` camera with the given free
    parameters replacing its own (distance None: fitted).

    Raises:
        TopoNaoError: an unknown camera name, or a name together with free parameters.
    """
    free = {k: v for k, v in (("azimuth", azimuth), ("elevation", elevation), ("distance", distance))
            if v is not None}
    if camera is not None and free:
        raise TopoNaoError("--camera: give a camera name or --azimuth/--elevation/--distance, not both")
    if camera is not None and camera not in CAMERAS:
        raise TopoNaoError(one_line(f"--camera: unknown camera {camera!r}; one of {', '.join(CAMERAS)}"))
    for key, value in free.items():
        if not math.isfinite(value) or (key == "distance" and value <= 0):
            raise TopoNaoError(f"--{key}: expected a finite number{' > 0' if key == 'distance' else ''}, got {value}")
        if key == "elevation" and not -90 <= value <= 90:
            raise TopoNaoError(f"--elevation: expected -90 to 90 degrees, got {value}")
    return replace(CAMERAS[camera or "front"], **free)


def frame_indices(times: np.ndarray, fps: float) -> np.ndarray:
    """For each video frame k (t = t_0 + k / fps, t_0 ≤ t ≤ the last time, t_0 the first
    row's: 0, or a served run's part's start), the nearest row of ``times`` (frames,) [s]."""
    start = float(times[0])  # 0, or where a part of a served run starts
    n = math.floor((float(times[-1]) - start) * fps + 1e-9) + 1
    wanted = start + np.arange(n) / fps
    right = np.clip(np.searchsorted(times, wanted), 1, len(times) - 1)
    left = right - 1
    return np.where(np.abs(times[right] - wanted) < np.abs(wanted - times[left]), right, left) if len(times) > 1 \
        else np.zeros(n, dtype=np.int64)


def render_run(run_dir: Path, out: Path | None = None, *, view: View | None = None, fps: float = DEFAULT_FPS,
               size: tuple[int, int] = DEFAULT_SIZE, overlay: bool = False, progress=None,
               flag: str = "--out") -> Rendered:
    """Film a run directory.

    Args:
        run_dir: a run directory of ``topo-nao run`` (scenario.yaml, joints.csv,
            timeseries.csv).
        out: .mp4, .webm or .gif (default ``RUN_DIR/video.mp4``).
        view: the camera (default the ``front`` camera, fitted).
        fps: frames per second of the video. size: (width, height) [px].
        overlay: draw the time, the pairs' (w, c, d) against their targets and the contact
            force onto each frame.
        progress: called with (frames done, frames) after each frame.
        flag: the option that named ``out``, for the messages.

    Raises:
        InputError: the run directory cannot be read. TopoNaoError: a bad output path,
        size or fps; MissingExtra: MP4/WebM without the video extra; RenderError: no GL
        context; WriteFailed: the video could not be written once rendered.
        KeyboardInterrupt: a stop signal while filming. Whatever stops it, no video is
        written and a file already at ``out`` is left as it was.
    """
    default = out is None
    out = Path(out) if out is not None else Path(run_dir) / "video.mp4"
    if not (math.isfinite(fps) and 0 < fps <= 240):
        raise TopoNaoError(f"--fps: expected 0 < fps <= 240, got {fps:g}")
    if not default or Path(run_dir).is_dir():  # (no run directory: that is what is reported, below)
        check_video_path(out, size, flag, fps)  # before the run directory is read and anything rendered
    replay = RunReplay.read(run_dir)
    width, height = size
    model = tinted_model(replay.model, replay.robots, fast=True)
    data = mujoco.MjData(model)
    indices = frame_indices(replay.times, fps)
    lows, highs = [], []
    for k in np.unique(indices):
        replay.pose(data, int(k))
        lo, hi = robot_bounds(model, data, replay.robots)
        lows.append(lo)
        highs.append(hi)
    low, high = np.min(lows, axis=0), np.max(highs, axis=0)
    low[2] = max(low[2], 0.0)  # the floor is no part of the robots
    if overlay:  # room below the robots for the overlay's charts (a fifth of the height)
        low[2] -= 0.3 * (high[2] - low[2])
    view = fit_view(view or CAMERAS["front"], low, high, width / height, float(model.vis.global_.fovy))
    cam = free_camera(view, (low + high) / 2)
    drawer = None
    if overlay:
        from topo_nao.video.overlay import Overlay

        drawer = Overlay(replay, size)
    writer = VideoWriter(out, fps, size, flag)
    try:
        with open_renderer(model, height, width) as renderer:
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            for i, k in enumerate(indices):
                replay.pose(data, int(k))
                renderer.update_scene(data, camera=cam)
                frame = renderer.render()
                writer.append(drawer.draw(frame, int(k)) if drawer is not None else frame)
                if progress is not None:
                    progress(i + 1, len(indices))
    except BaseException:  # a failure or a stop signal: no video of part of the run (an old one stays)
        writer.discard()
        raise
    nbytes = writer.close()
    return Rendered(out, writer.frames, size, fps, nbytes, view)
