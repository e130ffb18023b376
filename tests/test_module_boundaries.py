"""Architecture rules checked on the source (STYLE.md principles 1 and 4).

* The topology package (``topo_nao/topology/``) is pure maths: its modules import numpy, numba,
  the standard library modules they need and each other, down :data:`TOPOLOGY_ORDER`, nothing
  else (no mujoco, mink, rerun, no other topo_nao module).
* Only the recording package (``topo_nao/recording/``) may import rerun; every other module
  talks to a recorder interface. Inside it imports point one way, down :data:`RECORDING_ORDER`,
  and it uses Rerun's public API only (no ``rerun._*`` module or private SDK name); pyarrow only
  in ``columns.py``, whose tensor column the SDK cannot batch (checked against the SDK's own
  encoding in ``test_recording.py``).
  All files under ``topo_nao/`` are scanned, so new modules are covered.
* The sweep package (``topo_nao/sweep/``) sits on top: it may import scenario, simulation,
  outputs and the rest, but no module outside it imports it except the command line
  (``cli.py``). Inside it imports point one way, down :data:`SWEEP_ORDER`; the worker
  (run in a process of its own) imports no other sweep module.
* The bench package (``topo_nao/bench/``) sits on top too (:data:`TOP_PACKAGES`): it measures
  the core (topology, skeleton, tasks, controller, simulation, scenario, ...) and imports neither
  the sweep nor the command line; only ``cli.py`` imports it. Inside it imports point one way, down
  :data:`BENCH_ORDER`, and its ``__init__`` (``run_bench``) composes them.
* ``exit_codes.py`` and ``progress.py`` import nothing of topo_nao; ``errors.py`` and
  ``outputs.py`` import no topo_nao module but the exit codes and errors (everything may use them).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "topo_nao"
TOPOLOGY_ALLOWED = {"__future__", "numpy", "numba", "math", "dataclasses", "functools", "typing", "topo_nao"}
TOPOLOGY = PACKAGE / "topology"
TOPOLOGY_ORDER = ("numerics", "reference", "kernels", "matrices", "paths", "coordinates", "desired")
"""The topology package's modules, each importing only those before it (``__init__`` re-exports them)."""
RECORDING = PACKAGE / "recording"
RECORDING_ORDER = ("paths", "blueprint", "geometry", "columns", "recorder")
"""The recording package's modules, each importing only those before it (``__init__`` re-exports)."""
SWEEP = PACKAGE / "sweep"
SWEEP_ORDER = ("schema", "expansion", "backends", "report", "runner")
"""Sweep modules, each importing only those before it."""
SWEEP_USERS = {"cli.py"}
"""The modules outside the sweep package that may import it."""
BASE_MODULES = {"exit_codes.py": set(), "criteria.py": set(), "progress.py": set(), "errors.py": {"topo_nao.exit_codes"},
                "outputs.py": {"topo_nao.errors", "topo_nao.exit_codes"}}
"""Modules everything may import, and the topo_nao modules each may import itself."""


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module imported by ``path`` (anywhere in the file),
    including relative imports (reported as '.' + module) and literal
    ``importlib.import_module("x")`` / ``__import__("x")`` calls."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                names.add("." + (node.module or ""))
            elif node.module:
                names.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call):
            func = node.func
            called = (
                func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            )
            if (
                called in {"import_module", "__import__"}
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str)
            ):
                names.add(node.args[0].value.split(".")[0])
    return names


