"""The figures of runs: offscreen snapshots above plots of the run's time series.

Shared by ``topo-nao plot RUN_DIR`` (`plot_run`, any run directory) and
``docs/make_figures.py`` (the README's figures of the built-in experiments): `Film` holds
what a figure needs of every frame (body poses, topology coordinates, scalars), filled
either by recording a run in this process (it is a `topo_nao.observe.records.Recorder`) or from a
run directory (`film_from_run`, which poses the model from ``joints.csv``); `Canvas` lays
snapshots and plots out in pixels; `save` writes a small palette PNG.

The plots follow :mod:`topo_nao.app.plotting` (panels titled in words with units, targets
dashed, the hold window shaded, the criteria's bounds drawn on the series they judge); the
snapshots are drawn by :mod:`topo_nao.video.offscreen` (robot a tinted orange).

Rendering needs an OpenGL context: with no display set ``MUJOCO_GL=egl`` (or ``osmesa``)
before mujoco is imported; importing this module does so when mujoco is not imported yet.
"""

from __future__ import annotations

from topo_nao.video.offscreen import RenderError, View, free_camera, open_renderer, tinted_model  # first: GL

import io  # noqa: E402
import json  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from topo_nao.app import plotting  # noqa: E402
from topo_nao.errors import WriteFailed, one_line  # noqa: E402
from topo_nao.files import check_out_file, shown_path  # noqa: E402
from topo_nao.robots import index  # noqa: E402
from topo_nao.robots.nao_limits import is_nao  # noqa: E402

__all__ = ["RenderError", "View", "Film", "Canvas", "FRONT", "BEHIND", "COLORS", "FIGURE_FORMATS", "film_from_run",
           "check_figure_path", "plot_run", "run_figure", "plot_coordinates", "style", "save"]

IMG_H, IMG_W = 240, 320  # one snapshot [px]
DPI = 100
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


# ----------------------------------------------------------------------------- recorder


FRONT = View(120.0)   # from in front of b, to its right
BEHIND = View(50.0)   # from behind a, to its right


@dataclass
class Film:
    """Recorder (topo_nao.observe.records.Recorder) that keeps what the figures need of every
    frame; `render` draws chosen frames afterwards."""

    times: list[float] = field(default_factory=list)
    xpos: list[np.ndarray] = field(default_factory=list)
    xquat: list[np.ndarray] = field(default_factory=list)
    coords: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    scalars: dict[str, list[float]] = field(default_factory=dict)
    tangles: dict[str, list[np.ndarray]] = field(default_factory=dict)
    matrices: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    scenario: object = None  # the run's Scenario, when known: hold window and criteria for the plots

    def start(self, scene) -> None:
        self.scene = scene
        self.model = scene.model
        self.roots = [index.body_id(self.model, r, _root_body(self.model, r)) for r in scene.robots]

    def log_frame(self, frame) -> None:
        self.times.append(frame.time)
        self.xpos.append(frame.body_xpos.copy())
        self.xquat.append(frame.body_xquat.copy())
        for p in frame.pairs:
            c = self.coords.setdefault(p.name, {})
            for label, tc in (("", p.actual), ("target_", p.target)):
                for key, v in (("w", tc.writhe), ("c1", tc.center[0]), ("c2", tc.center[1]), ("d", tc.density)):
                    c.setdefault(label + key, []).append(float(v))
            self.matrices[p.name] = (p.writhe_matrix.copy(), p.desired_matrix.copy())
        for key, v in frame.scalars.items():
            self.scalars.setdefault(key, []).append(float(v))
        for key, m in frame.tangles.items():
            self.tangles.setdefault(key, []).append(np.array(m, dtype=float))

    def close(self) -> None:
        pass

    # -- after the run

    def t(self) -> np.ndarray:
        return np.array(self.times)

    def index(self, t: float) -> int:
        return int(np.argmin(np.abs(self.t() - t)))

    def series(self, pair: str, key: str) -> np.ndarray:
        return np.array(self.coords[pair][key])

    def scalar(self, key: str) -> np.ndarray:
        return np.array(self.scalars[key])

    def render(self, requests: list[tuple[float, View]]) -> list[np.ndarray]:
        """RGB images (IMG_H, IMG_W, 3) of the frames nearest the requested times."""
        m = tinted_model(self.model, self.scene.robots)
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)  # world-fixed things (light)
        out = []
        with open_renderer(m, IMG_H, IMG_W) as renderer:
            for t, view in requests:
                k = self.index(t)
                _pose(m, data, self.xpos[k], self.xquat[k])
                mid = np.mean([self.xpos[0][r] for r in self.roots], axis=0)
                renderer.update_scene(data, camera=free_camera(view, mid))
                out.append(renderer.render().copy())
        return out


