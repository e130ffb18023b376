"""Plots a reader understands (app/plotting.py, app/figures.py): panels titled in words with units,
legends in words, targets dashed, the hold window shaded, criteria bounds where they judge."""

from __future__ import annotations

import re
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from topo_nao.app import plotting  # noqa: E402

UNIT = re.compile(r"\[(N|mm|rad|s|m|ms)\]|\(no unit\)|\(0–1\)")


def test_series_and_fields_in_words():
    assert plotting.series_words("contact/a-b/force_n") == ("contact force a–b", "N", 1.0)
    assert plotting.series_words("contact_force_n/a-b") == ("contact force a–b", "N", 1.0)
    assert plotting.series_words("penetration_m") == ("robot–robot penetration", "mm", 1e3)
    assert plotting.series_words("b/foot_slip_m") == ("b's foot slip", "mm", 1e3)
    assert plotting.field_words("robots.b.x") == "b's x position [m]"
    assert plotting.field_words("robots.a.yaw") == "a's heading (yaw) [rad]"
    assert plotting.field_words("pairs[0].weight") == "pairs[0].weight"  # unknown: the path itself
    # a vector's components keep their axis (success.png of a sweep over force[0] and force[1])
    assert [plotting.field_words(f"disturbances[0].force[{k}]") for k in range(3)] == [
        "push force x (disturbances[0]) [N]", "push force y (disturbances[0]) [N]", "push force z (disturbances[0]) [N]"]
    assert plotting.field_words("disturbances[0].force") == "push force (disturbances[0]) [N]"


def _film(t, w, target):
    from topo_nao.app.figures import Film

    film = Film()
    film.times = list(t)
    film.coords = {"hold": {"w": list(w), "target_w": list(target), **{k: list(0.5 + 0 * t) for k in
                   ("c1", "c2", "target_c1", "target_c2")}, "d": list(0 * t), "target_d": list(0 * t)}}
    film.scenario = SimpleNamespace(success={"writhe_error_max": 0.1, "writhe_min_abs": 0.3, "center_error_max": 0.05},
                                    hold_window=lambda until=None: (2.0, 4.0), pairs=[])
    return film


def test_coordinates_panel_draws_target_window_and_bounds():
    from topo_nao.app.figures import plot_coordinates

    t = np.linspace(0, 4, 201)
    target = np.clip(-0.45 * t / 1.5, -0.45, 0.0)
    film = _film(t, target + 0.02, target)
    fig, axes = plt.subplots(1, 4)
    plot_coordinates(list(axes), film)
    titles = [ax.get_title() for ax in axes]
    assert titles[0] == "writhe w (no unit)" and titles[3] == "density d [rad]"
    assert all(UNIT.search(title) for title in titles), titles
    ax = axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert lines["pair hold: target"].get_linestyle() == "--"
    assert lines["pair hold"].get_linestyle() == "-"
    band = lines["criterion: |error| ≤ 0.1"]
    x, y = band.get_xdata(), band.get_ydata()
    assert x.min() >= 2.0 - 1e-9 and x.max() <= 4.0 + 1e-9  # only over the hold window
    assert np.allclose(y, target[(t >= 2.0 - 1e-9) & (t <= 4.0 + 1e-9)] + 0.1)
    floor = lines["criterion: |w| ≥ 0.3"]
    assert np.allclose(floor.get_ydata(), -0.3)  # on the side of the (negative) target
    shaded = [p for p in ax.patches if p.get_label() == "hold window (judged)"]
    assert len(shaded) == 1 and shaded[0].get_x() == pytest.approx(2.0) and shaded[0].get_width() == pytest.approx(2.0)
    assert not any(line.get_label().startswith("criterion") for line in axes[3].get_lines())  # d is not judged here
    plt.close(fig)


