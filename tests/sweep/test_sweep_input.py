"""Every sweep input ends in a clear exit (0, 1, 2 or 3), never a traceback: bad sweep files,
names, sizes, an internal error, resumes of corrupt or different sweeps, and a fuzz test of
the built-in sweep."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from topo_nao.sweep import BatchError, expand_sweep, load_sweep, parse_sweep, plan_difference, plan_of, run_sweep
from topo_nao.errors import ScenarioError, TopoNaoError
from topo_nao.scenario import load_yaml, scenario_dir

from cli_inputs import FUZZ_FIXED, FUZZ_SCALE, _dump, call, holding, mutate, write  # noqa: E402


def sweep_file(tmp_path: Path, text: str, name: str = "sw.yaml") -> Path:
    return write(tmp_path / name, "base: holding\n" + text)


@pytest.mark.parametrize("text, problem", [
    ("overrides: &o {duration: *o}\n", "inside its own anchor"),
    ("grid:\n  robots.b.x: &g [0.2, *g]\n", "inside its own anchor"),
    ("overrides:\n  pairs[0].schedule: [{time: 0.0, from_current: true}]\ngrid:\n  pairs[0].schedule[1].writhe: [-0.4]\n",
     "sw.yaml: grid.pairs[0].schedule[1].writhe: index 1 is out of range; pairs[0].schedule has 1 entry in "
     "holding.yaml with the overrides"),
    ("grid:\n  robots.b.x: [0.2]\n  robots.b: [{x: 0.3}]\n", "sw.yaml: grid.robots.b: robots.b overlaps robots.b.x"),
    ("seed: 99999999999999999999999\n", "sw.yaml: seed: an integer of 23 digits is too large"),
    ("name: ../up\n", "sw.yaml: name: '../up' is not a plain name"),
    ("grid: {robots.b.x: [1, 1.0]}\n", "sw.yaml: grid.robots.b.x: value 1.0 is listed twice"),
])
def test_bad_sweeps_are_one_line_each(tmp_path, text, problem):
    path = sweep_file(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        expand_sweep(load_sweep(path))
    assert any(problem in line for line in info.value.problems), info.value.problems
    assert all("\n" not in line for line in info.value.problems)


def test_a_sweep_file_name_that_is_not_plain_still_names_a_plain_directory(tmp_path):
    sweep = load_sweep(write(tmp_path / "my sweep (2).yaml", "base: holding\n"))
    assert sweep.name == "my_sweep__2_"


def test_sweep_size_is_checked_before_expansion_in_linear_time(tmp_path):
    import time

    path = tmp_path / "big.yaml"
    with pytest.raises(ScenarioError, match="grid.robots.b.x: 100001 entries; at most 100000"):
        parse_sweep({"base": "holding", "grid": {"robots.b.x": list(range(100_001))}}, path)
    start = time.perf_counter()  # 99 999 distinct values: checked for duplicates, not expanded
    sweep = parse_sweep({"base": "holding", "grid": {"robots.b.x": [k * 1e-6 for k in range(99_999)]}}, path)
    assert len(sweep.grid[0][1]) == 99_999 and time.perf_counter() - start < 60.0  # quadratic: hours
    with pytest.raises(ScenarioError, match="160000 runs; at most 100000"):
        parse_sweep({"base": "holding", "grid": {"robots.b.x": list(range(400)), "robots.b.y": list(range(400))}}, path)
    with pytest.raises(ScenarioError) as both:  # neither the grid nor the samples alone: their product
        parse_sweep({"base": "holding", "grid": {"robots.b.x": [0.18, 0.19]},
                     "random": {"samples": 60_000, "ranges": {"robots.b.y": [-0.01, 0.01]}}}, path)
    assert both.value.problems == [f"{path}: grid × random.samples: 120000 runs (2 grid points × 60000 samples); "
                                   "at most 100000 per sweep"]


@pytest.mark.slow
def test_an_internal_error_in_a_sweep_is_exit_3_with_error_log(tmp_path, monkeypatch):
    import topo_nao.sweep.runner

    def broken(*args, **kwargs):
        raise KeyError("injected")

    monkeypatch.setattr(topo_nao.sweep.runner, "summary_rows", broken)
    path = sweep_file(tmp_path, "overrides: {duration: 0.1, recording: {enabled: false}}\n")
    out = tmp_path / "out"
    code, stdout, err = call("batch", path, "--out", out, "--quiet", "--workers", "1")
    assert code == 3 and len(err.splitlines()) == 1 and "KeyError: 'injected'" in err, err
    assert "Traceback" not in stdout + err and "KeyError" in (out / "error.log").read_text()


@pytest.mark.slow
def test_resume_survives_corrupt_run_files(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, "overrides: {duration: 0.1, recording: {enabled: false}}\n"))
    out = tmp_path / "out"
    first = run_sweep(sweep, out, workers=1, progress=False)
    run_dir = next((out / "runs").iterdir())
    assert first.summary["not_judged"] == 1  # 0.1 s: too short for the hold window (summary: "not judged")
    (run_dir / "metrics.json").write_text(json.dumps({"status": "completed", "success": False, "criteria": [1], "pairs": {"a": 1},
                                                      "robots": [], "qp": 5, "timing_ms": "x"}))
    (run_dir / "result.json").write_text("[]")
    again = run_sweep(sweep, out, resume=True, progress=False)
    assert again.exit_code == 1 and again.summary["resumed"] == 1
    assert again.summary["failures"] == {"criteria missed": 1}


def test_resume_refuses_a_different_or_corrupt_sweep(tmp_path):
    text = "timeout: 100\noverrides: {duration: 0.1, recording: {enabled: false}}\ngrid: {robots.b.x: [0.2, 0.22]}\n"
    first = load_sweep(sweep_file(tmp_path, text))
    plan = plan_of(first, expand_sweep(first))
    out = tmp_path / "out"
    out.mkdir()
    for changed, words in ((text.replace("timeout: 100", "timeout: 50"), "the per-run timeout differs: 100.0 there, 50.0 now"),
                           (text.replace("duration: 0.1", "duration: 0.2"), "the overrides differ"),
                           (text.replace("0.22]", "0.24]"), "the runs differ: run 1 is {\"robots.b.x\": 0.22} there"),
                           (text.replace("robots.b.x", "robots.b.y"), "the varied fields differ")):
        (out / "sweep.json").write_text(json.dumps(plan))
        sweep = load_sweep(sweep_file(tmp_path, changed, "other.yaml"))
        with pytest.raises(BatchError, match=re.escape("holds a different sweep: " + words)):
            run_sweep(sweep, out, resume=True, progress=False)
    write(tmp_path / "base.yaml", holding(description="another base"))
    changed = load_sweep(write(tmp_path / "b.yaml", "base: base.yaml\n" + text))
    why = plan_difference(plan, plan_of(changed, expand_sweep(changed)), out / "sweep.json")
    assert "holds a different sweep: the base scenario's content differs" in why
    for corrupt in ("[1, 2]", "{not json", "{}", '{"runs": 3}'):
        (out / "sweep.json").write_text(corrupt)
        code, _, err = call("batch", sweep_file(tmp_path, text), "--out", out, "--resume", "--quiet")
        assert code == 2 and len(err.splitlines()) == 1 and "sweep.json" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]  # nothing run, nothing written


def test_resume_into_a_directory_without_a_sweep_is_refused(tmp_path):
    """--resume --out DIR finishes the sweep in DIR: where DIR does not exist, or holds no
    sweep.json, there is none to finish, and the command says so (exit 2) instead of starting
    a fresh sweep there."""
    path = sweep_file(tmp_path, "overrides: {duration: 0.1, recording: {enabled: false}}\n")
    (tmp_path / "empty").mkdir()
    for out, why in ((tmp_path / "none", "no such directory"), (tmp_path / "empty", "no sweep.json")):
        code, _, err = call("batch", path, "--out", out, "--resume", "--quiet")
        assert (code, err.strip()) == (2, f"topo-nao: {out}: no sweep to resume there ({why}); without --resume "
                                          "the sweep starts afresh"), err
    assert not (tmp_path / "none").exists() and not any((tmp_path / "empty").iterdir())  # nothing written


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=int(80 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_mutated_builtin_sweep(tmp_path_factory, data):
    base = load_yaml(scenario_dir() / "sweep-holding.yaml")
    base["overrides"]["duration"] = 0.1
    root = tmp_path_factory.mktemp("sweep")
    path = root / "fuzzed-sweep.yaml"
    path.write_text(_dump(mutate(base, data.draw)), encoding="utf-8")
    try:
        runs = expand_sweep(load_sweep(path))
    except ScenarioError as exc:
        assert exc.problems and all(line.startswith(("fuzzed-sweep.yaml", f"{path}:", "holding.yaml (base of "))
                                    and "\n" not in line for line in exc.problems), exc.problems
    except TopoNaoError as exc:
        assert "\n" not in str(exc)
    else:
        assert len(runs) >= 1
    assert {p.name for p in root.iterdir()} == {"fuzzed-sweep.yaml"}


def test_a_real_range_on_an_integer_boolean_or_list_field_is_one_line_not_one_per_draw(tmp_path):
    """A random range draws real numbers: on an integer (seed, skeleton_subdivide), boolean
    (constraints.zmp) or list field every draw is refused, each with its own value; validate
    gives one line per range, naming it and what the field takes, not one per run."""
    text = ("overrides: {disturbances: [{body: a/torso, force: [0.0, 0.0, 0.0], start: 4.2, duration: 0.2}]}\n"
            "random:\n  samples: 40\n  ranges:\n    seed: [0, 10]\n    robots.a.skeleton_subdivide: [1, 3]\n"
            "    constraints.zmp: [0, 1]\n    'disturbances[0].force': [0, 1]\n    robots.b.x: [0.18, 0.2]\n")
    file = sweep_file(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        expand_sweep(load_sweep(file))
    takes = "a range draws real numbers; this field takes"
    assert sorted(info.value.problems) == sorted(
        f"{file}: random.ranges.{path}: {takes} {what} (use grid) (every run)"
        for path, what in (("seed", "an integer"), ("robots.a.skeleton_subdivide", "an integer"),
                           ("constraints.zmp", "true or false"), ("disturbances[0].force", "a list of 3 numbers")))


def test_a_sweep_as_the_base_is_one_line_of_the_sweeps_base(tmp_path, monkeypatch):
    """A sweep whose base is a sweep (another, itself or a built-in one) is one line naming
    the base as found from here, not the base's lines read as a scenario's."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine").mkdir()
    write(tmp_path / "mine" / "sweep1.yaml", "base: holding\noverrides: {duration: 2.0}\n")
    cases = (("sweep-sweepbase.yaml", "base: sweep1.yaml\n", "mine/sweep1.yaml is a sweep"),
             ("self.yaml", "base: self.yaml\n", "mine/self.yaml is a sweep"),
             ("builtin.yaml", "base: sweep-holding\n", "'sweep-holding' is a built-in sweep"))
    for name, text, what in cases:
        write(tmp_path / "mine" / name, text)
        code, _, err = call("validate", f"mine/{name}")
        assert (code, err) == (2, f"mine/{name}: base: {what}, not a scenario; a sweep's base is a scenario file "
                                  "or a built-in name\n"), err


