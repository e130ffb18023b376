"""The command line's parser: every command with its arguments and ``--help`` text, and the
argument types, whose bad values end in one line and exit 2 (:class:`_Parser`).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from topo_nao import __version__
from topo_nao.errors import EXIT_INVALID, one_line


def _paths_help() -> str:
    # imported here, not at the top: `topo-nao plot` picks MuJoCo's GL backend before
    # anything imports mujoco (skeleton does)
    from topo_nao.robots.trees import NAO_TREE, STRAND_TREE

    return ("Paths are named '<from>-<to>' after two end effectors and written '<robot>/<path>' in "
            "scenarios, e.g. 'a/l_hand-r_hand'; the order sets the direction. Nao paths: "
            + ", ".join(NAO_TREE.path_names)
            + f". Strand paths: {', '.join(STRAND_TREE.path_names)}.")


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for bad arguments, and no
    abbreviated flags (``--vid`` for ``--video`` ran the run without the OpenGL the video
    needs: main() picks the backend from the flags as written)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # noqa: D401 - argparse API
        sys.stderr.write(one_line(f"{self.prog}: error: {message} (see {self.prog} --help)") + "\n")
        sys.exit(EXIT_INVALID)

    def parse_args(self, args=None, namespace=None):
        """argparse's, but an argument no parser took is refused by the command's own parser
        (``topo-nao dry-run: error: unrecognized arguments: --duration 3 (see topo-nao
        dry-run --help)``): argparse left it to the top level, which said ``see topo-nao
        --help``, where the command's options are not listed."""
        namespace, extras = self.parse_known_args(args, namespace)
        if extras:
            commands = next((a.choices for a in self._actions if isinstance(a, argparse._SubParsersAction)), {})
            parser = commands.get(getattr(namespace, "command", None), self)
            parser.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace


def _int_at_least(low: int, words: str):
    """An argparse type: an integer ≥ ``low``, else one line "expected <words>, got …"."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {words}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected {words}, got {value}")
        return value

    return parse


_non_negative_int = _int_at_least(0, "a non-negative integer")
_positive_int = _int_at_least(1, "a positive integer")


def _directory(text: str) -> Path:
    """An argparse type: a directory path; an empty one (which would mean the current
    directory) is refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a directory, got an empty path")
    return Path(text)


