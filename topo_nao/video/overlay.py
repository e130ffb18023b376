"""The overlay of a video frame: the time, each controlled pair's (w, c, d) against its
target, the contact force between the robots, and two small charts (writhe against its
dashed target, contact force with the hold's force band) with a cursor at the frame's time.

Drawn with Pillow on the rendered RGB frame; the values come from the run's
``timeseries.csv`` (the row of the frame).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from topo_nao.robots import index

PAIR_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40))   # matplotlib's tab10
FORCE_COLOUR = (148, 103, 189)
TEXT = (20, 20, 20)
PANEL = (255, 255, 255, 190)


def _font(size: int):
    """DejaVu Sans (shipped with matplotlib, a dependency) at ``size`` px: Pillow's own
    default font has no en dash or minus."""
    import matplotlib

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    try:
        return ImageFont.truetype(str(path), size)
    except OSError:
        return ImageFont.load_default(size=size)


class Overlay:
    """Draws a run's values onto its frames.

    Args:
        replay: the run (:class:`~topo_nao.video.replay.RunReplay`).
        size: (width, height) [px] of the frames.
    """

    def __init__(self, replay, size: tuple[int, int]):
        self.replay = replay
        self.w, self.h = size
        self.font = _font(max(9, self.h // 34))
        self.small = _font(max(8, self.h // 42))
        self.t = replay.times
        self.t_end = float(self.t[-1]) if len(self.t) else 1.0
        self.pairs = replay.pair_names()
        self.coords = {p: {k: replay.column(f"{p}/{k}") for k in
                           ("w", "c1", "c2", "d", "target_w", "target_c1", "target_c2", "target_d")}
                       for p in self.pairs}
        # the contact forces measured: none in a kinematic run (NaN columns; a run written before
        # they were, zeros), so no contact line nor chart rather than a 0 N read as measured
        measured = getattr(replay.scenario, "mode", "dynamic") != "kinematic"
        self.forces = {c.split("/")[1]: replay.column(c) for c in replay.series_header
                       if measured and c.startswith("contact/") and c.endswith("/force_n")
                       and not np.isnan(replay.column(c)).all()}
        self.bands = {}
        for pair in replay.scenario.pairs:
            if pair.contact is not None:
                key = index.robot_pair_key(pair.paths[0].robot, pair.paths[1].robot)
                self.bands[key] = tuple(float(f) for f in pair.contact.force)
        self.hold = replay.scenario.hold_window()

    # ------------------------------------------------------------------ text

    def lines(self, k: int) -> list[tuple[str, tuple[int, int, int]]]:
        """The overlay's text at frame ``k``: (line, colour)."""
        out = [(f"t = {self.t[k]:.2f} s", TEXT)]
        for i, p in enumerate(self.pairs):
            c = {key: float(v[k]) for key, v in self.coords[p].items()}
            colour = PAIR_COLOURS[i % len(PAIR_COLOURS)]
            for label, pre in ((f"{p}:", ""), ("    target", "target_")):
                out.append((f"{label} w {_num(c[pre + 'w'], '+.2f')}, c ({_num(c[pre + 'c1'])}, "
                            f"{_num(c[pre + 'c2'])}), d {_num(c[pre + 'd'])} rad", colour))
        for key, f in self.forces.items():
            band = self.bands.get(key)
            note = f"  (hold {band[0]:g}–{band[1]:g} N)" if band else ""
            out.append((f"contact force {key.replace('-', '–')}: {float(f[k]):.1f} N{note}", FORCE_COLOUR))
        return out

    # ------------------------------------------------------------------ drawing

    def draw(self, frame: np.ndarray, k: int) -> np.ndarray:
        """``frame`` (h, w, 3) uint8 with frame ``k``'s overlay drawn on it (a new array)."""
        img = Image.fromarray(frame).convert("RGBA")
        layer = Image.new("RGBA", img.size, (0, 0, 0, 0))
        d = ImageDraw.Draw(layer)
        pad = max(3, self.h // 80)
        lines = self.lines(k)
        heights = [d.textbbox((0, 0), text, font=self.font)[3] + pad // 2 for text, _ in lines]
        widths = [d.textlength(text, font=self.font) for text, _ in lines]
        d.rectangle((0, 0, max(widths) + 2 * pad, sum(heights) + 2 * pad), fill=PANEL)
        y = pad
        for (text, colour), hgt in zip(lines, heights):
            d.text((pad, y), text, fill=colour, font=self.font)
            y += hgt
        charts = [("writhe w", self._writhe_chart)] if self.pairs else []
        charts += [(f"contact force {key.replace('-', '–')} [N]", self._force_chart(key)) for key in self.forces][:1]
        if charts:
            ch = max(40, self.h // 5)
            top = self.h - ch - pad
            cw = (self.w - pad * (len(charts) + 1)) // len(charts)
            for i, (title, chart) in enumerate(charts):
                x0 = pad + i * (cw + pad)
                box = (x0, top, x0 + cw, top + ch)
                d.rectangle(box, fill=PANEL)
                d.text((x0 + pad, top + 1), title, fill=TEXT, font=self.small)
                title_h = d.textbbox((0, 0), title, font=self.small)[3] + 2
                chart(d, (x0 + pad, top + title_h, x0 + cw - pad, top + ch - pad), k)
        return np.asarray(Image.alpha_composite(img, layer).convert("RGB"))

    def _axes(self, box, lo: float, hi: float):
        x0, y0, x1, y1 = box
        span = hi - lo if hi > lo else 1.0

        def xy(t, v):
            return (x0 + (x1 - x0) * np.asarray(t) / max(self.t_end, 1e-9),
                    y1 - (y1 - y0) * (np.asarray(v) - lo) / span)
        return xy

    def _frame_axes(self, d, box, xy, k: int, zero: float | None = None) -> None:
        x0, y0, x1, y1 = box
        h0, h1 = self.hold
        hx0, _ = xy(h0, 0.0)
        hx1, _ = xy(h1, 0.0)
        d.rectangle((float(hx0), y0, float(hx1), y1), fill=(222, 222, 222, 215))  # the hold window
        if zero is not None:
            _, zy = xy(0.0, zero)
            if y0 <= zy <= y1:
                d.line((x0, float(zy), x1, float(zy)), fill=(150, 150, 150, 255), width=1)
        cx, _ = xy(self.t[k], 0.0)
        d.line((float(cx), y0, float(cx), y1), fill=(60, 60, 60, 255), width=1)  # the cursor

    def _writhe_chart(self, d, box, k: int) -> None:
        values = [v for p in self.pairs for v in (self.coords[p]["w"], self.coords[p]["target_w"])]
        lo, hi = float(min(np.nanmin(v) for v in values)), float(max(np.nanmax(v) for v in values))
        lo, hi = min(lo, 0.0) - 0.05, max(hi, 0.0) + 0.05
        xy = self._axes(box, lo, hi)
        self._frame_axes(d, box, xy, k, zero=0.0)
        for i, p in enumerate(self.pairs):
            colour = PAIR_COLOURS[i % len(PAIR_COLOURS)] + (255,)
            _dashed(d, *xy(self.t, self.coords[p]["target_w"]), colour)
            x, y = xy(self.t[: k + 1], self.coords[p]["w"][: k + 1])
            if len(x) > 1:
                d.line(list(zip(x.tolist(), y.tolist())), fill=colour, width=2)

    def _force_chart(self, key: str):
        def chart(d, box, k: int) -> None:
            f = self.forces[key]
            band = self.bands.get(key)
            hi = max(float(np.nanmax(f)) if len(f) else 1.0, band[1] if band else 0.0, 1.0) * 1.1
            xy = self._axes(box, 0.0, hi)
            self._frame_axes(d, box, xy, k, zero=0.0)
            if band:
                for b in band:
                    _dashed(d, *xy(np.array([self.hold[0], self.hold[1]]), np.array([b, b])), (90, 90, 90, 255))
            x, y = xy(self.t[: k + 1], f[: k + 1])
            if len(x) > 1:
                d.line(list(zip(x.tolist(), y.tolist())), fill=FORCE_COLOUR + (255,), width=2)
        return chart


def _num(value: float, fmt: str = ".2f") -> str:
    """``value`` formatted, with a typographic minus sign."""
    return format(value, fmt).replace("-", "\u2212")


def _dashed(d, x: np.ndarray, y: np.ndarray, colour, dash: float = 6.0) -> None:
    """A dashed polyline through (x, y) [px]: drawn ``dash`` px, skipped ``dash`` px."""
    pts = np.stack([x, y], axis=1)
    if len(pts) < 2:
        return
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    on = (s // dash) % 2 == 0
    run: list[tuple[float, float]] = []
    for p, visible in zip(pts, on):
        if visible:
            run.append((float(p[0]), float(p[1])))
        else:
            if len(run) > 1:
                d.line(run, fill=colour, width=1)
            run = []
    if len(run) > 1:
        d.line(run, fill=colour, width=1)