def _root_body(model: mujoco.MjModel, robot: str) -> str:
    for name in ("torso", "root"):
        try:
            index.body_id(model, robot, name)
            return name
        except KeyError:
            pass
    raise KeyError(robot)


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(n, 4) wxyz → (n, 3, 3)."""
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _pose(m: mujoco.MjModel, d: mujoco.MjData, xpos: np.ndarray, xquat: np.ndarray) -> None:
    """Geom and site poses of MjData from a frame's body poses (what the renderer reads)."""
    R = _quat_to_mat(xquat)
    d.xpos[:], d.xquat[:], d.xmat[:] = xpos, xquat, R.reshape(-1, 9)
    gb = m.geom_bodyid
    d.geom_xpos[:] = xpos[gb] + np.einsum("nij,nj->ni", R[gb], m.geom_pos)
    d.geom_xmat[:] = (R[gb] @ _quat_to_mat(m.geom_quat)).reshape(-1, 9)
    if m.nsite:
        sb = m.site_bodyid
        d.site_xpos[:] = xpos[sb] + np.einsum("nij,nj->ni", R[sb], m.site_pos)
        d.site_xmat[:] = (R[sb] @ _quat_to_mat(m.site_quat)).reshape(-1, 9)


# ----------------------------------------------------------------------------- drawing


class Canvas:
    """A figure laid out in pixels: rows of snapshots and rows of plots, top to bottom."""

    GAP = 4          # between snapshots [px]
    SNAP_TITLE = 16  # above each snapshot
    PLOT_TITLE = 20  # above each plot
    PLOT_FOOT = 30   # tick labels and x label below each plot
    PLOT_H = 150
    HEADER = 26

    def __init__(self, title: str, rows: list[str], n_snap: int = 4):
        self.W = n_snap * IMG_W + (n_snap + 1) * self.GAP
        heights = {"snap": self.SNAP_TITLE + IMG_H + self.GAP,
                   "plot": self.PLOT_TITLE + self.PLOT_H + self.PLOT_FOOT}
        self.H = self.HEADER + sum(heights[r] for r in rows)
        self.fig = plt.figure(figsize=(self.W / DPI, self.H / DPI), dpi=DPI)
        self.title = self.fig.text(0.5, 1 - 4 / self.H, title, ha="center", va="top", fontsize=10)
        _fit_width(self.fig, self.title, self.W - 2 * self.GAP)
        self.y = self.HEADER  # next row's top [px from the top]
        self.heights = heights

    def _axes(self, x: float, y_top: float, w: float, h: float):
        return self.fig.add_axes((x / self.W, 1 - (y_top + h) / self.H, w / self.W, h / self.H))

    def snapshots(self, images: list[np.ndarray], titles: list[str]) -> None:
        y = self.y + self.SNAP_TITLE
        for k, (img, title) in enumerate(zip(images, titles)):
            ax = self._axes(self.GAP + k * (IMG_W + self.GAP), y, IMG_W, IMG_H)
            ax.imshow(img, interpolation="none")
            ax.set_axis_off()
            ax.set_title(title, fontsize=8, pad=2)
        self.y += self.heights["snap"]

    def plots(self, n: int, left: float = 46, spacing: float = 56, right: float = 10) -> list:
        w = (self.W - left - right - (n - 1) * spacing) / n
        y = self.y + self.PLOT_TITLE
        axes = [self._axes(left + k * (w + spacing), y, w, self.PLOT_H) for k in range(n)]
        self.y += self.heights["plot"]
        return axes

    def save(self, path: Path) -> int:
        return save(self.fig, path)


