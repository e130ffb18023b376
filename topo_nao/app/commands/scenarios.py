"""``topo-nao list``, ``validate`` and ``schema``: the commands about scenario and sweep
files, which run nothing.
"""

from __future__ import annotations

import sys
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

    for name, path in builtin_scenarios().items():  # one per line, name first (scripts read it)
        print(f"{name:<16} {description(path)}")
    print("\nsweeps (topo-nao batch NAME):")
    for name, path in builtin_sweeps().items():
        print(f"{name:<16} {description(path)}")
    return EXIT_SUCCESS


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


def validate(args) -> int:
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
    if args.out.is_dir():
        raise OutputError(one_line(f"{args.out}: --out: is a directory; name a file"))
    make_dir(args.out.parent)  # missing folders are made (as export --out); one that cannot be is exit 2
    try:
        args.out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OutputError(one_line(f"{args.out}: --out: cannot write: {exc.strerror or exc}")) from None
    print(args.out)
    return EXIT_SUCCESS