def test_the_problems_of_a_sweeps_base_name_it_from_here_and_the_sweep(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine").mkdir()
    write(tmp_path / "mine" / "typo1.yaml", holding(robots__b__bogus=1))
    write(tmp_path / "mine" / "sweep.yaml", "base: typo1.yaml\n")
    code, _, err = call("validate", "mine/sweep.yaml")
    assert code == 2 and err.startswith("mine/typo1.yaml (base of mine/sweep.yaml): robots.b.bogus: unknown key"), err
    assert len(err.splitlines()) == 1, err


def test_a_problem_a_varied_field_causes_names_its_grid_or_random_key(tmp_path):
    """The base with the overrides alone is valid, so a problem of a run comes from its varied
    values: the line names the grid or random key whose values cause it (the one that alone
    does, of several), not 'base holding.yaml with the overrides'; a random key's problem that
    differs by the drawn value alone is one line."""
    cases = (("grid: {robots.b.place.distance: [0.2, 0.22]}\n",
              ["grid.robots.b.place.distance: robots.b.place.relative_to: missing (required) (every run)",
               "grid.robots.b.place.distance: robots.b.place: excludes x, y and yaw (x, y, yaw given too); give one or "
               "the other (every run)"]),
             ("random: {samples: 50, ranges: {physics_dt: [0.001, 0.002]}}\n",
              ["random.ranges.physics_dt: control_dt: 0.02 must be a whole multiple of physics_dt (0.0016369616873214542) "
               "(every run)"]),
             ("grid: {physics_dt: [0.001, 0.0015]}\nrandom: {samples: 2, ranges: {robots.b.x: [0.18, 0.2]}}\n",
              ["grid.physics_dt: control_dt: 0.02 must be a whole multiple of physics_dt (0.0015) (runs 2, 3)"]))
    for text, lines in cases:
        file = sweep_file(tmp_path, "overrides: {duration: 5.0}\n" + text)
        with pytest.raises(ScenarioError) as info:
            expand_sweep(load_sweep(file))
        assert info.value.problems == [f"{file}: {line}" for line in lines]


def test_resume_names_the_field_of_the_base_that_differs_and_goes_on_over_a_new_description(tmp_path):
    text = "base: myhold.yaml\noverrides: {duration: 5.0, recording: {enabled: false}}\ngrid: {robots.b.x: [0.18]}\n"
    base = write(tmp_path / "myhold.yaml", holding())
    path = write(tmp_path / "sw.yaml", text)
    first = load_sweep(path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps(plan_of(first, expand_sweep(first))))
    write(base, holding(description="edited: the description alone"))
    again = load_sweep(path)
    assert plan_difference(json.loads((out / "sweep.json").read_text()), plan_of(again, expand_sweep(again)),
                           out / "sweep.json") is None
    write(base, holding(robots__a__x=0.01))
    code, _, err = call("batch", path, "--out", out, "--resume", "--quiet")
    assert (code, err) == (2, f"topo-nao: {out / 'sweep.json'}: holds a different sweep: the base scenario's content "
                              f"differs: robots.a.x is 0.0 there, 0.01 now ({base.resolve()}); choose another --out\n"), err
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]


