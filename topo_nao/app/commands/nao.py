"""The commands toward a Nao: ``topo-nao export`` (a run's trajectory, checked against the
V3.3 limits), ``serve`` (the simulated Naos over NAOqi), ``play`` (a trajectory on a NAOqi
robot) and ``dry-run`` (trajectories replayed open loop in a scene).
"""

from __future__ import annotations

import sys
from pathlib import Path

from topo_nao.app.commands.terminal import aborted_line, result_lines
from topo_nao.errors import EXIT_ABORTED, EXIT_INVALID, EXIT_MISSED, EXIT_SUCCESS, OutputError, one_line


def export(args) -> int:
    from topo_nao.app.outputs import make_dir
    from topo_nao.observe.results import RUN_OUTPUTS
    from topo_nao.export.formats import (read_trajectory, robot_trajectory, run_clock_start, run_ended_early,
                                         write_trajectory)
    from topo_nao.export.trajectory import check_trajectory

    if args.check is not None:
        if args.run_dir is not None:
            print("topo-nao export: give RUN_DIR or --check FILE, not both", file=sys.stderr)
            return EXIT_INVALID
        unused = [flag for flag, value in (("--out", args.out), ("--robot", args.robot), ("--format", args.format),
                                           ("--force", args.force or None)) if value is not None]
        if unused:  # they shape a file written from a run; --check reads one and writes nothing
            print(f"topo-nao export: --check FILE only checks the file: {', '.join(unused)} do"
                  f"{'es' if len(unused) == 1 else ''} not apply", file=sys.stderr)
            return EXIT_INVALID
        traj = read_trajectory(args.check, "--check")
        violations = check_trajectory(traj)
        if violations:
            print(f"{args.check}: {violations[0]}{_more(violations)}", file=sys.stderr)
            return EXIT_MISSED
        print(f"{args.check}: inside every Nao V3.3 limit ({_extent(traj)})")
        return EXIT_SUCCESS
    if args.run_dir is None:
        print("topo-nao export: RUN_DIR (or --check FILE) is required", file=sys.stderr)
        return EXIT_INVALID
    args.robot = args.robot if args.robot is not None else "a"
    fmt = _export_format(args.format, args.out)
    traj = robot_trajectory(args.run_dir, args.robot, given_as="--robot")
    start = run_clock_start(args.run_dir)  # a part of a served run: its keys from 0, its files on the run's clock
    ended = run_ended_early(args.run_dir)
    if ended is not None:  # a file for a real robot: a truncated motion is said, whatever else is
        print(one_line(f"warning: {args.run_dir}: the run {ended}: its trajectory stops there, short of the "
                       "scenario's end"), file=sys.stderr)
    violations = check_trajectory(traj)
    out = args.out or args.run_dir / f"trajectory-{args.robot}.{FORMAT_SUFFIX[fmt]}"
    if out.is_dir():
        raise OutputError(one_line(f"{out}: --out: is a directory; name a file"))
    if out.resolve().parent == Path(args.run_dir).resolve() and out.name in RUN_OUTPUTS:
        raise OutputError(one_line(f"{out}: --out: is the run's own {out.name}; name another file"))
    make_dir(out.parent)  # missing folders are made; one that cannot be is exit 2, one line
    if violations:
        print(f"{args.run_dir}: robot {args.robot}: {violations[0].text(start)}{_more(violations)}", file=sys.stderr)
        if not args.force:
            print("topo-nao export: nothing written (--force writes it anyway)", file=sys.stderr)
            return EXIT_MISSED
    write_trajectory(traj, out, fmt)
    note = f", {len(violations)} limit violation(s) kept by --force" if violations else ", inside every Nao V3.3 limit"
    print(f"{out}: robot {args.robot} ({_extent(traj, start)}){note}")
    return EXIT_SUCCESS


FORMAT_SUFFIX = {"naoqi": "json", "csv": "csv"}
"""The suffix of each export format's files (what ``export --check`` and ``play`` read them by)."""


def _export_format(given: str | None, out: Path | None) -> str:
    """``--format``, or the one ``--out``'s suffix names (naoqi without either); a format the
    suffix contradicts is refused, since the file is read back by its suffix."""
    if out is not None and out.is_dir():
        raise OutputError(one_line(f"{out}: --out: is a directory; name a file"))
    by_suffix = {f".{suffix}": fmt for fmt, suffix in FORMAT_SUFFIX.items()}.get(out.suffix.lower()) if out else None
    if out is not None and by_suffix is None:
        raise OutputError(one_line(f"{out}: --out: a trajectory file ends in .json (naoqi) or .csv"))
    if given is not None and by_suffix is not None and given != by_suffix:
        raise OutputError(one_line(f"{out}: --out: a {given} trajectory is written as .{FORMAT_SUFFIX[given]} "
                                   f"(export --check and play read a file by its suffix)"))
    return given or by_suffix or "naoqi"


def _more(violations: list) -> str:
    return f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""


