"""The documentation against the repository: every path it names exists, nothing it names
lies outside the repository, design.md's layout table names every package and module and its
import floors are the checked ones, the Nao page agrees with the model, the API page's examples
run, the sweep tables are what docs/make_tables.py makes of the stored summaries, and the
licence and citation files are there. (The tables made from the built-ins' runs are
checked in tests/app/test_runs.py, which shares the session's runs.)"""

from __future__ import annotations

import copy
import functools
import importlib
import importlib.util
import os
import re
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from topo_nao.errors import TopoNaoError

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "models").glob("*/README.md")])
"""The documents whose named paths must exist."""

TOP_LEVEL = ("topo_nao/", "models/", "scenarios/", "docs/", "tests/", "examples/", ".ci/")
ROOT_FILES = ("README.md", "LICENSE", "CITATION.cff", "pyproject.toml")
CHECKED_BARE = (".py", ".xml", ".md", ".cff", ".toml")
"""Extensions of a bare file name (no folder) that must exist somewhere in the repository;
other bare names (metrics.json, joints.csv, scenario.yaml) are a run's outputs."""
OUTSIDE = tuple(name.replace("|", "") for name in ("DESIGN|.md", "STYLE|.md", "shared|/", "reference|/", "/work|/"))
"""Names of files outside the repository that no document may cite (spelt here with a "|"
taken out, so that this file, which only lists them, does not itself cite them)."""
ENV_ID = re.compile(r"topo_nao/[A-Z][A-Za-z]*-v[0-9]+")
"""A Gymnasium environment id (``topo_nao/Holding-v0``): checked against the registry
(:func:`unregistered_ids`), not as a path."""


