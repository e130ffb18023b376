"""Start-up of the command line: ``--help``, ``--version``, ``list`` and ``validate`` (without
``--scene``) load no simulator, no IK library and no JIT compiler (MuJoCo, mink, numba,
ProxSuite), each checked in a fresh
interpreter; the probe itself is shown to see them when a command does load them. The
times are measured by ``topo-nao bench`` (``sections.startup``), not here."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys

import pytest

HEAVY = ("mujoco", "mink", "numba", "proxsuite")

PROBE = """\
import json, sys
from topo_nao.app.cli import main
argv = json.loads(sys.argv[1])
try:
    code = main(argv)
except SystemExit as exc:
    code = exc.code
sys.stdout.flush()
print("\\nLOADED " + json.dumps({"code": code, "modules": [m for m in %r if m in sys.modules]}))
""" % (HEAVY,)


def loaded_after(*argv: str) -> dict:
    """The exit code and which of HEAVY are in sys.modules after ``topo-nao ARGV`` in a fresh
    interpreter."""
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(list(argv))], capture_output=True,
                          text=True, timeout=120)
    line = next(line for line in proc.stdout.splitlines() if line.startswith("LOADED "))
    return json.loads(line.removeprefix("LOADED "))


@pytest.mark.parametrize("argv", [("--help",), ("--version",), ("list",), ("run", "--help"), ("batch", "--help"),
                                  ("serve", "--help"), ("play", "--help"), ("dry-run", "--help")],
                         ids=" ".join)
def test_light_commands_import_no_simulator(argv):
    got = loaded_after(*argv)
    assert got["code"] in (0, None) and got["modules"] == [], got


def test_validate_imports_no_simulator():
    """Every field, name and reference of the files checked (the names from the MJCF text)
    without building a scene."""
    got = loaded_after("validate", "holding", "mutual-hold", "strands", "sweep-robust-holding")
    assert got["code"] == 0 and got["modules"] == [], got


@pytest.mark.slow  # a scene built in a process of its own
def test_the_probe_sees_validate_build_the_scene():
    """Control: ``validate --scene`` builds the scene, and the probe sees what that loads."""
    got = loaded_after("validate", "--scene", "strands")
    assert got["code"] == 0 and {"mujoco", "mink", "numba"} <= set(got["modules"]), got


def test_a_bad_field_is_one_line_and_exit_2_without_the_simulator(tmp_path):
    """A wrong joint name (checked against the robot file's names) and a value out of the
    joint's range: one line each, exit 2, nothing heavy imported."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 1\nrobots: {a: {joints: {LElbowRol: 0.1, HeadYaw: 3.0}}, b: {x: 0.3}}\n")
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(["validate", str(bad)])], capture_output=True,
                          text=True, timeout=120)
    got = json.loads(next(line for line in proc.stdout.splitlines() if line.startswith("LOADED ")).removeprefix("LOADED "))
    assert got == {"code": 2, "modules": []}, (got, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"{bad}: robots.a.joints.LElbowRol: unknown joint of model nao; joints: "), lines
    assert lines[1] == f"{bad}: robots.a.joints.HeadYaw: 3.0 is out of range; allowed: >= -2.0857 and <= 2.0857", lines


@pytest.mark.slow  # a run in a process of its own
def test_the_probe_sees_a_command_that_loads_them(tmp_path):
    """Control: a run loads every one of them, and the probe says so."""
    got = loaded_after("run", "holding", "--duration", "0.02", "--no-recording", "--quiet", "--out",
                       str(tmp_path / "run"))
    assert got["code"] in (0, 1) and set(got["modules"]) == set(HEAVY), got


def test_proxsuite_loads_its_generic_build_when_first_imported():
    """``import topo_nao`` no longer imports ProxSuite; the first import (here mink's) still gets
    the generic build (solver_build.py), and the opt-out keeps ProxSuite's own choice."""
    code = ("import sys, topo_nao; assert 'proxsuite' not in sys.modules; import mink; "
            "from topo_nao.control.solver_build import proxsuite_build; print(proxsuite_build()); "
            "assert 'proxsuite.instructionset' not in sys.modules")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "proxsuite_pywrap"


def test_list_reads_each_description_as_the_whole_file_s_parse_gives_it(tmp_path):
    """`topo-nao list` parses only the top-level ``description`` entry of each built-in:
    the first line it prints is that of the whole file's parse, for every built-in and for a
    folded multi-line description followed by other keys (the control: a key that only
    looks like it, indented, is not taken)."""
    from topo_nao.app.commands.scenarios import _top_level_entry
    from topo_nao.scenario.files import builtin_scenarios, builtin_sweeps
    from topo_nao.scenario.safe_yaml import load_yaml, parse_yaml_text

    for path in [*builtin_scenarios().values(), *builtin_sweeps().values()]:
        whole = str(load_yaml(path).get("description", "")).strip().splitlines()[0]
        part = parse_yaml_text(_top_level_entry(path.read_text(), "description"), "x")["description"]
        assert str(part).strip().splitlines()[0] == whole, path
    text = "name: x\nrobots:\n  description: not this\ndescription: >\n  first part\n\n  second\nmode: dynamic\n"
    assert parse_yaml_text(_top_level_entry(text, "description"), "x") == {"description": "first part\nsecond\n"}
    assert _top_level_entry("name: x\n  description: no\n", "description") is None


