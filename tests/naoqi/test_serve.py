"""``topo-nao serve`` and ``play`` through the real qi library (libqi's Python bindings):
a served holding with robot a driven by a qi client playing holding's own export of a,
the play command, the docs' five-line client, wrong and hostile calls, SIGTERM, the parts
that bound memory. Skipped, with the reason, where qi has no wheel."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

qi = pytest.importorskip("qi", reason="libqi's Python bindings (qi) are not installed: no wheel for this "
                         "Python/platform, or the naoqi extra is missing (pip install 'topo-nao[naoqi]')")

from topo_nao.robots.nao_limits import JOINT_RANGE, JOINT_VMAX  # noqa: E402
from topo_nao.naoqi import names as naoqi_names  # noqa: E402
from cli_inputs import call  # noqa: E402
from topo_nao.scenario.timing import MIN_WINDOW_FRAMES  # noqa: E402

CLI = [sys.executable, "-m", "topo_nao.app.cli"]
DOCS = Path(__file__).resolve().parents[2] / "docs" / "naoqi.md"
qi.logging.setLevel(qi.logging.ERROR)


@contextmanager
def served(*args: str, robots: int = 1, timeout: float = 120.0):
    """``topo-nao serve ARGS`` in a process; yields (process, endpoint URLs) once its
    endpoint lines are printed; terminated (SIGTERM) if still running at the end."""
    proc = subprocess.Popen([*CLI, "serve", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    urls: list[str] = []
    lines: list[str] = []

    def read():
        for line in proc.stdout:
            lines.append(line)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    start = time.monotonic()
    while len(urls) < robots and time.monotonic() - start < timeout and proc.poll() is None:
        urls = [m.group(1) for line in list(lines) if (m := re.match(r"robot \w+: (tcp://\S+)", line))]
        time.sleep(0.05)
    try:
        if len(urls) < robots:
            proc.kill()
            raise AssertionError(f"serve did not print its endpoints: {''.join(lines)} {proc.stderr.read()}")
        proc.lines = lines
        yield proc, urls
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
        reader.join(timeout=5)


def _session(url: str):
    s = qi.Session()
    s.connect(url)
    return s


def _window_writhe(run_dir: Path, t0: float, t1: float) -> float:
    """Mean measured writhe of pair 'hold' over [t0, t1] from timeseries.csv."""
    import csv

    with open(run_dir / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    values = [float(r["hold/w"]) for r in rows if t0 - 1e-9 <= float(r["time"]) <= t1 + 1e-9]
    return float(np.mean(values))


def _commands(run_dir: Path, names: list[str]) -> np.ndarray:
    """Robot a's servo targets per frame (frames, joints) from joints.csv."""
    header = (run_dir / "joints.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(run_dir / "joints.csv", delimiter=",", skiprows=1)
    return rows[:, [header.index(f"a/{n}/cmd") for n in names]]


@pytest.fixture(scope="module")
def holding_export(builtin_run, tmp_path_factory):
    """holding's closed-loop run and its export of a (NAOqi JSON)."""
    run = builtin_run("holding")
    out = tmp_path_factory.mktemp("export") / "trajectory-a.json"
    code, _, err = call("export", str(run.out), "--robot", "a", "--out", str(out))  # in process
    assert code == 0, err
    return run, out


@pytest.mark.slow
def test_served_holding_plays_its_export_and_holds(holding_export, tmp_path):
    """A qi client plays holding's export of a onto the served a while b stands (its
    scenario role): the served run's hold-window writhe is within 0.05 of the closed-loop
    run's, contact ≥ 80 % of the window, nobody falls, and the served servo targets are the
    closed loop's, frame by frame (time starts with the motion; getCoordinates before it
    reads the initial state's, as the run's t = 0 row, not NaN); getAngles after the motion
    gives the last keys (commanded) and the joints near them (measured); getLimits is the
    V3.3 table; wrong calls are answered with client-visible errors and the server goes on."""
    closed, file = holding_export
    traj = json.loads(file.read_text())
    out = tmp_path / "served"
    with served("holding", "--robot", "a", "--listen", "tcp://127.0.0.1:0", "--speed", "max",
                "--duration", "9", "--out", str(out)) as (proc, (url,)):
        session = _session(url)
        motion = session.service("ALMotion")
        # before the motion (time starts with the first call; these take milliseconds)
        limits = motion.getLimits("Body")
        assert len(limits) == 26
        for name, (lo, hi, vmax, torque) in zip(naoqi_names.BODY, limits):
            assert (lo, hi) == pytest.approx(JOINT_RANGE[name], abs=1e-6) and vmax == pytest.approx(JOINT_VMAX[name])
            assert torque > 0
        assert motion.getBodyNames("LArm") == list(naoqi_names.CHAINS["LArm"])
        with pytest.raises(RuntimeError, match=r"ALMotion::getAngles: names: 'Foo' is not a joint"):
            motion.getAngles("Foo", True)
        with pytest.raises(RuntimeError, match=r"ALMotion::angleInterpolation: angleLists: 1 values for 2 joints"):
            motion.angleInterpolation(["HeadYaw", "HeadPitch"], [0.1], [1.0], True)
        with pytest.raises(RuntimeError, match=r"ALMemory::getData: key: 'Device/SubDeviceList/Foo"):
            session.service("ALMemory").getData("Device/SubDeviceList/Foo/Position/Sensor/Value")
        assert motion.robotIsWakeUp() is True
        topo, memory_service = session.service("TopoNao"), session.service("ALMemory")
        initial = topo.getCoordinates("hold")  # the initial state's, before any frame
        assert topo.getTime() == 0.0
        # the export, as a NAOqi client plays it
        motion.angleInterpolation(traj["names"], traj["angleLists"], traj["timeLists"], True)
        finished_at = topo.getTime()
        commanded = np.array(motion.getAngles(traj["names"], False))
        measured = np.array(motion.getAngles(traj["names"], True))
        memory = memory_service.getData("Device/SubDeviceList/LShoulderPitch/Position/Actuator/Value")
        session.close()
        proc.wait(timeout=300)
        stderr = proc.stderr.read()
    assert proc.returncode == 0, stderr + "".join(proc.lines)
    last = np.array([a[-1] for a in traj["angleLists"]])
    assert commanded == pytest.approx(last, abs=1e-6)  # float32 over the wire
    assert np.max(np.abs(measured - commanded)) < 0.1  # the servos' lag
    assert memory == pytest.approx(last[traj["names"].index("LShoulderPitch")], abs=1e-6)
    assert 8.0 <= finished_at < 8.5  # time started with the motion (--speed max), which lasted 8 s
    first = (out / "timeseries.csv").read_text().splitlines()[:2]
    row = dict(zip(first[0].split(","), first[1].split(",")))
    assert float(row["time"]) == 0.0
    assert initial == pytest.approx([float(row[f"hold/{c}"]) for c in ("w", "c1", "c2", "d")], abs=1e-6)
    metrics = json.loads((out / "metrics.json").read_text())
    served_cmd, closed_cmd = _commands(out, traj["names"]), _commands(closed.out, traj["names"])
    assert np.max(np.abs(served_cmd[:len(closed_cmd)] - closed_cmd)) < 1e-6  # the closed loop's commands, frame by frame
    w_served, w_closed = _window_writhe(out, 4.0, 8.0), _window_writhe(closed.out, 4.0, 8.0)
    assert abs(w_served - w_closed) <= 0.05, (w_served, w_closed)
    assert metrics["contact"]["a-b"]["fraction"] >= 0.8
    assert not any(r["fell"] for r in metrics["robots"].values())
    assert metrics["served"]["a"]["errors"] == 3 and metrics["status"] == "completed"
    scenario = (out / "scenario.yaml").read_text()
    assert re.search(r"a:\n(    .*\n)*?    controlled: false", scenario)  # a was driven by its client


def _head_file(path: Path, start_yaw: float = 0.0, peak: float = 0.4, beyond: bool = False) -> Path:
    data = {"names": ["HeadYaw", "HeadPitch"], "angleLists": [[peak, 0.0], [0.1, 0.0]],
            "timeLists": [[0.5, 1.0], [0.5, 1.0]], "isAbsolute": True, "start": [start_yaw, 0.0]}
    if beyond:
        data["angleLists"][1] = [0.9, 0.0]  # beyond HeadPitch's range
    path.write_text(json.dumps(data))
    return path


def test_qi_missing_is_one_line(monkeypatch, capsys):
    """Without qi the NAOqi commands end in one line naming the extra (exit 2)."""
    from topo_nao.app.cli import main

    monkeypatch.setitem(sys.modules, "qi", None)
    assert main(["serve", "holding"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'topo-nao[naoqi]'" in err[0]


def test_play_refuses_bad_files_and_unreachable_endpoints(tmp_path, capsys, monkeypatch):
    """Exit 2 with one line for a missing file, an endpoint nobody listens on (after trying
    again for CONNECT_WAIT_S, said on stdout once) and an unknown host (at once); exit 1
    for a trajectory that breaks a limit (nothing sent)."""
    from topo_nao.app.cli import main
    from topo_nao.naoqi import play as play_module

    monkeypatch.setattr(play_module, "CONNECT_WAIT_S", 1.0)

    def play(*args: str) -> tuple[int, str]:
        code = main(["play", *args])
        return code, capsys.readouterr().err.strip()

    code, err = play(str(tmp_path / "nope.json"), "--url", "tcp://127.0.0.1:1")
    assert code == 2 and len(err.splitlines()) == 1 and "missing" in err
    began = time.monotonic()
    code = main(["play", str(_head_file(tmp_path / "head.json")), "--url", "tcp://127.0.0.1:1"])
    waited, (out, err) = time.monotonic() - began, capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "cannot reach ALMotion (Connect error: 111: Connection refused; tried for 1 s)" in err
    assert 0.7 <= waited < 5.0 and out.count("nothing answers yet") == 1
    code, err = play(str(_head_file(tmp_path / "head.json")), "--url", "tcp://nonexistent.invalid:9559")
    # not an endpoint starting: no retry (a retried connect says "tried for N s"; a time bound
    # here read a loaded host's slow DNS answer, 0.92 s, as a retry)
    assert code == 2 and len(err.splitlines()) == 1 and "cannot reach" in err and "tried for" not in err
    code, err = play(str(_head_file(tmp_path / "bad.json", beyond=True)), "--url", "tcp://127.0.0.1:1")
    assert code == 1 and "HeadPitch" in err and "nothing played" in err


def test_play_waits_for_a_serve_started_just_before(tmp_path, capsys):
    """docs/naoqi.md's first session starts ``serve ... &`` and ``play`` at once: play tries
    again while the served endpoint is not listening yet, then plays (exit 0)."""
    import socket

    from topo_nao.app.cli import main

    with socket.socket() as s:  # a free port for the serve to come
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"tcp://127.0.0.1:{port}"
    proc = subprocess.Popen([*CLI, "serve", "holding", "--robot", "a", "--listen", url, "--speed", "10",
                             "--out", str(tmp_path / "served")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        code = main(["play", str(_head_file(tmp_path / "head.json")), "--url", url])
        out, err = capsys.readouterr()
        assert code == 0, err
        assert "nothing answers yet" in out and "played on" in out  # it did start before serve listened
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    from topo_nao.app.commands.arguments import build_parser
    from topo_nao.naoqi.play import CONNECT_WAIT_S

    wait = f"up to {CONNECT_WAIT_S:g} s"  # what docs/naoqi.md and play --help say
    play_help = build_parser()._subparsers._group_actions[0].choices["play"].format_help()
    assert wait in " ".join(DOCS.read_text().split()) and wait in " ".join(play_help.split()), wait


def test_topo_nao_and_motion_services_name_the_refused_argument():
    """The service bodies (in process, no endpoint): a short center list is named as such;
    a speed fraction too slow for the 3600 s bound is refused and books nothing."""
    from topo_nao.naoqi.hub import Hub
    from topo_nao.naoqi.motion import MOTORS, MotionState
    from topo_nao.naoqi.services import ALMotion, ALRobotPosture, ServedRobot, TopoNao

    postures = {"Stand": np.zeros(len(MOTORS)), "Crouch": np.zeros(len(MOTORS))}
    state = MotionState(np.zeros(len(MOTORS)), np.zeros(26), postures)
    robot = ServedRobot("a", state, Hub({"hold": True}), np.ones(len(MOTORS)), postures)
    topo = TopoNao(robot)
    assert topo.setTarget("hold", -0.4, [0.5], 0.6, 1.0).error() == \
        "TopoNao::setTarget: center: expected 2 values [x, y], got 1"
    assert topo.setTarget("hold", -0.4, [0.5, 0.3, 0.1], 0.6, 1.0).error().endswith("expected 2 values [x, y], got 3")
    assert topo.setTarget("hold", -0.4, 0.5, 0.6, 1.0).error().startswith("TopoNao::setTarget: center: expected [x, y]")
    assert topo.setTarget("hold", -0.4, [0.5, 2.0], 0.6, 1.0).error().endswith("center[1]: 2 is outside [0, 1]")
    assert topo.setTarget("hold", -0.4, [0.5, 0.3], 0.6, 1.0) is None and "hold" in robot.hub.client_targets
    slow = ALMotion(robot).angleInterpolationWithSpeed("HeadYaw", 0.2, 1e-9).error()
    assert slow.startswith("ALMotion::angleInterpolationWithSpeed: maxSpeedFraction: 1e-09 is too slow: HeadYaw")
    assert ALRobotPosture(robot).goToPosture("Stand", 1e-5).error().startswith(
        "ALRobotPosture::goToPosture: maxSpeedFraction: 1e-05 is too slow")
    assert not state.tasks and robot.errors == 6


def _docs_client() -> str:
    """The five-line client of docs/naoqi.md (the python block after its marker)."""
    text = DOCS.read_text()
    block = text.split("<!-- five-line client -->", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    return block.strip("\n")


@pytest.mark.slow
def test_play_command_docs_client_stiffness_and_sigterm(tmp_path, capsys):
    """Against a served holding paced at 10x real time: ``topo-nao play`` plays a head motion (exit 0),
    refuses a start 1 rad off (exit 1, naming the joint and the gap) and plays it with
    --move-to-start; the docs' five-line qi client drives the served Nao; stiffness 0 makes
    an arm limp; a client that unregisters ALMotion finds it back; SIGTERM ends the run and
    writes its outputs."""
    out = tmp_path / "served"
    head = _head_file(tmp_path / "head.json")
    far = _head_file(tmp_path / "far.json", start_yaw=1.0, peak=1.0)
    with served("holding", "--robot", "a", "--listen", "tcp://127.0.0.1:0", "--speed", "10",
                "--out", str(out)) as (proc, (url,)):
        from topo_nao.app.cli import main

        assert main(["play", str(head), "--url", url]) == 0
        assert "played on" in capsys.readouterr().out
        assert main(["play", str(far), "--url", url]) == 1
        err = capsys.readouterr().err
        assert "HeadYaw" in err and "1.000 rad" in err and len(err.strip().splitlines()) == 1
        assert main(["play", str(far), "--url", url, "--move-to-start"]) == 0
        assert "moved to the start first" in capsys.readouterr().out
        script = _docs_client()
        assert len(script.splitlines()) == 5
        docs = subprocess.run([sys.executable, "-c", script.replace("tcp://127.0.0.1:9559", url)],
                              capture_output=True, text=True, timeout=120)
        assert docs.returncode == 0, docs.stderr
        assert abs(float(re.findall(r"-?\d+\.\d+(?:e-?\d+)?", docs.stdout)[-1])) < 0.05  # back to 0 rad
        session = _session(url)
        motion = session.service("ALMotion")
        motion.angleInterpolationWithSpeed("LShoulderPitch", 0.0, 0.5)  # the arm forward
        motion.setStiffnesses("LArm", 0.0)  # from the next cycle
        motion.angleInterpolation("HeadYaw", 0.0, 1.0, True)  # a 1 s wait in simulated time
        assert motion.getStiffnesses("LArm") == [0.0] * 6
        fallen = motion.getAngles("LShoulderPitch", True)[0]
        assert fallen > 0.3 and motion.getAngles("LShoulderPitch", False)[0] == pytest.approx(0.0, abs=1e-6)
        session.unregisterService(next(s["serviceId"] for s in session.services() if s["name"] == "ALMotion"))
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and "ALMotion" not in {s["name"] for s in session.services()}:
            time.sleep(0.1)
        assert session.service("ALMotion").getAngles("HeadYaw", False) is not None
        session.close()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
        stderr = proc.stderr.read()
    assert proc.returncode in (0, 1), stderr
    assert "registered again" in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and metrics["frames"] > 100
    assert metrics["served"]["a"]["calls"] >= 10
    header = (out / "joints.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(out / "joints.csv", delimiter=",", skiprows=1)
    yaw = rows[:, header.index("a/HeadYaw/cmd")]
    assert yaw.max() == pytest.approx(1.0, abs=1e-3) and yaw.min() <= 0.0 + 1e-9


# ----------------------------------------------------------------------------- hostile clients

SERVED_METHODS = {
    "ALMotion": ["angleInterpolation", "angleInterpolationWithSpeed", "setAngles", "changeAngles", "getAngles",
                 "setStiffnesses", "getStiffnesses", "stiffnessInterpolation", "robotIsWakeUp", "getBodyNames",
                 "getLimits", "openHand", "closeHand", "wakeUp", "rest", "_hand", "exit", "moveTo"],
    "ALMemory": ["getData", "insertData"],
    "ALRobotPosture": ["goToPosture"],
    "TopoNao": ["getCoordinates", "setTarget", "getMetrics", "getTime"],
}
NAMES = list(naoqi_names.BODY) + list(naoqi_names.CHAINS) + list(naoqi_names.GROUPS) + ["Foo", "", "larm"]
_scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70),
                     st.floats(allow_nan=True, allow_infinity=True), st.floats(-3.0, 3.0), st.floats(0.01, 2.0),
                     st.sampled_from(NAMES), st.text(max_size=12))
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=30), max_leaves=60)
_any_call = st.tuples(st.sampled_from([(s, m) for s, ms in SERVED_METHODS.items() for m in ms]),
                      st.lists(_values, max_size=6))
_wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-3.0, 3.0),
                  st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0]))