def topo_nao_imports(path: Path, package: str | None = None) -> set[str]:
    """Full names of the topo_nao modules ``path`` imports (anywhere in the file):
    ``from topo_nao.sweep.schema import x`` → ``topo_nao.sweep.schema``,
    ``from topo_nao import sweep`` → ``topo_nao.sweep``; relative imports resolved
    against ``package`` (default: the package ``path`` lies in)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    if package is None:
        package = ".".join(path.relative_to(PACKAGE.parent).parts[:-1])
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.split(".")[0] == "topo_nao")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != "topo_nao":
                continue
            names.add(module)
            # `from topo_nao import sweep`: the names may be submodules
            names.update(f"{module}.{a.name}" for a in node.names
                         if (PACKAGE.parent / module.replace(".", "/") / a.name).is_dir()
                         or (PACKAGE.parent / module.replace(".", "/") / f"{a.name}.py").is_file())
    return names


def package_modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", sorted(TOPOLOGY.glob("*.py")), ids=lambda p: p.name)
def test_topology_imports_only_numpy_numba_and_stdlib(path: Path):
    imports = imported_modules(path)
    assert imports <= TOPOLOGY_ALLOWED, (
        f"topology/{path.name} imports {sorted(imports - TOPOLOGY_ALLOWED)}; "
        f"allowed: {sorted(TOPOLOGY_ALLOWED)}"
    )
    outside = sorted(n for n in topo_nao_imports(path, package="topo_nao.topology")
                     if not n.startswith("topo_nao.topology."))
    assert not outside, f"topology/{path.name} imports {outside}; the topology package imports no other topo_nao module"


def test_topology_modules_import_one_way():
    assert {p.stem for p in TOPOLOGY.glob("*.py")} == {*TOPOLOGY_ORDER, "__init__"}, (
        "a new topology module: add it to TOPOLOGY_ORDER (where it sits) or to this test")
    for k, name in enumerate(TOPOLOGY_ORDER):
        used = {n.removeprefix("topo_nao.topology.")
                for n in topo_nao_imports(TOPOLOGY / f"{name}.py", package="topo_nao.topology")}
        later = sorted(used - set(TOPOLOGY_ORDER[:k]))
        assert not later, (f"topo_nao/topology/{name}.py imports {later}; a topology module imports only those "
                           f"before it in {TOPOLOGY_ORDER}")


def test_topology_package_keeps_its_import_surface():
    """Every name callers import from ``topo_nao.topology`` is still there after the split."""
    import topo_nao.topology as topology  # noqa: PLC0415

    missing = [name for name in topology.__all__ if not hasattr(topology, name)]
    assert not missing, missing
    assert {"gli", "writhe_matrix", "gli_matrix_and_gradient", "path_writhe_matrix_and_gradient",
            "topology_coordinates", "desired_writhe_matrix_info", "warm_up"} <= set(topology.__all__)
    assert callable(topology.gli) and callable(topology.writhe_matrix), "a submodule shadows a function"


@pytest.mark.parametrize("path", package_modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_only_recording_imports_rerun(path: Path):
    if RECORDING in path.parents:
        return
    assert "rerun" not in imported_modules(path), (
        f"{path.relative_to(PACKAGE.parent)} imports rerun; only "
        "topo_nao/recording/ may (use the recorder interface)"
    )


def test_import_scanner_sees_all_import_forms(tmp_path: Path):
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import rerun as rr\n"
        "from mujoco import MjModel\n"
        "from . import skeleton\n"
        "def f():\n"
        "    import mink.tasks\n"
        "    importlib.import_module('rerun.blueprint')\n",
        encoding="utf-8",
    )
    assert imported_modules(sample) == {"rerun", "mujoco", ".", "mink"}


def test_criteria_registry_is_plain_python():
    """criteria.py is read by both scenario.py (validation) and metrics.py (evaluation):
    it may import neither (nor any other topo_nao module), only the standard library."""
    imports = imported_modules(PACKAGE / "criteria.py")
    assert imports <= {"__future__", "math", "collections", "dataclasses", "typing"}, sorted(imports)


def _in_sweep(name: str) -> bool:
    return name == "topo_nao.sweep" or name.startswith("topo_nao.sweep.")


TOP_PACKAGES = {"sweep": SWEEP_USERS, "bench": {"cli.py"}}
"""Packages that sit on top of the rest, and the modules outside each that may import it."""


@pytest.mark.parametrize(("package", "path"), [(pkg, p) for pkg in TOP_PACKAGES for p in package_modules()
                                               if PACKAGE / pkg not in p.parents],
                         ids=lambda x: str(x.relative_to(PACKAGE)) if isinstance(x, Path) else x)
def test_only_the_command_line_imports_the_top_packages(package: str, path: Path):
    users = TOP_PACKAGES[package]
    used = sorted(n for n in topo_nao_imports(path) if n == f"topo_nao.{package}" or n.startswith(f"topo_nao.{package}."))
    if path.parent == PACKAGE and path.name in users:
        return
    assert not used, (f"{path.relative_to(PACKAGE.parent)} imports {used}; the {package} package sits on top "
                      f"(only {sorted(users)} may import it)")


def test_no_module_imports_the_old_batch_modules():
    for path in package_modules():
        old = sorted(n for n in topo_nao_imports(path) if n in ("topo_nao.batch", "topo_nao.batch_worker"))
        assert not old, f"{path.relative_to(PACKAGE.parent)} imports {old}; they are topo_nao.sweep now"


def test_sweep_modules_import_one_way():
    assert {p.stem for p in SWEEP.glob("*.py")} == {*SWEEP_ORDER, "worker", "__init__"}, (
        "a new sweep module: add it to SWEEP_ORDER (where it sits) or to this test")
    for k, name in enumerate(SWEEP_ORDER):
        used = {n.removeprefix("topo_nao.sweep.") for n in topo_nao_imports(SWEEP / f"{name}.py") if _in_sweep(n)}
        later = sorted(used - set(SWEEP_ORDER[:k]))
        assert not later, (f"topo_nao/sweep/{name}.py imports {later}; a sweep module imports only those "
                           f"before it in {SWEEP_ORDER}")
    used = sorted(n for n in topo_nao_imports(SWEEP / "worker.py") if _in_sweep(n))
    assert not used, f"topo_nao/sweep/worker.py imports {used}; the worker imports no other sweep module"


@pytest.mark.parametrize("name", sorted(BASE_MODULES))
def test_base_modules_import_only_the_base(name: str):
    used = topo_nao_imports(PACKAGE / name)
    assert used <= BASE_MODULES[name], (f"topo_nao/{name} imports {sorted(used - BASE_MODULES[name])}; "
                                        f"allowed: {sorted(BASE_MODULES[name]) or 'no topo_nao module'}")


def test_topo_nao_import_scanner_resolves_every_form(tmp_path: Path):
    sample = tmp_path / "sample.py"
    sample.write_text(
        "from topo_nao import sweep, outputs\n"
        "from . import report\n"
        "from .schema import Sweep\n"
        "from .. import errors\n"
        "def f():\n"
        "    import topo_nao.sweep.runner\n",
        encoding="utf-8",
    )
    found = topo_nao_imports(sample, package="topo_nao.sweep")
    assert found == {"topo_nao", "topo_nao.sweep", "topo_nao.outputs", "topo_nao.sweep.report",
                     "topo_nao.sweep.schema", "topo_nao.errors", "topo_nao.sweep.runner"}


SCENARIO = PACKAGE / "scenario"
SCENARIO_ORDER = ["schema", "reader", "robot_config", "pair_config", "motion", "comparison", "parse", "files"]
"""The scenario package's modules, each importing only those before it."""
SCENARIO_MAY_USE = {"topo_nao", "topo_nao.criteria", "topo_nao.errors", "topo_nao.outputs", "topo_nao.safe_yaml",
                    "topo_nao.skeleton", "topo_nao.robots", "topo_nao.exit_codes"}