def test_a_second_sweep_in_a_directory_where_one_runs_is_refused(tmp_path, monkeypatch):
    """A sweep holds an exclusive lock on DIR/.lock while it runs: a second batch --out DIR
    (fresh or --resume) is refused, exit 2, naming the process; nothing of it runs or is
    written. The lock goes with the process that held it (a crash leaves none)."""
    import fcntl
    import os
    import subprocess
    import sys

    import topo_nao.sweep.runner as runner

    def ran(*args, **kwargs):
        raise AssertionError("the second sweep ran")

    monkeypatch.setattr(runner, "_run_sweep_in", ran)
    probe, lock = getattr(runner, "_running_there", None), getattr(runner, "_lock", None)
    path = sweep_file(tmp_path, "overrides: {duration: 5.0, recording: {enabled: false}}\n")
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, b"4242\n")
    line = f"topo-nao: {out}: a sweep is running there (process 4242); wait for it to end, or choose another --out\n"
    try:
        for extra in ((), ("--resume",)):
            code, _, err = call("batch", path, "--out", out, "--quiet", "--workers", "1", *extra)
            assert (code, err) == (2, line), err
        monkeypatch.setattr(runner, "_running_there", lambda out_dir: None, raising=False)  # the check under the lock
        code, _, err = call("batch", path, "--out", out, "--quiet", "--workers", "1")
        assert (code, err) == (2, line), err
    finally:
        os.close(fd)
    assert sorted(p.name for p in out.iterdir()) == [".lock"]
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR); "
                               "fcntl.flock(fd, fcntl.LOCK_EX); print(flush=True); time.sleep(60)", str(out / ".lock")],
                              stdout=subprocess.PIPE, text=True)
    holder.stdout.readline()
    assert probe(out) is not None
    holder.kill()
    holder.wait()
    assert probe(out) is None  # not stale after the holder's crash
    os.close(lock(out))


