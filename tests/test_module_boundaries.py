"""Architecture rules checked on the source: the packages by role and the one way their
imports point (docs/design.md "Layout").

* The top level holds the public API (``__init__.py``), the errors and exit codes
  (``errors.py``), the file helpers every package uses (``files.py``) and the numba
  decorator of every compiled kernel (``compiled.py``); everything else lives in a package
  named by its role.
* The packages stand on floors, :data:`FLOORS`, and a module imports (at run time) only
  modules of its own package or of a lower floor: maths (``topology``) at the bottom, then
  the robots, the controller, the observers, the scenario (which validates against all of
  them), the loop (``sim``), the ways out (``recording``, ``export``; ``video`` above them), the
  application (``app``), the sweep, the bench and NAOqi serving (``naoqi``), and the command line
  (``app/cli.py`` and its commands, ``app/commands/``) on top. Names
  used only in annotations may come from anywhere under ``if TYPE_CHECKING:`` (they never
  run). No module is part of an import circle.
* The topology package is pure maths: numpy, numba (through ``topo_nao.compiled``) and the
  standard library only.
* Only the recording package imports rerun, through its public API; pyarrow only in
  ``columns.py``, whose tensor column the SDK cannot batch (checked against the SDK's own
  encoding in ``tests/recording``).
* Inside a package, imports point one way down its ``*_ORDER`` (topology, robots,
  control.tasks, observe, scenario, recording, sweep, bench); the sweep's worker (run in a
  process of its own) imports no other sweep module; only the command line imports the
  sweep and the bench.
"""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "topo_nao"
TOP_LEVEL = {"__init__.py", "errors.py", "files.py", "compiled.py"}
"""The modules directly under topo_nao/ (issue #22: ``__init__.py`` and at most five others)."""

FLOORS = (
    ("errors",),
    ("files",),
    ("topology",),
    ("robots",),
    ("control",),
    ("observe",),
    ("scenario",),
    ("sim",),
    ("recording", "export"),
    ("video",),
    ("app", "envs"),
    ("sweep", "bench", "naoqi"),
    ("app.cli",),
)
"""Rooms from the ground up: a module may import its own room and the rooms of lower floors
(``app.cli`` is the command line, the rest of ``app`` stands below the sweep and the bench,
which run scenarios through it; ``video`` renders run directories read back through the
export formats, below the figures and the Gymnasium environments that draw through it)."""

TOPOLOGY_ALLOWED = {"__future__", "numpy", "numba", "math", "dataclasses", "functools", "typing", "topo_nao"}
TOPOLOGY = PACKAGE / "topology"
TOPOLOGY_ORDER = ("numerics", "reference", "kernels", "matrices", "paths", "coordinates", "desired")
"""The topology package's modules, each importing only those before it (``__init__`` re-exports them)."""
ROBOTS = PACKAGE / "robots"
ROBOTS_ORDER = ("native", "index", "catalog", "nao_limits", "trees", "skeleton", "scene")
"""The robots package's modules, each importing only those before it."""
RECORDING = PACKAGE / "recording"
RECORDING_ORDER = ("paths", "blueprint", "geometry", "columns", "recorder")
"""The recording package's modules, each importing only those before it (``__init__`` re-exports)."""
SWEEP = PACKAGE / "sweep"
SWEEP_ORDER = ("schema", "expansion", "outcomes", "local_backend", "ray_backend", "report", "runner")
"""Sweep modules, each importing only those before it."""
OBSERVE = PACKAGE / "observe"
OBSERVE_ORDER = ("criteria", "records", "series", "contact", "penetration", "neck", "meters", "summary", "history", "observer",
                 "results")
"""Observation runs one way: meters → record → observer → summary → results."""
COMPILED = "topo_nao.compiled"
"""``numba.njit`` as every kernel takes it (no cfunc wrapper): a part of numba, not a room."""
BASE_MODULES = {"errors.py": set(), "compiled.py": set(), "files.py": {"topo_nao.errors"}, "app/progress.py": set(),
                "observe/criteria.py": set()}
"""Modules everything may import, and the topo_nao modules each may import itself."""