_joint_lists = st.one_of(st.sampled_from(NAMES), st.lists(st.sampled_from(list(naoqi_names.BODY)), min_size=1, max_size=4))


@st.composite
def _shaped_call(draw):
    """A call of the right shape (a served method, joint names, lists of about the right
    length) with wild numbers: what gets past qi's decoding into the service code."""
    names = draw(_joint_lists)
    n = 1 if isinstance(names, str) else len(names)
    k = draw(st.integers(1, 3))
    size = draw(st.sampled_from([n, n, n + 1, max(0, n - 1)]))
    flat = draw(st.lists(_wild, min_size=size, max_size=size))
    keys = [draw(st.lists(_wild, min_size=k, max_size=k)) for _ in range(size)]
    times = [sorted(draw(st.lists(st.one_of(st.floats(0.01, 0.4), _wild), min_size=k, max_size=k))) for _ in range(size)]
    fraction = draw(st.one_of(_wild, st.floats(0.05, 1.0)))
    method = draw(st.sampled_from(["setAngles", "changeAngles", "angleInterpolation", "angleInterpolationWithSpeed",
                                   "setStiffnesses", "stiffnessInterpolation", "goToPosture", "setTarget", "getData"]))
    if method in ("setAngles", "changeAngles"):
        return ("ALMotion", method), [names, draw(st.one_of(_wild, st.just(flat))), fraction]
    if method == "angleInterpolation":
        return ("ALMotion", method), [names, keys, times, draw(st.booleans())]
    if method == "angleInterpolationWithSpeed":
        return ("ALMotion", method), [names, flat, fraction]
    if method == "setStiffnesses":
        return ("ALMotion", method), [names, draw(st.one_of(_wild, st.just(flat)))]
    if method == "stiffnessInterpolation":
        return ("ALMotion", method), [names, keys, times]
    if method == "goToPosture":
        return ("ALRobotPosture", method), [draw(st.sampled_from(["Stand", "Crouch", "Sit", ""])), fraction]
    if method == "setTarget":
        return ("TopoNao", method), [draw(st.sampled_from(["hold", "x"])), draw(_wild), [draw(_wild), draw(_wild)],
                                     draw(_wild), draw(st.one_of(_wild, st.floats(0.0, 1.0)))]
    joint = draw(st.sampled_from(list(naoqi_names.BODY) + ["Foo"]))
    device = draw(st.sampled_from(["Position/Sensor", "Position/Actuator", "Hardness/Actuator", "Temperature/Sensor"]))
    return ("ALMemory", method), [f"Device/SubDeviceList/{joint}/{device}/Value"]