def test_validate_a_sweep_prints_each_distinct_timing_warning_of_its_runs_once(tmp_path):
    """A sweep whose overrides or grid shorten the run below holding's contact (3 s): validate
    says so, each warning once with the runs it applies to (those differing by a number
    alone in one line), still exit 0."""
    for text, which in (("overrides: {duration: 2.0}\ngrid: {robots.b.x: [0.17, 0.18]}\n", ["all 2 runs"] * 3),
                        ("grid: {duration: [2.0, 3.5, 5.0]}\n",
                         ["2 of 3 runs: 0, 1; as run 0 has it", "1 of 3 runs: 0", "1 of 3 runs: 0"])):
        path = sweep_file(tmp_path, text)
        code, out, err = call("validate", path)
        assert code == 0 and out.startswith(f"{path}: ok (sweep sw, base holding.yaml"), out
        assert err.splitlines() == [f"{path}: warning: {line}" for line in (
            "the hold window 2-2 s holds 1 control frame(s), fewer than 25 (0.5 s): its hold criteria are not judged "
            f"and the run cannot succeed (lengthen the run, or set success.hold_window) ({which[0]})",
            f"pairs[0].contact starts at 3 s, at or after the end of the run (2 s): it does nothing ({which[1]})",
            "pairs[0].schedule[1] is at 3 s, after the end of the run (2 s): its target is never reached "
            f"({which[2]})")], err