def parsed(path: Path) -> ast.AST:
    """The syntax tree of a source file, parsed once per version of it (many rules read each file)."""
    stat = path.stat()
    return _parse(path, stat.st_mtime_ns, stat.st_size)


@functools.cache
def _parse(path: Path, _mtime_ns: int, _size: int) -> ast.AST:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def runtime_imports(tree: ast.AST) -> list[ast.stmt]:
    """The import statements of a module that run: every one outside ``if TYPE_CHECKING:``
    blocks (function-level imports run when the function does)."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for child in node.body for n in ast.walk(child))
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) and id(n) not in skipped]


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module imported by ``path`` (anywhere in the file),
    including relative imports (reported as '.' + module) and literal
    ``importlib.import_module("x")`` / ``__import__("x")`` calls."""
    tree = parsed(path)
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


def topo_nao_imports(path: Path, package: str | None = None, runtime_only: bool = False) -> set[str]:
    """Full names of the topo_nao modules ``path`` imports (anywhere in the file):
    ``from topo_nao.sweep.schema import x`` → ``topo_nao.sweep.schema``,
    ``from topo_nao import sweep`` → ``topo_nao.sweep``; relative imports resolved
    against ``package`` (default: the package ``path`` lies in). ``runtime_only``: leave
    out the imports under ``if TYPE_CHECKING:``. ``topo_nao.compiled``, the package's numba
    decorator (:data:`COMPILED`), counts as numba: every room may use it, as it may numba."""
    tree = parsed(path)
    if package is None:
        package = ".".join(path.relative_to(PACKAGE.parent).parts[:-1])
    nodes = runtime_imports(tree) if runtime_only else [n for n in ast.walk(tree)
                                                         if isinstance(n, (ast.Import, ast.ImportFrom))]
    names: set[str] = set()
    for node in nodes:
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
    return names - {COMPILED}


def package_modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def room(module: str) -> str | None:
    """The room of a topo_nao module name (``topo_nao.control.qp`` → ``control``,
    ``topo_nao.app.cli`` and ``topo_nao.app.commands.*`` → ``app.cli``, ``topo_nao.errors`` →
    ``errors``); None for the package root (the public API, which every module may import)."""
    parts = module.split(".")[1:]
    if not parts:
        return None
    if parts[:2] in (["app", "cli"], ["app", "commands"]):
        return "app.cli"
    return parts[0]


def floor_of(name: str) -> int:
    return next(k for k, rooms in enumerate(FLOORS) if name in rooms)


def test_top_level_holds_only_the_api_the_errors_the_file_helpers_and_the_decorator():
    modules = {p.name for p in PACKAGE.glob("*.py")}
    assert modules == TOP_LEVEL, f"topo_nao/ holds {sorted(modules - TOP_LEVEL)}: put them in the package of their role"
    assert len(TOP_LEVEL - {"__init__.py"}) <= 5
    packages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert packages == {r for rooms in FLOORS for r in rooms if "." not in r and r not in ("errors", "files")}, (
        f"packages {sorted(packages)}: add a new one to FLOORS, where it stands")


