"""Command-line entry point ``topo-nao``.

Exit codes, enforced for every command in :func:`main`: 0 ran and met the scenario's
success criteria; 1 ran but missed them (or the scenario sets none: nothing judged);
2 invalid input (one line per problem on stderr, ``<file>: <field>: <problem>``, nothing
written); 3 aborted (diverged, interrupted, or an internal error: one line on stderr, the
traceback in the run or sweep directory's ``error.log``, what was recorded kept and
``metrics.json`` saying why). No command ends in a traceback on the terminal; set
``TOPO_NAO_TRACEBACK=1`` to also print it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import traceback
from pathlib import Path

from topo_nao import __version__
from topo_nao.errors import OutputError, RunAborted, ScenarioError, TopoNaoError, one_line
from topo_nao.errors import EXIT_ABORTED, EXIT_INVALID, EXIT_MISSED, EXIT_SUCCESS

TRACEBACK_ENV = "TOPO_NAO_TRACEBACK"


def _paths_help() -> str:
    # imported here, not at the top: `topo-nao plot` picks MuJoCo's GL backend before
    # anything imports mujoco (skeleton does)
    from topo_nao.robots.trees import NAO_TREE, STRAND_TREE

    return ("Paths are named '<from>-<to>' after two end effectors and written '<robot>/<path>' in "
            "scenarios, e.g. 'a/l_hand-r_hand'; the order sets the direction. Nao paths: "
            + ", ".join(NAO_TREE.path_names)
            + f". Strand paths: {', '.join(STRAND_TREE.path_names)}.")


def _offscreen_gl() -> None:
    """Offscreen rendering without a display: MUJOCO_GL=egl unless set (read by mujoco's import)."""
    import os

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("MUJOCO_GL", "egl")


def _no_gl() -> None:
    """A command that shows and films nothing: MUJOCO_GL=disable unless set, so that
    mujoco's import loads no OpenGL library (GLFW: ~0.1 s of a short run's start-up)."""
    os.environ.setdefault("MUJOCO_GL", "disable")


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for bad arguments."""

    def error(self, message: str):  # noqa: D401 - argparse API
        sys.stderr.write(one_line(f"{self.prog}: error: {message} (see {self.prog} --help)") + "\n")
        sys.exit(EXIT_INVALID)


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    paths_help = _paths_help()
    parser = _Parser(
        prog="topo-nao",
        description="Two Nao humanoids in MuJoCo controlled in topology coordinates "
        "(Ho, Komura, Ramamoorthy, Vijayakumar, IROS 2010).",
        epilog=paths_help,
    )
    parser.add_argument("--version", action="version", version=f"topo-nao {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    run = sub.add_parser("run", help="run a scenario", description="Run a scenario and write its run "
                         "directory (scenario.yaml, metrics.json, timeseries.csv, recording.rrd).",
                         epilog=paths_help)
    run.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or a built-in name (holding, holding.yaml)")
    run.add_argument("--out", type=Path, help="run directory (default runs/<scenario>-<timestamp>)")
    run.add_argument("--mode", choices=["dynamic", "kinematic"], help="override the scenario's mode")
    run.add_argument("--duration", type=_positive_float, help="override the simulated duration [s]")
    run.add_argument("--seed", type=_non_negative_int, help="override the seed")
    run.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
    run.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (needs a display)")
    run.add_argument("--video", type=Path, metavar="FILE",
                     help="also film the run into FILE (.mp4/.webm: needs topo-nao[video]; .gif) as "
                     "`topo-nao render RUN_DIR --out FILE` does, with the default camera, size and fps")
    run.add_argument("--quiet", action="store_true", help="print only the run directory (stdout) and errors")

    sub.add_parser("list", help="list the built-in scenarios and sweeps")

    validate = sub.add_parser("validate", help="check scenario and sweep files without running them",
                              description="Check scenario files (and build their scenes: robots placed inside "
                              "each other are found here) and sweep files (with every run's scenario) without "
                              "running them. Exit codes: 0 all valid, 2 a file is invalid, 3 an internal error.")
    validate.add_argument("scenarios", metavar="FILE", nargs="+",
                          help="a scenario or sweep file, or a built-in name (holding, sweep-holding)")

    schema = sub.add_parser("schema", help="print the JSON Schema of scenario (or sweep) files",
                            description="Print the JSON Schema of scenario files (--sweep: of sweep files), "
                            "generated from the declared schema; an editor with a YAML language server checks "
                            "and completes a file that starts with '# yaml-language-server: $schema=FILE'.")
    schema.add_argument("--sweep", action="store_true", help="the schema of sweep files")
    schema.add_argument("--out", type=Path, metavar="FILE", help="write it to FILE instead of printing it")

    batch = sub.add_parser("batch", help="run a sweep of scenario variations",
                           description="Run every variation of a sweep file (a base scenario, a grid "
                           "and/or random draws of its fields) in parallel and write DIR/runs/<index>-"
                           "<params>/, DIR/summary.csv, DIR/summary.json and DIR/success.png. Exit codes: "
                           "0 every run succeeded, 1 some run failed, 2 invalid input, 3 interrupted.")
    batch.add_argument("sweep", metavar="SWEEP", help="a sweep file, or a built-in sweep name (sweep-holding)")
    batch.add_argument("--workers", type=_positive_int,
                       help="runs at a time (default: the number of cores; ray: the cluster's CPUs)")
    batch.add_argument("--backend", choices=["local", "ray"], default="local",
                       help="local process pool (default) or Ray (needs topo-nao[ray])")
    batch.add_argument("--ray-address", metavar="ADDR",
                       help="Ray cluster address (default $RAY_ADDRESS; neither: a local Ray instance)")
    batch.add_argument("--out", type=Path, help="sweep directory (default runs/<sweep>-<timestamp>)")
    batch.add_argument("--resume", action="store_true",
                       help="finish the sweep in --out: skip runs whose metrics.json exists")
    batch.add_argument("--quiet", action="store_true", help="no progress bar")

    export = sub.add_parser("export", help="write a robot's joint trajectory for NAOqi (checked against the V3.3 limits)",
                            description="Write one Nao's commanded joint angles of a run as the arguments of "
                            "NAOqi's ALMotion.angleInterpolation (JSON: names, angleLists, timeLists, isAbsolute; "
                            "start: the pose at t = 0) or as CSV, after checking them against every Nao V3.3 "
                            "limit (joint ranges, velocity limits, HeadPitch(HeadYaw), the coupled HipYawPitch). "
                            "Exit codes: 0 written (or --check: inside every limit), 1 a limit is broken "
                            "(the first violation is named; nothing written), 2 invalid input.")
    export.add_argument("run_dir", metavar="RUN_DIR", nargs="?", type=Path, help="a run directory of `topo-nao run`")
    export.add_argument("--robot", default="a", help="which robot (default a)")
    export.add_argument("--format", choices=["naoqi", "csv"], default="naoqi", help="NAOqi JSON (default) or CSV")
    export.add_argument("--out", type=Path, metavar="FILE",
                        help="output file (default RUN_DIR/trajectory-<robot>.json or .csv)")
    export.add_argument("--force", action="store_true", help="write even if a limit is broken (exit 0, warning)")
    export.add_argument("--check", type=Path, metavar="FILE",
                        help="only check an existing trajectory file (.json NAOqi, .csv) against the limits")

    plot = sub.add_parser("plot", help="draw the README-style figure of a run",
                          description="Draw a run's figure (snapshots rendered offscreen, its topology "
                          "coordinates against their targets, penetration, contact when recorded) from "
                          "its run directory. Without a display set MUJOCO_GL=egl (the default here) or osmesa. "
                          "Exit codes: 0 written, 2 invalid input, 3 no OpenGL context for rendering.")
    plot.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="a run directory of `topo-nao run`")
    plot.add_argument("--out", type=Path, metavar="PNG", help="output file (default RUN_DIR/figure.png)")

    render = sub.add_parser("render", help="film a run into a video (MP4, WebM or GIF)",
                            description="Film a run from its run directory (joints.csv holds every control "
                            "frame's configuration) in MuJoCo's offscreen renderer: frame k shows the control "
                            "frame nearest t = k / fps. MP4 and WebM need the video extra (pip install "
                            "'topo-nao[video]': imageio, imageio-ffmpeg); GIF needs nothing extra. Without a "
                            "display set MUJOCO_GL=egl (the default here) or osmesa. "
                            "Exit codes: 0 written, 2 invalid input (or the extra missing), 3 no OpenGL context.")
    render.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="a run directory of `topo-nao run`")
    render.add_argument("--out", type=Path, metavar="FILE", help="FILE.mp4, .webm or .gif (default RUN_DIR/video.mp4)")
    render.add_argument("--camera", metavar="NAME",
                        help="a named camera (front, behind, side, left, top; default front), aimed at and "
                        "fitted to both robots over the whole run")
    render.add_argument("--azimuth", type=float, metavar="A", help="free camera: azimuth [deg] (0 looks along +x)")
    render.add_argument("--elevation", type=float, metavar="E", help="free camera: elevation [deg] (negative looks down)")
    render.add_argument("--distance", type=float, metavar="D", help="free camera: distance [m] (default: fitted)")
    render.add_argument("--fps", type=_positive_float_fps, default=25.0, metavar="N", help="frames per second (default 25)")
    render.add_argument("--size", default="640x480", metavar="WxH", help="frame size in pixels (default 640x480)")
    render.add_argument("--overlay", action="store_true",
                        help="draw the time, the pairs' (w, c, d) against their targets and the contact force")
    render.add_argument("--quiet", action="store_true", help="print nothing but errors")

    serve = sub.add_parser("serve", help="serve a scenario's Naos over NAOqi (qi) to client programs",
                           description="Run a scenario's scene in physics and serve each --robot as a NAOqi robot "
                           "(ALMotion, ALMemory, ALRobotPosture and TopoNao over libqi; one endpoint per robot, "
                           "printed at start) until --duration or SIGTERM/Ctrl-C, then write the run directory. "
                           "Needs topo-nao[naoqi]. See docs/naoqi.md. Exit codes as run: 0 criteria met, 1 missed, "
                           "2 invalid input (a bad flag, an endpoint that cannot be opened), 3 aborted.")
    serve.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or a built-in name")
    serve.add_argument("--robot", action="append", dest="robots", metavar="NAME",
                       help="a robot driven by its clients (repeat for several; default: the scenario's first)")
    serve.add_argument("--listen", default="tcp://127.0.0.1:9559", metavar="URL",
                       help="endpoint of the first robot, tcp://HOST:PORT (default tcp://127.0.0.1:9559; port 0: "
                       "any free port); the others take the following ports")
    serve.add_argument("--speed", type=_speed, default=1.0, metavar="X|max",
                       help="simulated time per real time (default 1); max: as fast as the host allows, "
                       "starting with the first command")
    serve.add_argument("--duration", type=_positive_float, help="stop after this simulated time [s] "
                       "(default: run until stopped)")
    serve.add_argument("--out", type=Path, help="run directory (default runs/<scenario>-serve-<timestamp>)")
    serve.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (needs a display)")

    play = sub.add_parser("play", help="play an exported trajectory on a NAOqi robot (a Nao, or serve)",
                          description="Check a trajectory file against the Nao V3.3 limits, connect to a NAOqi "
                          "endpoint over qi, stiffen the joints, check the robot is at the trajectory's start "
                          "pose, and play it with ALMotion.angleInterpolation. Exit codes: 0 played, 1 a limit "
                          "is broken or the robot is not at the start (nothing played), 2 invalid input or an "
                          "endpoint that cannot be reached, 3 the robot answered a call with an error.")
    play.add_argument("file", metavar="FILE", type=Path, help="a trajectory file of `topo-nao export` (.json, .csv)")
    play.add_argument("--url", required=True, metavar="URL", help="the robot's endpoint, tcp://HOST:PORT")
    play.add_argument("--move-to-start", action="store_true",
                      help="move the robot to the trajectory's start pose first, at 0.1 of the maximum speed")
    play.add_argument("--force", action="store_true", help="skip the start-pose check")
    play.add_argument("--tolerance", type=_positive_angle, default=0.05, metavar="RAD",
                      help="largest gap to the start pose played without --move-to-start [rad] (default 0.05)")
    play.add_argument("--restore-stiffness", action="store_true",
                      help="set the joints' stiffness back to what it was before, after playing")

    dry = sub.add_parser("dry-run", help="replay exported trajectories open loop in a scenario's scene",
                         description="Run a scenario with each --motion robot driven only by its trajectory "
                         "(the keys joined as the served ALMotion.angleInterpolation joins them; no topology "
                         "feedback), the other robots in their scenario roles, and write the usual run "
                         "directory with its metrics and criteria. Exit codes as run.")
    dry.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or a built-in name")
    dry.add_argument("--motion", action="append", dest="motions", metavar="ROBOT=FILE", required=True,
                     help="a robot and its trajectory file (repeat for several)")
    dry.add_argument("--out", type=Path, help="run directory (default runs/<scenario>-<timestamp>)")
    dry.add_argument("--interpolation", choices=["cubic", "linear"], default="cubic",
                     help="curve between keys (default cubic, as the served robot; see docs/naoqi.md)")
    dry.add_argument("--quiet", action="store_true", help="print nothing but errors")

    bench = sub.add_parser("bench", help="measure performance against the paper and peers",
                           description="Time the topology kernel, the control frame, mink, RRT-Connect "
                           "(OMPL) and the physics in this process; print a table and write JSON. "
                           "Peers come with `pip install topo-nao[bench]`; missing ones are reported "
                           "as skipped.")
    bench.add_argument("--quick", action="store_true", help="fewer repeats and trials (about 15 s on a 2-core machine)")
    bench.add_argument("--json", type=Path, metavar="PATH", help="write the result as JSON to PATH")
    bench.add_argument("--plot", type=Path, metavar="PNG",
                       help="write the scaling section's log-log plot to PNG (default: next to the JSON, "
                       "<stem>_scaling.png)")
    return parser


def _positive_float_fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected frames per second, got {text!r}") from None
    if not math.isfinite(value) or not 0 < value <= 240:
        raise argparse.ArgumentTypeError(f"expected 0 < fps <= 240, got {text}")
    return value


def _positive_angle(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an angle in radians, got {text!r}") from None
    if not math.isfinite(value) or value <= 0 or value > math.pi:
        raise argparse.ArgumentTypeError(f"expected an angle in (0, pi] rad, got {text}")
    return value


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number or max, got {text!r}") from None
    if not math.isfinite(value) or value <= 0 or value > 1000:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1000] or max, got {text}")
    return value


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return value


def _cmd_list() -> int:
    from topo_nao.scenario.files import builtin_scenarios, builtin_sweeps, load_yaml

    def description(path: Path) -> str:
        try:
            text = load_yaml(path).get("description", "")
            return str(text).strip().splitlines()[0]
        except (ScenarioError, AttributeError, IndexError):
            return ""

    for name, path in builtin_scenarios().items():  # one per line, name first (scripts read it)
        print(f"{name:<16} {description(path)}")
    print("\nsweeps (topo-nao batch NAME):")
    for name, path in builtin_sweeps().items():
        print(f"{name:<16} {description(path)}")
    return EXIT_SUCCESS


def _is_sweep(arg: str) -> bool:
    """Whether ``arg`` names a sweep: a built-in sweep, or a file that names a base scenario."""
    from topo_nao.files import is_file
    from topo_nao.scenario.files import builtin_sweeps, is_sweep_data, load_yaml

    if not is_file(Path(arg)):
        stem = Path(arg).name.removesuffix(".yaml")
        return Path(arg).parent == Path(".") and stem in builtin_sweeps()
    return is_sweep_data(load_yaml(Path(arg), arg))


def _validate_sweep(arg: str) -> tuple[str, list[str]]:
    """The ok line of a valid sweep file (every run's scenario validated) and no warnings."""
    from topo_nao.sweep import expand_sweep, load_sweep

    sweep = load_sweep(arg)
    runs = expand_sweep(sweep)
    return f"{arg}: ok (sweep {sweep.name}, base {sweep.base.name}, {len(runs)} run(s))", []


def _validate_scenario(arg: str) -> tuple[str, list[str]]:
    """The ok line of a valid scenario (its scenes built) and its timing warnings."""
    from topo_nao.scenario import load_scenario
    from topo_nao.scenario.timing import timing_warnings
    from topo_nao.sim.simulation import Simulation

    sc = load_scenario(arg)
    Simulation(sc)  # builds the scene: catches what only the model can tell (overlaps)
    for variant in sc.variants:
        Simulation(variant.scenario)
    judged = ("" if any(k not in ("tracking_start", "hold_window") for k in sc.success)
              else "; no success criteria: nothing judged, exit 1")
    extra = f", {len(sc.variants)} variant(s)" if sc.variants else ""
    return (f"{arg}: ok ({sc.name}, {sc.mode}, {sc.duration:g} s, {len(sc.pairs)} pair(s){extra}{judged})",
            timing_warnings(sc))


def _cmd_validate(args) -> int:
    bad = broken = 0
    for arg in args.scenarios:
        try:
            line, warnings = _validate_sweep(arg) if _is_sweep(arg) else _validate_scenario(arg)
        except ScenarioError as exc:
            bad += 1
            for problem in exc.problems:
                print(problem, file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - one file's internal error does not stop the others
            broken += 1
            _internal_error(exc, prefix=f"{one_line(arg)}: ")
        else:
            print(one_line(line))
            for warning in warnings:
                print(one_line(f"{arg}: warning: {warning}"), file=sys.stderr)
    return EXIT_ABORTED if broken else (EXIT_INVALID if bad else EXIT_SUCCESS)


def _cmd_schema(args) -> int:
    import json

    from topo_nao.app.outputs import make_dir
    from topo_nao.scenario.reference import json_schema

    text = json.dumps(json_schema("sweep" if args.sweep else "scenario"), indent=2, ensure_ascii=False) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return EXIT_SUCCESS
    if args.out.is_dir():
        raise OutputError(one_line(f"{args.out}: --out: is a directory; name a file"))
    make_dir(args.out.parent)  # missing folders are made (as export --out); one that cannot be is exit 2
    try:
        args.out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OutputError(one_line(f"{args.out}: --out: cannot write: {exc.strerror or exc}")) from None
    print(args.out)
    return EXIT_SUCCESS


def _summary_lines(metrics: dict) -> list[str]:
    success = "none (no criteria)" if metrics["success"] is None else metrics["success"]
    lines = [f"status {metrics['status']}, success {success}, "
             f"{metrics['duration_s']:.2f} s simulated in {metrics['wall_s']:.1f} s "
             f"(realtime x{metrics['realtime_factor'] or 0:.1f})"]
    for p in metrics["pairs"]:
        if p.get("not_judged") and metrics["criteria"]:
            lines.append(f"  pair {p['name']}: not judged: {', '.join(p['not_judged'])} (no criterion sets them)")
    if metrics.get("reason"):
        lines.append(f"  reason: {metrics['reason']}")
    for warning in metrics.get("warnings", []):
        lines.append(f"  warning: {warning}")
    for p in metrics["pairs"]:
        if "final" in p:
            f, t = p["final"], p["target"]
            lines.append(f"  pair {p['name']}: w {f['writhe']:+.3f} (target {t['writhe']:+.3f}), "
                         f"c ({f['center'][0]:.2f}, {f['center'][1]:.2f}), d {f['density']:+.2f}")
    lines.append(f"  max penetration {metrics['max_penetration_m'] * 1e3:.1f} mm, QP fallbacks {metrics['qp']['fallback']}, "
                 f"control frame median {metrics['timing_ms'].get('control', {}).get('median', float('nan')):.2f} ms")
    window = metrics.get("hold_window_s")
    for key, c in (metrics.get("contact") or {}).items():
        if c.get("fraction"):
            lines.append(f"  contact {key} over the hold window {window[0]:g}-{window[1]:g} s: "
                         f"{100 * c['fraction']:.0f} % of frames, mean {c['mean_force_n']:.2f} N")
    for side, c in (metrics.get("comparison") or {}).items():
        if "max_writhe_error" in c:  # the frozen peer and the run beside it
            lines.append(f"  {side} from {c['from_s']:g} s: max writhe error {c['max_writhe_error']:.3f}, "
                         f"fell {c['fell']}")
    from topo_nao.observe.criteria import REGISTRY

    for name, c in metrics["criteria"].items():
        mark = "ok  " if c["passed"] else "MISS"
        criterion = REGISTRY.get(name)
        if c.get("note"):
            shown = c["note"]
        elif criterion is not None:
            shown = criterion.shown(c["value"], c["threshold"])
        else:  # a variant's own outcome
            shown = "met its criteria" if c["passed"] else "missed its criteria"
        lines.append(f"  [{mark}] {name}: {shown}")
    return lines


def _cmd_run(args) -> int:
    """``topo-nao run``: the summary and the run directory on stdout; with ``--quiet`` only
    the run directory (``dir=$(topo-nao run X --quiet)``), also when the run was aborted."""
    from contextlib import nullcontext

    from topo_nao.app.progress import CompileNotice
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario

    overrides = {k: v for k, v in (("mode", args.mode), ("duration", args.duration), ("seed", args.seed))
                 if v is not None}
    if args.video is not None:  # an unusable video path or a missing extra fails before the run
        from topo_nao.video.encode import check_video_path
        from topo_nao.video.render import DEFAULT_SIZE

        check_video_path(args.video, DEFAULT_SIZE, "--video")
    scenario = load_scenario(args.scenario, overrides)
    say = (lambda *a, **k: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    try:
        with nullcontext() if args.quiet else CompileNotice():
            result = run_scenario(scenario, args.out, recording=False if args.no_recording else None,
                                  viewer=args.viewer, log=say, progress=False if args.quiet else None)
    except RunAborted as exc:  # an internal error: main() says it on stderr
        if args.quiet:
            print(exc.out_dir)
        raise
    if args.quiet:
        print(result.out_dir)
    else:
        for line in _result_lines(result.metrics):
            print(line)
        print(f"run directory: {result.out_dir}")
    if args.video is not None and (result.out_dir / "joints.csv").is_file():
        from topo_nao.video.render import render_run

        video = render_run(result.out_dir, args.video)
        if not args.quiet:
            print(f"video: {video.path} ({video.frames} frames, {video.bytes / 1e3:.0f} kB)")
    return result.exit_code


def _cmd_batch(args) -> int:
    from topo_nao.sweep import load_sweep, run_sweep, summary_lines

    sweep = load_sweep(args.sweep)
    result = run_sweep(sweep, args.out, backend=args.backend, workers=args.workers,
                       ray_address=args.ray_address, resume=args.resume,
                       progress=False if args.quiet else None)
    for line in summary_lines(result):
        print(line)
    return result.exit_code


def _cmd_bench(args) -> int:
    from topo_nao.bench import format_table, run_bench
    from topo_nao.app.outputs import check_out_dir

    if args.json is not None:  # before minutes of timing: the path must be writable
        if args.json.is_dir():
            raise OutputError(one_line(f"{args.json}: --json: is a directory; name a file"))
        check_out_dir(args.json.parent, "--json")
    if args.plot is not None:
        if args.plot.is_dir():
            raise OutputError(one_line(f"{args.plot}: --plot: is a directory; name a file"))
        check_out_dir(args.plot.parent, "--plot")
    result = run_bench(quick=args.quick, json_path=args.json, plot_path=args.plot)
    print(format_table(result))
    m = result["machine"]
    print(f"\n{result['command']} on {m['cpu']} ({m['cores']} cores), {result['date']}, {result['wall_s']:.0f} s; "
          f"load average at start {m['load_average_at_start']}, process CPU/wall {m['process_cpu_over_wall']}")
    errors = [name for name, sec in result["sections"].items() if isinstance(sec, dict) and "error" in sec]
    for name in errors:
        print(f"topo-nao bench: section {name} failed: {result['sections'][name]['error']}", file=sys.stderr)
    if args.json:
        print(f"json: {args.json}")
    return EXIT_ABORTED if errors else EXIT_SUCCESS


def _cmd_export(args) -> int:
    from topo_nao.app.outputs import make_dir
    from topo_nao.export.formats import read_trajectory, robot_trajectory, write_trajectory
    from topo_nao.export.trajectory import check_trajectory

    if args.check is not None:
        if args.run_dir is not None:
            print("topo-nao export: give RUN_DIR or --check FILE, not both", file=sys.stderr)
            return EXIT_INVALID
        traj = read_trajectory(args.check)
        violations = check_trajectory(traj)
        if violations:
            print(f"{args.check}: {violations[0]}{_more(violations)}", file=sys.stderr)
            return EXIT_MISSED
        print(f"{args.check}: inside every Nao V3.3 limit ({_extent(traj)})")
        return EXIT_SUCCESS
    if args.run_dir is None:
        print("topo-nao export: RUN_DIR (or --check FILE) is required", file=sys.stderr)
        return EXIT_INVALID
    traj = robot_trajectory(args.run_dir, args.robot)
    violations = check_trajectory(traj)
    out = args.out or args.run_dir / f"trajectory-{args.robot}.{'json' if args.format == 'naoqi' else 'csv'}"
    if out.is_dir():
        raise OutputError(one_line(f"{out}: --out: is a directory; name a file"))
    make_dir(out.parent)  # missing folders are made; one that cannot be is exit 2, one line
    if violations:
        print(f"{args.run_dir}: robot {args.robot}: {violations[0]}{_more(violations)}", file=sys.stderr)
        if not args.force:
            print("topo-nao export: nothing written (--force writes it anyway)", file=sys.stderr)
            return EXIT_MISSED
    write_trajectory(traj, out, args.format)
    note = f", {len(violations)} limit violation(s) kept by --force" if violations else ", inside every Nao V3.3 limit"
    print(f"{out}: robot {args.robot} ({_extent(traj)}){note}")
    return EXIT_SUCCESS


def _more(violations: list) -> str:
    return f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""


def _extent(traj) -> str:
    keys = max(len(t) for t in traj.times)
    end = max(float(t[-1]) for t in traj.times)
    return f"{len(traj.names)} joints, {keys} keys, up to t = {end:.2f} s"


def _cmd_plot(args) -> int:
    from topo_nao.app.figures import RenderError, plot_run

    out = args.out or args.run_dir / "figure.png"
    try:
        plot_run(args.run_dir, out)
    except RenderError as exc:
        print(f"topo-nao plot: {exc}", file=sys.stderr)
        return EXIT_ABORTED
    print(out)
    return EXIT_SUCCESS


def _cmd_render(args) -> int:
    from topo_nao.video.render import camera_view, parse_size, render_run

    try:
        size = parse_size(args.size)
    except ValueError as exc:
        print(one_line(f"topo-nao render: --size: {exc}"), file=sys.stderr)
        return EXIT_INVALID
    view = camera_view(args.camera, args.azimuth, args.elevation, args.distance)
    video = render_run(args.run_dir, args.out, view=view, fps=args.fps, size=size, overlay=args.overlay)
    if not args.quiet:
        print(f"{video.path} ({video.frames} frames, {video.size[0]}x{video.size[1]} px at {video.fps:g} fps, "
              f"{video.bytes / 1e3:.0f} kB)")
    return 0


def _cmd_serve(args) -> int:
    from topo_nao.naoqi import require_qi
    from topo_nao.scenario import load_scenario

    require_qi()  # before the scene is built: one line where the extra is missing
    from topo_nao.naoqi.server import Server, parse_listen

    parse_listen(args.listen)
    scenario = load_scenario(args.scenario)
    robots = args.robots or [scenario.robots[0].name]
    file = scenario.source.name if scenario.source else args.scenario
    if args.out is not None:
        from topo_nao.app.outputs import check_out_dir

        check_out_dir(args.out)
    server = Server(scenario, robots, file, speed=args.speed, duration=args.duration, out_dir=args.out)
    server.listen(args.listen)
    result = server.run(viewer=args.viewer)
    for line in _result_lines(result.metrics):
        print(line)
    for robot, entry in result.metrics.get("served", {}).items():
        print(f"  robot {robot} at {entry['endpoint']}: {entry['calls']} calls, {entry['errors']} answered with an error")
    print(f"run directory: {result.out_dir}" + (f" ({len(result.parts)} parts)" if result.parts else ""))
    return result.exit_code


def _result_lines(metrics: dict) -> list[str]:
    try:
        return _summary_lines(metrics)
    except (KeyError, TypeError, ValueError):  # the short metrics of a run stopped early
        return [f"status {metrics.get('status')}, success {metrics.get('success')}"] + (
            [f"  reason: {metrics['reason']}"] if metrics.get("reason") else [])


def _cmd_play(args) -> int:
    from topo_nao.naoqi.play import play

    report = play(args.file, args.url, move_to_start=args.move_to_start, force=args.force,
                  tolerance=args.tolerance, restore_stiffness=args.restore_stiffness)
    print(f"{args.file}: played on {args.url}: {report.joints} joints, {report.duration_s:.2f} s; start gap "
          f"{report.start_gap_rad:.3f} rad ({report.start_gap_joint})"
          + (", moved to the start first" if report.moved_to_start else "")
          + f"; commanded angles at the end within {report.end_gap_rad:.2g} rad of the last keys")
    return 0


def _cmd_dry_run(args) -> int:
    from topo_nao.naoqi.dry_run import dry_run

    say = (lambda *a, **k: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    result = dry_run(args.scenario, args.motions, args.out, args.interpolation, log=say,
                     progress=False if args.quiet else None)
    if not args.quiet:
        for line in _result_lines(result.metrics):
            print(line)
        print(f"run directory: {result.out_dir}")
    return result.exit_code


def _internal_error(exc: BaseException, prefix: str = "topo-nao: ") -> None:
    """One line on stderr for an unexpected exception (the traceback only with
    TOPO_NAO_TRACEBACK=1; a run or sweep writes it to its error.log)."""
    text = one_line(f"{type(exc).__name__}: {exc}")[:300]
    hint = "" if os.environ.get(TRACEBACK_ENV) else f" (set {TRACEBACK_ENV}=1 for the traceback)"
    print(f"{prefix}internal error: {text}{hint}", file=sys.stderr)
    if os.environ.get(TRACEBACK_ENV):
        traceback.print_exception(exc, file=sys.stderr)


def _dispatch(args) -> int:
    commands = {"list": lambda: _cmd_list(), "validate": lambda: _cmd_validate(args), "run": lambda: _cmd_run(args),
                "schema": lambda: _cmd_schema(args),
                "batch": lambda: _cmd_batch(args), "bench": lambda: _cmd_bench(args),
                "export": lambda: _cmd_export(args), "plot": lambda: _cmd_plot(args),
                "render": lambda: _cmd_render(args),
                "serve": lambda: _cmd_serve(args), "play": lambda: _cmd_play(args),
                "dry-run": lambda: _cmd_dry_run(args)}
    command = commands.get(args.command)
    return command() if command is not None else 0


def main(argv: list[str] | None = None) -> int:
    """Run one command; the one place where every outcome becomes its exit code
    (module docstring). argparse's own exits (--help, bad flags) are SystemExit 0 / 2."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (["plot"], ["render"]) or (argv[:1] == ["run"] and any(a == "--video" or a.startswith("--video=")
                                                                          for a in argv)):
        _offscreen_gl()
    elif argv[:1] in (["run"], ["validate"], ["dry-run"], ["serve"]) and "--viewer" not in argv:
        _no_gl()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_SUCCESS
    from topo_nao.sim.stop_signals import stops_as_interrupt

    try:
        with stops_as_interrupt():  # SIGTERM and SIGHUP stop every command as Ctrl-C does (exit 3, results kept)
            return _dispatch(args)
    except ScenarioError as exc:
        for line in exc.problems:
            print(line, file=sys.stderr)
        return EXIT_INVALID
    except RunAborted as exc:
        print(f"topo-nao: {exc}", file=sys.stderr)
        if os.environ.get(TRACEBACK_ENV) and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__, file=sys.stderr)
        return EXIT_ABORTED
    except TopoNaoError as exc:
        print(one_line(f"topo-nao: {exc}"), file=sys.stderr)
        return getattr(exc, "exit_code", EXIT_INVALID)
    except KeyboardInterrupt as stop:
        from topo_nao.sim.stop_signals import reason_of

        print(f"topo-nao: {reason_of(stop)}", file=sys.stderr)
        return EXIT_ABORTED
    except BrokenPipeError:  # stdout closed early (| head): nothing more to say
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_ABORTED
    except MemoryError:
        print("topo-nao: internal error: out of memory", file=sys.stderr)
        return EXIT_ABORTED
    except RecursionError as exc:
        _internal_error(exc)
        return EXIT_ABORTED
    except Exception as exc:  # noqa: BLE001 - the rule: an unexpected exception is exit 3, one line
        _internal_error(exc)
        return EXIT_ABORTED


if __name__ == "__main__":
    sys.exit(main())
