"""The diagnosis when a target stalls (control/diagnosis.py, metrics.json pairs[k].diagnosis)
and what a pair's criteria do not judge (pairs[k].not_judged): issue 24 item 5."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml

from topo_nao.control.diagnosis import ROW_FAMILIES, _count_active, objective_step, rows_at_bound
from topo_nao.observe.criteria import HOLD_ASPECTS, not_judged
from topo_nao.observe.results import sign_hint, stall_words

from cli_inputs import call  # noqa: E402


def test_objective_step_is_the_equality_constrained_minimiser():
    """Known value: the KKT solution of min ½ xᵀHx + gᵀx s.t. Ax = b, checked against the
    null-space solution; the frozen dofs stay 0."""
    rng = np.random.default_rng(3)
    nv, act = 9, np.array([1, 2, 4, 5, 6, 8])
    M = rng.normal(size=(nv, nv))
    H, g = M @ M.T + nv * np.eye(nv), rng.normal(size=nv)
    A, b = rng.normal(size=(2, nv)), rng.normal(size=2)
    x = objective_step(H, g, A, b, act)
    assert np.all(x[np.setdiff1d(np.arange(nv), act)] == 0)
    Aa, Ha, ga = A[:, act], H[np.ix_(act, act)], g[act]
    x0 = np.linalg.lstsq(Aa, b, rcond=None)[0]
    Z = np.linalg.svd(Aa)[2][2:].T  # null space of Aa
    z = np.linalg.solve(Z.T @ Ha @ Z, -Z.T @ (Ha @ x0 + ga))
    assert np.allclose(x[act], x0 + Z @ z, atol=1e-10)
    assert np.allclose(objective_step(H, g, None, None, act)[act], np.linalg.solve(Ha, -ga))
    # H not positive definite on the active dofs: the compiled path refuses, the KKT
    # system answers (the same stationary point)
    Hi = H.copy()
    Hi[np.ix_(act, act)] -= 3 * np.linalg.eigvalsh(Ha).max() * np.eye(len(act)) / 2
    xi = objective_step(Hi, g, A, b, act)
    assert np.allclose(A @ xi, b) and np.allclose(Z.T @ (Hi[np.ix_(act, act)] @ xi[act] + ga), 0, atol=1e-9)


def test_rows_at_bound():
    C = np.eye(4)
    dq = np.array([1.0, 0.5, -1.0, 0.0])
    lower = np.array([-np.inf, -1.0, -1.0, -np.inf])
    upper = np.array([1.0, 1.0, np.inf, np.inf])
    assert rows_at_bound(C, lower, upper, dq).tolist() == [True, False, True, False]


def test_the_compiled_family_count_agrees_with_rows_at_bound():
    """What StallDiagnosis.add computes per frame (compiled) against the plain definition,
    on random rows with some steps placed exactly at a bound, some rows inactive."""
    rng = np.random.default_rng(7)
    counts = np.zeros(len(ROW_FAMILIES) + 1, dtype=np.int64)
    expected = np.zeros_like(counts)
    for _ in range(200):
        n_in, nv = 12, 8
        C, dq = rng.normal(size=(n_in, nv)), rng.normal(size=nv)
        row = C @ dq
        lower, upper = row - rng.uniform(0, 1, n_in), row + rng.uniform(0, 1, n_in)
        at_upper, at_lower = rng.random(n_in) < 0.05, rng.random(n_in) < 0.05
        upper[at_upper], lower[at_lower] = row[at_upper], row[at_lower]
        inactive = rng.random(n_in) < 0.3
        lower[inactive], upper[inactive] = -np.inf, np.inf
        family = rng.integers(0, len(ROW_FAMILIES), n_in)
        active = np.array([0, 2, 3, 5])
        box_lo, box_hi = dq - rng.uniform(0, 1, nv), dq + rng.uniform(0, 1, nv)
        if rng.random() < 0.3:
            k = rng.choice(active)
            box_lo[k] = dq[k]
        mask = _count_active(C, lower, upper, box_lo, box_hi, dq, active, family, counts)
        at = rows_at_bound(C, lower, upper, dq)
        flags = [bool(at[family == f].any()) for f in range(len(ROW_FAMILIES))]
        flags.append(bool(rows_at_bound(None, box_lo[active], box_hi[active], dq[active]).any()))
        assert [bool(mask & (1 << f)) for f in range(len(flags))] == flags
        expected += flags
    assert counts.tolist() == expected.tolist() and 0 < counts.min() and counts.max() < 200  # both cases met


@pytest.mark.parametrize("success, contact_keys, expected", [
    ({"writhe_error_max": 0.1}, (), ["center", "density", "contact"]),
    ({"writhe_min_abs": 0.3, "center_error_max": 0.1, "density_error_max": 0.2, "contact_fraction_min": 0.8}, (), []),
    ({"writhe_error_max": 0.1, "contact_force_min": 0.3}, ("a-c",), ["center", "density", "contact"]),
    ({"upright": True, "max_penetration_m": 0.003}, (), list(HOLD_ASPECTS)),
    ({"frozen_min_writhe_error": 0.19, "controlled_writhe_error_max": 0.1}, (), ["center", "density", "contact"]),
])
def test_not_judged_lists_what_no_criterion_judges(success, contact_keys, expected):
    assert not_judged(success, "a-b", contact_keys) == expected


def _one_arm(tmp_path, name, writhe, facing=False):
    b = {"place": {"relative_to": "a", "distance": 0.22, "facing": True}} if facing else {"x": 0.17}
    data = {"description": f"a's left arm around b's trunk, writhe {writhe}", "duration": 5.0,
            "robots": {"a": {}, "b": {**b, "controlled": False}},
            "pairs": [{"name": "hold", "paths": ["a/l_hand-l_foot", "b/head-l_foot"],
                       "schedule": [{"time": 0.0, "from_current": True},
                                    {"time": 3.0, "writhe": writhe, "center": [0.5, 0.5], "density": 0.0}]}],
            "success": {"writhe_error_max": 0.1}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / name
    args = ("run", str(path), "--no-recording", "--out", str(out))
    proc = subprocess.CompletedProcess(args, *call(*args))  # in this process: the same exit code and stdout
    return proc, json.loads((out / "metrics.json").read_text())


def test_a_one_armed_hold_with_the_wrong_sign_names_the_rows_that_hold_it(tmp_path):
    """From behind, a/l_hand-l_foot around b/head-l_foot: w* = −0.3 is reached (exit 0, no
    diagnosis, but the center, density and contact it does not judge printed after the
    status line); w* = +0.3 asks the arm to wrap the other way: it stalls near 0 against
    a's own body and joint ranges, and the diagnosis says so, with the sign hint."""
    right, metrics = _one_arm(tmp_path, "right-sign", -0.3)
    assert right.returncode == 0, right.stdout + right.stderr
    pair = metrics["pairs"][0]
    assert "diagnosis" not in pair and pair["not_judged"] == ["center", "density", "contact"]
    lines = right.stdout.splitlines()
    assert lines[1] == "  pair hold: not judged: center, density, contact (no criterion sets them)", lines

    wrong, metrics = _one_arm(tmp_path, "wrong-sign", 0.3)
    assert wrong.returncode == 1, wrong.stdout + wrong.stderr
    diagnosis = metrics["pairs"][0]["diagnosis"]
    assert diagnosis["frames"] == metrics["hold_window_frames"]
    assert abs(diagnosis["writhe"]) < 0.1 and diagnosis["target_writhe"] == 0.3
    assert diagnosis["active_share"]["self_distance"] > 0.9 and diagnosis["active_share"]["joint_box"] > 0.9
    assert diagnosis["held_back_share"] > 0.5 and diagnosis["blocked"] == 0
    [warning] = metrics["warnings"]  # the terminal prints it; the stall's one line
    assert warning == ("pair hold missed writhe_error_max " f"{metrics['criteria']['writhe_error_max']['value']:.3g}"
                       " (allowed 0.1): " + stall_words(diagnosis) + sign_hint(diagnosis))
    [line] = [line for line in wrong.stdout.splitlines() if line.startswith("  warning: pair hold")]
    assert line == "  warning: " + warning
    assert "writhe stalled at +0.01 (target +0.30): self distance rows active on 100 %" in line, line
    assert line.endswith("— the target sign may be reversed for these path directions"), line