def _make_tables():
    spec = importlib.util.spec_from_file_location("make_tables", ROOT / "docs" / "make_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def named_paths(text: str, where: Path) -> list[tuple[str, Path]]:
    """(as written, resolved path) of every repository path a Markdown text names: the
    targets of relative links (resolved from the document's folder), and backticked names
    that start with a top-level folder or are a root file (resolved from the root). Code
    blocks are skipped: they hold commands and files of a run, not repository paths."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    found = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        found.append((target, (where.parent / target.split("#", 1)[0]).resolve()))
    for span in re.findall(r"`([^`\n]+)`", text):
        if " " in span or any(c in span for c in "*<>{}$|"):
            continue
        if ENV_ID.fullmatch(span):
            continue
        if span.startswith(TOP_LEVEL) or span in ROOT_FILES:
            found.append((span, (ROOT / span.split("::", 1)[0]).resolve()))
    return found


def bare_files(text: str) -> list[str]:
    """Backticked bare file names (no folder) with an extension of :data:`CHECKED_BARE`."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return [s for s in re.findall(r"`([A-Za-z0-9_.-]+)`", text) if s.endswith(CHECKED_BARE) and "/" not in s]


def unregistered_ids(text: str) -> list[str]:
    """Gymnasium ids ``topo_nao/<Name>-v<N>`` a text names (backticked or quoted) that
    :mod:`topo_nao.envs` does not register."""
    from topo_nao.envs import ENVIRONMENTS

    return [i for i in re.findall(r"[`\"](" + ENV_ID.pattern + r")[`\"]", text) if i not in ENVIRONMENTS]


def dotted_names(text: str) -> list[str]:
    """Backticked ``topo_nao.x.y`` names."""
    return re.findall(r"`(topo_nao(?:\.[A-Za-z_][A-Za-z0-9_]*)+)", text)


def anchors(text: str) -> set[str]:
    """The anchors GitHub gives a Markdown text's headings (the heading's text without
    markup, lowercased, every character but letters, digits, spaces, - and _ dropped,
    spaces made hyphens), and those the text sets itself (``<a id="name"></a>``)."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    out = set(re.findall(r"<a (?:id|name)=\"([^\"]+)\"", text))
    for heading in re.findall(r"^#{1,6} (.+)$", text, flags=re.M):
        plain = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "").replace("*", "")
        out.add("".join(c for c in plain.strip().lower() if c.isalnum() or c in " -_").replace(" ", "-"))
    return out


def _module_file(name: str) -> Path | None:
    """The source file of a ``topo_nao`` module or package named ``a.b.c``, found without
    importing it (None: no such module)."""
    path = ROOT.joinpath(*name.split("."))
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def defined_in_source(file: Path, attributes: list[str]) -> bool:
    """Whether a module's source defines ``attributes[0]`` at its top level (a class, a
    function, an assignment or an imported name) and, when that is a class, its method or
    attribute ``attributes[1]``: the check of a name in a module that cannot be imported
    here (its package needs an extra that is not installed)."""
    import ast

    def names(body) -> dict[str, ast.AST]:
        out = {}
        for node in body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                out[node.name] = node
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                    if isinstance(target, ast.Name):
                        out[target.id] = node
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                out.update({(a.asname or a.name).split(".")[0]: node for a in node.names})
        return out

    top = names(ast.parse(file.read_text()).body)
    if attributes[0] not in top:
        return False
    node = top[attributes[0]]
    return len(attributes) < 2 or not isinstance(node, ast.ClassDef) or attributes[1] in names(node.body)


@functools.cache
def repo_file_names() -> frozenset[str]:
    """The name of every file and folder in the working tree outside ``.venv`` and ``.git``
    (walked once: those two hold most of the files)."""
    names = set()
    for folder, subfolders, files in os.walk(ROOT):
        subfolders[:] = [d for d in subfolders if d not in (".venv", ".git")]
        names.update(subfolders, (f for f in files if f not in (".venv", ".git")))
    return frozenset(names)


def missing_paths(doc: Path, text: str | None = None) -> list[str]:
    text = doc.read_text() if text is None else text
    problems = [f"{doc.relative_to(ROOT)}: {written}: no such file or folder"
                for written, path in named_paths(text, doc) if not path.exists()]
    for target in re.findall(r"\]\(([^)\s]*#[^)\s]+)\)", re.sub(r"```.*?```", "", text, flags=re.S)):
        file, anchor = target.split("#", 1)
        if re.match(r"[a-z]+:", file):
            continue
        page = (doc.parent / file).resolve() if file else doc
        if page.suffix == ".md" and page.exists():
            if anchor not in anchors(page.read_text() if file else text):
                problems.append(f"{doc.relative_to(ROOT)}: {target}: no such heading")
    problems += [f"{doc.relative_to(ROOT)}: {name}: no such file in the repository"
                 for name in bare_files(text) if name not in repo_file_names()]
    for name in dotted_names(text):
        parts = name.split(".")
        module = next(".".join(parts[:k]) for k in range(len(parts), 0, -1) if _module_file(".".join(parts[:k])))
        attributes = parts[len(module.split(".")):]
        try:
            obj = importlib.import_module(module)
        except (ImportError, TopoNaoError):  # a package of an extra that is not installed (gym)
            found = not attributes or defined_in_source(_module_file(module), attributes)
        else:
            for attribute in attributes:
                obj = getattr(obj, attribute, None)
            found = obj is not None
        if not found:
            problems.append(f"{doc.relative_to(ROOT)}: {name}: no such module or name")
    return problems


def test_every_path_the_docs_name_exists():
    problems = [p for doc in DOCS for p in missing_paths(doc)]
    assert not problems, "\n".join(problems)


def test_the_path_check_finds_a_dangling_name():
    """The control: a link, a backticked path, a bare module and a dotted name that do not
    exist are each reported; existing ones are not."""
    assert {"set-here", "a-heading"} <= anchors('<a id="set-here"></a>**Set.**\n## A heading\n')
    text = ("See [the page](nope.md), [ok](design.md#layout-by-role), [bad](design.md#no-such-heading), "
            "`topo_nao/nope.py`, `scenarios/`, `nope_module.py`, `topo_nao.nope`, `topo_nao.topology.writhe_matrix` "
            "and\n```\nrun `docs/x.md`\n```\n")
    problems = missing_paths(ROOT / "docs" / "design.md", text)
    assert [p.split(": ")[1] for p in problems] == ["nope.md", "topo_nao/nope.py", "design.md#no-such-heading",
                                                   "nope_module.py", "topo_nao.nope"]


def layout_table(text: str) -> dict[str, set[str]]:
    """design.md's layout table: package folder (``topo_nao/x/``, or ``topo_nao/`` for the
    top level) → the module files its row names."""
    body = re.search(r"<!-- layout -->\n(.*?)<!-- /layout -->", text, re.S).group(1)
    out = {}
    for line in body.strip().splitlines()[2:]:
        package, _owns, modules = (c.strip() for c in line.strip().strip("|").split("|"))
        folder = "topo_nao/" if package == "top level" else package.strip("`")
        if folder.startswith("topo_nao/"):
            out[folder] = set(re.findall(r"`([a-z_]+\.py)`", modules))
    return out


def layout_problems(text: str) -> list[str]:
    """What design.md's layout table gets wrong about ``topo_nao/``: a package without a
    row, a module its row leaves out, a module it names that is not there."""
    table = layout_table(text)
    package = ROOT / "topo_nao"
    folders = {"topo_nao/"} | {f"{p.parent.relative_to(ROOT).as_posix()}/" for p in package.rglob("__init__.py")}
    problems = [f"{f}: no row in the layout table" for f in sorted(folders - set(table))]
    problems += [f"{f}: a row for a package that is not there" for f in sorted(set(table) - folders)]
    for folder in sorted(folders & set(table)):
        here = {p.name for p in (ROOT / folder).glob("*.py")} - ({"__init__.py"} if folder != "topo_nao/" else set())
        problems += [f"{folder}{m}: not in the layout table" for m in sorted(here - table[folder])]
        problems += [f"{folder}{m}: in the layout table, not in the package" for m in sorted(table[folder] - here)]
    return problems


def floors(text: str) -> tuple[tuple[str, ...], ...]:
    """design.md's numbered list of import floors, from the ground up."""
    body = re.search(r"<!-- floors -->\n(.*?)<!-- /floors -->", text, re.S).group(1)
    return tuple(tuple(re.findall(r"`([a-z_.]+)`", line)) for line in body.strip().splitlines())


