"""Scenario and sweep files: the built-ins, resolving a name or path, loading and
validating a scenario, telling a scenario from a sweep.

Listing the built-ins reads neither pydantic nor the robot models: the validation modules
are imported when a file is validated."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from topo_nao.scenario.safe_yaml import load_yaml  # one reader of YAML files: UTF-8, size, depth, aliases, duplicate keys
from topo_nao.errors import ScenarioError, did_you_mean
from topo_nao.files import is_file, not_a_file, shown_path


def scenario_dir() -> Path:
    """The built-in scenarios and sweeps: the installed copy first, else the repository's."""
    here = Path(__file__).resolve().parents[1]  # topo_nao/
    for candidate in (here / "scenarios", here.parent / "scenarios"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("built-in scenarios not found next to the package")


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario name → file."""
    return {p.stem: p for p in sorted(scenario_dir().glob("*.yaml")) if not p.stem.startswith("sweep")}


def builtin_sweeps() -> dict[str, Path]:
    """Built-in sweep name → file (their names start with ``sweep``)."""
    return {p.stem: p for p in sorted(scenario_dir().glob("sweep*.yaml"))}


def _builtin(arg: str, builtins: dict[str, Path]) -> Path | None:
    path = Path(arg)
    stem = path.name[:-5] if path.name.endswith(".yaml") else path.name
    return builtins.get(stem) if path.parent == Path(".") else None


def builtin_scenario_path(arg: str) -> Path | None:
    """The built-in scenario ``arg`` names (``holding``, ``holding.yaml``), or None."""
    return _builtin(arg, builtin_scenarios())


def resolve_scenario_path(arg: str) -> Path:
    """An existing path as given, else the built-in of that name (``holding``, ``holding.yaml``).

    Raises:
        ScenarioError: neither exists (a built-in sweep's name says so; a directory is named
            as one); lists the built-in names.
    """
    path = Path(arg)
    if is_file(path):
        return path
    builtin = _builtin(arg, builtin_scenarios())
    if builtin is not None:
        return builtin
    if not_a_file(path, "scenario file") != "missing":
        raise ScenarioError([f"{shown_path(arg)}: {not_a_file(path, 'scenario file')}"])
    if _builtin(arg, builtin_sweeps()) is not None:
        raise ScenarioError([f"{shown_path(arg)}: a built-in sweep, not a scenario; run it with topo-nao batch "
                             f"{shown_path(arg)}"])
    stem = path.name.removesuffix(".yaml")
    guess = did_you_mean(stem, builtin_scenarios()) if path.parent == Path(".") else ""
    raise ScenarioError([f"{shown_path(arg)}: no such file, and not a built-in scenario; built-ins: "
                         f"{', '.join(builtin_scenarios())}{guess}"])


def shown_name(arg: str | Path, path: Path) -> str:
    """How problem lines name a file: the path as the user gave it, or a built-in's file name."""
    return path.name if not is_file(Path(arg)) else str(arg)


def is_sweep_data(data: Any) -> bool:
    """Whether a file's content is a sweep (it names a ``base`` scenario and no robots)."""
    return isinstance(data, Mapping) and "base" in data and "robots" not in data


def load_scenario(arg: str | Path, overrides: Mapping[str, Any] | None = None):
    """Load and validate a scenario file (a path, or a built-in name).

    Args:
        arg: path or built-in name.
        overrides: as a sweep's ``overrides``: a top-level key replaces the file's entry
            (``{"duration": 2.0}``, the command line's flags), a field path sets that field
            alone (``{"robots.b.x": 0.2, "pairs[0].weight": 2.0}``).

    Raises:
        ScenarioError: the file is missing or invalid (or a sweep), or an override's path
            runs through a list index the file does not have.
    """
    from topo_nao.scenario.parse import parse_scenario

    data, label, path = scenario_data(arg, overrides)
    return parse_scenario(data, file=label, source=path.resolve())


def scenario_data(arg: str | Path, overrides: Mapping[str, Any] | None = None) -> tuple[Any, str, Path]:
    """A scenario file's raw content with ``overrides`` set (:func:`load_scenario`), not yet
    validated; with the label its problem lines start with and the file's path. What
    ``run --mode kinematic`` reads before the one validation (``app.commands.runs``).

    Raises:
        ScenarioError: the file is missing, not YAML, a sweep, or an override's path runs
            through a list index the file does not have.
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise TypeError(f"overrides: expected a mapping of field paths to values ({{'duration': 2.0}}), got "
                        f"{type(overrides).__name__}")
    path = resolve_scenario_path(str(arg))
    label = shown_name(arg, path)
    data = load_yaml(path, label)
    if is_sweep_data(data):
        raise ScenarioError([f"{label}: a sweep (it names a base scenario), not a scenario; run it with "
                             f"topo-nao batch {shown_path(arg)}"])
    if overrides and isinstance(data, dict):
        data = _with_overrides(data, overrides, label)
    return data, label, path


def check_robot_paths(data: Mapping, paths, label: str, where: str = "") -> None:
    """Refuse a field path into a robot the scenario's data does not have (``robots.c.x``):
    setting it would add a robot, reported as too many robots or a robot without a model.
    ``where`` prefixes the path in the message (``ranges.``: the Gymnasium environment's).

    Raises:
        ScenarioError: ``"<label>: <where><path>: no robot 'c' in <label> (robots: a, b); ..."``.
    """
    from topo_nao.scenario.reader import parse_field_path

    robots = data.get("robots") if isinstance(data.get("robots"), Mapping) else {}
    for key in paths:
        tokens = parse_field_path(key)
        if tokens and len(tokens) > 2 and tokens[0] == "robots" and tokens[1] not in robots:
            raise ScenarioError([f"{label}: {where}{key}: no robot {tokens[1]!r} in {label} (robots: "
                                 f"{', '.join(map(str, robots)) or 'none'}); a field path sets a field of a robot the "
                                 "file has"])


def _with_overrides(data: dict, overrides: Mapping[str, Any], label: str) -> dict:
    """A copy of a scenario's raw data with each override set (:func:`load_scenario`)."""
    from topo_nao.scenario.reader import FieldPathError, with_fields

    check_robot_paths(data, overrides, label)
    try:
        return with_fields(data, overrides.items())
    except FieldPathError as exc:
        raise ScenarioError([f"{label}: {exc.path or repr(exc.path)}: " + (exc.reason or f"no such field in {label} to override (a list "
                                                         "index past the list's end, or a name where a list takes "
                                                         "an index)")]) from None
