"""``topo-nao list``, ``validate`` and ``schema``: the commands about scenario and sweep
files, which run nothing.
"""

from __future__ import annotations

import shutil
import sys
import textwrap
from pathlib import Path

from topo_nao.app.commands.terminal import internal_error
from topo_nao.errors import EXIT_ABORTED, EXIT_INVALID, EXIT_SUCCESS, OutputError, ScenarioError, one_line


def list_builtins(args=None) -> int:
    """``topo-nao list``: the built-in scenarios and sweeps, one per line, name first."""
    from topo_nao.scenario.files import builtin_scenarios, builtin_sweeps
    from topo_nao.scenario.safe_yaml import parse_yaml_text

    def description(path: Path) -> str:
        """The first line of the file's top-level ``description``: only that entry is
        parsed (the whole file cost ~50 ms in the pure-Python YAML reader, 20 files a list)."""
        try:
            text = _top_level_entry(path.read_text(encoding="utf-8"), "description")
            if text is None:
                return ""
            return str(parse_yaml_text(text, str(path)).get("description", "")).strip().splitlines()[0]
        except (OSError, UnicodeDecodeError, ScenarioError, AttributeError, IndexError):
            return ""

    scenarios, sweeps = builtin_scenarios(), builtin_sweeps()
    width = max(map(len, [*scenarios, *sweeps]), default=0)  # the descriptions start in one column
    columns = shutil.get_terminal_size().columns if sys.stdout.isatty() else None
    for name, path in scenarios.items():  # one per line, name first (scripts read it)
        print(list_entry(name, description(path), width, columns))
    print("\nsweeps (topo-nao batch NAME):")
    for name, path in sweeps.items():
        print(list_entry(name, description(path), width, columns))
    return EXIT_SUCCESS


def list_entry(name: str, description: str, width: int, columns: int | None) -> str:
    """One entry of ``topo-nao list``: the name padded to ``width``, then the description; in
    a terminal ``columns`` wide, the description wrapped under itself (piped: one line)."""
    head = f"{name:<{width}}  "
    if columns is None or columns - len(head) < 20 or len(head) + len(description) <= columns:
        return head + description
    lines = textwrap.wrap(description, columns - len(head), break_on_hyphens=False) or [""]
    return head + ("\n" + " " * len(head)).join(lines)


def _top_level_entry(text: str, key: str) -> str | None:
    """The lines of a YAML mapping's top-level entry ``key:`` (its line and the indented
    or blank lines after it, up to the next top-level line), or None without one."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith(f"{key}:"):
            end = i + 1
            while end < len(lines) and (not lines[end].strip() or lines[end][0] in " \t"):
                end += 1
            return "\n".join(lines[i:end]) + "\n"
    return None


def _is_sweep(arg: str) -> bool:
    """Whether ``arg`` names a sweep: a built-in sweep, or a file that names a base scenario."""
    from topo_nao.files import is_file
    from topo_nao.scenario.files import builtin_sweeps, is_sweep_data, load_yaml

    if not is_file(Path(arg)):
        stem = Path(arg).name.removesuffix(".yaml")
        return Path(arg).parent == Path(".") and stem in builtin_sweeps()
    return is_sweep_data(load_yaml(Path(arg), arg))


PLACEMENT_NOT_CHECKED = "placement checked when the scene is built (validate --scene)"
"""What the ok line of ``validate`` without ``--scene`` says of the robots' placement."""


