"""Figures of the paper's experiments, one PNG per built-in experiment.

    MUJOCO_GL=egl python docs/make_figures.py [--out docs/img] [--only NAME ...]

Each experiment's scenario is run here (topo_nao.scenario.load_scenario +
topo_nao.simulation.Simulation) with a small recorder, `Film`, that keeps every control
frame's body poses, topology coordinates, penetration, balance scalars and path-pair
tangles. After the run the chosen frames are rendered offscreen with mujoco.Renderer
(so rendering does not count in the run's timings) and drawn above plots of the same run
made with matplotlib. The key numbers of each run (what README.md quotes) are printed.

Figures: strands (paper Figs. 3-5), holding (Fig. 7 top), neck-hold (Fig. 7 bottom),
interpolation (Fig. 8, with its joint-space peer), partner-moves, morphology (a x1.25, and
b x0.8), mutual-hold.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import argparse
import copy
import io
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402
from PIL import Image  # noqa: E402

from topo_nao.scenario import builtin_scenarios, load_scenario, parse_scenario  # noqa: E402
from topo_nao.simulation import COMPARISON_KEYS, Simulation  # noqa: E402

IMG_H, IMG_W = 240, 320  # one snapshot [px]
DPI = 100
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


# ----------------------------------------------------------------------------- recorder


@dataclass
class View:
    """A free camera looking at ``lookat`` (None: midpoint of the robots' roots at ``z``)."""

    azimuth: float = 120.0
    elevation: float = -15.0
    distance: float = 0.85
    z: float = 0.22
    lookat: tuple[float, float, float] | None = None


FRONT = View(120.0)   # from in front of b, to its right
BEHIND = View(50.0)   # from behind a, to its right


@dataclass
class Film:
    """Recorder (topo_nao.observation.Recorder) that keeps what the figures need of every
    frame; `render` draws chosen frames afterwards."""

    times: list[float] = field(default_factory=list)
    xpos: list[np.ndarray] = field(default_factory=list)
    xquat: list[np.ndarray] = field(default_factory=list)
    coords: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    scalars: dict[str, list[float]] = field(default_factory=dict)
    tangles: dict[str, list[np.ndarray]] = field(default_factory=dict)
    matrices: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def start(self, scene) -> None:
        self.scene = scene
        self.model = scene.model
        self.roots = [self.model.body(f"{r}/{_root_body(self.model, r)}").id for r in scene.robots]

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
        m = _tinted(self.model, self.scene.robots)
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)  # world-fixed things (light)
        out = []
        with mujoco.Renderer(m, IMG_H, IMG_W) as renderer:
            for t, view in requests:
                k = self.index(t)
                _pose(m, data, self.xpos[k], self.xquat[k])
                cam = mujoco.MjvCamera()
                cam.type = mujoco.mjtCamera.mjCAMERA_FREE
                if view.lookat is None:
                    mid = np.mean([self.xpos[0][r] for r in self.roots], axis=0)
                    cam.lookat[:] = (mid[0], mid[1], view.z)
                else:
                    cam.lookat[:] = view.lookat
                cam.distance, cam.azimuth, cam.elevation = view.distance, view.azimuth, view.elevation
                renderer.update_scene(data, camera=cam)
                out.append(renderer.render().copy())
        return out


A_COLOR = np.array([0.95, 0.55, 0.2])   # robot a's light parts in the snapshots
B_STRAND = np.array([0.3, 0.5, 0.85])   # strand b


def _tinted(model: mujoco.MjModel, robots: tuple[str, ...]) -> mujoco.MjModel:
    """A copy of the model for drawing only, robot a tinted orange so the two robots
    are told apart (Nao: its light shells; strands: b blue instead)."""
    m = copy.deepcopy(model)
    for g in range(m.ngeom):
        name = m.geom(g).name
        rgb = m.geom_rgba[g, :3]
        if name.startswith("a/") and rgb.mean() > 0.5 and not np.allclose(rgb, [0.85, 0.55, 0.2]):
            m.geom_rgba[g, :3] = 0.35 * rgb + 0.65 * A_COLOR
        elif name.startswith("b/") and np.allclose(rgb, [0.85, 0.55, 0.2]):
            m.geom_rgba[g, :3] = B_STRAND
    return m


