"""The robustness sweeps of the holds (issue 20: the four, and the neck hold's reach
envelope) and the partner's control (b alone), each run as a 3-run version: the same sweep
file with 3 draws and a shorter duration, through the same runner; what summary.json and summary.csv then say about falls, their
cause, invalid draws and contact forces. The full sweeps are for the docs (docs/holding.md)
and whoever checks them."""

from __future__ import annotations

import csv
import json

import pytest
import yaml

from topo_nao.scenario import builtin_scenarios
from topo_nao.sweep import load_sweep, run_sweep
from topo_nao.sweep.schema import resolve_sweep_path

SHORTER = {"sweep-robust-partner": 6.0, "sweep-robust-partner-alone": 6.0, "sweep-robust-holding": 6.0,
           "sweep-robust-mutual-hold": 6.0, "sweep-robust-neck-hold": 11.0, "sweep-robust-neck-reach": 11.0}
"""Each sweep's duration in its 3-run version [s]: the hold window and the push kept in."""


def _three_runs(name: str, tmp_path):
    data = yaml.safe_load(resolve_sweep_path(name).read_text())
    data["base"] = str(builtin_scenarios()[data["base"]])
    data["random"]["samples"] = 3 if "grid" not in data else 2
    data["overrides"]["duration"] = SHORTER[name]
    path = tmp_path / f"{name}-3.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return run_sweep(load_sweep(path), tmp_path / "out", workers=2, progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHORTER))
def test_a_three_run_robust_sweep_reports_falls_causes_and_forces(name, tmp_path):
    result = _three_runs(name, tmp_path)
    s = result.summary
    assert s["runs"] == 3 if name != "sweep-robust-mutual-hold" else s["runs"] == 4
    assert s["finished"] + s["invalid"] == s["runs"] and s["not_run"] == 0
    rows = list(csv.DictReader((result.out_dir / "summary.csv").open()))
    counted = [r for r in rows if r["status"] in ("ok", "failed")]
    fallen = [r["name"] for r in counted if r["fell"]]
    assert s["falls"] == len(fallen) and s["fallen_runs"] == fallen  # the runs that fell, named
    assert s["invalid"] == sum(r["status"] == "invalid" for r in rows)
    assert s["success_rate"] == (s["ok"] / s["finished"] if s["finished"] else None)
    if name == "sweep-robust-partner":  # every run has its frozen peer: falls it did not cause are told apart
        assert all(r["frozen_fell"] in ("true", "false") for r in counted)
        caused = sum(r["controller_caused_fall"] == "true" for r in counted)
        assert s["controller_caused_falls"] == caused <= s["falls"]
        metrics = [json.loads((result.out_dir / "runs" / r["name"] / "metrics.json").read_text()) for r in counted]
        assert all("frozen_min_writhe_error" not in m["criteria"] for m in metrics)  # removed by the sweep
    else:
        assert s["controller_caused_falls"] is None  # no frozen comparison in the base
    forces = [float(r["p95_force_n"]) for r in counted]
    assert s["contact_forces"]["p95_force_n"]["max"] == pytest.approx(max(forces)) if forces else True
    peaks = [float(r["frame_peak_force_n"]) for r in counted]
    assert all(p >= q for p, q in zip(peaks, forces))
