"""Figures of the paper's experiments, one PNG per built-in experiment.

    MUJOCO_GL=egl python docs/make_figures.py [--out docs/img] [--only NAME ...]

Each experiment's scenario is run here (topo_nao.scenario.load_scenario +
topo_nao.simulation.Simulation) with a small recorder, `topo_nao.figures.Film`, that keeps
every control frame's body poses, topology coordinates, penetration, balance scalars and
path-pair tangles. After the run the chosen frames are rendered offscreen with
mujoco.Renderer (so rendering does not count in the run's timings) and drawn above plots of
the same run made with matplotlib. The drawing code is `topo_nao.figures`, which `topo-nao
plot RUN_DIR` uses for any run. The key numbers of each run (what README.md quotes) are
printed.

Figures: strands (paper Figs. 3-5), holding (Fig. 7 top), neck-hold (Fig. 7 bottom),
interpolation (Fig. 8, with its joint-space peer), partner-moves, morphology (a x1.25, and
b x0.8), mutual-hold.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from topo_nao.figures import (BEHIND, COLORS, FRONT, Canvas, Film, View, plot_coordinates,  # noqa: E402
                              run_figure, style)
from topo_nao.scenario import builtin_scenarios, load_scenario, parse_scenario  # noqa: E402
from topo_nao.simulation import COMPARISON_KEYS, Simulation  # noqa: E402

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
    cv = run_figure(r.film, "holding: a puts its arms around b's trunk (pair a/l_hand-r_hand, b/head-l_foot)  "
                    "[paper Fig. 7 top]", [0.0, 1.5, 3.0, 8.0], (FRONT, BEHIND), measures=False,
                    last_caption="from behind a")
    return {"holding": cv.save(out / "holding.png")}


def fig_neck_hold(out: Path) -> dict:
    r = run(load_scenario("neck-hold"))
    report("neck-hold", r.metrics)
    cv = run_figure(r.film, "neck-hold: from the hold (4 s) the center moves up b's trunk to the neck (8 s)  "
                    "[paper Fig. 7 bottom]", [4.0, 6.0, 8.0, 10.0], (FRONT, BEHIND), measures=False,
                    last_caption="from behind a")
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
        style(ax)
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
        style(ax)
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
        style(ax)
    axes[0].legend(fontsize=6)
    return {"morphology": cv.save(out / "morphology.png")}


def fig_mutual_hold(out: Path) -> dict:
    r = run(load_scenario("mutual-hold"))
    report("mutual-hold", r.metrics)
    cv = run_figure(r.film, "mutual-hold: a holds b and b holds a, face to face, both pairs controlled at once "
                    "(the scene is symmetric: the two pairs' curves coincide)", [0.0, 1.5, 3.0, 8.0],
                    (FRONT, BEHIND), measures=False)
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