@pytest.mark.slow
def test_a_resumed_run_that_crashes_before_it_starts_keeps_no_earlier_outputs(tmp_path, monkeypatch):
    """A run's folder was cleared of an earlier invocation's `variants/`, `error.log` or
    figure only when the run itself started (run_scenario): a rerun that crashed before then
    (here SIGSEGV before the scenario runs, as a worker that dies on start) left them beside its
    own failure. The backend now clears them before it hands the run over."""
    from topo_nao.sweep import FAULT_ENV

    path = sweep_file(tmp_path, "overrides: {duration: 0.1, recording: {enabled: false}}\n")
    out = tmp_path / "out"
    monkeypatch.setenv(FAULT_ENV, "0:crash")
    code, _, err = call("batch", path, "--out", out, "--quiet", "--workers", "1")
    assert code == 1, err
    (run_dir,) = (out / "runs").iterdir()
    (run_dir / "variants" / "wide").mkdir(parents=True)
    (run_dir / "variants" / "wide" / "metrics.json").write_text('{"status": "completed", "success": true}')
    (run_dir / "error.log").write_text("Traceback of an earlier invocation\n")
    (run_dir / "figure.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    code, stdout, err = call("batch", path, "--out", out, "--resume", "--quiet", "--workers", "1")
    assert code == 1 and "Traceback" not in stdout + err, err
    left = {p.name for p in run_dir.iterdir()}
    assert not left & {"variants", "error.log", "figure.png"}, left
    assert {"params.json", "run.log"} <= left, left
