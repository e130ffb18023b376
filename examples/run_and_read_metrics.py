"""Run a built-in scenario, read its metrics, and check robot a's trajectory for a Nao.

    python examples/run_and_read_metrics.py [OUT_DIR]

Runs `holding` (robot a puts its arms around robot b, MuJoCo physics) shortened to 5 s,
prints the reached topology coordinates against their targets and the success criteria
from the metrics, then reads a's commanded joint angles from the run's joints.csv and
checks them against every Nao V3.3 limit (what `topo-nao export` does before writing).
"""

import sys
import tempfile
from pathlib import Path

import topo_nao


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()) / "holding"
    scenario = topo_nao.load_scenario("holding", {"duration": 5.0})
    result = topo_nao.run_scenario(scenario, out, recording=False, progress=False)
    m = result.metrics
    pair = m["pairs"][0]
    print(f"{m['scenario']}: {m['frames']} frames, success {m['success']} (exit code {result.exit_code})")
    print(f"  pair {pair['name']}: writhe {pair['final']['writhe']:+.3f} (target {pair['target']['writhe']:+.3f}), "
          f"density {pair['final']['density']:.3f} (target {pair['target']['density']:.3f})")
    print(f"  max penetration {1e3 * m['max_penetration_m']:.2f} mm, control frame median "
          f"{m['timing_ms']['control']['median']:.2f} ms")
    for name, c in m["criteria"].items():
        print(f"  {'ok  ' if c['passed'] else 'MISS'} {name}: {c['value']} (threshold {c['threshold']})")

    traj = topo_nao.robot_trajectory(out, "a")
    violations = topo_nao.check_trajectory(traj)
    print(f"  robot a: {len(traj.names)} NAOqi joints, {len(traj.times[0])} keys; "
          + (f"first violation: {violations[0]}" if violations else "inside every Nao V3.3 limit"))
    return 0 if m["status"] == "completed" and not violations else 1


if __name__ == "__main__":
    sys.exit(main())