def _bounded_float(what: str, high: float, bounds: str):
    """An argparse type: a finite number in (0, high], else one line "expected <what>" (not a
    number) or "expected <bounds>" (out of range), each with what was given."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not math.isfinite(value) or not 0 < value <= high:
            raise argparse.ArgumentTypeError(f"expected {bounds}, got {text}")
        return value

    return parse


_positive_float = _bounded_float("a number of seconds", math.inf, "a positive number of seconds")
_positive_float_fps = _bounded_float("frames per second", 240.0, "0 < fps <= 240")
_positive_angle = _bounded_float("an angle in radians", math.pi, "an angle in (0, pi] rad")
_speed_number = _bounded_float("a number in (0, 1000] or max", 1000.0, "a number in (0, 1000] or max")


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
                         "directory (scenario.yaml, metrics.json, timeseries.csv, joints.csv, recording.rrd).",
                         epilog=paths_help)
    run.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or a built-in name (holding, holding.yaml)")
    run.add_argument("--out", type=_directory, help="run directory (default runs/<scenario>-<timestamp>)")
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
                              description="Check scenario files and sweep files (with every run's scenario) "
                              "without running them: every field, name, path and reference, without building "
                              "a scene. Robots placed inside each other are found when the scene is built: by "
                              "run and batch, or here with --scene. Exit codes: 0 all valid, 2 a file is "
                              "invalid, 3 an internal error.")
    validate.add_argument("scenarios", metavar="FILE", nargs="+",
                          help="a scenario or sweep file, or a built-in name (holding, sweep-holding)")
    validate.add_argument("--scene", action="store_true",
                          help="also build each scenario's scenes (a sweep's: every run's) and check the "
                          "robots' placement: a scenario whose robots start inside each other is invalid "
                          "(exit 2); a sweep's run that does is one warning line (batch records it invalid)")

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
    batch.add_argument("--out", type=_directory, help="sweep directory (default runs/<sweep>-<timestamp>)")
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
    export.add_argument("--robot", default=None, help="which robot (default a)")  # None: not given (--check)
    export.add_argument("--format", choices=["naoqi", "csv"], default=None,
                        help="NAOqi JSON or CSV (default: by --out's suffix, .csv or .json; without --out, naoqi)")
    export.add_argument("--out", type=Path, metavar="FILE",
                        help="output file (default RUN_DIR/trajectory-<robot>.json or .csv)")
    export.add_argument("--force", action="store_true", help="write even if a limit is broken (exit 0, warning)")
    export.add_argument("--check", type=Path, metavar="FILE",
                        help="only check an existing trajectory file (.json NAOqi, .csv) against the limits "
                             "(no RUN_DIR, --robot, --format, --out or --force with it)")

    plot = sub.add_parser("plot", help="draw the README-style figure of a run",
                          description="Draw a run's figure (snapshots rendered offscreen, its topology "
                          "coordinates against their targets, penetration, contact when recorded) from "
                          "its run directory. Without a display set MUJOCO_GL=egl (the default here) or osmesa. "
                          "Exit codes: 0 written, 2 invalid input, 3 no OpenGL context for rendering, or the figure "
                          "could not be written once drawn (a full disk).")
    plot.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="a run directory of `topo-nao run`")
    plot.add_argument("--out", type=Path, metavar="PNG", help="output file, .png (default RUN_DIR/figure.png)")

    render = sub.add_parser("render", help="film a run into a video (MP4, WebM or GIF)",
                            description="Film a run from its run directory (joints.csv holds every control "
                            "frame's configuration) in MuJoCo's offscreen renderer: frame k shows the control "
                            "frame nearest t = k / fps. MP4 and WebM need the video extra (pip install "
                            "'topo-nao[video]': imageio, imageio-ffmpeg); GIF needs nothing extra. Without a "
                            "display set MUJOCO_GL=egl (the default here) or osmesa. "
                            "Exit codes: 0 written, 2 invalid input (or the extra missing), 3 no OpenGL context, or the "
                            "video could not be written once rendered (a full disk).")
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
    serve.add_argument("--out", type=_directory, help="run directory (default runs/<scenario>-serve-<timestamp>)")
    serve.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (needs a display)")

    play = sub.add_parser("play", help="play an exported trajectory on a NAOqi robot (a Nao, or serve)",
                          description="Check a trajectory file against the Nao V3.3 limits, connect to a NAOqi "
                          "endpoint over qi (trying again for up to 20 s while nothing listens there yet, as when "
                          "`topo-nao serve` was just started), stiffen the joints, check the robot is at the trajectory's start "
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
    dry.add_argument("--out", type=_directory, help="run directory (default runs/<scenario>-<timestamp>)")
    dry.add_argument("--interpolation", choices=["cubic", "linear"], default="cubic",
                     help="curve between keys (default cubic, as the served robot; see docs/naoqi.md)")
    dry.add_argument("--quiet", action="store_true", help="print nothing but errors")

    bench = sub.add_parser("bench", help="measure performance against the paper and peers",
                           description="Time the topology kernel, the control frame, mink, RRT-Connect "
                           "(OMPL) and the physics in this process; print a table and write JSON. "
                           "Peers come with `pip install topo-nao[bench]`; missing ones are reported "
                           "as skipped.")
    bench.add_argument("--quick", action="store_true", help="fewer repeats and trials (about 40 s on an idle 2-core machine, longer under load)")
    bench.add_argument("--json", type=Path, metavar="PATH", help="write the result as JSON to PATH")
    bench.add_argument("--plot", type=Path, metavar="PNG",
                       help="write the scaling section's log-log plot to PNG (default: next to the JSON, "
                       "<stem>_scaling.png)")
    return parser


def _speed(text: str) -> float | None:
    return None if text == "max" else _speed_number(text)