def test_design_layout_names_every_package_and_module():
    text = (ROOT / "docs" / "design.md").read_text()
    problems = layout_problems(text)
    assert not problems, "\n".join(problems)
    # the control: a module left out of its row, and a row for a package that is gone, are reported
    broken = text.replace("`stop_signals.py` |", "|").replace("| `topo_nao/envs/` |", "| `topo_nao/gone/` |")
    assert layout_problems(broken) == ["topo_nao/envs/: no row in the layout table",
                                       "topo_nao/gone/: a row for a package that is not there",
                                       "topo_nao/sim/stop_signals.py: not in the layout table"]


def test_design_import_floors_are_the_checked_ones():
    """design.md's floors are the list tests/test_module_boundaries.py checks every import against."""
    spec = importlib.util.spec_from_file_location("boundaries", ROOT / "tests" / "test_module_boundaries.py")
    boundaries = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(boundaries)
    assert floors((ROOT / "docs" / "design.md").read_text()) == boundaries.FLOORS


def test_names_of_a_package_that_needs_an_extra_are_read_from_its_source():
    """topo_nao.envs cannot be imported without the gym extra; its names are then checked in
    its source. The control: a neighbouring name, and a method the class lacks, are not found."""
    envs = _module_file("topo_nao.envs.topology_env")
    assert envs is not None and _module_file("topo_nao.envs.nope") is None
    assert defined_in_source(envs, ["TopologyEnv"]) and defined_in_source(envs, ["TopologyEnv", "step"])
    assert defined_in_source(_module_file("topo_nao.envs"), ["ENVIRONMENTS"])
    assert not defined_in_source(envs, ["TopologyEnvs"]) and not defined_in_source(envs, ["TopologyEnv", "nope"])


def test_environment_ids_the_docs_name_are_registered():
    pytest.importorskip("gymnasium", reason="needs the gym extra (pip install 'topo-nao[gym]')")
    named = [i for doc in DOCS for i in re.findall(ENV_ID.pattern, doc.read_text())]
    assert len(named) >= 5  # docs/gymnasium.md's table names every registered id
    problems = [f"{doc.relative_to(ROOT)}: {i}: no such registered environment"
                for doc in DOCS for i in unregistered_ids(doc.read_text())]
    assert not problems, "\n".join(problems)
    # the control: a neighbouring id is reported, and an id is not taken for a path
    text = 'gym.make("topo_nao/Holding-v1"), `topo_nao/Holding-v0`, `topo_nao/NeckHold-v0`'
    assert unregistered_ids(text) == ["topo_nao/Holding-v1"]
    assert missing_paths(ROOT / "docs" / "gymnasium.md", text) == []


def test_no_document_cites_a_file_outside_the_repository():
    problems = [f"{doc.relative_to(ROOT)}: line {n}: {line.strip()}"
                for doc in DOCS for n, line in enumerate(doc.read_text().splitlines(), 1)
                if any(name in line for name in OUTSIDE)]
    assert not problems, "\n".join(problems)


def test_readme_is_short_and_keeps_the_two_commands():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 400
    setup = 'python3 -m venv .venv && .venv/bin/pip install -e ".[test,bench,ray,video,gym,naoqi]" && .venv/bin/topo-nao run holding'
    assert setup in readme and ".venv/bin/python -m pytest -q" in readme
    assert "python -m pytest -q" in (ROOT / ".ci" / "run").read_text()  # CI runs the README's test command
    for page in sorted((ROOT / "docs").glob("*.md")):  # one link line per docs page
        assert f"(docs/{page.name})" in readme, page.name


# ----------------------------------------------------------------------------- the Nao page


def _marked_table(text: str, name: str) -> list[list[str]]:
    body = re.search(rf"<!-- nao:{name} -->\n(.*?)<!-- /nao:{name} -->", text, re.S).group(1)
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in body.strip().splitlines()]
    return rows[2:]  # no header, no rule


def _number(text: str) -> float:
    return float(text.replace("−", "-").replace("\\", ""))