def test_a_hold_blocked_by_the_partners_body_says_so(tmp_path):
    """Face to face (b placed facing a at 22 cm), the same arm with w* = +0.3 presses on
    b: robot–robot distance rows active and the objective's own step blocked by b's body."""
    proc, metrics = _one_arm(tmp_path, "face", 0.3, facing=True)
    assert proc.returncode == 1
    diagnosis = metrics["pairs"][0]["diagnosis"]
    assert diagnosis["active_share"]["robot_distance"] > 0.9 and diagnosis["blocked_share"] > 0.5
    [line] = [line for line in proc.stdout.splitlines() if line.startswith("  warning: pair hold")]
    assert "robot–robot distance rows active on" in line and "blocked by b's body on" in line, line


def test_a_window_the_qp_mostly_failed_on_is_said_as_such():
    """With every frame of the window a QP fallback the rows' shares are all 0: the line said
    'no hard row active of the window's frames' (writhe_weight 1e6 on holding)."""
    diagnosis = {"writhe": -0.05, "target_writhe": -0.45, "writhe_error_trend_per_s": 0.0, "frames": 51,
                 "unsolved_frames": 51, "active_share": {"sigma": 0.0}, "held_back": 0, "held_back_share": 0.0,
                 "partner": "b", "blocked_share": 0.0}
    assert stall_words(diagnosis) == ("writhe stalled at -0.05 (target -0.45): the QP failed on 51 of the window's 51 "
                                      "frames (each fell back to Δq = 0: the controller did not move the robots "
                                      "there)")
    assert stall_words({**diagnosis, "unsolved_frames": 10}).endswith("no hard row active on any of the window's "
                                                                      "frames")