def _root_body(model: mujoco.MjModel, robot: str) -> str:
    for name in ("torso", "root"):
        try:
            model.body(f"{robot}/{name}")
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


# ----------------------------------------------------------------------------- runs


@dataclass
class Run:
    sim: Simulation
    film: Film
    metrics: dict
    status: str
    wall_s: float


def run(scenario, joint_space=None) -> Run:
    sim = Simulation(scenario, joint_space=joint_space)
    film = Film()
    status, wall = sim.run([film])
    if status != "completed":
        raise RuntimeError(f"{scenario.name}: run {status}")
    return Run(sim, film, sim.results(status, wall), status, wall)


def morphology_case(scale_a: float, scale_b: float, x_b: float, name: str):
    """morphology.yaml with the robots' scales and b's placement replaced (nothing else)."""
    data = yaml.safe_load(builtin_scenarios()["morphology"].read_text())
    data["name"] = name
    data["robots"]["a"]["scale"], data["robots"]["b"]["scale"], data["robots"]["b"]["x"] = scale_a, scale_b, x_b
    return parse_scenario(data, file="morphology.yaml")


def report(label: str, m: dict, criteria: bool = True) -> None:
    """Print the numbers README.md quotes."""
    print(f"[{label}] success={m['success']} status={m['status']}")
    for p in m["pairs"]:
        f, t = p["final"], p["target"]
        print(f"  pair {p['name']}: final w={f['writhe']:+.3f} c=({f['center'][0]:.3f}, {f['center'][1]:.3f}) "
              f"d={f['density']:.3f} | target w={t['writhe']:+.3f} c=({t['center'][0]:.2f}, {t['center'][1]:.2f}) "
              f"d={t['density']:.2f} | max per-frame |dw|={p['max_writhe_jump']:.4f}")
    falls = [r for r, v in m["robots"].items() if v.get("fell")]
    tm = m["timing_ms"]["control"]
    print(f"  max penetration {1e3 * m['max_penetration_m']:.2f} mm, max tangle jump {m['max_tangle_jump']:.3f}, "
          f"pass-through frames {m['pass_through_frames']}, falls {falls or 'none'}, "
          f"control median {tm['median']:.2f} ms (p95 {tm['p95']:.2f}), realtime factor {m['realtime_factor']:.1f}, "
          f"QP fallbacks {m['qp']['fallback']}")
    for r, v in m["robots"].items():
        if "max_foot_slip_m" in v:
            print(f"  robot {r}: max tilt {v['max_tilt_rad']:.3f} rad, "
                  f"max foot slip {1e3 * v['max_foot_slip_m']:.1f} mm, "
                  f"min CoM margin {1e3 * v['min_com_margin_m']:.1f} mm")
    failed = [k for k, c in m["criteria"].items() if not c["passed"]]
    if failed and criteria:
        print(f"  criteria missed: {failed}")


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
        self.fig.text(0.5, 1 - 4 / self.H, title, ha="center", va="top", fontsize=10)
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


def plot_coordinates(axes, film: Film, pairs: list[str] | None = None, keys=("w", "c1", "c2", "d"),
                     labels: dict[str, str] | None = None) -> None:
    """Actual (solid) and target (dashed) coordinates; a second pair is drawn thinner on
    top of a wide first one, so that coinciding pairs stay visible."""
    names = {"w": "writhe w", "c1": "center c1", "c2": "center c2", "d": "density d [rad]"}
    t = film.t()
    for i, pair in enumerate(pairs or list(film.coords)):
        color = COLORS[i % len(COLORS)]
        lab = (labels or {}).get(pair, pair)
        for ax, key in zip(axes, keys):
            ax.plot(t, film.series(pair, key), "-", color=color, lw=3.0 if i == 0 and len(film.coords) > 1 else 1.4,
                    label=f"{lab}")
            ax.plot(t, film.series(pair, "target_" + key), "--", color=color, lw=1.0, alpha=0.8,
                    label=f"{lab} target")
            ax.set_title(names[key], fontsize=8, pad=2)
    for ax in axes:
        _style(ax)


def _style(ax, xlabel: str = "t [s]") -> None:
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


# ----------------------------------------------------------------------------- experiments


