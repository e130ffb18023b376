"""`topo-nao render RUN_DIR` and `topo-nao run … --video`: videos read back (frame count,
size, content), the camera fit, the frame times, and the one-line errors."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from cli_inputs import call  # noqa: E402

CLI = [sys.executable, "-m", "topo_nao.app.cli"]
GL_ENV = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def extra(module: str, what: str):
    """An optional extra's module: skipped where it is not installed, except in CI (which
    installs every extra: .ci/run), where its absence fails."""
    if os.environ.get("CI"):
        import importlib

        return importlib.import_module(module)
    return pytest.importorskip(module, reason=f"needs {what}")


def topo_nao(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **GL_ENV, **(env or {})})


@pytest.fixture(scope="module")
def holding_run(tmp_path_factory):
    """The holding scenario, its first second (51 control frames)."""
    out = tmp_path_factory.mktemp("video") / "holding"
    code, _, err = call("run", "holding", "--duration", 1.0, "--no-recording", "--quiet", "--out", out)  # in process
    assert code in (0, 1), err
    return out


@pytest.mark.slow
def test_mp4_has_the_requested_frames_and_size(offscreen_gl, holding_run, tmp_path):
    iio = extra("imageio.v2", "the video extra (pip install 'topo-nao[video]')")
    out = tmp_path / "holding.mp4"
    proc = topo_nao("render", holding_run, "--out", out, "--fps", 12, "--size", "160x120", "--camera", "side")
    assert proc.returncode == 0, proc.stderr
    reader = iio.get_reader(out)
    assert reader.get_meta_data()["size"] == (160, 120)
    assert reader.count_frames() == math.floor(1.0 * 12) + 1
    first, last = reader.get_data(0).astype(float), reader.get_data(12).astype(float)
    assert first.shape == (120, 160, 3) and first.std() > 10  # rendered, not blank
    assert np.abs(first - last).mean() > 0.5  # a's arms moved in that second
    assert "13 frames, 160x120 px at 12 fps" in proc.stdout


@pytest.mark.slow
def test_gif_with_overlay(offscreen_gl, holding_run, tmp_path):
    from PIL import Image

    plain, overlaid = tmp_path / "plain.gif", tmp_path / "overlay.gif"
    for path, extra in ((plain, ()), (overlaid, ("--overlay",))):
        proc = topo_nao("render", holding_run, "--out", path, "--fps", 10, "--size", "320x240", *extra)
        assert proc.returncode == 0, proc.stderr
    with Image.open(overlaid) as gif:
        assert gif.size == (320, 240) and gif.n_frames == 11
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
        assert sum(durations) == 11 * 100  # 10 fps
        gif.seek(5)
        with_text = np.asarray(gif.convert("RGB")).astype(float)
    with Image.open(plain) as gif:
        gif.seek(5)
        without = np.asarray(gif.convert("RGB")).astype(float)
    # the overlay's light panel over the dark sky at the top left, and its charts at the bottom
    assert with_text[2:12, 2:60].mean() > without[2:12, 2:60].mean() + 60
    assert with_text[-30:, :].mean() > without[-30:, :].mean() + 30


@pytest.mark.slow
def test_run_with_video(offscreen_gl, tmp_path):
    out = tmp_path / "run"
    proc = topo_nao("run", "holding", "--duration", 0.4, "--no-recording", "--out", out, "--video", tmp_path / "v.gif")
    assert proc.returncode in (0, 1), proc.stderr
    from PIL import Image

    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.size == (640, 480) and gif.n_frames == math.floor(0.4 * 25) + 1
    assert "video: " in proc.stdout


@pytest.mark.slow
def test_bad_requests_are_one_line_before_anything_runs(holding_run, tmp_path, capsys):
    from topo_nao.app.cli import main

    for args, words in ((("--out", tmp_path / "v.avi"), "unknown video format '.avi'"),
                        (("--size", "641x480"), "needs an even width and height"),
                        (("--size", "big"), "expected WIDTHxHEIGHT"),
                        (("--camera", "drone"), "unknown camera 'drone'; one of front"),
                        (("--camera", "top", "--azimuth", "10"), "not both"),
                        (("--distance", "-1"), "--distance"),
                        (("--fps", "0"), "0 < fps"),
                        (("--fps", "60", "--out", tmp_path / "v.gif"), "a GIF shows at most 50 frames a second")):
        code = _exit_code(main, ["render", str(holding_run), *map(str, args)])
        err = capsys.readouterr().err
        assert code == 2, (args, err)
        assert len(err.strip().splitlines()) == 1 and words in err, (args, err)
    # a .gif needs no extra, so the missing run directory is what is reported, with or without imageio
    assert _exit_code(main, ["render", str(tmp_path / "nothing"), "--out", str(tmp_path / "n.gif")]) == 2
    assert "missing" in capsys.readouterr().err
    code = _exit_code(main, ["run", "holding", "--out", str(tmp_path / "never"), "--video", str(tmp_path / "v.mov")])
    assert code == 2 and "--video: unknown video format" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()  # refused before the run


@pytest.mark.parametrize("command", [("plot",), ("render", "--size", "64x48"),
                                     ("render", "--size", "64x48", "--overlay")])
def test_a_timeseries_shorter_than_the_joints_is_one_line_exit_2(command, holding_run, tmp_path):
    """A run directory whose timeseries.csv has fewer rows than its joints.csv (a copy cut
    short) used to end plot and render --overlay in an internal error (x and y must have the
    same first dimension; all input arrays must have the same shape): now it is invalid input."""
    import shutil

    run = tmp_path / "c4"
    shutil.copytree(holding_run, run)
    lines = (holding_run / "timeseries.csv").read_text().splitlines(keepends=True)
    (run / "timeseries.csv").write_text("".join(lines[:10]))
    frames = len((run / "joints.csv").read_text().splitlines()) - 1
    out = ("--out", tmp_path / ("f.png" if command[0] == "plot" else "v.gif"))
    code, stdout, err = call(command[0], run, *out, *command[1:])
    assert code == 2 and err == (f"{run / 'timeseries.csv'}: (rows): 9 frames, but joints.csv has {frames} (a run "
                                 "writes a row per control frame into each)\n"), err
    assert stdout == "" and not out[1].exists()


def _exit_code(main, argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own refusals
        return exc.code


def test_missing_extra_is_one_line(monkeypatch, tmp_path):
    from topo_nao.video.encode import MissingExtra, check_video_path

    monkeypatch.setitem(sys.modules, "imageio", None)  # `import imageio` raises ImportError
    with pytest.raises(MissingExtra, match=r"needs the video extra .*pip install 'topo-nao\[video\]'"):
        check_video_path(tmp_path / "v.mp4", (640, 480))
    check_video_path(tmp_path / "v.gif", (640, 480))  # a GIF needs only Pillow


@pytest.mark.parametrize("flag", ["render", "run"])
def test_an_unusable_video_path_is_refused_before_anything_runs(flag, tmp_path, monkeypatch):
    """``render --out`` and ``run --video``: exit 2, one line naming the path and the flag,
    before the run directory is read (render) or the scenario run (run)."""
    import topo_nao.video.render as render

    class NotRead:
        @staticmethod
        def read(*args, **kwargs):
            raise AssertionError("the run directory was read")

    monkeypatch.setattr(render, "RunReplay", NotRead)
    (tmp_path / "afile").write_text("keep")
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir.gif").mkdir()
    (tmp_path / "readonly").mkdir()
    access = os.access  # (root writes into a read-only folder: its mode is what is checked)
    monkeypatch.setattr(os, "access", lambda p, mode: access(p, mode) and os.path.basename(p) != "readonly")
    option = "--out" if flag == "render" else "--video"
    for name, problem in (("afile/x.gif", f"{tmp_path}/afile is a file, not a directory"),
                          ("adir", "is a directory; name a file"), ("adir.gif", "is a directory; name a file"),
                          ("readonly/x.gif", f"{tmp_path}/readonly is not writable"),
                          ("x.svg", "unknown video format '.svg'; one of .mp4, .webm, .gif")):
        out = tmp_path / name
        argv = (("render", tmp_path / "run", "--out", out) if flag == "render"
                else ("run", "holding", "--duration", 0.1, "--no-recording", "--out", tmp_path / "run", "--video", out))
        code, stdout, err = call(*argv)
        assert code == 2 and err.strip() == f"topo-nao: {out}: {option}: {problem}", (name, err)
        assert not (tmp_path / "run").exists()  # nothing ran
    assert (tmp_path / "afile").read_text() == "keep"


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
@pytest.mark.parametrize("flag", ["render", "run", "schema"])
def test_a_folder_that_refuses_a_file_is_refused_before_anything_runs(flag, tmp_path, monkeypatch):
    """``render --out /proc/x.mp4``: /proc's mode lets root write, but no file can be made
    there. It rendered every frame, then said ffmpeg's lines and 'the encoder wrote no file'
    (exit 3; ``run --video``: 'Broken pipe'); a file made in the folder is tried first now:
    exit 2, one line naming the flag, nothing run or read."""
    import topo_nao.video.render as render

    class NotRead:
        @staticmethod
        def read(*args, **kwargs):
            raise AssertionError("the run directory was read")

    monkeypatch.setattr(render, "RunReplay", NotRead)
    from pathlib import Path

    out = Path("/proc") / ("x.json" if flag == "schema" else "x.mp4")
    option = {"render": "--out", "run": "--video", "schema": "--out"}[flag]
    argv = {"render": ("render", tmp_path / "run", "--out", out),
            "run": ("run", "holding", "--duration", 0.1, "--no-recording", "--out", tmp_path / "run", "--video", out),
            "schema": ("schema", "--out", out)}[flag]
    code, stdout, err = call(*argv)
    assert code == 2 and err.startswith(f"topo-nao: {out}: {option}: /proc is not writable"), err
    assert len(err.strip().splitlines()) == 1 and stdout == "" and not (tmp_path / "run").exists()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_video_whose_folder_goes_while_it_is_written_is_one_line_and_leaves_no_file(suffix, tmp_path):
    from topo_nao.errors import EXIT_ABORTED, TopoNaoError
    from topo_nao.video.encode import VideoWriter

    if suffix == ".mp4":
        extra("imageio.v2", "the video extra (pip install 'topo-nao[video]')")
    path = tmp_path / "sub" / f"v{suffix}"
    writer = VideoWriter(path, 10, (32, 32))
    (tmp_path / "sub").rmdir()  # made by the writer, removed before ffmpeg or Pillow writes
    with pytest.raises(TopoNaoError, match=rf"^{path}: video not written: ") as failed:
        for _ in range(3):
            writer.append(np.zeros((32, 32, 3), np.uint8))
        writer.close()
    assert failed.value.exit_code == EXIT_ABORTED  # one line, exit 3 (not "internal error")
    assert writer.close() == 0 and not path.exists()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_video_stopped_while_filmed_leaves_the_old_file_and_no_other(suffix, offscreen_gl, holding_run, tmp_path):
    """A stop signal while a video is filmed (render, run --video) used to leave what had been
    encoded at --out (a 48-byte or shorter MP4), over a good file there: the encoder now
    writes a temporary file beside it, renamed into place only once the video is finished."""
    import signal

    from topo_nao.sim.stop_signals import Stopped
    from topo_nao.video.render import render_run

    if suffix == ".mp4":
        extra("imageio.v2", "the video extra (pip install 'topo-nao[video]')")
    out = tmp_path / f"full{suffix}"
    out.write_bytes(b"an earlier good video")

    def stop_at_third(done, frames):
        if done == 3:
            raise Stopped(signal.SIGTERM)

    with pytest.raises(Stopped):
        render_run(holding_run, out, size=(64, 48), progress=stop_at_third)
    assert out.read_bytes() == b"an earlier good video"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temporary file left
    video = render_run(holding_run, out, size=(64, 48))  # finished: renamed into place
    assert video.bytes == out.stat().st_size > 100 and sorted(p.name for p in tmp_path.iterdir()) == [out.name]


@pytest.mark.parametrize("command", ["render", "run"])
def test_a_stop_while_filming_is_exit_3_and_one_line(command, holding_run, tmp_path, monkeypatch):
    """render and run --video stopped while filming: exit 3, one line saying no video was written."""
    import signal

    import topo_nao.video.render as render
    from topo_nao.sim.stop_signals import Stopped

    def stopped(*args, **kwargs):
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr(render, "render_run", stopped)
    out, video = tmp_path / "run", tmp_path / "v.gif"
    if command == "render":
        code, stdout, err = call("render", holding_run, "--out", video)
        assert err == (f"topo-nao render: {video}: video not written: stopped by SIGTERM (a file already there is "
                       "left as it was)\n"), err
    else:
        code, stdout, err = call("run", "holding", "--duration", 0.1, "--no-recording", "--out", out, "--video", video)
        assert err.endswith(f"topo-nao run: {video}: video not written: stopped by SIGTERM; the run's outputs are "
                            f"kept in {out} (its own exit code: 1)\n") and err.count("\n") == 1, err
        assert (out / "metrics.json").is_file()
    assert code == 3 and not video.exists()


@pytest.mark.parametrize("fps", [10.0, 25.0, 30.0, 24.0, 15.0, 50.0, 7.5])
def test_a_gif_lasts_its_time_at_any_fps_it_takes(fps, tmp_path):
    """GIF delays are whole hundredths of a second: 30 fps used to store 30 ms a frame (a
    video 10 % short); the delays carry the rounding, so the frames end within 5 ms of k / fps."""
    from PIL import Image

    from topo_nao.video.encode import VideoWriter

    path, n = tmp_path / "v.gif", 40
    writer = VideoWriter(path, fps, (16, 16))
    for k in range(n):  # every frame different (a white pixel moving over black): none merged
        frame = np.zeros((16, 16, 3), np.uint8)
        frame[k // 16, k % 16] = 255
        writer.append(frame)
    writer.close()
    with Image.open(path) as gif:
        delays = []
        for i in range(gif.n_frames):
            gif.seek(i)
            delays.append(gif.info["duration"])
    assert len(delays) == n and min(delays) >= 20
    ends = np.cumsum(delays)
    assert np.max(np.abs(ends - 1000.0 * np.arange(1, n + 1) / fps)) <= 5.0


@pytest.mark.slow
def test_a_video_that_cannot_be_written_after_the_run_keeps_the_run(offscreen_gl, tmp_path, monkeypatch):
    """``run --video`` (and ``render``) whose video fails at write time (a full disk): one
    line saying so, exit 3, the run's directory and summary kept."""
    import errno
    import json

    from PIL import Image

    save = Image.Image.save

    def full(self, fp, *args, **kwargs):
        if str(fp).endswith(".gif"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return save(self, fp, *args, **kwargs)

    monkeypatch.setattr(Image.Image, "save", full)
    out, video = tmp_path / "run", tmp_path / "v.gif"
    code, stdout, err = call("run", "holding", "--duration", 0.1, "--no-recording", "--out", out, "--video", video)
    metrics = json.loads((out / "metrics.json").read_text())
    own = 0 if metrics["success"] else 1
    assert code == 3 and err.strip() == (f"topo-nao run: {video}: video not written: No space left on device; the run's "
                                         f"outputs are kept in {out} (its own exit code: {own})"), err
    assert f"run directory: {out}" in stdout and not video.exists()
    code, stdout, err = call("render", out, "--out", video, "--size", "64x48")
    assert code == 3 and err.strip() == f"topo-nao: {video}: video not written: No space left on device", err
    assert stdout == "" and not video.exists()


def test_frame_times():
    from topo_nao.video.render import frame_indices

    times = np.arange(51) * 0.02  # 0 … 1 s, 50 control frames per second
    assert frame_indices(times, 25).tolist() == list(range(0, 51, 2))
    assert frame_indices(times, 10).tolist() == list(range(0, 51, 5))
    k = frame_indices(times, 7)  # t = 0, 1/7, … 1: the nearest control frame
    assert len(k) == 8 and np.all(np.abs(times[k] - np.arange(8) / 7) <= 0.01 + 1e-12)


@pytest.mark.parametrize("name", ["front", "behind", "side", "top"])
def test_fitted_camera_sees_every_corner(name):
    from topo_nao.video.offscreen import CAMERAS, camera_axes, fit_view

    low, high = np.array([-0.1, -0.2, 0.0]), np.array([0.3, 0.15, 0.55])
    aspect, fovy, margin = 4 / 3, 45.0, 1.08
    view = fit_view(CAMERAS[name], low, high, aspect, fovy, margin)
    forward, right, up = camera_axes(view.azimuth, view.elevation)
    corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                        for z in (low[2], high[2])]) - np.array(view.lookat)
    depth = view.distance + corners @ forward
    tan = math.tan(math.radians(fovy) / 2)
    used = np.maximum(np.abs(corners @ up) / (depth * tan), np.abs(corners @ right) / (depth * tan * aspect))
    assert used.max() < 1.0  # inside the picture ...
    assert used.max() > 0.85  # ... and not much further than needed


def test_a_kinematic_runs_overlay_has_no_contact_force(tmp_path):
    """A kinematic run measures no contact force (metrics.json null, timeseries.csv nan): the
    overlay said 'contact force a–b: 0.0 N' and charted a 0 N line, read as measured. It has
    neither now, also for a run written when the columns were zeros."""
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario
    from topo_nao.video.overlay import Overlay
    from topo_nao.video.replay import RunReplay

    out = tmp_path / "s"
    run_scenario(load_scenario("strands", {"duration": 0.3}), out, recording=False, progress=False,
                 log=lambda *a, **k: None)
    overlay = Overlay(RunReplay.read(out), (320, 240))
    assert not overlay.forces and not any("contact force" in text for text, _ in overlay.lines(0))
    replay = RunReplay.read(out)  # an earlier run's zeros: not measured either, in kinematic mode
    replay.series[:, [replay.series_header.index(c) for c in replay.series_header if c.startswith("contact/")]] = 0.0
    assert not Overlay(replay, (320, 240)).forces