"""What the scenario schema may build on: no simulation, controller, metrics or sweep."""


def test_scenario_package_imports_one_way_and_nothing_above_it():
    assert {p.stem for p in SCENARIO.glob("*.py")} == {*SCENARIO_ORDER, "__init__"}
    for k, name in enumerate(SCENARIO_ORDER):
        used = topo_nao_imports(SCENARIO / f"{name}.py", package="topo_nao.scenario")
        inner = {n.removeprefix("topo_nao.scenario.") for n in used if n.startswith("topo_nao.scenario.")}
        assert inner <= set(SCENARIO_ORDER[:k]), (name, sorted(inner - set(SCENARIO_ORDER[:k])))
        outer = {n for n in used if not n.startswith("topo_nao.scenario")}
        assert outer <= SCENARIO_MAY_USE, (name, sorted(outer - SCENARIO_MAY_USE))


BENCH = PACKAGE / "bench"
BENCH_ORDER = ("timing", "validity", "holding", "writhe", "frame", "mink_peer", "physics", "observers", "scaling",
               "solvers", "planners", "rrt", "report")
"""The bench package's modules, each importing only those before it (``__init__`` imports them all)."""


def _in_bench(name: str) -> bool:
    return name == "topo_nao.bench" or name.startswith("topo_nao.bench.")


