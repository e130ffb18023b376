"""The one style of every plot topo-nao draws (`topo-nao plot`, the docs' figures, a sweep's
``success.png``, the bench's scaling plot): each panel titled in words with its unit, legends
in words, targets dashed, the hold window shaded, and the bounds of the success criteria
that judge a series drawn on it (dotted, over the time they judge).

Pure matplotlib on axes handed in; imports nothing of MuJoCo. The words for a run's series
(:func:`series_words`) and for a scenario's field paths (:func:`field_words`) live here too.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping, Sequence

import numpy as np

TIME_LABEL = "time [s]"
HOLD_COLOUR = "0.9"
BOUND_COLOUR = "tab:red"
COORDINATE_KEYS = ("w", "c1", "c2", "d")

COORDINATE_TITLES = {
    "w": "writhe w (no unit)",
    "c1": "center c1 along the first path (0–1)",
    "c2": "center c2 along the second path (0–1)",
    "d": "density d [rad]",
}
"""Panel titles of the topology coordinates (the center is a position along each path,
0 at its start and 1 at its end)."""

COORDINATE_CRITERIA = {"w": "writhe_error_max", "c1": "center_error_max", "c2": "center_error_max",
                       "d": "density_error_max"}
"""The hold criterion that judges each coordinate's error over the hold window."""

# A run's or sweep's name may be in any script (拥抱, from its file's name): a title drawn in
# DejaVu Sans shows a glyph the font lacks as a box; matplotlib's warning, one per glyph on
# stderr, is not the user's to act on.
warnings.filterwarnings("ignore", message=r"Glyph \d+ .*missing from font", category=UserWarning)


def panel(ax, title: str, xlabel: str = TIME_LABEL, ylabel: str | None = None) -> None:
    """Title (words and unit), axis labels, ticks and grid of one panel."""
    ax.set_title(title, fontsize=8, pad=2)
    ax.tick_params(labelsize=7)
    ax.set_xlabel(xlabel, fontsize=7, labelpad=1)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=7, labelpad=1)
    ax.grid(alpha=0.3)


def legend(ax, **kwargs) -> None:
    """A small legend of the panel's labelled artists (none: nothing)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=6, **kwargs)


def shade_hold_window(ax, window: tuple[float, float] | None, label: bool = True) -> None:
    """The hold window [t0, t1] [s] shaded light grey behind the curves."""
    if window is None:
        return
    t0, t1 = window
    ax.axvspan(t0, max(t1, t0 + 1e-6), color=HOLD_COLOUR, zorder=0, lw=0,
               label="hold window (judged)" if label else None)


def target(ax, t: np.ndarray, y: np.ndarray, colour, label: str | None = None, lw: float = 1.0) -> None:
    """A target series: dashed."""
    ax.plot(t, y, "--", color=colour, lw=lw, alpha=0.9, label=label)


def bound(ax, value: float, span: tuple[float, float], label: str | None = None, ls: str = ":") -> None:
    """A criterion's bound ``value`` (in the panel's unit), dotted (or ``ls``) over ``span`` [s]."""
    ax.plot(list(span), [value, value], ls, color=BOUND_COLOUR, lw=1.2, label=label)


def bound_band(ax, t: np.ndarray, centre: np.ndarray, half_width: float, span: tuple[float, float],
               label: str | None = None) -> None:
    """A criterion's bounds around a moving target: ``centre ± half_width`` over ``span``."""
    inside = (t >= span[0] - 1e-9) & (t <= span[1] + 1e-9)
    if not inside.any():
        return
    ax.plot(t[inside], centre[inside] + half_width, ":", color=BOUND_COLOUR, lw=1.2, label=label)
    ax.plot(t[inside], centre[inside] - half_width, ":", color=BOUND_COLOUR, lw=1.2)


def coordinate_bounds(ax, key: str, t: np.ndarray, target_series: np.ndarray, success: Mapping,
                      window: tuple[float, float] | None, end: float, label: bool = True) -> None:
    """The bounds of the criteria that judge coordinate ``key`` (``w``, ``c1``, ``c2``, ``d``):
    the hold-window error (target ± threshold), for the writhe also the smallest |w| and the
    tracking error from ``tracking_start`` to the end."""
    name = COORDINATE_CRITERIA[key]
    if name in success and window is not None:
        thr = float(success[name])
        bound_band(ax, t, target_series, thr, window, f"criterion: |error| ≤ {thr:g}" if label else None)
    if key != "w":
        return
    if "writhe_min_abs" in success and window is not None:
        thr = float(success["writhe_min_abs"])
        inside = (t >= window[0]) & (t <= window[1])
        sign = np.sign(np.nanmean(target_series[inside])) if inside.any() else 1.0
        bound(ax, float(sign or 1.0) * thr, window, f"criterion: |w| ≥ {thr:g}" if label else None)
    if "tracking_writhe_error_max" in success:
        thr = float(success["tracking_writhe_error_max"])
        start = float(success.get("tracking_start", 0.0))
        bound_band(ax, t, target_series, thr, (start, end), f"criterion: tracking |error| ≤ {thr:g}" if label else None)