def _extent(traj, start: float = 0.0) -> str:
    """Joints, keys and the last key's time; ``start`` [s]: where t = 0 is on the served
    run's clock (a part of one), whose span is then named too."""
    keys = max(len(t) for t in traj.times)
    end = max(float(t[-1]) for t in traj.times)
    joints = len(traj.names)
    return (f"{joints} joint{'' if joints == 1 else 's'}, {keys} key{'' if keys == 1 else 's'}, up to t = {end:.2f} s"
            + (f"; the served run's {start:.2f}-{start + end:.2f} s" if start else ""))


def serve(args) -> int:
    from topo_nao.naoqi import require_qi
    from topo_nao.scenario import load_scenario

    require_qi()  # before the scene is built: one line where the extra is missing
    from topo_nao.naoqi.server import Server, parse_listen

    parse_listen(args.listen)
    scenario = load_scenario(args.scenario)
    if args.duration is not None:  # whole control frames, as `run --duration` (the same check)
        from topo_nao.errors import ScenarioError
        from topo_nao.scenario.parse import whole_frames_problem

        problem = whole_frames_problem(args.duration, scenario.control_dt)
        if problem is not None:
            raise ScenarioError([f"--duration: {problem}"])
    robots = args.robots or [scenario.robots[0].name]
    if args.duration is not None:  # steps cut by the end: refused as `run --duration` refuses them
        from topo_nao.errors import ScenarioError
        from topo_nao.scenario.steps import duration_problems

        cut = duration_problems([r for r in scenario.robots if r.name not in robots], args.duration)
        if cut:
            raise ScenarioError([f"--duration: {problem}" for problem in cut])
    file = scenario.source.name if scenario.source else args.scenario
    if args.out is not None:
        from topo_nao.app.outputs import check_out_dir

        check_out_dir(args.out)
    server = Server(scenario, robots, file, speed=args.speed, duration=args.duration, out_dir=args.out,
                    given_as="--robot")
    server.listen(args.listen)
    result = server.run(viewer=args.viewer)
    if result.outcomes:  # in parts: the whole served run, each part, then the last part's summary
        for line in _parts_lines(result):
            print(line)
    for line in result_lines(result.metrics):
        print(line)
    part = result.metrics.get("served", {})
    for robot, entry in (result.served or part).items():  # the whole served run's calls (and the last part's)
        mine = part.get(robot) if result.outcomes else None
        print(f"  robot {robot} at {entry['endpoint']}: {entry['calls']} calls, {entry['errors']} answered with an error"
              + (f" (in the served run; in part-{result.outcomes[-1]['number']:03d}: {mine['calls']} calls, "
                 f"{mine['errors']} with an error)" if mine else ""))
    where = server.out_dir if result.parts else result.out_dir  # in parts: the folder of them all
    print(f"run directory: {where}" + (f" ({len(result.parts)} parts, {result.parts[0].name} to "
                                      f"{result.parts[-1].name})" if result.parts else ""))
    if result.exit_code == EXIT_ABORTED:  # diverged or stopped before --duration: the exit code's one line
        print(aborted_line("serve", result.metrics, where), file=sys.stderr)
    return result.exit_code


def _parts_lines(result) -> list[str]:
    """A served run in parts: its status and simulated time, whether every part met the
    criteria, one line per part, then the heading of the last part's summary."""
    outcomes = result.outcomes
    judged = [o["success"] for o in outcomes]
    success = False if False in judged else (None if None in judged else True)
    missed = [f"part-{o['number']:03d}" for o in outcomes if o["success"] is False]
    last = outcomes[-1]
    lines = [f"served run: status {last['status']}, {result.simulated_s:.2f} s simulated in {len(outcomes)} parts, "
             f"success {success}" + (f" (missed in {', '.join(missed)})" if missed else "")]
    lines += [f"  part-{o['number']:03d}: {o['start_s']:.2f}-{o['end_s']:.2f} s, status {o['status']}, success "
              f"{o['success']}" for o in outcomes]
    lines.append(f"the last part's summary (part-{last['number']:03d}, {last['start_s']:.2f}-{last['end_s']:.2f} s):")
    return lines


def play(args) -> int:
    from topo_nao.naoqi.play import play

    report = play(args.file, args.url, move_to_start=args.move_to_start, force=args.force,
                  tolerance=args.tolerance, restore_stiffness=args.restore_stiffness)
    print(f"{args.file}: played on {args.url}: {report.joints} joints, {report.duration_s:.2f} s; start gap "
          f"{report.start_gap_rad:.3f} rad ({report.start_gap_joint})"
          + (", moved to the start first" if report.moved_to_start else "")
          + f"; commanded angles at the end within {report.end_gap_rad:.2g} rad of the last keys")
    return 0


def dry_run(args) -> int:
    from topo_nao.naoqi.dry_run import dry_run

    say = (lambda *a, **k: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    result = dry_run(args.scenario, args.motions, args.out, args.interpolation, log=say,
                     progress=False if args.quiet else None)
    if not args.quiet:
        for line in result_lines(result.metrics):
            print(line)
        print(f"run directory: {result.out_dir}")
    return result.exit_code
