"""Sweeps over overrides: sweep-push varies the force its overrides add, and a grid may index only
what the overrides add."""

from __future__ import annotations

import pytest
import yaml

from topo_nao.errors import ScenarioError
from topo_nao.scenario import parse_scenario


PUSH = {"body": "a/torso", "force": [-12.0, 0.0, 0.0], "start": 5.0, "duration": 0.2}


def test_sweep_push_varies_the_force_its_overrides_add():
    from topo_nao.sweep import expand_sweep, load_sweep

    runs = expand_sweep(load_sweep("sweep-push"))
    assert len(runs) == 48
    forces = {tuple(r.params["disturbances[0].force"]) for r in runs}
    for m in (6.0, 10.0, 12.0, 16.0):
        assert {(-m, 0.0, 0.0), (m, 0.0, 0.0), (0.0, -m, 0.0), (0.0, m, 0.0)} <= forces
    sc = parse_scenario(runs[3].data, file="sweep-push.yaml")
    assert sc.disturbances[0].body == "a/torso" and sc.disturbances[0].start == 5.0
    assert sc.disturbances[0].duration == 0.2 and sc.disturbances[0].force == (-12.0, 0.0, 0.0)


def test_a_sweep_grid_may_index_only_what_its_overrides_add(tmp_path):
    from topo_nao.sweep import load_sweep

    sweep = {"base": "holding", "overrides": {"disturbances": [PUSH]},
             "grid": {"disturbances[1].force": [[1.0, 0.0, 0.0]]}}
    path = tmp_path / "bad-push.yaml"
    path.write_text(yaml.safe_dump(sweep))
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    assert info.value.problems == [f"{path}: grid.disturbances[1].force: index 1 is out of range; "
                                   "disturbances has 1 entry in holding.yaml with the overrides"]
    del sweep["overrides"]
    path.write_text(yaml.safe_dump({**sweep, "grid": {"disturbances[0].force": [[1.0, 0.0, 0.0]]}}))
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    assert info.value.problems == [f"{path}: grid.disturbances[0].force: disturbances is absent in "
                                   "holding.yaml; cannot index it (the overrides may set it)"]


def test_a_sweep_may_vary_a_field_of_a_mapping_its_overrides_give(tmp_path):
    """As for a list: an override that gives a mapping (robots.b.place) and a range on one
    of its fields; the runs have the drawn value. An override of that very path overlaps."""
    from topo_nao.scenario import load_yaml, scenario_dir
    from topo_nao.sweep import expand_sweep, load_sweep

    base = load_yaml(scenario_dir() / "holding.yaml")
    base["robots"]["b"] = {"keyframe": "stand", "controlled": False}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    sweep = {"base": "base.yaml", "overrides": {"duration": 5.0, "robots.b.place": {"relative_to": "a", "distance": 0.17}},
             "random": {"samples": 2, "ranges": {"robots.b.place.distance": [0.16, 0.18]}}}
    path = tmp_path / "place.yaml"
    path.write_text(yaml.safe_dump(sweep))
    runs = expand_sweep(load_sweep(path))
    assert [r.data["robots"]["b"]["place"] for r in runs] == [
        {"relative_to": "a", "distance": r.params["robots.b.place.distance"]} for r in runs]
    assert all(0.16 <= r.params["robots.b.place.distance"] <= 0.18 for r in runs)
    sweep["overrides"] = {"robots.b.place": {"relative_to": "a"}, "robots.b.place.distance": 0.17}
    path.write_text(yaml.safe_dump(sweep))
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    assert info.value.problems == [f"{path}: random.ranges.robots.b.place.distance: robots.b.place.distance is also "
                                   "set by overrides.robots.b.place.distance"]
