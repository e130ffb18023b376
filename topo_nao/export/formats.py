"""Run directories to files a Nao plays: reading joints.csv, writing and reading trajectories.

The I/O around `topo_nao.export.trajectory` (which holds the checks): `robot_trajectory` reads a
run directory's ``scenario.yaml`` and ``joints.csv`` into a `Trajectory` of one Nao's 25
motors (their commanded angles, frame 1 onward at the control frames' times; frame 0 is
``start``); `write_trajectory` writes it as NAOqi JSON or CSV; `read_trajectory` reads
either back; `run_ended_early` says how a run that did not complete ended (from its
``metrics.json``). Problems with the input raise `InputError` with one line
``<file>: <field>: <problem>``.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import yaml

from topo_nao.errors import InputError
from topo_nao.files import is_file, not_a_file, write_atomic
from topo_nao.robots import index
from topo_nao.robots.nao_limits import NAO, is_nao
from topo_nao.export.trajectory import NAOQI_MOTORS, Trajectory, TrajectoryError, from_frames, from_naoqi

FORMATS = ("naoqi", "csv")


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_joints_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """(column names, rows (frames, columns)) of a run's joints.csv.

    Raises:
        InputError: missing, empty, or rows that are not numbers of the header's width.
    """
    problem = not_a_file(path)
    if problem is not None:
        raise InputError([f"{path}: (file): {problem} (written by `topo-nao run` into every run directory)"])
    text = path.read_text()
    lines = text.splitlines()
    if len(lines) < 2:
        raise InputError([f"{path}: (rows): no frames"])
    header = lines[0].split(",")
    if header[0] != "time":
        raise InputError([f"{path}: (header): expected 'time' first, got {header[0]!r}"])
    rows = np.empty((len(lines) - 1, len(header)))
    for k, line in enumerate(lines[1:]):
        cells = line.split(",")
        if len(cells) != len(header):
            raise InputError([f"{path}: line {k + 2}: {len(cells)} values for {len(header)} columns"])
        try:
            rows[k] = [float(c) for c in cells]
        except ValueError:
            column = next(i for i, c in enumerate(cells) if not _is_float(c))
            raise InputError([f"{path}: line {k + 2}: column {header[column][:80]!r}: {cells[column][:60]!r} is not "
                              "a number"]) from None
    return header, rows


def check_run_dir(run_dir: Path) -> None:
    """Raise InputError unless ``run_dir`` is a folder holding a ``scenario.yaml``: what a
    command that reads a run's outputs (export, render, plot) says of anything else."""
    if not run_dir.is_dir():
        problem = "is a file, not a directory" if is_file(run_dir) else "missing"
        raise InputError([f"{run_dir}: (directory): {problem} (a run's directory: `topo-nao run` writes one "
                          "under runs/, or where --out says)"])
    problem = not_a_file(run_dir / "scenario.yaml")
    if problem is not None:
        raise InputError([f"{run_dir / 'scenario.yaml'}: (file): {problem} (is {run_dir} a run directory?)"])


def _scenario_robots(run_dir: Path) -> dict[str, dict]:
    check_run_dir(run_dir)
    path = run_dir / "scenario.yaml"
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError([f"{path}: (file): not YAML ({str(exc).splitlines()[0]})"]) from None
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, dict):
        raise InputError([f"{path}: robots: missing"])
    return robots