def test_every_panel_of_a_run_figure_names_its_unit(monkeypatch, tmp_path):
    """The measures row of `topo-nao plot`'s figure: titles with units, legends in words,
    the criteria's bounds (no rendering: the snapshots are stubbed)."""
    from topo_nao.app import figures

    t = np.linspace(0, 4, 201)
    film = _film(t, -0.3 + 0 * t, -0.3 + 0 * t)
    film.scalars = {"penetration_m": list(0 * t), "self_penetration_m/a": list(0 * t),
                    "contact_force_n/a-b": list(4.5 + 0 * t), "foot_slip_m/a": list(0 * t)}
    film.scenario.success.update({"max_penetration_m": 0.003, "contact_force_min": 0.3, "max_foot_slip_m": 0.01})
    film.scenario.pairs = [SimpleNamespace(name="hold", paths=("a/l_hand-r_hand", "b/head-l_foot"),
                                           contact=SimpleNamespace(force=(4.0, 5.0), start=3.0))]
    monkeypatch.setattr(figures.Film, "render", lambda self, req: [np.zeros((240, 320, 3), np.uint8)] * len(req))
    cv = figures.run_figure(film, "test", [0, 1, 2, 4], (figures.FRONT, figures.BEHIND))
    plots = [ax for ax in cv.fig.axes if ax.get_xlabel()]
    titles = [ax.get_title() for ax in plots]
    assert len(plots) == 7 and all(UNIT.search(title) for title in titles), titles
    contact = plots[titles.index("contact force between the robots [N]")]
    labels = [line.get_label() for line in contact.get_lines()]
    assert "contact force a–b" in labels and "squeeze target 4–5 N" in labels and "criterion: mean ≥ 0.3 N" in labels
    pen = plots[titles.index("penetration depth [mm]")]
    bound = next(line for line in pen.get_lines() if line.get_label().startswith("criterion: robot–robot"))
    assert np.allclose(bound.get_ydata(), 3.0)  # 0.003 m drawn in mm
    plt.close(cv.fig)


def test_every_panel_of_a_sweeps_success_plot_is_titled_with_its_unit(monkeypatch):
    """success.png (sweep/report.plot_success): the suptitle gives the rate; each visible
    panel has a title in words and both axis labels, a numeric field's axis its unit, and
    the rates' axis says they are shares of runs."""
    from matplotlib.figure import Figure

    from topo_nao.sweep.report import plot_success

    figures = []
    original = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figures.append(self), original(self, *a, **k))[1])
    rows = [{"robots.b.x": 0.15 + 0.002 * k, "robots.b.yaw": -0.1 + 0.01 * k, "status": "ok" if k % 3 else "failed",
             "reason": "" if k % 3 else "criteria"} for k in range(20)]
    assert plot_success({"name": "s", "varied": ["robots.b.x", "robots.b.yaw"]}, rows)[:4] == b"\x89PNG"
    (fig,) = figures
    assert fig._suptitle.get_text() == "s: 13/20 runs succeeded"
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 3  # the outcome of each run, then the rate over each field
    for ax in panels:
        assert ax.get_title() and ax.get_xlabel() and ax.get_ylabel()
    assert [ax.get_xlabel() for ax in panels] == ["b's x position [m]", "b's x position [m]", "b's heading (yaw) [rad]"]
    assert panels[0].get_ylabel() == "b's heading (yaw) [rad]"
    assert {ax.get_ylabel() for ax in panels[1:]} == {"success rate (share of runs)"}


def test_a_run_stopped_early_is_drawn_to_where_it_got(tmp_path):
    """The hold window shaded and the squeeze band end at the run's last frame, as its metrics
    judge it (a run stopped at 53 s of 300 shaded to 300 s; a 2 s holding run drew its band
    from 3 s back to 2 s)."""
    from topo_nao.app.figures import judged_window
    from topo_nao.scenario import load_scenario

    scenario = load_scenario("holding")  # hold window 4-8 s
    assert judged_window(scenario, np.array([0.0, 10.0])) == (4.0, 8.0)
    assert judged_window(scenario, np.array([0.0, 5.5])) == (4.0, 5.5)
    assert judged_window(scenario, np.array([0.0, 3.1])) == (4.0, 4.0)
    assert scenario.hold_window() == (4.0, 8.0)  # the planned window itself unchanged


def test_a_kinematic_runs_figure_draws_no_contact_force(monkeypatch):
    """A kinematic run has no contacts nor forces (its timeseries.csv's contact columns are
    nan; they were 0): its figure has no contact-force panel, rather than a 0 N line read as measured."""
    from topo_nao.app import figures

    t = np.linspace(0, 4, 201)
    film = _film(t, -0.3 + 0 * t, -0.3 + 0 * t)
    film.scalars = {"penetration_m": list(0 * t), "contact_force_n/a-b": list(0 * t)}
    film.scenario.mode = "kinematic"
    monkeypatch.setattr(figures.Film, "render", lambda self, req: [np.zeros((240, 320, 3), np.uint8)] * len(req))
    cv = figures.run_figure(film, "test", [0, 1, 2, 4], (figures.FRONT, figures.BEHIND))
    titles = [ax.get_title() for ax in cv.fig.axes if ax.get_xlabel()]
    assert "contact force between the robots [N]" not in titles and "penetration depth [mm]" in titles, titles
    plt.close(cv.fig)