@pytest.mark.parametrize("path", package_modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_the_floors(path: Path):
    own = room(module_name(path))
    if own is None or module_name(path) == COMPILED:  # the lazy public API; numba's decorator
        return
    floor = floor_of(own)
    for name in sorted(topo_nao_imports(path, runtime_only=True)):
        other = room(name)
        if other is None or other == own or (own == "app.cli" and other == "app"):
            continue
        assert floor_of(other) < floor, (
            f"{path.relative_to(ROOT)} imports {name}: {other} stands on floor {floor_of(other)}, {own} on "
            f"{floor}; imports point down {FLOORS} (a name used only in annotations: under TYPE_CHECKING)")


def test_no_import_circle():
    graph: dict[str, set[str]] = {}
    files = {module_name(p): p for p in package_modules()}
    for name, path in files.items():
        used = {m for m in topo_nao_imports(path, runtime_only=True) if m in files and m != name}
        graph[name] = {m for m in used if m != "topo_nao"}  # the root's lazy API imports nothing on use
    visiting, done, circles = set(), set(), []

    def visit(node: str, trail: list[str]) -> None:
        visiting.add(node)
        for nxt in sorted(graph[node]):
            if nxt in visiting:
                circles.append(trail[trail.index(nxt):] + [nxt] if nxt in trail else [node, nxt])
            elif nxt not in done:
                visit(nxt, trail + [nxt])
        visiting.discard(node)
        done.add(node)

    for node in sorted(graph):
        if node not in done:
            visit(node, [node])
    assert not circles, f"import circles: {circles}"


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


def _one_way(directory: Path, package: str, order: tuple[str, ...]) -> None:
    assert {p.stem for p in directory.glob("*.py")} == {*order, "__init__"}, (
        f"a new {package} module: add it to its order (where it sits) or to this test")
    for k, name in enumerate(order):
        used = {n.removeprefix(f"{package}.")
                for n in topo_nao_imports(directory / f"{name}.py", package=package, runtime_only=True)
                if n.startswith(f"{package}.")}
        later = sorted(used - set(order[:k]))
        assert not later, (f"{directory.relative_to(ROOT)}/{name}.py imports {later}; a module of {package} "
                           f"imports only those before it in {order}")


def test_topology_modules_import_one_way():
    _one_way(TOPOLOGY, "topo_nao.topology", TOPOLOGY_ORDER)


def test_robots_modules_import_one_way():
    _one_way(ROBOTS, "topo_nao.robots", ROBOTS_ORDER)


def test_observe_modules_import_one_way():
    _one_way(OBSERVE, "topo_nao.observe", OBSERVE_ORDER)
    for name in OBSERVE_ORDER:  # none imports the simulation, the run or the peers that feed it
        used = topo_nao_imports(OBSERVE / f"{name}.py", runtime_only=True)
        assert not {n for n in used if room(n) in ("sim", "app", "app.cli")}, (name, sorted(used))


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
    """observe/criteria.py is read by both the scenario (validation) and the results
    (evaluation): it imports neither (nor any other topo_nao module), only the standard library."""
    imports = imported_modules(OBSERVE / "criteria.py")
    assert imports <= {"__future__", "math", "collections", "dataclasses", "typing"}, sorted(imports)


def _in_sweep(name: str) -> bool:
    return name == "topo_nao.sweep" or name.startswith("topo_nao.sweep.")


TOP_PACKAGES = {"sweep": {"app/commands/scenarios.py", "app/commands/runs.py"}, "bench": {"app/commands/bench.py"}}
"""Packages that sit on top of the rest, and the modules outside each that may import it."""


@pytest.mark.parametrize(("package", "path"), [(pkg, p) for pkg in TOP_PACKAGES for p in package_modules()
                                               if PACKAGE / pkg not in p.parents],
                         ids=lambda x: str(x.relative_to(PACKAGE)) if isinstance(x, Path) else x)
def test_only_the_command_line_imports_the_top_packages(package: str, path: Path):
    users = TOP_PACKAGES[package]
    used = sorted(n for n in topo_nao_imports(path) if n == f"topo_nao.{package}" or n.startswith(f"topo_nao.{package}."))
    if str(path.relative_to(PACKAGE)) in users:
        return
    assert not used, (f"{path.relative_to(PACKAGE.parent)} imports {used}; the {package} package sits on top "
                      f"(only {sorted(users)} may import it)")


OLD_MODULES = {"topo_nao.batch", "topo_nao.batch_worker", "topo_nao.simulation", "topo_nao.controller",
               "topo_nao.scene", "topo_nao.robots.robots", "topo_nao.skeleton", "topo_nao.compiled_mujoco",
               "topo_nao.nao_limits", "topo_nao.qp_solve", "topo_nao.solver_build", "topo_nao.head_limit",
               "topo_nao.tasks", "topo_nao.schedules", "topo_nao.observer", "topo_nao.observation",
               "topo_nao.metrics", "topo_nao.series", "topo_nao.results", "topo_nao.criteria", "topo_nao.contact",
               "topo_nao.cli", "topo_nao.run", "topo_nao.peers", "topo_nao.outputs", "topo_nao.progress",
               "topo_nao.figures", "topo_nao.trajectory", "topo_nao.safe_yaml", "topo_nao.exit_codes",
               "topo_nao.sweep.backends", "topo_nao.scenario.fields"}
"""Module names that no longer exist (the sweep's old modules, and the flat modules that
moved into the packages of issue #22)."""


@pytest.mark.parametrize("path", [*package_modules(), *sorted((ROOT / "tests").rglob("*.py")),
                                  *sorted((ROOT / "examples").glob("*.py")), *sorted((ROOT / "docs").glob("*.py"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_an_old_module(path: Path):
    used = topo_nao_imports(path, package="tests" if PACKAGE not in path.parents else None)
    old = sorted(n for n in used if n in OLD_MODULES or any(n.startswith(o + ".") for o in OLD_MODULES))
    if path.name == "test_module_boundaries.py":
        return
    assert not old, f"{path.relative_to(ROOT)} imports {old}; they moved (issue #22)"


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
        "from topo_nao import sweep, files\n"
        "from . import report\n"
        "from .schema import Sweep\n"
        "from .. import errors\n"
        "def f():\n"
        "    import topo_nao.sweep.runner\n"
        "if TYPE_CHECKING:\n"
        "    from topo_nao.app.run import RunResult\n",
        encoding="utf-8",
    )
    found = topo_nao_imports(sample, package="topo_nao.sweep")
    assert found == {"topo_nao", "topo_nao.sweep", "topo_nao.files", "topo_nao.sweep.report",
                     "topo_nao.sweep.schema", "topo_nao.errors", "topo_nao.sweep.runner", "topo_nao.app.run"}
    assert topo_nao_imports(sample, package="topo_nao.sweep", runtime_only=True) == found - {"topo_nao.app.run"}


SCENARIO = PACKAGE / "scenario"
SCENARIO_ORDER = ["safe_yaml", "schema.fields", "reader", "schema.bounds", "schema.robots", "schema.pairs",
                  "schema.scenario_file", "schema.sweep_file", "assembled", "robot_config", "pair_config", "motion",
                  "comparison", "steps", "approach", "timing", "parse", "files", "reference"]
"""The scenario package's modules (``schema.x``: ``scenario/schema/x.py``), each importing only those before it
(``schema/__init__.py`` imports nothing; ``reader`` needs only the field types, and a RobotConfig built in code
words its problems with it)."""
SCENARIO_MAY_USE = {"topo_nao", "topo_nao.observe.criteria", "topo_nao.errors", "topo_nao.files",
                    "topo_nao.robots.trees", "topo_nao.robots.catalog", "topo_nao.robots.nao_limits"}
"""What the scenario schema may build on: no simulation, controller, meters or sweep."""


def test_scenario_package_imports_one_way_and_nothing_above_it():
    found = {".".join(p.relative_to(SCENARIO).with_suffix("").parts) for p in SCENARIO.rglob("*.py")}
    assert found == {*SCENARIO_ORDER, "__init__", "schema.__init__"}, sorted(found)
    assert not topo_nao_imports(SCENARIO / "schema" / "__init__.py")
    for k, name in enumerate(SCENARIO_ORDER):
        path = SCENARIO.joinpath(*name.split(".")).with_suffix(".py")
        used = topo_nao_imports(path, package=".".join(["topo_nao.scenario", *name.split(".")[:-1]]))
        inner = {n.removeprefix("topo_nao.scenario.") for n in used if n.startswith("topo_nao.scenario.")}
        assert inner <= set(SCENARIO_ORDER[:k]), (name, sorted(inner - set(SCENARIO_ORDER[:k])))
        outer = {n for n in used if not n.startswith("topo_nao.scenario")}
        assert outer <= SCENARIO_MAY_USE, (name, sorted(outer - SCENARIO_MAY_USE))


BENCH = PACKAGE / "bench"
BENCH_ORDER = ("timing", "validity", "holding", "writhe", "frame", "mink_peer", "physics", "observers", "env", "scaling",
               "solvers", "planners", "rrt", "startup", "sweeps", "report")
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
                       if _in_sweep(n) or room(n) == "app.cli")
        assert not above, f"{path.relative_to(PACKAGE.parent)} imports {above}; the bench measures the core only"


def test_recording_modules_import_one_way_and_use_rerun_publicly():
    _one_way(RECORDING, "topo_nao.recording", RECORDING_ORDER)
    for path in RECORDING.glob("*.py"):
        tree = parsed(path)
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


def test_no_module_calls_private_simulation_methods():
    """Bench, peers, run and the rest drive a Simulation through its public API (step,
    advance, observer, results, ...), never its private methods."""
    private = re.compile(r"\b\w*sim\w*\._(?!_)\w+")
    for path in [*package_modules(), *sorted((ROOT / "tests").rglob("*.py"))]:
        if path == PACKAGE / "sim" / "simulation.py":
            continue
        found = private.findall(path.read_text(encoding="utf-8"))
        assert not found, f"{path.relative_to(ROOT)} calls {sorted(set(found))}"


TASKS = PACKAGE / "control" / "tasks"
TASKS_ORDER = ("rows", "joints", "frames", "tree_writhe", "writhe", "balance", "distance", "contact_approach")
"""The tasks package's modules (QP building blocks), each importing only those before it."""
TASKS_MAY_USE = {"topo_nao", "topo_nao.topology", "topo_nao.robots.skeleton", "topo_nao.robots.native", "topo_nao.robots.index",
                 "topo_nao.robots",
                 "topo_nao.errors"}
"""What the building blocks stand on: no controller, solver, simulation or scenario."""
CORE_LAYERS = {
    "robots/native.py": {"topo_nao.errors"},
    "control/qp.py": {"topo_nao.errors"},
    "robots/skeleton.py": {"topo_nao.robots", "topo_nao.robots.index", "topo_nao.robots.native", "topo_nao.robots.trees",
                           "topo_nao.errors"},
    "robots/trees.py": {"topo_nao.errors"},
}
"""Core modules below the controller and the topo_nao modules each may import."""


def test_tasks_package_imports_one_way_and_nothing_above_it():
    assert {p.stem for p in TASKS.glob("*.py")} == {*TASKS_ORDER, "__init__"}, (
        "a new tasks module: add it to TASKS_ORDER (where it sits) or to this test")
    for k, name in enumerate(TASKS_ORDER):
        used = topo_nao_imports(TASKS / f"{name}.py", package="topo_nao.control.tasks")
        inner = {n.removeprefix("topo_nao.control.tasks.") for n in used if n.startswith("topo_nao.control.tasks.")}
        assert inner <= set(TASKS_ORDER[:k]), (f"topo_nao/control/tasks/{name}.py imports "
                                               f"{sorted(inner - set(TASKS_ORDER[:k]))}; a tasks module imports "
                                               f"only those before it in {TASKS_ORDER}")
        outer = {n for n in used if not n.startswith("topo_nao.control.tasks")}
        assert outer <= TASKS_MAY_USE, (f"topo_nao/control/tasks/{name}.py imports {sorted(outer - TASKS_MAY_USE)}; "
                                        f"allowed: {sorted(TASKS_MAY_USE)}")


@pytest.mark.parametrize("name", sorted(CORE_LAYERS))
def test_core_layers_import_only_below_them(name: str):
    used = topo_nao_imports(PACKAGE / name)
    assert used <= CORE_LAYERS[name], (f"topo_nao/{name} imports {sorted(used - CORE_LAYERS[name])}; "
                                       f"allowed: {sorted(CORE_LAYERS[name])}")


def test_controller_sits_below_the_simulation():
    used = topo_nao_imports(PACKAGE / "control" / "controller.py")
    above = sorted(n for n in used if room(n) in ("sim", "observe", "recording", "app", "app.cli", "sweep", "bench"))
    assert not above, f"topo_nao/control/controller.py imports {above}; the simulation uses the controller, not back"


def test_test_folders_mirror_the_packages():
    """tests/ has a folder per package it tests (and ``experiments`` for the paper's
    experiments run end to end); its top level holds only the tests of the API, the
    examples, the docs and these architecture rules (and the helpers several folders share)."""
    folders = {d.name for d in (ROOT / "tests").iterdir() if d.is_dir() and d.name != "__pycache__"}
    packages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert folders <= packages | {"experiments"}, sorted(folders - packages)
    top = {p.name for p in (ROOT / "tests").glob("test_*.py")}
    assert top == {"test_api.py", "test_docs.py", "test_examples.py", "test_module_boundaries.py"}, sorted(top)


PRIVATE_USERS = {"mink": {"control/tasks/frames.py"}, "mujoco": {"robots/native.py"}}
"""The one module that may use private names of each library (a measured speed needs them;
each pins the versions it was checked on in its test)."""


def _private_names_of(library: str) -> set[str]:
    """Private (single-underscore) names the library defines: on its modules and classes
    (mink, every module; MuJoCo, its top module and the classes there, with their
    attributes as dir() lists them: ``MjModel._address`` and the like)."""
    import importlib  # noqa: PLC0415
    import pkgutil  # noqa: PLC0415

    top = importlib.import_module(library)
    modules = [top]
    if library == "mink":
        modules += [importlib.import_module(i.name) for i in pkgutil.walk_packages(top.__path__, "mink.")]
    names = set()
    for module in modules:
        for name, value in vars(module).items():
            if name.startswith("_") and not name.startswith("__"):
                names.add(name)
            if isinstance(value, type) and getattr(value, "__module__", "").startswith(library):
                names.update(n for n in dir(value) if n.startswith("_") and not n.startswith("__"))
        source = getattr(module, "__file__", None)
        if source and source.endswith(".py"):  # instance attributes: self._x = ... in the library's code
            tree = parsed(Path(source))
            names.update(n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr.startswith("_")
                         and not n.attr.startswith("__") and isinstance(n.ctx, ast.Store))
    import collections  # noqa: PLC0415

    return names - set(dir(collections.namedtuple("Public", "x")))  # _asdict, _fields, ...: NamedTuple's public API


@pytest.mark.parametrize("library", sorted(PRIVATE_USERS))
def test_private_names_of_a_library_in_one_module(library: str):
    private = _private_names_of(library)
    assert library != "mujoco" or "_address" in private
    users = set()
    for path in package_modules():
        tree = parsed(path)
        used = {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute) and node.attr in private
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))}
        used |= {a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
                 and node.module.split(".")[0] == library for a in node.names if a.name.startswith("_")}
        if used:
            users.add(str(path.relative_to(PACKAGE)))
    assert users <= PRIVATE_USERS[library], (f"private {library} names used in {sorted(users - PRIVATE_USERS[library])}; "
                                             f"only {sorted(PRIVATE_USERS[library])} may")