def judged_window(scenario, times: np.ndarray) -> tuple[float, float] | None:
    """The scenario's hold window [s] as the run's metrics judge it (up to the run's last
    frame, ``times`` [s], for a run stopped early); None without a scenario."""
    if scenario is None:
        return None
    return scenario.hold_window(float(times[-1]) if len(times) else None)


def plot_coordinates(axes, film: Film, pairs: list[str] | None = None, keys=plotting.COORDINATE_KEYS,
                     labels: dict[str, str] | None = None, scenario=None) -> None:
    """Actual (solid) and target (dashed) coordinates, one panel per key, titled in words
    with units; with a ``scenario`` (default the film's) the hold window is shaded and the
    bounds of the criteria that judge each coordinate are drawn. A second pair is drawn
    thinner on top of a wide first one, so that coinciding pairs stay visible."""
    scenario = scenario if scenario is not None else film.scenario
    success = dict(scenario.success) if scenario is not None else {}
    t = film.t()
    window = judged_window(scenario, t)
    paths = {p.name: tuple(str(x) for x in p.paths) for p in scenario.pairs} if scenario is not None else {}
    names = pairs or list(film.coords)
    for ax in axes:
        plotting.shade_hold_window(ax, window)
    for i, pair in enumerate(names):
        color = COLORS[i % len(COLORS)]
        lab = (labels or {}).get(pair, plotting.pair_label(pair))
        for ax, key in zip(axes, keys):
            ax.plot(t, film.series(pair, key), "-", color=color, lw=3.0 if i == 0 and len(film.coords) > 1 else 1.4,
                    label=lab)
            plotting.target(ax, t, film.series(pair, "target_" + key), color, f"{lab}: target")
            if i == 0:
                plotting.coordinate_bounds(ax, key, t, film.series(pair, "target_" + key), success, window,
                                           float(t[-1]) if len(t) else 0.0)
    one = paths.get(names[0]) if len(names) == 1 else None
    for ax, key in zip(axes, keys):
        title = plotting.COORDINATE_TITLES[key]
        if one is not None and key in ("c1", "c2"):
            title = f"center {key} along {one[0 if key == 'c1' else 1]} (0–1)"
        plotting.panel(ax, title)


def style(ax, xlabel: str = plotting.TIME_LABEL, title: str | None = None) -> None:
    """The panel style of :mod:`topo_nao.plotting` (ticks, x label, grid; a title if given)."""
    if title is not None:
        plotting.panel(ax, title, xlabel)
        return
    ax.tick_params(labelsize=7)
    ax.set_xlabel(xlabel, fontsize=7, labelpad=1)
    ax.grid(alpha=0.3)


