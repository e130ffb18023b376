"""The quick sweep the sweep tests run (holding cut to 0.6 s, recording off, criteria that
cannot depend on the controller's tuning) and the helpers they share: the command line as
a process, ``batch`` in this process, the summary's rows and the live worker processes."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

from cli_inputs import call  # noqa: E402


CLI = [sys.executable, "-m", "topo_nao.app.cli"]


def batch_here(*args: str) -> subprocess.CompletedProcess:
    """``topo-nao batch ARGS`` through cli.main in this process: its exit code, stdout and
    stderr lines (the runs are in worker processes as always). The progress lines and the
    signal tests need the command as a process of its own."""
    code, out, err = call("batch", *args)
    return subprocess.CompletedProcess(["topo-nao", "batch", *args], code, out, err)

BASE = """\
name: base
duration: 1.0
robots:
  a: {x: 0.0}
  b: {x: 0.17, controlled: false}
pairs:
  - name: hold
    paths: [a/l_hand-r_hand, b/head-l_foot]
    schedule:
      - {time: 0.0, from_current: true}
      - {time: 1.0, writhe: -0.4, center: [0.5, 0.3], density: 0.6}
"""

# Four 0.6 s runs of holding, the hold judged over all of it (31 frames, a window must hold 25):
# max_foot_slip_m 1.0 always passes, 0.0 always misses; every
# other criterion relaxed so that the outcome does not depend on the controller's tuning.
QUICK = """\
base: holding
seed: 0
timeout: {timeout}
overrides:
  duration: 0.6
  recording: {{enabled: false}}
  success: {{hold_window: [0.0, null], writhe_min_abs: 0.0, writhe_error_max: 10.0, max_penetration_m: 1.0,
             center_error_max: 1.0, density_error_max: 1.57, contact_fraction_min: 0.0,
             contact_force_min: 0.0}}
grid:
  robots.b.x: [0.16, 0.18]
  success.max_foot_slip_m: [1.0, 0.0]
"""


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def rows_of(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def worker_pids(fragment: str) -> list[int]:
    """Live sweep worker processes whose command line mentions ``fragment``."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                state = next(line for line in (proc / "status").read_text().splitlines() if line.startswith("State"))
            except (OSError, StopIteration):
                continue
            if "topo_nao.sweep.worker" in cmd and fragment in cmd and "zombie" not in state:
                pids.append(int(proc.name))
    return pids