def test_a_hold_whose_holder_is_driven_from_outside_does_not_blame_the_rows():
    """A served run whose client never moved a (serve holding, no client) said 'writhe stalled
    …: no hard row active of the window's frames', the controller's rows of a robot it does
    not move."""
    from topo_nao.observe.results import stall_warnings

    diagnosis = {"holder": "a", "partner": "b", "writhe": -0.23, "target_writhe": -0.45, "frames": 100,
                 "unsolved_frames": 0, "writhe_error_trend_per_s": 0.0, "active_share": {}, "held_back": 0,
                 "held_back_share": 0.0, "blocked_share": 0.0}
    metrics = {"criteria": {"writhe_error_max": {"value": 0.22, "threshold": 0.1, "passed": False}},
               "pairs": [{"name": "hold", "diagnosis": diagnosis}],
               "robots": {"a": {"controlled": False, "reach_limits": None}, "b": {"controlled": False}}}
    assert stall_warnings(metrics) == ["pair hold missed writhe_error_max 0.22 (allowed 0.1): its holder a is not "
                                       "topology-controlled (driven from outside, or still): the controller's rows did "
                                       "not move it"]
    metrics["robots"]["a"]["controlled"] = True
    assert stall_warnings(metrics)[0].endswith("no hard row active on any of the window's frames")


def test_the_stall_words_name_the_errors_direction_not_the_writhes():
    """The trend is of |w − w*|: with w* = +0.30 and w falling 0.26 → 0.18 the error grows,
    and the line said 'writhe growing at +0.18' (the writhe was falling); it says the error's
    direction now, and an error that shrinks is not said to be a falling writhe."""
    diagnosis = {"writhe": 0.184, "target_writhe": 0.30, "writhe_error_trend_per_s": 0.18, "frames": 51,
                 "unsolved_frames": 0, "active_share": {"joint_box": 1.0}, "held_back": 0, "held_back_share": 0.0,
                 "partner": "b", "blocked_share": 0.0}
    growing = stall_words(diagnosis)
    assert growing.startswith("writhe at +0.18 (target +0.30), its error growing by 0.18/s: joint range"), growing
    assert "writhe growing" not in growing and "falling" not in growing
    shrinking = stall_words({**diagnosis, "writhe_error_trend_per_s": -0.05})
    assert shrinking.startswith("writhe at +0.18 (target +0.30), its error still shrinking by 0.05/s:"), shrinking
    assert "writhe still falling" not in shrinking
    assert stall_words({**diagnosis, "writhe_error_trend_per_s": 0.001}).startswith("writhe stalled at +0.18")