def save(fig, path: Path) -> int:
    """PNG with a 256-colour palette: the image's own colours (the flat-shaded snapshots)
    and the plots' line colours, so that those survive the quantisation."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    buf.seek(0)
    img = Image.open(buf).convert("RGB")
    lines = [matplotlib.colors.to_rgb(c) for c in matplotlib.colormaps["tab10"].colors]
    reserved = [round(255 * (a * v + (1 - a))) for c in lines for a in (1.0, 0.8, 0.5) for v in c]
    n_own = 256 - len(reserved) // 3
    own = img.quantize(colors=n_own, method=Image.Quantize.MEDIANCUT,
                       dither=Image.Dither.NONE).getpalette()[: 3 * n_own]
    palette = Image.new("P", (1, 1))
    palette.putpalette(own + reserved)
    img.quantize(palette=palette, dither=Image.Dither.NONE).save(path, optimize=True)
    return path.stat().st_size


# ----------------------------------------------------------------------------- any run


@dataclass(frozen=True)
class _RunScene:
    """What `Film` needs of a scene when it is filled from a run directory."""

    model: mujoco.MjModel
    robots: tuple[str, ...]


def _scalar_key(column: str) -> str | None:
    """A timeseries.csv column as a recorder's scalar key (``contact/a-b/force_n`` →
    ``contact_force_n/a-b``, ``a/foot_slip_m`` → ``foot_slip_m/a``), so that a film of a run
    directory and a recorded one have the same keys; None for contact counts."""
    from topo_nao.observe.meters import BALANCE_SERIES_KEYS

    parts = column.split("/")
    if len(parts) == 3 and parts[0] == "contact":
        return f"contact_force_n/{parts[1]}" if parts[2] == "force_n" else None
    if len(parts) == 2 and parts[1] in BALANCE_SERIES_KEYS:
        return f"{parts[1]}/{parts[0]}"
    return column


def film_from_run(run_dir: Path) -> tuple[Film, object]:
    """A `Film` of a run directory, and its scenario (`topo_nao.scenario.Scenario`).

    Reads the run with :class:`~topo_nao.video.replay.RunReplay` (``scenario.yaml`` rebuilds
    the scene, ``joints.csv`` poses every frame by mj_kinematics, ``timeseries.csv`` gives the
    coordinates, targets and the other series, keyed as a recorder keys them).

    Raises:
        InputError: a file missing or unreadable.
    """
    from topo_nao.video.replay import RunReplay

    replay = RunReplay.read(run_dir)
    model = replay.model
    data = mujoco.MjData(model)
    film = Film()
    film.start(_RunScene(model, replay.robots))
    film.scenario = replay.scenario
    for k, t in enumerate(replay.times):
        replay.pose(data, k)
        film.times.append(float(t))
        film.xpos.append(data.xpos.copy())
        film.xquat.append(data.xquat.copy())
    header, series = replay.series_header, replay.series
    for pair in replay.pair_names():
        film.coords[pair] = {label + k: series[:, header.index(f"{pair}/{label}{k}")].tolist()
                             for label in ("", "target_") for k in plotting.COORDINATE_KEYS}
    for c, column in enumerate(header):
        key = _scalar_key(column)
        if c > 0 and key is not None and not any(column.startswith(f"{p}/") for p in film.coords):
            film.scalars[key] = series[:, c].tolist()
    return film, replay.scenario


def snapshot_views(robots: tuple[str, ...], strands: bool) -> tuple[View, View]:
    """(front, other side) views for a scene of Naos or of strands."""
    if strands:
        return View(120.0, -15.0, 0.75, lookat=(0.04, 0.0, 0.3)), View(50.0, -15.0, 0.75, lookat=(0.04, 0.0, 0.3))
    return FRONT, BEHIND


def snapshot_times(end: float, start: float = 0.0) -> list[float]:
    """Four snapshot times [s]: the start, a third, two thirds and the end of a run (from
    ``start``: a part of a served run starts later)."""
    return [start, round(start + (end - start) / 3, 2), round(start + 2 * (end - start) / 3, 2), round(end, 2)]


def contact_columns(scalars: dict) -> list[str]:
    """The contact-force series (``contact_force_n/<a>-<b>``), in order."""
    return [k for k in scalars if k.startswith("contact_force_n/")]


def _robots_with(film: Film, key: str) -> list[str]:
    return [k.split("/", 1)[1] for k in film.scalars if k.startswith(f"{key}/")]


def plot_penetration(ax, film: Film, scenario=None) -> None:
    """Robot–robot and own-body penetration [mm], with their criteria's bounds."""
    scenario = scenario if scenario is not None else film.scenario
    success = dict(scenario.success) if scenario is not None else {}
    t = film.t()
    start, end = (float(t[0]), float(t[-1])) if len(t) else (0.0, 0.0)  # start: 0, or a served part's
    if "penetration_m" in film.scalars:
        ax.plot(t, 1e3 * film.scalar("penetration_m"), color="tab:red", lw=1.4, label="robot–robot")
    for k, robot in enumerate(_robots_with(film, "self_penetration_m")):
        ax.plot(t, 1e3 * film.scalar(f"self_penetration_m/{robot}"), color=COLORS[k % len(COLORS)], lw=1.0,
                alpha=0.8, label=f"{robot}'s limbs into its own body")
    if "max_penetration_m" in success:
        thr = 1e3 * float(success["max_penetration_m"])
        plotting.bound(ax, thr, (start, end), f"criterion: robot–robot ≤ {thr:g} mm")
    if "max_self_penetration_m" in success:
        thr = 1e3 * float(success["max_self_penetration_m"])
        plotting.bound(ax, thr, (start, end), f"criterion: own body ≤ {thr:g} mm", ls="-.")
    plotting.panel(ax, "penetration depth [mm]")
    plotting.legend(ax)