def test_bench_modules_import_one_way_and_only_the_core():
    assert {p.stem for p in BENCH.glob("*.py")} == {*BENCH_ORDER, "__init__"}, (
        "a new bench module: add it to BENCH_ORDER (where it sits) or to this test")
    for k, name in enumerate(BENCH_ORDER):
        used = topo_nao_imports(BENCH / f"{name}.py", package="topo_nao.bench")
        inner = {n.removeprefix("topo_nao.bench.") for n in used if _in_bench(n) and n != "topo_nao.bench"}
        later = sorted(inner - set(BENCH_ORDER[:k]))
        assert not later, (f"topo_nao/bench/{name}.py imports {later}; a bench module imports only those "
                           f"before it in {BENCH_ORDER}")
        assert "topo_nao.bench" not in used, f"topo_nao/bench/{name}.py imports the package's __init__"
    for path in BENCH.glob("*.py"):
        above = sorted(n for n in topo_nao_imports(path, package="topo_nao.bench")
                       if _in_sweep(n) or n == "topo_nao.cli")
        assert not above, f"{path.relative_to(PACKAGE.parent)} imports {above}; the bench measures the core only"


def test_recording_modules_import_one_way_and_use_rerun_publicly():
    assert {p.stem for p in RECORDING.glob("*.py")} == {*RECORDING_ORDER, "__init__"}, (
        "a new recording module: add it to RECORDING_ORDER (where it sits) or to this test")
    for k, name in enumerate(RECORDING_ORDER):
        path = RECORDING / f"{name}.py"
        used = {n.removeprefix("topo_nao.recording.") for n in topo_nao_imports(path, package="topo_nao.recording")
                if n.startswith("topo_nao.recording.")}
        later = sorted(used - set(RECORDING_ORDER[:k]))
        assert not later, (f"topo_nao/recording/{name}.py imports {later}; a recording module imports only those "
                           f"before it in {RECORDING_ORDER}")
    for path in RECORDING.glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        modules = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        modules |= {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
        private = sorted(m for m in modules if m != "__future__" and any(p.startswith("_") for p in m.split(".")))
        assert not private, f"{path.relative_to(PACKAGE.parent)} imports private modules {private}"
        assert path.name == "columns.py" or "pyarrow" not in imported_modules(path), (
            f"{path.relative_to(PACKAGE.parent)} imports pyarrow: build columns with Rerun's public API")
        sdk_private = sorted({node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)
                              and isinstance(node.value, ast.Name) and node.value.id in ("rr", "rrb")
                              and node.attr.startswith("_")})
        assert not sdk_private, f"{path.relative_to(PACKAGE.parent)} uses private SDK names {sdk_private}"


def test_every_package_directory_is_installed():
    """pyproject.toml lists packages by hand: a new subpackage left out would be missing
    from a non-editable install (the tests, run from an editable one, would not notice)."""
    import tomllib  # noqa: PLC0415

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text(encoding="utf-8"))
                 ["tool"]["setuptools"]["packages"])
    on_disk = {".".join(p.parent.relative_to(PACKAGE.parent).parts) for p in PACKAGE.rglob("__init__.py")}
    assert on_disk <= listed, f"not in pyproject.toml's packages: {sorted(on_disk - listed)}"

OBSERVATION_MODULES = {
    "observation.py": {"topo_nao.topology"},
    "series.py": set(),
    "metrics.py": {"topo_nao", "topo_nao.criteria", "topo_nao.robots", "topo_nao.tasks", "topo_nao.topology"},
    "observer.py": {"topo_nao", "topo_nao.controller", "topo_nao.metrics", "topo_nao.observation", "topo_nao.robots",
                    "topo_nao.scenario", "topo_nao.schedules", "topo_nao.series", "topo_nao.tasks",
                    "topo_nao.topology"},
    "results.py": {"topo_nao", "topo_nao.errors", "topo_nao.metrics", "topo_nao.observer", "topo_nao.outputs",
                   "topo_nao.scenario", "topo_nao.series", "topo_nao.solver_build"},
}
"""Observation runs one way: simulation → observer → summary → results. Each of these
modules imports only the topo_nao modules listed (none imports the simulation, the run or
the peers that feed it); ``controller`` and ``schedules`` only for type names."""


