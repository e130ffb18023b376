"""The scripts in examples/ run as a user runs them (as mink's tests run its examples), and the
scenarios of examples/interactions/ are the guide's (docs/writing-interactions.md)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from topo_nao.scenario import builtin_scenarios, load_scenario
from topo_nao.sweep import load_sweep, run_sweep

from cli_inputs import call  # noqa: E402


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXPECTED = {
    "run_and_read_metrics.py": ["holding: 251 frames, success True", "inside every Nao V3.3 limit"],
    "own_control_loop.py": ["final writhe -0.4"],
    "writhe_of_two_curves.py": ["linking number -1.0000", "linking number -0.0000"],
    # exits 1 unless the controller's mean return beats the random policy's by 3 of its standard deviations
    "gym_random_vs_controller.py": ["controller: mean return", "random: mean return", "(required: 3)"],
}
SLOW = {"gym_random_vs_controller.py", "run_and_read_metrics.py"}  # 15 episodes (about 15 s idle); holding, whole


def test_every_example_is_listed():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(EXPECTED)])
def test_example_runs(name, tmp_path):
    if name == "gym_random_vs_controller.py" and not os.environ.get("CI"):
        pytest.importorskip("gymnasium", reason="needs the gym extra (pip install 'topo-nao[gym]')")
    args = [sys.executable, str(EXAMPLES / name)]
    if name == "run_and_read_metrics.py":
        args.append(str(tmp_path / "holding"))
    if name == "gym_random_vs_controller.py":
        args += ["--duration", "2"]  # 2 s episodes: the same verdict (14.6 sds at 2 s, 30 at 4 s) in half the time
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    for text in EXPECTED[name]:
        assert text in proc.stdout, proc.stdout


# ----------------------------------------------------------------------------- the guide's scenarios
# docs/writing-interactions.md: every YAML block in it is a file of examples/interactions/
# (and every file there is in the guide), each validates, the holds it shows run as it says
# (the two ways of writing the first hold meet every criterion with opposite writhes, the
# wrong sign stalls with its diagnosis, the writhe-only hold says what it does not judge),
# the sweep runs, and its table of typical targets is the built-ins' own.

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "writing-interactions.md"
INTERACTIONS = EXAMPLES / "interactions"
BLOCK = re.compile(r"^```yaml\n(.*?)^```$", re.S | re.M)


def _blocks() -> list[str]:
    return BLOCK.findall(GUIDE.read_text())


def _is_sweep(text: str) -> bool:
    return "base" in yaml.safe_load(text)


def _run(name: str, tmp_path: Path) -> tuple[subprocess.CompletedProcess, dict]:
    """``topo-nao run`` of the guide's scenario ``name`` in this process (``cli.main``: the
    exit code, stdout and stderr a user's process gives, without an interpreter's start-up)."""
    out = tmp_path / name
    args = ("run", str(INTERACTIONS / f"{name}.yaml"), "--no-recording", "--out", str(out))
    proc = subprocess.CompletedProcess(args, *call(*args))
    return proc, json.loads((out / "metrics.json").read_text())


def test_every_yaml_block_of_the_guide_is_an_example_file_and_back():
    blocks = _blocks()
    files = {p.name: p.read_text() for p in sorted(INTERACTIONS.glob("*.yaml"))}
    assert len(blocks) == len(files) >= 5
    for block in blocks:
        name = yaml.safe_load(block)["name"]
        assert files.get(f"{name}.yaml") == block, f"the guide's {name} differs from examples/interactions/{name}.yaml"


def test_every_example_validates():
    for path in sorted(INTERACTIONS.glob("*.yaml")):
        if _is_sweep(path.read_text()):
            assert load_sweep(path).samples > 0
        else:
            sc = load_scenario(path)
            assert sc.success and sc.name == path.stem


@pytest.mark.slow
def test_the_first_hold_written_both_ways_meets_every_criterion_with_opposite_writhes(tmp_path):
    """Measured, not assumed: a's path reversed, the target writhe's sign reversed, the same hold."""
    finals = {}
    for name in ("hold-from-behind", "hold-from-behind-reversed"):
        proc, metrics = _run(name, tmp_path)
        assert proc.returncode == 0 and metrics["success"], (name, proc.stdout)
        assert metrics["contact"]["a-b"]["fraction"] == 1.0
        finals[name] = metrics["pairs"][0]["final"]
    plain, reversed_ = finals["hold-from-behind"], finals["hold-from-behind-reversed"]
    assert plain["writhe"] < -0.4 and reversed_["writhe"] > 0.4
    assert abs(plain["writhe"] + reversed_["writhe"]) < 0.02
    assert abs(plain["center"][0] - (1 - reversed_["center"][0])) < 0.05  # c1 -> 1 - c1
    assert abs(plain["center"][1] - reversed_["center"][1]) < 0.05


@pytest.mark.slow
def test_the_wrong_sign_stalls_and_its_warning_names_the_rows_and_the_reach(tmp_path):
    proc, metrics = _run("one-arm-wrong-sign", tmp_path)
    assert proc.returncode == 1
    pair = metrics["pairs"][0]
    assert abs(pair["final"]["writhe"]) < 0.1 and "diagnosis" in pair
    [warning] = [w for w in metrics["warnings"] if w.startswith("pair hold missed")]
    assert "self distance rows active on" in warning and "joint range and velocity rows active on" in warning
    assert "what limited a's reach: " in warning and "a stayed upright" in warning
    assert warning.endswith("— the target sign may be reversed for these path directions")
    assert f"  warning: {warning}" in proc.stdout.splitlines()
    assert "writhe stalled at +0.01 (target +0.30)" in GUIDE.read_text().replace("\n    ", " ")


@pytest.mark.slow
def test_the_writhe_only_hold_passes_and_says_what_it_does_not_judge(tmp_path):
    proc, metrics = _run("one-arm-writhe-only", tmp_path)
    assert proc.returncode == 0 and metrics["success"]
    assert metrics["pairs"][0]["not_judged"] == ["center", "density", "contact"]
    assert proc.stdout.splitlines()[1] == "  pair hold: not judged: center, density, contact (no criterion sets them)"


@pytest.mark.slow
def test_the_guides_sweep_runs(tmp_path):
    """Two of its draws, as the guide's command runs them (the whole file: docs' business)."""
    data = yaml.safe_load((INTERACTIONS / "sweep-hold-from-behind.yaml").read_text())
    data["base"] = str(INTERACTIONS / data["base"])
    data["random"]["samples"] = 2
    data["overrides"]["duration"] = 5.0
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    result = run_sweep(load_sweep(path), tmp_path / "out", workers=1, progress=False)  # one process start
    assert result.summary["runs"] == 2 and result.summary["not_run"] == 0


def _table_rows() -> list[list[str]]:
    text = GUIDE.read_text()
    section = text[text.index("## Typical targets and criteria"):]
    lines = [line for line in section.splitlines() if line.startswith("| ") and "`" in line.split("|")[2]]
    return [[cell.strip() for cell in line.strip("|").split("|")] for line in lines]


def _number(text: str) -> float:
    return float(text.replace("−", "-").split()[0])


def test_the_table_of_typical_targets_is_the_built_ins_own():
    rows = _table_rows()
    builtins = builtin_scenarios()
    assert [row[1].strip("`") for row in rows] == ["holding", "face-hold", "one-arm-hold", "neck-hold",
                                                   "mutual-hold", "b-holds-a"]
    for _hold, name, _place, paths, w, c, d, force in rows:
        name = name.strip("`")
        data = yaml.safe_load(builtins[name].read_text())
        pair = data["pairs"][0]
        last = [k for k in pair["schedule"] if "writhe" in k][-1]
        assert paths.split(" and ")[0] == f"`{pair['paths'][0]}`, `{pair['paths'][1]}`", name
        assert _number(w) == last["writhe"] and _number(d) == last["density"], name
        assert [float(x) for x in c.strip("()").split(",")] == last["center"], name
        assert [float(x) for x in force.split("–")] == pair["contact"]["force"], name


STEPPING = EXAMPLES / "partner-steps.yaml"
"""partner-moves with b at 19 cm, a stepping 2 x 2 cm toward b before the hold (docs/holding.md,
"Scripted footsteps")."""


def test_the_stepping_example_validates_and_steps_before_its_hold():
    sc = load_scenario(STEPPING)
    assert sc.name == "partner-steps" and [(s.foot, s.forward) for s in sc.robot("a").steps] == [
        ("right", 0.02), ("left", 0.02)]
    assert sc.robot("b").x == 0.19 and sc.pairs[0].contact.start >= 9.0  # a hands back at 9.0 s


@pytest.mark.slow
def test_the_stepping_example_holds_b_at_19_cm_and_without_the_steps_misses(tmp_path):
    from topo_nao.sim.simulation import Simulation

    proc = subprocess.CompletedProcess((), *call("run", str(STEPPING), "--no-recording", "--out", str(tmp_path / "s")))
    metrics = json.loads((tmp_path / "s" / "metrics.json").read_text())
    failed = {k: v for k, v in metrics["criteria"].items() if not v["passed"]}
    assert proc.returncode == 0 and metrics["success"], failed  # measured: writhe error 0.089, slip 2.8 mm
    holds = metrics["robots"]["a"]["footholds"]
    assert all(abs(holds[s]["stepped_m"] - 0.02) < 0.002 for s in holds)
    sim = Simulation(load_scenario(STEPPING, {"robots.a.steps": [], "recording.enabled": False}))
    sim.run()
    control = sim.finish()
    assert not control["success"] and not control["criteria"]["writhe_error_max"]["passed"]  # measured: 0.109