EXIT_PROBE = """\
import atexit, sys, threading, time
from topo_nao.errors import exit_without_teardown
atexit.register(lambda: print("atexit ran", file=sys.stderr, flush=True))  # stdout is left to the exit
if sys.argv[1] == "thread":  # a thread still working: the usual exit waits for it
    threading.Thread(target=lambda: (time.sleep(0.3), print("thread done", flush=True))).start()
print("written, not flushed", end="")
exit_without_teardown(int(sys.argv[2]))
print("never")
"""


@pytest.mark.parametrize("mode", ["alone", "thread"])
def test_exit_without_teardown_keeps_the_status_the_atexit_callbacks_and_the_output(mode):
    """``exit_without_teardown``: the exit status given, the atexit callbacks run, what was
    printed and still buffered reaches the pipe; with a non-daemon thread still running it
    waits for the thread as ``sys.exit`` does."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # stdout block-buffered, as piped
    proc = subprocess.run([sys.executable, "-c", EXIT_PROBE, mode, "3"], capture_output=True, text=True, timeout=60,
                          env=env)
    assert proc.returncode == 3, proc.stderr
    assert proc.stdout.startswith("written, not flushed") and "never" not in proc.stdout
    assert "atexit ran" in proc.stderr
    assert ("thread done" in proc.stdout) == (mode == "thread")


def test_the_command_as_a_process_prints_what_it_does_in_process():
    """``python -m topo_nao.app.cli list`` (the process ends without teardown) writes to a
    pipe every line that ``main(["list"])`` prints in this process, and exits 0."""
    from cli_inputs import call  # noqa: PLC0415 - tests/ is on the path once the session runs

    proc = subprocess.run([sys.executable, "-m", "topo_nao.app.cli", "list"], capture_output=True, text=True,
                          timeout=60)
    code, stdout, _ = call("list")
    assert proc.returncode == code == 0 and proc.stdout == stdout and proc.stdout.count("\n") > 10



class _ClosedAfterOneLine(io.StringIO):
    """A stdout whose reader stops after the first line (``| head -1``): later writes fail."""

    def write(self, text: str) -> int:
        if "\n" in self.getvalue():
            raise BrokenPipeError(32, "Broken pipe")
        return super().write(text)


@pytest.mark.parametrize("argv, code", [(["list"], 0), (["schema"], 0), (["validate", "holding", "holding"], 3)])
def test_a_reader_that_stops_early_ends_a_listing_with_0_and_another_command_with_3(argv, code, monkeypatch,
                                                                                     capsys):
    """``topo-nao list | head -1``: the listing did its job (exit 0); a command whose
    outcome is more than its output (``validate``, its reader gone before the verdict)
    cannot say it finished: exit 3, and its one line on stderr says why."""
    from topo_nao.app.cli import main  # noqa: PLC0415

    monkeypatch.setattr(sys, "stdout", _ClosedAfterOneLine())
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err == ("" if code == 0 else f"topo-nao {argv[0]}: its output was cut (the reader of stdout stopped); "
                   "what it wrote to files is kept\n")


class _ClosedPipe(io.StringIO):
    """A stream whose reader is gone (``2>&1 | head -0``): every write fails."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")


@pytest.mark.parametrize("argv, code", [(["export", "/nonexistent"], 3), (["validate", "missing-file.yaml"], 3),
                                        (["run", "--bogus"], 3), (["validate"], 3), (["list"], 0)])
def test_a_closed_stderr_ends_with_3_as_any_cut_output(argv, code, monkeypatch):
    """``topo-nao export /nonexistent 2>&1 | head -0``: the error line meets the closed pipe;
    the command cannot say what went wrong, so it ends with 3 as any command whose output is
    cut (it ended with 1, the print in main's handler raising); a listing cut while listing 0."""
    from topo_nao.app.cli import main  # noqa: PLC0415

    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    monkeypatch.setattr(sys, "stderr", _ClosedPipe())
    assert main(argv) == code


def test_a_closed_stderr_in_a_process_ends_with_3():
    """The same through the process's own exit (``entry``): a pipe whose read end is closed."""
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([sys.executable, "-m", "topo_nao.app.cli", "export", "/nonexistent"], stdout=write,
                              stderr=write, timeout=60)
    finally:
        os.close(write)
    assert proc.returncode == 3
