"""Architecture rules checked on the source (STYLE.md principles 1 and 4).

* ``topo_nao/topology.py`` is pure maths: it imports numpy, numba and the standard library
  modules it needs, nothing else (no mujoco, mink, rerun, no other topo_nao module).
* Only ``topo_nao/recording.py`` may import rerun; every other module talks to a recorder
  interface. All files under ``topo_nao/`` are scanned, so new modules are covered.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "topo_nao"
TOPOLOGY_ALLOWED = {"__future__", "numpy", "numba", "math", "dataclasses", "functools", "typing"}
RERUN_ALLOWED_IN = {"recording.py"}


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


def package_modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_topology_imports_only_numpy_numba_and_stdlib():
    imports = imported_modules(PACKAGE / "topology.py")
    assert imports <= TOPOLOGY_ALLOWED, (
        f"topology.py imports {sorted(imports - TOPOLOGY_ALLOWED)}; "
        f"allowed: {sorted(TOPOLOGY_ALLOWED)}"
    )


@pytest.mark.parametrize("path", package_modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_only_recording_imports_rerun(path: Path):
    if path.name in RERUN_ALLOWED_IN and path.parent == PACKAGE:
        return
    assert "rerun" not in imported_modules(path), (
        f"{path.relative_to(PACKAGE.parent)} imports rerun; only "
        f"{sorted(RERUN_ALLOWED_IN)} may (use the recorder interface)"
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