def plot_contact(ax, film: Film, scenario=None) -> None:
    """The normal force between each two robots [N]: the squeeze's target band (dashed,
    from the hold's start), the hold window and the contact criteria's bounds."""
    scenario = scenario if scenario is not None else film.scenario
    success = dict(scenario.success) if scenario is not None else {}
    t = film.t()
    window = judged_window(scenario, t)
    end = float(t[-1]) if len(t) else 0.0
    plotting.shade_hold_window(ax, window)
    for k, key in enumerate(contact_columns(film.scalars)):
        words, _, _ = plotting.series_words(key)
        ax.plot(t, film.scalar(key), color=COLORS[k % len(COLORS)], lw=1.2, label=words)
    for pair in (scenario.pairs if scenario is not None else ()):
        if pair.contact is not None and pair.contact.start < end:  # (a run that ended before its hold: none)
            lo, hi = pair.contact.force
            span = [max(pair.contact.start, float(t[0])), end]  # from the run's first frame on (a served part's)
            ax.plot(span, [lo, lo], "--", color="0.35", lw=1.0, label=f"squeeze target {lo:g}–{hi:g} N")
            ax.plot(span, [hi, hi], "--", color="0.35", lw=1.0)
    if window is not None:
        for name, words in (("contact_force_min", "mean ≥"), ("contact_force_max", "mean ≤"),
                            ("contact_peak_force_max", "peak ≤")):
            if name in success:
                plotting.bound(ax, float(success[name]), window, f"criterion: {words} {float(success[name]):g} N")
    plotting.panel(ax, "contact force between the robots [N]")
    plotting.legend(ax)


def plot_balance(ax, film: Film, scenario=None) -> None:
    """Each Nao's foot slip [mm], with the max_foot_slip_m bound."""
    scenario = scenario if scenario is not None else film.scenario
    success = dict(scenario.success) if scenario is not None else {}
    t = film.t()
    for k, robot in enumerate(_robots_with(film, "foot_slip_m")):
        ax.plot(t, 1e3 * film.scalar(f"foot_slip_m/{robot}"), color=COLORS[k % len(COLORS)], lw=1.2,
                label=f"{robot}'s feet")
    if "max_foot_slip_m" in success and len(t):
        thr = 1e3 * float(success["max_foot_slip_m"])
        plotting.bound(ax, thr, (float(t[0]), float(t[-1])), f"criterion: ≤ {thr:g} mm")
    plotting.panel(ax, "foot slip on the floor [mm]")
    plotting.legend(ax)


