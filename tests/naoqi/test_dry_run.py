"""``topo-nao dry-run``: holding's export of a replayed open loop (no qi needed) holds as
the closed loop does on the nominal scene, with the closed loop's servo targets, and fails
a criterion where the open loop cannot adapt (b 1 cm closer: the squeeze is not regulated
and exceeds the 5 N the scenario allows); bad arguments are exit 2 with one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cli_inputs import call  # noqa: E402

CLI = [sys.executable, "-m", "topo_nao.app.cli"]
ROOT = Path(__file__).resolve().parents[2]


def topo_nao(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def export(builtin_run, tmp_path_factory):
    run = builtin_run("holding")
    out = tmp_path_factory.mktemp("dry") / "trajectory-a.json"
    code, _, err = call("export", str(run.out), "--robot", "a", "--out", str(out))  # in process
    assert code == 0, err
    return run, out


def _cmd(run_dir: Path) -> np.ndarray:
    header = (run_dir / "joints.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(run_dir / "joints.csv", delimiter=",", skiprows=1)
    return rows[:, [k for k, c in enumerate(header) if c.startswith("a/") and c.endswith("/cmd")]]


@pytest.mark.slow
def test_dry_run_of_holding_holds_and_b_closer_breaks_the_force_limit(export, tmp_path):
    from topo_nao.app.cli import main

    closed, file = export
    out = tmp_path / "open"
    assert main(["dry-run", "holding", "--motion", f"a={file}", "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    w_open, w_closed = m["pairs"][0]["final"]["writhe"], closed.metrics["pairs"][0]["final"]["writhe"]
    assert abs(w_open - w_closed) < 0.05 and m["contact"]["a-b"]["fraction"] >= 0.8
    assert not any(r["fell"] for r in m["robots"].values())
    assert np.max(np.abs(_cmd(out) - _cmd(closed.out))) < 1e-6  # the trajectory's keys, cycle by cycle
    assert "controlled: false" in (out / "scenario.yaml").read_text()
    # its record is drawn like any run's (plot, render read it: every robot driven or still,
    # no robot controlled, which no scenario to run may be; was exit 2 'no robot is controlled')
    assert main(["plot", str(out), "--out", str(tmp_path / "open.png")]) == 0
    assert main(["validate", str(out / "scenario.yaml")]) == 2  # not a scenario to run as it stands
    # the control: b 1 cm closer; the open-loop arms close as far as before and squeeze too hard
    data = yaml.safe_load((ROOT / "scenarios" / "holding.yaml").read_text())
    data["robots"]["b"]["x"] = 0.16
    closer = tmp_path / "holding-closer.yaml"
    closer.write_text(yaml.safe_dump(data))
    assert main(["dry-run", str(closer), "--motion", f"a={file}", "--out", str(tmp_path / "closer"), "--quiet"]) == 1
    m = json.loads((tmp_path / "closer" / "metrics.json").read_text())
    assert not m["criteria"]["contact_force_max"]["passed"] and m["contact"]["a-b"]["mean_force_n"] > 5.0


@pytest.mark.parametrize("args, message", [
    (["holding", "--motion", "a"], "expected ROBOT=FILE"),
    (["holding", "--motion", "a=missing.json"], "missing.json: --motion a: missing"),
    (["holding", "--motion", "a=DIR"], "DIR: --motion a: is a directory, not a trajectory file"),
    (["holding", "--motion", "z=TRAJ"], "no robot 'z'"),
    (["strands", "--motion", "a=TRAJ"], "not a Nao"),
    (["holding", "--motion", "a=TRAJ", "--motion", "a=TRAJ"], "--motion: a named more than once"),
    (["holding", "--motion", "a=LATE"], "LATE: --motion a: HeadYaw at t = 100000.000 s: key time 100000 is outside "
                                        "(0, 3600] s (the longest motion topo-nao serve accepts in one call); "
                                        "nothing replayed"),
    (["holding", "--motion", "a=BACKWARDS"], "BACKWARDS: --motion a: HeadYaw at t = 1.000 s: key times must "
                                             "increase strictly from > 0 s; nothing replayed"),
])
def test_bad_dry_runs_are_one_line(args, message, tmp_path, capsys):
    from topo_nao.app.cli import main

    traj = tmp_path / "t.json"
    traj.write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[1.0]]}))
    files = {"TRAJ": traj, "LATE": tmp_path / "late.json", "BACKWARDS": tmp_path / "backwards.json", "DIR": tmp_path}
    files["LATE"].write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[100000.0]]}))
    files["BACKWARDS"].write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1, 0.2]],
                                              "timeLists": [[2.0, 1.0]]}))

    def put(text: str) -> str:
        for key, path in files.items():
            text = text.replace(key, str(path))
        return text
    assert main(["dry-run", *[put(a) for a in args]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and put(message) in err[-1], err


def test_a_bad_motion_robot_is_blamed_on_the_flag(tmp_path, capsys):
    """``dry-run holding --motion c=F`` said ``holding.yaml: robots: no robot 'c'``: the file is
    right, the flag names a robot it lacks."""
    from topo_nao.app.cli import main

    traj = tmp_path / "t.json"
    traj.write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[1.0]]}))
    assert main(["dry-run", "holding", "--motion", f"c={traj}"]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == "--motion: no robot 'c' in holding.yaml (robots: a, b)"
    assert main(["dry-run", "strands", "--motion", f"a={traj}"]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == "--motion: robot 'a' of strands.yaml is a 'strand', not a Nao"


def test_a_driven_robot_with_steps_is_refused_naming_the_flag(tmp_path, capsys):
    """``dry-run partner-steps --motion a=F`` (and ``serve`` of a): a driven robot is not
    controlled but kept its ``steps``, and building the run failed with an internal
    ``StopIteration`` (exit 3, nothing written). Its steps are the controller's plan: refused
    in one line naming the flag, before anything is built; a robot without steps is driven
    as before."""
    from topo_nao.app.cli import main

    traj = tmp_path / "t.json"
    traj.write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[0.2]]}))
    file = ROOT / "examples" / "partner-steps.yaml"
    assert main(["dry-run", str(file), "--motion", f"a={traj}", "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["--motion: robot 'a' of partner-steps.yaml has steps (robots.a.steps): a robot driven from outside "
                   "does not step, its steps are the topology controller's plan; drive another robot, or remove its "
                   "steps (its client or trajectory steps it)"], err
    assert not (tmp_path / "run").exists()
    # steps sized by an approach are refused naming the field the file has (it said robots.a.steps)
    assert main(["dry-run", "partner-approach", "--motion", f"a={traj}", "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has steps (robots.a.approach)" in err[0] and "remove its approach" in err[0], err