NAOQI = PACKAGE / "naoqi"
NAOQI_ORDER = ("names", "endpoints", "arguments", "interpolation", "motion", "hub", "drives", "dry_run", "services", "server", "play")
"""The naoqi package's modules, each importing only those before it."""
NAOQI_PURE = {"names", "endpoints", "arguments", "interpolation", "motion", "hub"}
"""Modules that import neither qi nor MuJoCo (the checks and ALMotion's state, tested alone)."""
NAOQI_QI = {"services", "server", "play"}
"""The only modules that use qi (the optional extra)."""


def test_naoqi_package_imports_one_way_and_qi_only_where_served():
    assert {p.stem for p in NAOQI.glob("*.py")} == {*NAOQI_ORDER, "__init__"}, (
        "a new naoqi module: add it to NAOQI_ORDER (where it sits) or to this test")
    for k, name in enumerate(NAOQI_ORDER):
        path = NAOQI / f"{name}.py"
        used = topo_nao_imports(path, package="topo_nao.naoqi")
        inner = {n.removeprefix("topo_nao.naoqi.") for n in used if n.startswith("topo_nao.naoqi.")}
        assert inner <= set(NAOQI_ORDER[:k]), f"topo_nao/naoqi/{name}.py imports {sorted(inner - set(NAOQI_ORDER[:k]))}"
        external = imported_modules(path)
        uses_qi = "qi" in external or "require_qi(" in path.read_text(encoding="utf-8")
        if name in NAOQI_PURE:
            assert not external & {"mujoco", "mink"}, f"topo_nao/naoqi/{name}.py imports {external & {'mujoco', 'mink'}}"
        assert uses_qi == (name in NAOQI_QI), f"topo_nao/naoqi/{name}.py: uses qi {uses_qi}, expected {name in NAOQI_QI}"
    for path in package_modules():
        if NAOQI not in path.parents:
            assert "qi" not in imported_modules(path), f"{path.relative_to(PACKAGE)} imports qi"