@pytest.mark.parametrize("name", sorted(OBSERVATION_MODULES))
def test_observation_imports_one_way(name: str):
    used = topo_nao_imports(PACKAGE / name)
    assert used <= OBSERVATION_MODULES[name], (
        f"topo_nao/{name} imports {sorted(used - OBSERVATION_MODULES[name])}; observation runs one way "
        f"(allowed: {sorted(OBSERVATION_MODULES[name]) or 'no topo_nao module'})")
    assert not used & {"topo_nao.simulation", "topo_nao.run", "topo_nao.peers"}


def test_no_module_calls_private_simulation_methods():
    """Bench, peers, run and the rest drive a Simulation through its public API (step,
    advance, observer, results, ...), never its private methods."""
    import re

    private = re.compile(r"\b\w*sim\w*\._(?!_)\w+")
    for path in [*package_modules(), *sorted((PACKAGE.parent / "tests").glob("*.py"))]:
        if path.name == "simulation.py":
            continue
        found = private.findall(path.read_text(encoding="utf-8"))
        assert not found, f"{path.relative_to(PACKAGE.parent)} calls {sorted(set(found))}"


TASKS = PACKAGE / "tasks"
TASKS_ORDER = ("rows", "joints", "frames", "writhe", "balance", "distance")
"""The tasks package's modules (QP building blocks), each importing only those before it."""
TASKS_MAY_USE = {"topo_nao", "topo_nao.topology", "topo_nao.skeleton", "topo_nao.compiled_mujoco", "topo_nao.errors"}
"""What the building blocks stand on: no controller, solver, simulation or scenario."""
CORE_LAYERS = {
    "compiled_mujoco.py": {"topo_nao.errors"},
    "qp_solve.py": {"topo_nao.errors"},
    "skeleton.py": {"topo_nao.compiled_mujoco", "topo_nao.errors"},
}
"""Core modules below the controller and the topo_nao modules each may import."""


def test_tasks_package_imports_one_way_and_nothing_above_it():
    assert {p.stem for p in TASKS.glob("*.py")} == {*TASKS_ORDER, "__init__"}, (
        "a new tasks module: add it to TASKS_ORDER (where it sits) or to this test")
    for k, name in enumerate(TASKS_ORDER):
        used = topo_nao_imports(TASKS / f"{name}.py", package="topo_nao.tasks")
        inner = {n.removeprefix("topo_nao.tasks.") for n in used if n.startswith("topo_nao.tasks.")}
        assert inner <= set(TASKS_ORDER[:k]), (f"topo_nao/tasks/{name}.py imports {sorted(inner - set(TASKS_ORDER[:k]))}; "
                                               f"a tasks module imports only those before it in {TASKS_ORDER}")
        outer = {n for n in used if not n.startswith("topo_nao.tasks")}
        assert outer <= TASKS_MAY_USE, (f"topo_nao/tasks/{name}.py imports {sorted(outer - TASKS_MAY_USE)}; "
                                        f"allowed: {sorted(TASKS_MAY_USE)}")


@pytest.mark.parametrize("name", sorted(CORE_LAYERS))
def test_core_layers_import_only_below_them(name: str):
    used = topo_nao_imports(PACKAGE / name)
    assert used <= CORE_LAYERS[name], (f"topo_nao/{name} imports {sorted(used - CORE_LAYERS[name])}; "
                                       f"allowed: {sorted(CORE_LAYERS[name])}")


def test_controller_sits_below_the_simulation():
    used = topo_nao_imports(PACKAGE / "controller.py")
    above = sorted(n for n in used if n in {"topo_nao.simulation", "topo_nao.metrics", "topo_nao.recording",
                                            "topo_nao.run"} or _in_sweep(n) or _in_bench(n))
    assert not above, f"topo_nao/controller.py imports {above}; the simulation uses the controller, not back"