def pair_label(pair: str, paths: Sequence[str] | None = None) -> str:
    """A pair's legend entry: its name and, when known, its two paths."""
    return f"pair {pair}" + (f" ({paths[0]} × {paths[1]})" if paths else "")


# ----------------------------------------------------------------------------- words


def robot_pair_words(key: str) -> str:
    """``a-b`` → ``a–b`` (an en dash between robot names)."""
    return key.replace("-", "–")


def series_words(column: str) -> tuple[str, str, float]:
    """(words, unit, scale) of a run's series: what a legend or a title says of it, the unit
    its values are drawn in and the factor from the stored unit (metres → mm).

    Knows timeseries.csv's columns (``penetration_m``, ``contact/<a>-<b>/force_n``,
    ``<robot>/<balance key>``) and a recorder's scalars (``contact_force_n/<a>-<b>``);
    anything else is returned as it is, without a unit.
    """
    m = re.fullmatch(r"contact/([^/]+)/force_n|contact_force_n/([^/]+)", column)
    if m:
        return f"contact force {robot_pair_words(m.group(1) or m.group(2))}", "N", 1.0
    m = re.fullmatch(r"contact/([^/]+)/count", column)
    if m:
        return f"contact points {robot_pair_words(m.group(1))}", "count", 1.0
    if column == "penetration_m":
        return "robot–robot penetration", "mm", 1e3
    if column == "push_force_n":
        return "push force", "N", 1.0
    if column == "control_ms":
        return "control frame time", "ms", 1.0
    robot, _, key = column.partition("/")
    words = {"torso_height_m": ("torso height", "mm", 1e3), "tilt_rad": ("torso tilt", "rad", 1.0),
             "foot_slip_m": ("foot slip", "mm", 1e3), "com_margin_m": ("CoM margin in the support polygon", "mm", 1e3),
             "zmp_margin_m": ("ZMP margin in the support polygon", "mm", 1e3), "fell": ("fell", "0/1", 1.0),
             "self_penetration_m": ("own-body penetration", "mm", 1e3)}.get(key)
    if words is not None and robot:
        return f"{robot}'s {words[0]}", words[1], words[2]
    return column, "", 1.0


_FIELD_UNITS = {"x": ("x position", "m"), "y": ("y position", "m"), "yaw": ("heading (yaw)", "rad"),
                "scale": ("size (scale factor)", ""), "duration": ("duration", "s"),
                "control_dt": ("control period", "s"), "physics_dt": ("physics step", "s"),
                "writhe": ("target writhe", ""), "density": ("target density", "rad"),
                "force": ("push force", "N"), "magnitude": ("push force", "N"), "start": ("start time", "s"),
                "time": ("time", "s"), "sigma": ("σ (collision row smoothing)", "m"),
                "collision_distance": ("collision distance", "m"), "com_margin": ("CoM margin", "m")}


_COMPONENTS = ("x", "y", "z")
"""The words of a vector field's component by index (``force[1]``: y)."""


def field_words(path: str) -> str:
    """A scenario field path in words with its unit (``robots.b.x`` → ``b's x position
    [m]``, ``disturbances[0].force[1]`` → ``push force y (disturbances[0]) [N]``: a
    component keeps its axis); unknown fields keep their path."""
    parts = path.split(".")
    index = re.search(r"\[(\d+)\]$", parts[-1])
    last = parts[-1][:index.start()] if index else parts[-1]
    words = _FIELD_UNITS.get(last)
    if words is None:
        return path
    text, unit = words
    if index:
        k = int(index.group(1))
        text = f"{text} {_COMPONENTS[k] if k < len(_COMPONENTS) else f'[{k}]'}"
    if len(parts) >= 3 and parts[0] == "robots":
        text = f"{parts[1]}'s {text}"
    elif len(parts) >= 2:
        text = f"{text} ({'.'.join(parts[:-1])})"
    return f"{text} [{unit}]" if unit else text