@pytest.fixture(scope="module")
def nao_page() -> str:
    return (ROOT / "docs" / "nao-v33.md").read_text()


def test_nao_page_joint_table_is_the_code_and_the_model(nao_page):
    from topo_nao.robots.nao_limits import JOINT_RANGE, JOINT_VMAX

    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "nao" / "nao.xml"))
    rows = _marked_table(nao_page, "joints")
    assert [r[0] for r in rows] == list(JOINT_RANGE)
    for name, bounds, vmax, _effort in rows:
        low, high = (_number(x) for x in bounds.split("…"))
        assert (low, high) == JOINT_RANGE[name], name
        np.testing.assert_allclose(model.joint(name).range, (low, high), atol=1e-12, err_msg=name)
        assert _number(vmax) == JOINT_VMAX[name], name


def test_nao_page_head_table_is_the_code(nao_page):
    from topo_nao.robots.nao_limits import HEAD_PITCH_LIMITS_DEG

    rows = [tuple(_number(c) for c in r) for r in _marked_table(nao_page, "head")]
    assert rows == [tuple(row) for row in HEAD_PITCH_LIMITS_DEG]


def test_nao_page_masses_are_the_models(nao_page):
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "nao" / "nao.xml"))
    total = 0.0
    for _link, bodies, mass in _marked_table(nao_page, "masses"):
        for side in bodies.split(", "):  # "`LWrist` + `LGripper`, `RWrist` + `RGripper`"
            names = re.findall(r"`([A-Za-z]+)`", side)
            assert sum(model.body(n).mass[0] for n in names) == pytest.approx(_number(mass), abs=5e-6), names
            total += _number(mass)
    assert total == pytest.approx(model.body_mass.sum(), abs=1e-5)


# ----------------------------------------------------------------------------- examples, tables, files


@pytest.mark.slow
def test_api_page_examples_run(tmp_path, monkeypatch):
    """Every Python block of docs/api.md runs as written (in a scratch folder)."""
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "api.md").read_text(), re.S)
    assert len(blocks) >= 2
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/api.md, block {k + 1}", "exec"), {})
    assert (tmp_path / "runs" / "my-holding" / "metrics.json").exists()


def test_sweep_and_bench_tables_are_the_stored_results():
    """The sweep and bench tables of the documents are what the script makes of docs/data/
    (the sweeps and the bench are too long, and the bench too load-dependent, to run here;
    `python docs/make_tables.py --sweep DIR --bench FILE` stores new results)."""
    mt = _make_tables()
    tables = mt.render_stored_tables()
    assert set(tables) == {*mt.SWEEP_TABLES, "bench"}
    problems = mt.differences(tables)
    assert not problems, "\n".join(problems)


def test_sweep_table_follows_its_data():
    """The control: a push run that failed instead of surviving changes the table."""
    mt = _make_tables()
    rows = mt.read_sweep("sweep-push")
    changed = copy.deepcopy(rows)
    first = next(r for r in changed if r["success"] == "true")
    first["success"], first["fell"] = "false", "a"
    assert mt.push_table(changed) != mt.push_table(rows)


def test_license_and_citation():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    license_text = (ROOT / "LICENSE").read_text()
    assert project["license"] == "BSD-3-Clause" and license_text.startswith("BSD 3-Clause License")
    assert "Copyright (c) 2026, the topo-nao authors" in license_text
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and {"message", "title", "authors"} <= set(cff)
    assert cff["license"] == project["license"] and cff["version"] == project["version"]
    paper = cff["preferred-citation"]
    assert paper["title"] == "Controlling Humanoid Robots in Topology Coordinates" and paper["year"] == 2010
    assert [a["family-names"] for a in paper["authors"]] == ["Ho", "Komura", "Ramamoorthy", "Vijayakumar"]


@pytest.mark.parametrize("script", ["make_tables.py", "make_figures.py"])
def test_docs_scripts_import_the_current_modules(script):
    """The docs' scripts start (their imports of topo_nao resolve): `--help` after the imports."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "docs" / script), "--help"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "usage:" in proc.stdout, proc.stderr


def test_make_tables_stores_nothing_when_its_runs_cannot_be_read(tmp_path):
    """`--runs DIR --bench FILE` with DIR lacking the runs stopped only after storing FILE:
    the stored data and the pages then told different stories."""
    mt = _make_tables()
    stored = (ROOT / "docs" / "data" / "bench-quick.json").read_bytes()
    other = tmp_path / "bench.json"
    other.write_text("{}")
    with pytest.raises(SystemExit, match="no run of"):
        mt.main(["--runs", str(tmp_path), "--bench", str(other)])
    assert (ROOT / "docs" / "data" / "bench-quick.json").read_bytes() == stored
    assert mt.main(["--bench", str(tmp_path / "none.json")]) == 2  # a missing file: said, nothing stored