def run_ended_early(run_dir: Path) -> str | None:
    """How a run that did not complete ended, from its metrics.json: ``"aborted at t = 1.84
    s (interrupted (Ctrl-C))"`` for a status other than ``completed`` (its joints.csv, and so
    its trajectory, stop there); None for a completed run or a missing or unreadable
    metrics.json."""
    try:
        metrics = json.loads((Path(run_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    status = metrics.get("status") if isinstance(metrics, dict) else None
    if not isinstance(status, str) or status == "completed":
        return None
    t = metrics.get("duration_s")
    start = (metrics.get("part") or {}).get("start_s", 0.0) if isinstance(metrics.get("part"), dict) else 0.0
    if isinstance(t, (int, float)) and isinstance(start, (int, float)) and not isinstance(t, bool):
        t += start  # a part of a served run: its times are the served run's, from its start
    at = f" at t = {t:.2f} s" if isinstance(t, (int, float)) and not isinstance(t, bool) else ""
    reason = metrics.get("reason")
    return f"{status}{at}" + (f" ({reason})" if isinstance(reason, str) and reason and reason != status else "")


def run_clock_start(run_dir: Path) -> float:
    """Where a run's exported trajectory starts on the run's clock [s]: a part of a served
    run, whose times are the served run's, its ``part.start_s`` (metrics.json); else 0 (also
    for a missing or unreadable metrics.json)."""
    try:
        metrics = json.loads((Path(run_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return 0.0
    part = metrics.get("part") if isinstance(metrics, dict) else None
    start = part.get("start_s") if isinstance(part, dict) else None
    return float(start) if isinstance(start, (int, float)) and not isinstance(start, bool) and start > 0 else 0.0


SOURCES = ("cmd", "meas")
"""What a trajectory of a run is made of: the commanded servo targets or the measured angles
(joints.csv's ``<robot>/<joint>/cmd`` and ``/meas`` columns)."""


def robot_trajectory(run_dir: Path, robot: str = "a", source: str = "cmd", given_as: str = "robot") -> Trajectory:
    """The trajectory of one Nao of a run: its 25 motors' ``cmd`` (servo targets) or
    ``meas`` angles; keys at the control frames from frame 1, frame 0 as ``start``, timed
    from frame 0 (a part of a served run, whose times start later, plays from its start).
    ``given_as`` names where ``robot`` came from in the messages (``--robot`` for
    ``topo-nao export``): a robot the run does not have is its fault, not the run's.

    Raises:
        ValueError: ``source`` is neither ``cmd`` nor ``meas``.
        InputError: not a run directory, no such robot (``"<given_as>: no robot 'c' in RUN
            (robots: a, b)"``), not a Nao, a corrupt joints.csv.
    """
    if source not in SOURCES:
        raise ValueError(f"source: {source!r}; one of {', '.join(SOURCES)} (the servo targets or the measured angles)")
    run_dir = Path(run_dir)
    robots = _scenario_robots(run_dir)
    if robot not in robots:
        raise InputError([f"{given_as}: no robot {robot!r} in {run_dir} (robots: {', '.join(robots)})"])
    if not is_nao((robots[robot] or {}).get("model", NAO)):
        raise InputError([f"{given_as}: robot {robot!r} of {run_dir} is a {robots[robot]['model']!r}, "
                          "not a Nao: nothing to export"])
    path = run_dir / "joints.csv"
    header, rows = read_joints_csv(path)
    cols = []
    for name in NAOQI_MOTORS:
        key = index.scoped(robot, f"{name}/{source}")
        if key not in header:
            raise InputError([f"{path}: (header): no column {key!r}"])
        cols.append(header.index(key))
    times = rows[:, 0]
    if len(times) and times[0] != 0.0:  # a part of a served run starts later: its keys from its first frame
        times = np.round(times - times[0], 9)
    try:
        return from_frames(NAOQI_MOTORS, times, rows[:, cols])
    except TrajectoryError as exc:
        raise InputError([f"{path}: {exc}"]) from None


def trajectory_text(traj: Trajectory, fmt: str = "naoqi") -> str:
    """The file text: NAOqi JSON (`Trajectory.to_naoqi`) or CSV (``time`` [s] and one
    column per joint [rad], the start pose as the row at t = 0; common key times only)."""
    if fmt == "naoqi":  # one key per line, each list on one line
        lines = [f" {json.dumps(k)}: " + (json.dumps(v) if not isinstance(v, list) or not v or not isinstance(v[0], list)
                                          else "[\n" + ",\n".join(f"  {json.dumps(x)}" for x in v) + "\n ]")
                 for k, v in traj.to_naoqi().items()]
        return "{\n" + ",\n".join(lines) + "\n}\n"
    if fmt != "csv":
        raise ValueError(f"unknown format {fmt!r}; formats: {', '.join(FORMATS)}")
    times = traj.times[0]
    if any(len(t) != len(times) or not np.array_equal(t, times) for t in traj.times):
        raise ValueError("CSV needs the same key times for every joint")
    buf = io.StringIO()
    buf.write(",".join(("time",) + traj.names) + "\n")
    rows = np.column_stack([times] + list(traj.angles))
    if traj.start is not None:
        rows = np.vstack([np.concatenate([[0.0], traj.start]), rows])
    np.savetxt(buf, rows, fmt="%.9g", delimiter=",")
    return buf.getvalue()


def write_trajectory(traj: Trajectory, path: Path, fmt: str = "naoqi") -> None:
    """Write `trajectory_text` to ``path`` atomically."""
    write_atomic(Path(path), trajectory_text(traj, fmt))


def read_trajectory(path: Path, field: str = "(file)") -> Trajectory:
    """A NAOqi JSON (``.json``) or CSV trajectory file (``trajectory_text``'s formats; a
    CSV row at t = 0 is the start pose); ``field`` names where the path came from in the
    message of a missing file or a directory (a flag: ``--check``).

    Raises:
        InputError: missing, a directory, unreadable, or not a trajectory.
    """
    path = Path(path)
    problem = not_a_file(path, "trajectory file")
    if problem is not None:
        raise InputError([f"{path}: {field}: {problem}"])
    text = path.read_text(errors="replace")
    try:
        if path.suffix.lower() == ".csv":
            return _read_csv(text)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise TrajectoryError("(file)", f"not JSON ({exc.msg} at line {exc.lineno})") from None
        return from_naoqi(data)
    except TrajectoryError as exc:
        raise InputError([f"{path}: {exc}"]) from None


def _read_csv(text: str) -> Trajectory:
    rows = list(csv.reader(io.StringIO(text)))
    if len(rows) < 2 or not rows[0] or rows[0][0] != "time":
        raise TrajectoryError("(header)", "expected a header 'time,<joint>,...' and at least one row")
    names = rows[0][1:]
    values = []
    for k, row in enumerate(rows[1:]):
        if len(row) != len(rows[0]):
            raise TrajectoryError(f"line {k + 2}", f"{len(row)} values for {len(rows[0])} columns")
        try:
            values.append([float(c) for c in row])
        except ValueError:
            raise TrajectoryError(f"line {k + 2}", "not a number") from None
    table = np.array(values)
    first = 1 if table[0, 0] == 0.0 else 0  # a row at t = 0 is the start pose
    data = {"names": names, "timeLists": [table[first:, 0].tolist()] * len(names),
            "angleLists": [table[first:, j + 1].tolist() for j in range(len(names))]}
    if first:
        data["start"] = table[0, 1:].tolist()
    return from_naoqi(data)