def run_figure(film: Film, title: str, times: list[float], views: tuple[View, View],
               measures: bool = True, last_caption: str = "other side") -> Canvas:
    """The README-style figure: four snapshots (the last from the other side), the pairs'
    topology coordinates (solid) against their targets (dashed), and with ``measures`` a
    row with the penetration [mm] and, when the run has them, the contact force [N] and the
    Naos' foot slip [mm]; the hold window shaded and the criteria's bounds drawn."""
    rows = ["snap", "plot"] + (["plot"] if measures else [])
    cv = Canvas(title, rows)
    imgs = film.render([(t, views[0]) for t in times[:3]] + [(times[3], views[1])])
    cv.snapshots(imgs, [f"t = {t:.1f} s" for t in times[:3]] + [f"t = {times[3]:.1f} s, {last_caption}"])
    if film.coords:
        axes = cv.plots(4)
        plot_coordinates(axes, film)
        plotting.legend(axes[0])
    else:
        plotting.panel(cv.plots(1)[0], "no controlled pair")
    if measures:
        panels = [plot_penetration]
        if contact_columns(film.scalars) and getattr(film.scenario, "mode", None) != "kinematic":
            panels.append(plot_contact)  # a kinematic run's contact columns are 0: no contact, no force
        if _robots_with(film, "foot_slip_m"):
            panels.append(plot_balance)
        for ax, draw in zip(cv.plots(len(panels)), panels):
            draw(ax, film)
    return cv


FIGURE_FORMATS = (".png",)
"""The suffixes `plot_run` writes (`save`'s palette PNG)."""


def check_figure_path(path: Path, flag: str = "--out") -> None:
    """Raise before anything is read or rendered if ``path`` cannot be written as a figure:
    a suffix not in :data:`FIGURE_FORMATS`, a directory, or a folder that cannot be made or
    written.

    Raises:
        OutputError: one line ``<path>: <flag>: <problem>`` (exit 2).
    """
    check_out_file(path, flag, FIGURE_FORMATS, "figure")


def _stopped_note(run_dir: Path, end: float) -> str:
    """``", aborted at 5.78 s: interrupted (Ctrl-C)"`` for a run whose metrics.json says it
    did not complete (its figure ends early), else ``""`` (no or unreadable metrics.json too)."""
    try:
        metrics = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return ""
    status = metrics.get("status") if isinstance(metrics, dict) else None
    if status in (None, "completed"):
        return ""
    reason = metrics.get("reason")
    return f", {status} at {end:.2f} s" + (f": {reason}" if reason else "")


def _fit_width(fig, text, width_px: float) -> None:
    """Shorten a one-line ``text`` of ``fig`` (at a word, ending in …) until it is at most
    ``width_px`` wide: a long description ran past both edges of the figure."""
    renderer = fig.canvas.get_renderer()
    words = text.get_text().split(" ")
    while len(words) > 1 and text.get_window_extent(renderer).width > width_px:
        words = words[:-1]
        text.set_text(" ".join(words).rstrip(",;:") + " …")


def plot_run(run_dir: Path, out: Path) -> int:
    """Draw `run_figure` of a run directory to ``out`` (PNG); returns its size [bytes].

    Raises:
        InputError: the run directory's files are missing or unreadable. WriteFailed:
        ``out`` could not be written once drawn (a full disk, a folder removed meanwhile).
    """
    film, scenario = film_from_run(run_dir)
    strands = any(not is_nao(r.model) for r in scenario.robots)
    end = film.times[-1] if film.times else 0.0
    description = (scenario.description or "").strip().splitlines()
    stopped = _stopped_note(Path(run_dir), end)
    title = f"{scenario.name} ({scenario.mode}{stopped})" + (f": {description[0]}" if description else "")
    start = film.times[0] if film.times else 0.0  # 0, or where a part of a served run starts
    cv = run_figure(film, title, snapshot_times(end, start), snapshot_views(film.scene.robots, strands))
    try:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        return cv.save(Path(out))
    except OSError as exc:  # Pillow removes what it wrote of the file
        raise WriteFailed(one_line(f"{shown_path(out)}: figure not written: {exc.strerror or exc}")) from None