_call = st.one_of(_any_call, _shaped_call())


@pytest.mark.slow
def test_hostile_clients_never_stop_stall_or_corrupt_the_run(tmp_path):
    """Two clients send random calls (served and unknown methods; random names, lengths,
    types, NaN, infinities and huge values) interleaved from two threads: every call is
    answered (a value or an error) or is a valid blocking motion still running; afterwards
    the server still answers, simulated time kept advancing, and the run ends cleanly with
    finite joints inside the V3.3 ranges."""
    out = tmp_path / "served"
    with served("holding", "--robot", "a", "--listen", "tcp://127.0.0.1:0", "--speed", "10",
                "--out", str(out)) as (proc, (url,)):
        sessions = [_session(url), _session(url)]
        services = [{name: s.service(name) for name in SERVED_METHODS} for s in sessions]
        t_start = services[0]["TopoNao"].getTime()
        answered = {"value": 0, "error": 0, "running": 0}

        def fire(client: int, calls) -> None:
            for (service, method), args in calls:
                try:
                    future = services[client][service].call(method, *args, _async=True)
                except (RuntimeError, TypeError, OverflowError):  # qi's own encoding refused it
                    answered["error"] += 1
                    continue
                if not future.wait(500) == qi.FutureState.Running:
                    answered["error" if future.hasError() else "value"] += 1
                else:
                    answered["running"] += 1

        @settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
        @given(st.lists(_call, max_size=6), st.lists(_call, max_size=6))
        def interleaved(first, second):
            other = threading.Thread(target=fire, args=(1, second))
            other.start()
            fire(0, first)
            other.join(timeout=60)
            assert not other.is_alive()

        interleaved()
        t_end = services[1]["TopoNao"].getTime()
        assert t_end - t_start > 0.5  # the simulation went on (paced at 10x real time)
        angles = services[0]["ALMotion"].getAngles("Body", True)
        assert len(angles) == 26 and all(math.isfinite(a) for a in angles)
        assert answered["error"] > 0 and answered["value"] > 0
        for s in sessions:
            s.close()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
        stderr = proc.stderr.read()
    assert proc.returncode in (0, 1), stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and not metrics.get("reason")
    header = (out / "joints.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(out / "joints.csv", delimiter=",", skiprows=1)
    assert np.all(np.isfinite(rows))
    for name, (lo, hi) in JOINT_RANGE.items():
        cmd = rows[:, header.index(f"a/{name}/cmd")]
        assert np.all(cmd >= lo - 1e-6) and np.all(cmd <= hi + 1e-6), name


def test_parts_bound_the_tables(monkeypatch, tmp_path):
    """A run longer than a part writes each part as a run directory of its own, each with
    at most a part's frames and the next part's first (memory bounded however long it runs),
    contiguous in time; a last part too short to judge (under MIN_WINDOW_FRAMES frames) is
    not written: the part before goes on to the end (a run in one part is OUT itself); a
    non-loopback --listen is warned about; TopoNao.setTarget steers the controlled robot's pair."""
    from topo_nao.naoqi import server as server_module
    from topo_nao.scenario import load_scenario

    monkeypatch.setattr(server_module, "PART_S", 0.5)
    notes = []
    srv = server_module.Server(load_scenario("holding"), ["b"], "holding.yaml", speed=None, duration=1.2,
                               out_dir=tmp_path / "parts", log=notes.append)
    srv.listen("tcp://0.0.0.0:0")
    assert any("anyone who can reach this address can move" in n for n in notes)  # not loopback: said
    # b served, a topology controlled: a TopoNao target replaces hold's schedule (time starts with it)
    session = _session(srv.endpoints[0])
    session.service("TopoNao").setTarget("hold", -0.2, [0.5, 0.5], 0.3, 0.5)
    result = srv.run()
    session.close()
    # 0-0.5 s, then 0.5-1.0 s carried on to 1.2 s (1.0-1.2 s: 11 frames, too short to judge)
    assert [p.name for p in result.parts] == ["part-001", "part-002"] and result.simulated_s == pytest.approx(1.2)
    assert sorted(p.name for p in (tmp_path / "parts").iterdir()) == ["part-001", "part-002"]
    times, last = [], None
    for part in result.parts:
        rows = np.loadtxt(part / "joints.csv", delimiter=",", skiprows=1, ndmin=2)
        assert len(rows) <= round(0.5 / 0.02) + MIN_WINDOW_FRAMES
        if last is not None:  # the frame that ends a part starts the next
            assert np.array_equal(rows[0], last)
            rows = rows[1:]
        last = np.loadtxt(part / "joints.csv", delimiter=",", skiprows=1, ndmin=2)[-1]
        times.extend(rows[:, 0])
        metrics = json.loads((part / "metrics.json").read_text())
        assert metrics["status"] == "completed"
        # its own physics steps, part-002 carried on to the end counting from its own start
        frames = len(np.loadtxt(part / "joints.csv", delimiter=",", skiprows=1, ndmin=2))
        assert metrics["frames"] == frames and metrics["physics_steps"] == (frames - 1) * 10, part
        # each part's served entry counts its own calls: the one setTarget came in part-001
        # (part-002, carried on to the end, counts from its own start)
        calls = 1 if part.name == "part-001" else 0
        assert metrics["served"] == {"b": {"endpoint": srv.endpoints[0], "calls": calls, "errors": 0}}, part
    assert result.served == {"b": {"endpoint": srv.endpoints[0], "calls": 1, "errors": 0}}  # the whole run's
    assert np.allclose(np.diff(times), 0.02)
    assert times[0] == 0.0 and times[-1] == pytest.approx(1.2)
    target = result.metrics["pairs"][0]["target"]
    assert target["writhe"] == pytest.approx(-0.2) and target["center"] == pytest.approx([0.5, 0.5])
    one = server_module.Server(load_scenario("holding"), ["a"], "holding.yaml", speed=1000, duration=0.6,
                               out_dir=tmp_path / "one", log=notes.append)
    one.listen("tcp://127.0.0.1:0")
    result = one.run()  # 0-0.5 s, 0.5-0.6 s too short: one part of 0.6 s, OUT itself
    assert result.parts == [] and result.out_dir == tmp_path / "one" and not (tmp_path / "one" / "part-001").exists()
    metrics = json.loads((tmp_path / "one" / "metrics.json").read_text())
    assert metrics["frames"] == 31 and "part" not in metrics
    assert "duration: 0.6" in (tmp_path / "one" / "scenario.yaml").read_text()


def test_each_part_is_a_run_directory_of_its_own(monkeypatch, tmp_path, capsys):
    """Every part of a long serve is a consistent run directory on the served run's clock:
    its scenario.yaml's duration is the part's end and (after the first) its hold window
    the part's span, as metrics.json's hold_window_s and ``part``, joints.csv's times and
    the warnings say; render, plot and export work on each (export's keys from the part's
    first frame, so playing it starts at once); the summary describes the whole serve."""
    import yaml

    from topo_nao.app.cli import main
    from topo_nao.naoqi import server as server_module

    monkeypatch.setattr(server_module, "PART_S", 0.5)
    out = tmp_path / "long"
    code = main(["serve", "holding", "--listen", "tcp://127.0.0.1:0", "--speed", "1000", "--duration", "1.6",
                 "--out", str(out)])
    stdout = capsys.readouterr().out
    assert code == 1, stdout  # a driven holder misses the hold
    assert "served run: status completed, 1.60 s simulated in 3 parts, success False" in stdout
    assert "the last part's summary (part-003, 1.00-1.60 s):" in stdout
    assert f"run directory: {out} (3 parts, part-001 to part-003)" in stdout
    spans = [(0.0, 0.5), (0.5, 1.0), (1.0, 1.6)]
    for k, (t0, t1) in enumerate(spans, start=1):
        part = out / f"part-{k:03d}"
        scenario = yaml.safe_load((part / "scenario.yaml").read_text())
        metrics = json.loads((part / "metrics.json").read_text())
        rows = np.loadtxt(part / "joints.csv", delimiter=",", skiprows=1, ndmin=2)
        assert scenario["duration"] == pytest.approx(t1) and metrics["part"] == {"number": k, "start_s": t0,
                                                                                 "end_s": pytest.approx(t1)}
        assert rows[0, 0] == pytest.approx(t0) and rows[-1, 0] == pytest.approx(t1)
        assert metrics["frames"] == len(rows) and metrics["duration_s"] == pytest.approx(t1 - t0)
        # every count is the part's own: the physics steps of its frames' advances (10 a frame
        # for holding), its QP solves, no MuJoCo warning carried over from a part before
        substeps = round(scenario["control_dt"] / scenario["physics_dt"])
        assert metrics["physics_steps"] == (len(rows) - 1) * substeps, (k, metrics["physics_steps"])
        assert metrics["qp"]["solved"] + metrics["qp"]["fallback"] == len(rows)
        assert metrics["served"]["a"]["calls"] == 0 and metrics["served"]["a"]["errors"] == 0
        if k > 1:
            assert scenario["success"]["hold_window"] == pytest.approx([t0, t1])
            assert metrics["hold_window_s"] == pytest.approx([t0, t1]) and metrics["hold_window_frames"] == len(rows)
            assert not [w for w in metrics.get("warnings", []) if "hold window" in w], metrics["warnings"]
    # a part's scenario.yaml is a record of the scene served (a driven by its client, so no
    # robot controlled), not a file to run: validate refuses it as it does any served
    # run's with no robot left controlled (docs/naoqi.md says why it is not made to pass)
    capsys.readouterr()
    assert main(["validate", str(out / "part-002" / "scenario.yaml")]) == 2
    assert "robots: no robot is controlled" in capsys.readouterr().err
    assert main(["render", str(out / "part-002"), "--out", str(tmp_path / "p2.gif"), "--size", "80x60", "--fps",
                 "10"]) == 0
    assert "(6 frames" in capsys.readouterr().out  # 0.5-1.0 s at 10 fps, from the part's start
    assert main(["plot", str(out / "part-003"), "--out", str(tmp_path / "p3.png")]) == 0
    assert main(["export", str(out / "part-002"), "--robot", "a", "--out", str(tmp_path / "p2.json")]) == 0
    # its messages name the served run's clock beside the file's own (keys from 0)
    assert "up to t = 0.50 s; the served run's 0.50-1.00 s" in capsys.readouterr().out
    from topo_nao.export.trajectory import Violation

    late = Violation("range", "HeadYaw", 0.3, 2.2, "[-2.0857, 2.0857] rad")
    assert late.text(0.5).startswith("HeadYaw at t = 0.300 s (0.800 s on the served run's clock): 2.2000 rad")
    assert late.text() == str(late) and "served run" not in str(late)
    traj = json.loads((tmp_path / "p2.json").read_text())
    header = (out / "part-002" / "joints.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(out / "part-002" / "joints.csv", delimiter=",", skiprows=1, ndmin=2)
    assert traj["timeLists"][0][0] == 0.02 and traj["timeLists"][0][-1] == pytest.approx(0.5)
    assert traj["start"][traj["names"].index("HeadYaw")] == rows[0, header.index("a/HeadYaw/cmd")]


def test_listen_urls_and_loopback():
    from topo_nao.naoqi.server import ServeError, endpoint_urls, is_loopback, parse_listen

    assert parse_listen("tcp://127.0.0.1:9559") == ("127.0.0.1", 9559)
    assert endpoint_urls("tcp://127.0.0.1:9559", 2) == ["tcp://127.0.0.1:9559", "tcp://127.0.0.1:9560"]
    assert endpoint_urls("tcp://localhost:0", 2) == ["tcp://localhost:0", "tcp://localhost:0"]
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("[::1]") and is_loopback("127.5.0.1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10") and not is_loopback("nao.local")
    for bad in ("http://127.0.0.1:9559", "tcp://127.0.0.1", "tcp://127.0.0.1:99999", "tcp://a b:1", ""):
        with pytest.raises(ServeError):
            parse_listen(bad)


def test_serve_refuses_a_bad_url_and_a_taken_port(capsys):
    """Exit 2 with one line: a URL that is not tcp://HOST:PORT (before the scene is built),
    a port another process listens on."""
    from topo_nao.app.cli import main

    assert main(["serve", "holding", "--listen", "http://127.0.0.1:9559"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected tcp://HOST:PORT" in err[0]
    other = qi.Session()
    other.listenStandalone("tcp://127.0.0.1:0")
    url = other.endpoints()[0]
    try:
        assert main(["serve", "holding", "--listen", url, "--duration", "1"]) == 2
    finally:
        other.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot listen" in err[0] and "in use" in err[0]


def test_serve_duration_is_whole_control_frames(tmp_path, capsys):
    """``serve --duration`` is checked as ``run --duration`` is (the same check): a duration
    that is not a whole number of control frames, or shorter than one, is exit 2 with one
    line naming --duration, before anything is served or written."""
    from topo_nao.app.cli import main

    for duration, said in (("0.55", "27.5 control frames"), ("0.01", "shorter than one control step")):
        out = tmp_path / f"served-{duration}"
        code = main(["serve", "holding", "--listen", "tcp://127.0.0.1:0", "--speed", "1000", "--duration", duration,
                     "--out", str(out)])
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("--duration: ") and said in err[0], captured
        assert "robot a:" not in captured.out and not out.exists()
        assert main(["run", "holding", "--duration", duration, "--no-recording", "--out", str(out)]) == 2
        assert capsys.readouterr().err.strip() == err[0]  # run says the same line


def test_a_stopped_serve_says_so_on_stderr_with_one_time_for_its_stop(tmp_path):
    """SIGTERM before --duration: exit 3 and, as ``run`` (README, exit codes), one line on
    stderr with the status, the reason of metrics.json and where the outputs are kept; the
    reason names the time of the last frame recorded, the time its summary ("... s
    simulated"), joints.csv and ``export`` give: one time, not the last frame's beside the
    next frame's."""
    out = tmp_path / "served"
    with served("holding", "--listen", "tcp://127.0.0.1:0", "--speed", "1", "--duration", "60",
                "--out", str(out)) as (proc, _):
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
        stderr = proc.stderr.read()
        stdout = "".join(proc.lines)
    metrics = json.loads((out / "metrics.json").read_text())
    assert proc.returncode == 3 and metrics["status"] == "aborted", stderr
    assert stderr.strip().splitlines()[-1:] == [
        f"topo-nao: serve aborted: {metrics['reason']}; what was recorded is kept in {out}"], stderr
    last = np.loadtxt(out / "joints.csv", delimiter=",", skiprows=1, ndmin=2)[-1, 0]
    assert metrics["duration_s"] == pytest.approx(last)
    assert metrics["reason"] == f"stopped by SIGTERM after the frame at t = {last:.2f} s"
    assert f"status aborted, success False, {last:.2f} s simulated" in stdout
    code, _, err = call("export", str(out), "--robot", "a", "--out", str(tmp_path / "a.json"))
    assert f"aborted at t = {last:.2f} s (stopped by SIGTERM after the frame at t = {last:.2f} s)" in err, err


@pytest.mark.parametrize("url", ["tcp://127.0.0.1:99999", "tcp://127.0.0.1", "127.0.0.1:9559", "tcp://127.0.0.1:0"])
def test_play_checks_its_url_at_once_as_serve_checks_listen(url, tmp_path, capsys):
    """``play --url`` that is not tcp://HOST:PORT with a port in 1-65535 is exit 2 at once
    (no 20 s of retries), one line naming --url: the check of ``serve --listen`` (one
    function), port 0 aside (a port to listen on, not to connect to)."""
    from topo_nao.app.cli import main

    began = time.monotonic()
    code = main(["play", str(_head_file(tmp_path / "head.json")), "--url", url])
    waited, (out, err) = time.monotonic() - began, capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and ": --url: " in lines[0] and "cannot reach" not in lines[0], err
    assert waited < 15.0 and "nothing answers yet" not in out  # not play's 20 s of retries (a loaded host's imports aside)
    if not url.endswith(":0"):  # serve --listen refuses it with the same words
        assert main(["serve", "holding", "--listen", url]) == 2
        assert capsys.readouterr().err.strip() == lines[0].replace("--url", "--listen")


def test_serve_duration_that_cuts_the_steps_is_refused(tmp_path, capsys):
    """``serve partner-steps --robot b --duration 1`` was accepted silently (a ended mid-step)
    where ``run --duration 1`` refuses: the same line naming --duration, exit 2, nothing
    served or written."""
    from topo_nao.app.cli import main

    file = str(DOCS.parents[1] / "examples" / "partner-steps.yaml")
    out = tmp_path / "served"
    code = main(["serve", file, "--robot", "b", "--listen", "tcp://127.0.0.1:0", "--speed", "1000", "--duration", "1",
                 "--out", str(out)])
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert code == 2 and err == ["--duration: robots.a.steps[1]: the robot stands again and hands back at 9 s, after "
                                 "the end of the run (1 s): a step needs 3 s from the middle (4 s more for each next "
                                 "one) and 1.8 s to come back; make duration at least 9"], captured
    assert not out.exists()
    assert main(["run", file, "--duration", "1", "--no-recording", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == err[0]  # run says the same line


def test_a_long_serves_parts_measure_their_own_steps(monkeypatch, tmp_path):
    """``robots.a.steps`` in a serve of b in parts: a later part's ``stepped_m`` was the
    previous part's offset (measured from the feet where the part started, not from the
    plan's footholds then). Each part gives how far its own steps moved each foothold: the
    right foot's 2 cm in the first part, the left's in the second, none in the third."""
    from topo_nao.app.cli import main
    from topo_nao.naoqi import server as server_module

    monkeypatch.setattr(server_module, "PART_S", 4.0)
    file = tmp_path / "alone.yaml"
    file.write_text(json.dumps({
        "name": "alone", "mode": "dynamic", "duration": 9.6,
        "robots": {"a": {"x": 0.0, "y": 0.0, "yaw": 0.0, "keyframe": "stand",
                         "steps": [{"foot": "right", "forward": 0.02}, {"foot": "left", "forward": 0.02}]},
                   "b": {"x": 1.0, "y": 0.0, "yaw": 0.0, "keyframe": "stand"}},
        "recording": {"enabled": False}, "success": {"upright": True}}))
    out = tmp_path / "served"
    code = main(["serve", str(file), "--robot", "b", "--listen", "tcp://127.0.0.1:0", "--speed", "1000",
                 "--duration", "9.6", "--out", str(out)])
    assert code in (0, 1) and (out / "part-003").is_dir()
    moved = []
    for k in (1, 2, 3):
        holds = json.loads((out / f"part-{k:03d}" / "metrics.json").read_text())["robots"]["a"]["footholds"]
        moved.append((holds["r_sole"]["stepped_m"], holds["l_sole"]["stepped_m"]))
    (r1, l1), (r2, l2), (r3, l3) = moved
    assert r1 == pytest.approx(0.02, abs=0.002) and l1 < 1e-6, moved
    assert r2 < 1e-6 and l2 == pytest.approx(0.02, abs=0.002), moved
    assert r3 < 1e-6 and l3 < 1e-6, moved
