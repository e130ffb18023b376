"""The open-loop dry runs of docs/naoqi.md: every Nao built-in's export replayed, and
holding's replayed on perturbed scenes beside the closed loop on the same scenes.

    python docs/naoqi_dry_runs.py [--out DIR] [--figure docs/img/naoqi-dry-run.png] [--only NAME ...]

Everything goes through the command line as a user runs it: ``topo-nao run NAME
--no-recording``, ``topo-nao export RUN --robot R`` (each controlled Nao),
``topo-nao dry-run SCENARIO --motion R=FILE ...``. Perturbed scenes are holding.yaml with
b moved (x +1, +2 and -1 cm: 1.5 cm closer the feet overlap; y ±1, ±2 cm) or a 0.2 s push
on a's torso at 5 s (±10 N along x; the robust sweeps' kind of spread); on each, the closed loop (the controller re-plans from the
moved scene) and the open-loop replay of the nominal export. Prints one line per run and
writes DIR/summary.json and the figure (writhe and contact force over time, closed loop
against open loop, nominal and b 2 cm farther).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "topo_nao.app.cli"]
BUILTINS = {"holding": ["a"], "neck-hold": ["a"], "partner-moves": ["a"], "morphology": ["a"],
            "mutual-hold": ["a", "b"], "interpolation": ["a"], "face-hold": ["a"], "one-arm-hold": ["a"],
            "b-holds-a": ["b"]}
"""Nao built-in → its topology-controlled Naos (each exported and replayed)."""

PERTURBATIONS = {
    "b x +1 cm": {"robots.b.x": 0.18}, "b x +2 cm": {"robots.b.x": 0.19}, "b x -1 cm": {"robots.b.x": 0.16},
    "b y +1 cm": {"robots.b.y": 0.01}, "b y -1 cm": {"robots.b.y": -0.01},
    "b y +2 cm": {"robots.b.y": 0.02}, "b y -2 cm": {"robots.b.y": -0.02},
    "push -x 10 N": {"disturbances": [{"body": "a/torso", "force": [-10.0, 0.0, 0.0], "start": 5.0, "duration": 0.2}]},
    "push +x 10 N": {"disturbances": [{"body": "a/torso", "force": [10.0, 0.0, 0.0], "start": 5.0, "duration": 0.2}]},
}
"""Label → fields of holding.yaml changed (dotted paths into robots, or top-level keys)."""


def cli(*args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=1800)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"topo-nao {' '.join(args)}: exit {proc.returncode}: {proc.stderr.strip()[-400:]}")
    return proc


def figures(run_dir: Path) -> dict:
    """The figures a line of the table shows, from a run directory."""
    m = json.loads((run_dir / "metrics.json").read_text())
    t0, t1 = m["hold_window_s"]
    rows = list(csv.DictReader(open(run_dir / "timeseries.csv")))
    out = {"success": m["success"], "fell": [r for r, v in m["robots"].items() if v["fell"]],
           "max_penetration_mm": 1e3 * m["max_penetration_m"], "window_s": [t0, t1], "pairs": {}}
    for p in m["pairs"]:
        name = p["name"]
        w = np.array([float(r[f"{name}/w"]) for r in rows if t0 - 1e-9 <= float(r["time"]) <= t1 + 1e-9])
        out["pairs"][name] = {"writhe_error_max": p["window"]["writhe_error_max"], "mean_writhe": float(np.mean(w)),
                              "target_writhe": p["target"]["writhe"]}
    out["contact"] = {k: {"fraction": c["fraction"], "mean_force_n": c["mean_force_n"]}
                      for k, c in (m.get("contact") or {}).items() if c.get("fraction") is not None}
    return out


def perturbed(base: Path, changes: dict, path: Path) -> Path:
    data = yaml.safe_load(base.read_text())
    for key, value in changes.items():
        node, parts = data, key.split(".")
        for part in parts[:-1]:
            node = node[part]
        node[parts[-1]] = value
    data["name"] = path.stem
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def line(label: str, f: dict) -> str:
    pairs = ", ".join(f"{n}: w {p['mean_writhe']:+.3f} (target {p['target_writhe']:+.2f}, err max "
                      f"{p['writhe_error_max']:.3f})" for n, p in f["pairs"].items())
    contact = ", ".join(f"contact {k} {100 * c['fraction']:.0f} % {c['mean_force_n']:.1f} N" for k, c in f["contact"].items())
    return (f"{label:<34} success {str(f['success']):<5} fell {','.join(f['fell']) or 'none':<5} {pairs}; {contact}; "
            f"penetration {f['max_penetration_mm']:.1f} mm")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/naoqi-dry-runs"))
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "img" / "naoqi-dry-run.png")
    parser.add_argument("--only", nargs="*", choices=list(BUILTINS), metavar="NAME",
                        help=f"built-ins to run (default all, then the perturbed scenes): {', '.join(BUILTINS)}")
    args = parser.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"builtins": {}, "perturbed": {}}
    names = args.only or list(BUILTINS)
    for name in names:
        closed = out / name / "closed"
        if not (closed / "metrics.json").exists():
            cli("run", name, "--no-recording", "--out", str(closed))
        motions = []
        for robot in BUILTINS[name]:
            file = closed / f"trajectory-{robot}.json"
            cli("export", str(closed), "--robot", robot, "--out", str(file))
            motions += ["--motion", f"{robot}={file}"]
        entry = {"closed": figures(closed)}
        for interpolation in ("cubic", "linear"):
            dry = out / name / f"open-{interpolation}"
            if not (dry / "metrics.json").exists():
                cli("dry-run", name, *motions, "--interpolation", interpolation, "--out", str(dry), "--quiet")
            entry[f"open_{interpolation}"] = figures(dry)
        summary["builtins"][name] = entry
        print(line(f"{name} closed loop", entry["closed"]))
        print(line(f"{name} open loop", entry["open_cubic"]))
        print(line(f"{name} open loop (linear)", entry["open_linear"]))
    if args.only is None or "holding" in names:
        nominal = out / "holding" / "closed" / "trajectory-a.json"
        base = ROOT / "scenarios" / "holding.yaml"
        (out / "scenes").mkdir(exist_ok=True)
        for label, changes in PERTURBATIONS.items():
            slug = label.replace(" ", "_").replace("+", "p").replace("-", "m").replace(".", "")
            scenario = perturbed(base, changes, out / "scenes" / f"holding_{slug}.yaml")
            closed, dry = out / "perturbed" / slug / "closed", out / "perturbed" / slug / "open"
            if not (closed / "metrics.json").exists():
                cli("run", str(scenario), "--no-recording", "--out", str(closed))
            if not (dry / "metrics.json").exists():
                cli("dry-run", str(scenario), "--motion", f"a={nominal}", "--out", str(dry), "--quiet")
            entry = {"closed": figures(closed), "open": figures(dry)}
            summary["perturbed"][label] = entry
            print(line(f"holding, {label}, closed", entry["closed"]))
            print(line(f"holding, {label}, open", entry["open"]))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if "holding" in summary["builtins"] and "b x +2 cm" in summary["perturbed"]:
        draw(out, args.figure)
    return 0


def _series(run_dir: Path, key: str) -> tuple[np.ndarray, np.ndarray]:
    rows = list(csv.DictReader(open(run_dir / "timeseries.csv")))
    return np.array([float(r["time"]) for r in rows]), np.array([float(r[key]) for r in rows])


def draw(out: Path, figure: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {"nominal, closed loop": out / "holding" / "closed", "nominal, open loop": out / "holding" / "open-cubic",
            "b 2 cm farther, closed loop": out / "perturbed" / "b_x_p2_cm" / "closed",
            "b 2 cm farther, open loop": out / "perturbed" / "b_x_p2_cm" / "open",
            "push -x 10 N, open loop": out / "perturbed" / "push_mx_10_N" / "open"}
    styles = ["-", "--", "-", "--", ":"]
    colors = ["#1f77b4", "#1f77b4", "#d62728", "#d62728", "#2ca02c"]
    fig, (ax_w, ax_f) = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True)
    for (label, run_dir), ls, color in zip(runs.items(), styles, colors):
        t, w = _series(run_dir, "hold/w")
        ax_w.plot(t, w, ls, color=color, label=label, lw=1.4)
        t, f = _series(run_dir, "contact/a-b/force_n")
        ax_f.plot(t, f, ls, color=color, lw=1.2)
    t, target = _series(runs["nominal, closed loop"], "hold/target_w")
    ax_w.plot(t, target, color="0.4", lw=0.8, label="target")
    ax_w.set_ylabel("writhe w (pair hold)")
    ax_f.set_ylabel("contact force a-b [N]")
    ax_f.set_xlabel("time [s]")
    for ax in (ax_w, ax_f):
        ax.axvspan(4.0, 8.0, color="0.93", zorder=0)
        ax.grid(alpha=0.3)
    ax_w.legend(fontsize=7, loc="upper right", ncol=2)
    ax_w.set_title("holding: the controller's run against its export played open loop (hold window shaded)",
                   fontsize=9)
    fig.tight_layout()
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=110)
    print(f"figure: {figure}")


if __name__ == "__main__":
    sys.exit(main())
