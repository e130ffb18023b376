"""Pushes (sim.schedules.Pushes): a disturbance acts over its window through xfrc_applied."""

from __future__ import annotations

import numpy as np

from scenario_data import KeptFrames, pushed_run as _pushed_run  # noqa: E402


def test_a_push_acts_over_its_window_through_xfrc_applied():
    """30 N forward on a's torso for 0.1 s (3 N s on 5 kg) moves it forward by centimetres
    against the same run unpushed; the force is on in exactly the frames of its window and
    cleared from xfrc_applied afterwards."""
    frames = KeptFrames()
    pushed = _pushed_run([30.0, 0.0, 0.0], [frames])
    calm = _pushed_run([0.0, 0.0, 0.0])
    torso = pushed.model.body("a/torso").id
    ahead = pushed.data.xpos[torso, 0] - calm.data.xpos[torso, 0]
    assert ahead > 0.01
    assert np.abs(pushed.data.xpos[torso, 1] - calm.data.xpos[torso, 1]) < 0.2 * ahead
    on = [round(f.time, 3) for f in frames.frames if np.any(f.disturbances[0][3])]
    assert on == [0.2, 0.22, 0.24, 0.26, 0.28]
    assert [row["push_force_n"] for row in pushed.observer.series_dicts() if row["push_force_n"] > 0] == [30.0] * 5
    assert not np.any(pushed.data.xfrc_applied)
    k, body, origin, force = frames.frames[11].disturbances[0]
    assert body == "a/torso" and np.allclose(force, [30.0, 0.0, 0.0])
    np.testing.assert_allclose(origin, frames.frames[11].body_xpos[torso], atol=0.05)  # at the torso's CoM