def fig_strands(out: Path) -> dict:
    r = run(load_scenario("strands"))
    report("strands", r.metrics)
    f = r.film
    view = View(120.0, -15.0, 0.75, lookat=(0.04, 0.0, 0.3))
    view2 = View(50.0, -15.0, 0.75, lookat=(0.04, 0.0, 0.3))
    times = [0.0, 1.5, 3.0, 6.0]
    imgs = f.render([(t, view) for t in times[:3]] + [(times[3], view2)])
    cv = Canvas("strands: two 8-link chains twisted to (w, c, d) = (0.8, (0.5, 0.5), 0)  [paper Figs. 3-5]",
                ["snap", "plot"])
    cv.snapshots(imgs, [f"t = {t:.1f} s" for t in times[:3]] + [f"t = {times[3]:.1f} s, other side"])
    axes = cv.plots(6)
    plot_coordinates(axes[:4], f)
    axes[0].legend(fontsize=6, loc="lower right")
    T, Td = f.matrices["twist"]
    lim = max(np.abs(T).max(), np.abs(Td).max())
    for ax, M, title in ((axes[4], T, "T at 6 s"), (axes[5], Td, "desired T_d")):
        ax.imshow(M, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_title(title, fontsize=8, pad=2)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("segment of b", fontsize=7, labelpad=1)
    axes[4].set_ylabel("segment of a", fontsize=7, labelpad=1)
    return {"strands": cv.save(out / "strands.png")}


def fig_holding(out: Path) -> dict:
    r = run(load_scenario("holding"))
    report("holding", r.metrics)
    times = [0.0, 1.5, 3.0, 8.0]
    imgs = r.film.render([(t, FRONT) for t in times[:3]] + [(times[3], BEHIND)])
    cv = Canvas("holding: a puts its arms around b's trunk (pair a/l_hand-r_hand, b/head-l_foot)  [paper Fig. 7 top]",
                ["snap", "plot"])
    cv.snapshots(imgs, [f"t = {t:.1f} s" for t in times[:3]] + [f"t = {times[3]:.1f} s, from behind a"])
    axes = cv.plots(4)
    plot_coordinates(axes, r.film)
    axes[0].legend(fontsize=6)
    return {"holding": cv.save(out / "holding.png")}


def fig_neck_hold(out: Path) -> dict:
    r = run(load_scenario("neck-hold"))
    report("neck-hold", r.metrics)
    times = [4.0, 6.0, 8.0, 10.0]
    imgs = r.film.render([(t, FRONT) for t in times[:3]] + [(times[3], BEHIND)])
    cv = Canvas("neck-hold: from the hold (4 s) the center moves up b's trunk to the neck (8 s)  [paper Fig. 7 bottom]",
                ["snap", "plot"])
    cv.snapshots(imgs, [f"t = {t:.1f} s" for t in times[:3]] + [f"t = {times[3]:.1f} s, from behind a"])
    axes = cv.plots(4)
    plot_coordinates(axes, r.film)
    axes[0].legend(fontsize=6)
    return {"neck-hold": cv.save(out / "neck-hold.png")}


def fig_interpolation(out: Path) -> dict:
    sc = load_scenario("interpolation")
    topo = run(sc)
    peer = run(sc, joint_space=sc.comparison)

    def jumps(m: dict) -> dict:  # as topo_nao.simulation.joint_space_comparison
        return {k: m[k] for k in COMPARISON_KEYS} | {
            "max_writhe_jump": max((p["max_writhe_jump"] for p in m["pairs"]), default=0.0)}

    comparison = {"joint_space": jumps(peer.metrics), "topology": jumps(topo.metrics)}
    topo.metrics = topo.sim.results(topo.status, topo.wall_s, comparison=comparison)  # judged with its peer
    report("interpolation (topology route)", topo.metrics)
    report("interpolation (joint-space peer)", peer.metrics, criteria=False)
    for side, c in comparison.items():
        print(f"  comparison {side}: max penetration {1e3 * c['max_penetration_m']:.1f} mm in "
              f"{c['penetration_frames']} frames, max tangle jump {c['max_tangle_jump']:.3f}, "
              f"pass-through frames {c['pass_through_frames']}, max |dw| of the controlled pair "
              f"{c['max_writhe_jump']:.4f}")
    # the path pair (any of the 10 x 10) whose writhe jumps most in the joint-space run
    key = next(iter(peer.film.tangles))
    P = np.array(peer.film.tangles[key])
    jumps = np.abs(np.diff(P, axis=0)).max(axis=0)
    i, j = np.unravel_index(np.argmax(jumps), jumps.shape)
    ra, rb = key.split("|")
    pname = f"{ra}/{peer.film.scene.path_names[ra][i]} x {rb}/{peer.film.scene.path_names[rb][j]}"
    k_jump = int(np.argmax(np.abs(np.diff(P[:, i, j])))) + 1
    t_jump = peer.film.times[k_jump]
    pen = peer.film.scalar("penetration_m")
    t_pen = peer.film.times[int(np.nanargmax(pen))]
    print(f"  joint-space: largest jump {jumps[i, j]:.3f} in {pname} at t = {t_jump:.2f} s; "
          f"deepest penetration at t = {t_pen:.2f} s")
    times = [0.5, round(t_jump, 2), 4.0]
    if abs(t_pen - t_jump) > 0.2:
        times.insert(2 if t_pen > t_jump else 1, round(t_pen, 2))
    else:
        times.insert(1, round(0.5 + (t_jump - 0.5) / 2, 2))
    times = sorted(times)
    cv = Canvas("interpolation between two keyframes: topology coordinates (top) vs joint angles (middle)  [paper Fig. 8]",
                ["snap", "snap", "plot"])
    cv.snapshots(topo.film.render([(t, FRONT) for t in times]),
                 [f"topology route, t = {t:.2f} s" for t in times])
    cv.snapshots(peer.film.render([(t, FRONT) for t in times]),
                 [f"joint-space line, t = {t:.2f} s" for t in times])
    axes = cv.plots(3)
    for r, label, color in ((topo, "topology", COLORS[0]), (peer, "joint space", COLORS[3])):
        axes[0].plot(r.film.t(), 1e3 * r.film.scalar("penetration_m"), color=color, lw=1.4, label=label)
        axes[1].plot(r.film.t(), r.film.series("hold", "w"), color=color, lw=1.4, label=label)
        T = np.array(r.film.tangles[key])[:, i, j]
        axes[2].plot(r.film.t(), T, color=color, lw=1.4, label=label)
    axes[1].plot(topo.film.t(), topo.film.series("hold", "target_w"), "--", color=COLORS[0], lw=1.0, label="target")
    axes[0].set_title("penetration depth [mm]", fontsize=8, pad=2)
    axes[1].set_title("writhe w of the controlled pair", fontsize=8, pad=2)
    axes[2].set_title(f"writhe of {pname}", fontsize=8, pad=2)
    for ax in axes:
        _style(ax)
    axes[0].legend(fontsize=6)
    axes[1].legend(fontsize=6)
    return {"interpolation": cv.save(out / "interpolation.png")}


def fig_partner_moves(out: Path) -> dict:
    r = run(load_scenario("partner-moves"))
    report("partner-moves", r.metrics)
    f = r.film
    torso = f.model.body("b/torso").id
    height = 1e3 * np.array([x[torso, 2] for x in f.xpos])  # b's torso height [mm]
    print(f"  b's torso height range {height.max() - height.min():.1f} mm; b's max tilt "
          f"{np.degrees(np.nanmax(f.scalar('tilt_rad/b'))):.1f} deg, max foot slip "
          f"{1e3 * np.nanmax(f.scalar('foot_slip_m/b')):.2f} mm; max |w - w_target| after 3.5 s "
          f"{np.max(np.abs((f.series('hold', 'w') - f.series('hold', 'target_w'))[f.t() >= 3.5])):.3f}")
    times = [3.0, 6.0, 8.5, 11.0]
    imgs = f.render([(t, FRONT) for t in times[:3]] + [(times[3], BEHIND)])
    cv = Canvas("partner-moves: a keeps the hold while b (not controlled) sways, crouches, swings its arms "
                "and turns its head from 3.5 s", ["snap", "plot"])
    cv.snapshots(imgs, [f"t = {t:.1f} s" for t in times[:3]] + [f"t = {times[3]:.1f} s, from behind a"])
    axes = cv.plots(4)
    plot_coordinates(axes[:2], f, keys=("w", "d"))
    axes[0].legend(fontsize=6)
    axes[2].plot(f.t(), height - height[0], color="tab:purple", lw=1.4, label="torso height")
    axes[2].set_title("b's torso height change [mm]", fontsize=8, pad=2)
    axes[2].legend(fontsize=6)
    axes[3].plot(f.t(), 1e3 * f.scalar("penetration_m"), color="tab:red", lw=1.4, label="penetration")
    axes[3].plot(f.t(), 1e3 * f.scalar("foot_slip_m/b"), color="tab:brown", lw=1.2, label="b's foot slip")
    axes[3].set_title("[mm]", fontsize=8, pad=2)
    axes[3].legend(fontsize=6)
    for ax in axes:
        _style(ax)
        ax.axvspan(0, 3.5, color="0.92", zorder=0)  # before b moves
    return {"partner-moves": cv.save(out / "partner-moves.png")}


def fig_morphology(out: Path) -> dict:
    big = run(morphology_case(1.25, 1.0, 0.20, "morphology"))
    small = run(morphology_case(1.0, 0.8, 0.16, "morphology-b0.8"))
    report("morphology a x1.25", big.metrics)
    report("morphology b x0.8", small.metrics)
    vb_front = View(120.0, distance=1.0, z=0.27)
    vb_behind = View(50.0, distance=1.0, z=0.27)
    imgs = (big.film.render([(8.0, vb_front), (8.0, vb_behind)])
            + small.film.render([(8.0, FRONT), (8.0, BEHIND)]))
    cv = Canvas("morphology: the holding targets, no retuning, on a x1.25 (left) and on b x0.8 (right); final postures",
                ["snap", "plot"])
    cv.snapshots(imgs, ["a x1.25, t = 8 s", "a x1.25, from behind a", "b x0.8, t = 8 s",
                                    "b x0.8, from behind a"])
    axes = cv.plots(4)
    names = {"w": "writhe w", "c1": "center c1", "c2": "center c2", "d": "density d [rad]"}
    for r, label, color in ((big, "a x1.25", COLORS[0]), (small, "b x0.8", COLORS[1])):
        for ax, key in zip(axes, ("w", "c1", "c2", "d")):
            ax.plot(r.film.t(), r.film.series("hold", key), color=color, lw=1.4, label=label)
            ax.plot(r.film.t(), r.film.series("hold", "target_" + key), "--", color=color, lw=1.0, alpha=0.8)
            ax.set_title(names[key], fontsize=8, pad=2)
    for ax in axes:
        _style(ax)
    axes[0].legend(fontsize=6)
    return {"morphology": cv.save(out / "morphology.png")}


def fig_mutual_hold(out: Path) -> dict:
    r = run(load_scenario("mutual-hold"))
    report("mutual-hold", r.metrics)
    times = [0.0, 1.5, 3.0, 8.0]
    imgs = r.film.render([(t, FRONT) for t in times[:3]] + [(times[3], BEHIND)])
    cv = Canvas("mutual-hold: a holds b and b holds a, face to face, both pairs controlled at once "
                "(the scene is symmetric: the two pairs' curves coincide)", ["snap", "plot"])
    cv.snapshots(imgs, [f"t = {t:.1f} s" for t in times[:3]] + [f"t = {times[3]:.1f} s, other side"])
    axes = cv.plots(4)
    plot_coordinates(axes, r.film)
    axes[0].legend(fontsize=6)
    return {"mutual-hold": cv.save(out / "mutual-hold.png")}


EXPERIMENTS = {
    "strands": fig_strands,
    "holding": fig_holding,
    "neck-hold": fig_neck_hold,
    "interpolation": fig_interpolation,
    "partner-moves": fig_partner_moves,
    "morphology": fig_morphology,
    "mutual-hold": fig_mutual_hold,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "img")
    parser.add_argument("--only", nargs="+", choices=list(EXPERIMENTS), help="just these figures")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    sizes = {}
    for name in args.only or EXPERIMENTS:
        t0 = time.perf_counter()
        sizes.update(EXPERIMENTS[name](args.out))
        print(f"  -> {args.out / (name + '.png')} ({sizes[name] / 1e3:.0f} kB, {time.perf_counter() - t0:.1f} s)")
        sys.stdout.flush()
    print(f"{len(sizes)} figures in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
