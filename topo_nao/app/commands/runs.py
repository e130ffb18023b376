"""``topo-nao run`` (one scenario, its summary and run directory) and ``batch`` (a sweep)."""

from __future__ import annotations

import sys
from contextlib import contextmanager

from topo_nao.app.commands.terminal import aborted_line, result_lines
from topo_nao.errors import EXIT_ABORTED, RunAborted, TopoNaoError, one_line


def run(args) -> int:
    """``topo-nao run``: the summary and the run directory on stdout; with ``--quiet`` only
    the run directory (``dir=$(topo-nao run X --quiet)``), also when the run was aborted."""
    from contextlib import nullcontext

    from topo_nao.app.progress import CompileNotice
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario
    from topo_nao.app.outputs import check_run_out_dir
    from topo_nao.sim.warm_up import HELPER_EVENT, warm_up_run_kernels

    overrides = {k: v for k, v in (("mode", args.mode), ("duration", args.duration), ("seed", args.seed))
                 if v is not None}
    if args.video is not None:  # an unusable video path or a missing extra fails before the run
        from topo_nao.video.encode import check_video_path
        from topo_nao.video.render import DEFAULT_FPS, DEFAULT_SIZE

        check_video_path(args.video, DEFAULT_SIZE, "--video", DEFAULT_FPS)
    say = (lambda *a, **k: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    with _flags_named(overrides):
        if args.mode == "kinematic":  # the criteria a kinematic run cannot judge leave with the physics, said here
            scenario = _load_kinematic(args.scenario, overrides, say)
        else:
            scenario = load_scenario(args.scenario, overrides)
    if args.out is not None:  # an unusable --out fails before a cold cache's compile, not after it
        check_run_out_dir(args.out, "--out")
    # the compile phase alone is said: a stop there is said as one; none after it is counted
    # (a stop in the run ends it with its outputs, and nothing compiled then was the warm-up's)
    with nullcontext() if args.quiet else CompileNotice(helper_event=HELPER_EVENT):
        warm_up_run_kernels()
    try:
        result = run_scenario(scenario, args.out, recording=False if args.no_recording else None,
                              viewer=args.viewer, log=say, progress=False if args.quiet else None,
                              out_name="--out")
    except RunAborted as exc:  # an internal error: main() says it on stderr
        if args.quiet:
            print(exc.out_dir)
        raise
    if args.quiet:
        print(result.out_dir)
    else:
        for line in result_lines(result.metrics):
            print(line)
        print(f"run directory: {result.out_dir}")
    if result.exit_code == EXIT_ABORTED:  # diverged or interrupted: the exit code's one line on stderr
        print(aborted_line("run", result.metrics, result.out_dir), file=sys.stderr)
    if args.video is not None and (result.out_dir / "joints.csv").is_file():
        from topo_nao.video.render import render_run

        try:
            video = render_run(result.out_dir, args.video, flag="--video")
        except (TopoNaoError, KeyboardInterrupt) as exc:  # checked before the run; now a full disk, no GL, a stop
            if isinstance(exc, KeyboardInterrupt):
                from topo_nao.sim.stop_signals import reason_of

                exc = f"{args.video}: video not written: {reason_of(exc)}"
            print(one_line(f"topo-nao run: {exc}; the run's outputs are kept in {result.out_dir} (its own exit "
                           f"code: {result.exit_code})"), file=sys.stderr)
            return EXIT_ABORTED
        if not args.quiet:
            print(f"video: {video.path} ({video.frames} frames, {video.bytes / 1e3:.0f} kB)")
    return result.exit_code


@contextmanager
def _flags_named(flags: dict):
    """A problem with a value a flag gave (``--duration 1e9``) names the flag, not the file
    (``--duration: 1000000000.0 is out of range …``, was ``holding.yaml: duration: …``)."""
    from topo_nao.errors import ScenarioError  # noqa: PLC0415

    try:
        yield
    except ScenarioError as exc:
        lines = []
        for line in exc.problems:
            for key in flags:
                _, sep, rest = line.partition(f": {key}: ")
                if sep and ": " not in _.replace(":\\", ""):  # '<file>: <key>: <problem>' (a Windows drive aside)
                    line = f"--{key}: {rest}"
                    break
            lines.append(line)
        raise ScenarioError(lines) from None


def _load_kinematic(name: str, overrides: dict, say):
    """Scenario ``name`` for ``--mode kinematic`` (a run without physics), validated once: a
    scenario with pushes or a frozen peer is refused first, naming the flag (what it is about
    is what the physics does; its other problems, such as a freeze after a shortened run's
    end, are moot without it); the criteria only a dynamic run judges (the contact forces)
    leave with the physics (``success.<criterion>: null``), said on stderr. Steps
    (``robots.<r>.steps``) are refused as pushes are."""
    from collections.abc import Mapping

    from topo_nao.errors import ScenarioError  # noqa: PLC0415
    from topo_nao.observe.criteria import DYNAMIC_ONLY
    from topo_nao.scenario.files import _with_overrides, scenario_data
    from topo_nao.scenario.parse import parse_scenario

    data, label, path = scenario_data(name, {k: v for k, v in overrides.items() if k != "mode"})
    if not isinstance(data, dict) or data.get("mode") == "kinematic":  # the file's own problems, its own mode
        return parse_scenario(data, file=label, source=path.resolve())
    raw = data
    comparison, success = raw.get("comparison"), raw.get("success")
    physics = [what for what, present in (
        ("disturbances (pushes)", isinstance(raw.get("disturbances"), list) and len(raw["disturbances"]) > 0),
        ("comparison.frozen (a frozen peer's servos)",
         isinstance(comparison, Mapping) and comparison.get("frozen") is not None),
        *((f"robots.{r}.{key} (scripted footsteps: a weight shift on the floor)",
           isinstance(robot, Mapping) and bool(robot.get(key)))
          for r, robot in (raw.get("robots") if isinstance(raw.get("robots"), Mapping) else {}).items()
          for key in ("steps", "approach"))) if present]
    if physics:  # the scenario is about what the physics does: refused, naming the flag
        raise ScenarioError([f"--mode kinematic: {label} has {' and '.join(physics)}, which only "
                             "MuJoCo physics carries out; run it in its own mode (dynamic)"])
    names = [c for c in DYNAMIC_ONLY if isinstance(success, Mapping) and success.get(c) is not None]
    if names:
        say(f"topo-nao: --mode kinematic: leaves out {', '.join(f'success.{c}' for c in names)} "
            "(a kinematic run has no contact forces)")
    data = _with_overrides(data, {"mode": "kinematic"} | {f"success.{c}": None for c in names}, label)
    return parse_scenario(data, file=label, source=path.resolve())


def batch(args) -> int:
    from topo_nao.sweep import load_sweep, run_sweep, summary_lines

    sweep = load_sweep(args.sweep)
    result = run_sweep(sweep, args.out, backend=args.backend, workers=args.workers,
                       ray_address=args.ray_address, resume=args.resume,
                       progress=False if args.quiet else None)
    for line in summary_lines(result):
        print(line)
    if result.exit_code == EXIT_ABORTED:  # the exit code's one line on stderr, as a stopped run's
        s = result.summary
        print(f"topo-nao: sweep interrupted: {s.get('interrupted', 0)} run(s) interrupted, {s.get('not_run', 0)} not "
              f"run; `topo-nao batch {args.sweep} --resume --out {result.out_dir}` goes on", file=sys.stderr)
    return result.exit_code