def _validate_sweep(arg: str, scene: bool) -> tuple[str, list[str]]:
    """The ok line of a valid sweep file (every run's scenario validated) and its warnings:
    each distinct timing warning of its runs once, with how many runs it applies to; with ``scene``, every run's scene built: a run whose robots start inside each other is
    one warning line (``batch`` records it as an invalid run, the sweep stays valid)."""
    from topo_nao.sweep import expand_sweep, load_sweep
    from topo_nao.sweep.expansion import warning_lines

    sweep = load_sweep(arg)
    timing: dict[str, list[int]] = {}
    runs = expand_sweep(sweep, warnings=timing)
    head = f"{arg}: ok (sweep {sweep.name}, base {sweep.base.name}, {len(runs)} run(s)"
    timing_lines = warning_lines(timing, len(runs))
    if not scene:
        return f"{head}; {PLACEMENT_NOT_CHECKED})", timing_lines
    from topo_nao.scenario import parse_scenario
    from topo_nao.sim.simulation import Simulation

    warnings, invalid = list(timing_lines), 0
    for run in runs:
        try:
            Simulation(parse_scenario(run.data, file=run.label))  # as the run's worker builds it
        except ScenarioError as exc:
            invalid += 1
            warnings.extend(f"{problem} (batch records this run as invalid)" for problem in exc.problems)
    placed = f"{len(runs) - invalid} of {len(runs)} placement(s) valid" if invalid else "every placement valid"
    return f"{head}; {placed})", warnings


def _validate_scenario(arg: str, scene: bool) -> tuple[str, list[str]]:
    """The ok line of a valid scenario and its timing warnings; with ``scene``, its scenes
    built (and its variants' and peers'): robots placed inside each other are an invalid file."""
    from topo_nao.scenario import load_scenario
    from topo_nao.observe.criteria import asks_something
    from topo_nao.scenario.timing import timing_warnings

    sc = load_scenario(arg)
    if scene:
        from topo_nao.sim.simulation import Simulation

        Simulation(sc)  # builds the scene: catches what only the model can tell (overlaps)
        for variant in sc.variants:
            Simulation(variant.scenario)
        for peer in sc.peers:  # each peer's scene as well (the line drives change no placement)
            Simulation(peer.scenario)
    judged = ("" if any(asks_something(k, v) for k, v in sc.success.items())
              else "; no success criteria: nothing judged, exit 1")
    extra = f", {len(sc.variants)} variant(s)" if sc.variants else ""
    placed = "; scene built, placement valid" if scene else f"; {PLACEMENT_NOT_CHECKED}"
    return (f"{arg}: ok ({sc.name}, {sc.mode}, {sc.duration:g} s, {len(sc.pairs)} pair(s){extra}{judged}{placed})",
            timing_warnings(sc))


def validate(args) -> int:
    """``topo-nao validate``: every field, name and reference of each file, without MuJoCo,
    mink or numba; with ``--scene`` also its scenes (the robots' placement)."""
    bad = broken = 0
    scene = getattr(args, "scene", False)
    for arg in args.scenarios:
        try:
            line, warnings = _validate_sweep(arg, scene) if _is_sweep(arg) else _validate_scenario(arg, scene)
        except ScenarioError as exc:
            bad += 1
            for problem in exc.problems:
                print(problem, file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - one file's internal error does not stop the others
            broken += 1
            internal_error(exc, prefix=f"{one_line(arg)}: ")
        else:
            print(one_line(line))
            for warning in warnings:
                print(one_line(f"{arg}: warning: {warning}"), file=sys.stderr)
    return EXIT_ABORTED if broken else (EXIT_INVALID if bad else EXIT_SUCCESS)


def schema(args) -> int:
    import json

    from topo_nao.app.outputs import make_dir
    from topo_nao.scenario.reference import json_schema

    text = json.dumps(json_schema("sweep" if args.sweep else "scenario"), indent=2, ensure_ascii=False) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return EXIT_SUCCESS
    from topo_nao.files import check_out_file

    check_out_file(args.out, "--out")  # a directory, a folder that refuses a file: exit 2, naming the file
    make_dir(args.out.parent)  # missing folders are made (as export --out); one that cannot be is exit 2
    try:
        args.out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OutputError(one_line(f"{args.out}: --out: cannot write: {exc.strerror or exc}")) from None
    print(args.out)
    return EXIT_SUCCESS
