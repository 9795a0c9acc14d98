"""A small line and scatter plotter that draws into a numpy RGBA array.

Axes may be linear or logarithmic; ticks carry numbers in a 3 x 5 pixel font
(digits, a few signs and capital letters, scaled up), enough for tick labels
and short axis titles. Legends are left to results.md.
"""

import math

import numpy as np

# 3 x 5 glyphs, rows top to bottom, '#' is ink.
_GLYPHS = {
    "0": "###|#.#|#.#|#.#|###", "1": ".#.|##.|.#.|.#.|###", "2": "###|..#|###|#..|###",
    "3": "###|..#|.##|..#|###", "4": "#.#|#.#|###|..#|..#", "5": "###|#..|###|..#|###",
    "6": "###|#..|###|#.#|###", "7": "###|..#|.#.|.#.|.#.", "8": "###|#.#|###|#.#|###",
    "9": "###|#.#|###|..#|###", ".": "...|...|...|...|.#.", "-": "...|...|###|...|...",
    "+": "...|.#.|###|.#.|...", "/": "..#|..#|.#.|#..|#..", "(": ".#.|#..|#..|#..|.#.",
    ")": ".#.|..#|..#|..#|.#.", " ": "...|...|...|...|...", "=": "...|###|...|###|...",
    "x": "...|#.#|.#.|#.#|...", "%": "#.#|..#|.#.|#..|#.#", ":": "...|.#.|...|.#.|...",
    "A": ".#.|#.#|###|#.#|#.#", "B": "##.|#.#|##.|#.#|##.", "C": "###|#..|#..|#..|###",
    "D": "##.|#.#|#.#|#.#|##.", "E": "###|#..|##.|#..|###", "F": "###|#..|##.|#..|#..",
    "G": "###|#..|#.#|#.#|###", "H": "#.#|#.#|###|#.#|#.#", "I": "###|.#.|.#.|.#.|###",
    "J": "..#|..#|..#|#.#|###", "K": "#.#|#.#|##.|#.#|#.#", "L": "#..|#..|#..|#..|###",
    "M": "#.#|###|###|#.#|#.#", "N": "##.|#.#|#.#|#.#|#.#", "O": "###|#.#|#.#|#.#|###",
    "P": "###|#.#|###|#..|#..", "Q": "###|#.#|#.#|###|..#", "R": "##.|#.#|##.|#.#|#.#",
    "S": "###|#..|###|..#|###", "T": "###|.#.|.#.|.#.|.#.", "U": "#.#|#.#|#.#|#.#|###",
    "V": "#.#|#.#|#.#|#.#|.#.", "W": "#.#|#.#|###|###|#.#", "X": "#.#|#.#|.#.|#.#|#.#",
    "Y": "#.#|#.#|.#.|.#.|.#.", "Z": "###|..#|.#.|#..|###",
}

COLORS = {
    "ours": (0.10, 0.35, 0.85),
    "ours_smooth": (0.10, 0.60, 0.30),
    "ours_follow": (0.55, 0.75, 0.20),
    "paper": (0.85, 0.20, 0.15),
    "cubemap": (0.90, 0.55, 0.05),
    "cycles": (0.45, 0.20, 0.65),
    "eevee": (0.10, 0.65, 0.70),
    "target": (0.55, 0.55, 0.55),
    "axis": (0.15, 0.15, 0.15),
    "grid": (0.90, 0.90, 0.90),
}


def _glyph_mask(ch):
    rows = _GLYPHS.get(ch.upper(), _GLYPHS.get(ch, "###|#.#|#.#|#.#|###"))
    return np.array([[c == "#" for c in row] for row in rows.split("|")])


class Canvas:
    """A white RGBA image with a plot area; rows top to bottom."""

    def __init__(self, width=720, height=480, margin=(70, 20, 30, 60), x_log=False, y_log=False):
        self.width, self.height = width, height
        self.pixels = np.ones((height, width, 4), dtype=np.float32)
        self.left, self.right, self.top, self.bottom = margin
        self.x_log, self.y_log = x_log, y_log
        self.x_range = self.y_range = (0.0, 1.0)

    # Coordinates ---------------------------------------------------------

    def set_ranges(self, xs, ys, pad=0.05):
        self.x_range = self._range(xs, self.x_log, pad)
        self.y_range = self._range(ys, self.y_log, pad)

    @staticmethod
    def _range(values, log, pad):
        values = [float(v) for v in values if v is not None and math.isfinite(float(v)) and (not log or v > 0)]
        if not values:
            values = [1.0, 10.0] if log else [0.0, 1.0]
        lo, hi = min(values), max(values)
        if log:
            lo, hi = math.floor(math.log10(lo) * 4) / 4, math.ceil(math.log10(hi) * 4) / 4
            if hi <= lo:
                hi = lo + 1
            return 10**lo, 10**hi
        if hi <= lo:
            hi = lo + 1.0
        span = hi - lo
        return lo - pad * span, hi + pad * span

    def _t(self, value, rng, log):
        lo, hi = rng
        if log:
            return (math.log10(max(value, 1e-300)) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
        return (value - lo) / (hi - lo)

    def to_px(self, x, y):
        w = self.width - self.left - self.right
        h = self.height - self.top - self.bottom
        px = self.left + self._t(x, self.x_range, self.x_log) * w
        py = self.height - self.bottom - self._t(y, self.y_range, self.y_log) * h
        return px, py

    # Primitives ------------------------------------------------------------

    def _dot(self, x, y, color, radius):
        x0, x1 = int(round(x - radius)), int(round(x + radius)) + 1
        y0, y1 = int(round(y - radius)), int(round(y + radius)) + 1
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.width), min(y1, self.height)
        if x0 < x1 and y0 < y1:
            self.pixels[y0:y1, x0:x1, :3] = color

    def segment(self, a, b, color, width=2, dash=0, offset=0.0):
        """A straight line; dashes of `dash` px, the pattern starting `offset` px in. Returns its length."""
        (x0, y0), (x1, y1) = a, b
        length = math.hypot(x1 - x0, y1 - y0)
        steps = max(int(length * 2), 1)
        for i in range(steps + 1):
            t = i / steps
            if dash and int((offset + t * length) / dash) % 2:
                continue
            self._dot(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, color, width / 2)
        return length

    def clip_inside(self, p):
        x, y = p
        return self.left - 1 <= x <= self.width - self.right + 1 and self.top - 1 <= y <= self.height - self.bottom + 1

    def line(self, xs, ys, color, width=2, dash=0):
        pts = [self.to_px(x, y) for x, y in zip(xs, ys) if x is not None and y is not None
               and math.isfinite(x) and math.isfinite(y)]
        travelled = 0.0
        for a, b in zip(pts, pts[1:]):
            if self.clip_inside(a) and self.clip_inside(b):
                travelled += self.segment(a, b, color, width, dash, travelled)

    def function(self, f, color, width=2, dash=0, samples=200):
        lo, hi = self.x_range
        if self.x_log:
            xs = [10 ** (math.log10(lo) + (math.log10(hi) - math.log10(lo)) * i / samples) for i in range(samples + 1)]
        else:
            xs = [lo + (hi - lo) * i / samples for i in range(samples + 1)]
        ys = [f(x) for x in xs]
        ylo, yhi = self.y_range
        kept = [(x, y) for x, y in zip(xs, ys) if ylo <= y <= yhi]
        if kept:
            self.line([k[0] for k in kept], [k[1] for k in kept], color, width, dash)

    def hline(self, y, color, width=1, dash=6):
        lo, hi = self.x_range
        self.line([lo, hi], [y, y], color, width, dash)

    def markers(self, xs, ys, color, shape="square", size=4):
        for x, y in zip(xs, ys):
            if x is None or y is None or not (math.isfinite(x) and math.isfinite(y)):
                continue
            px, py = self.to_px(x, y)
            if not self.clip_inside((px, py)):
                continue
            if shape == "square":
                self._dot(px, py, color, size)
            elif shape == "cross":
                self.segment((px - size, py - size), (px + size, py + size), color, 2)
                self.segment((px - size, py + size), (px + size, py - size), color, 2)
            elif shape == "diamond":
                for d in range(size + 1):
                    self.segment((px - (size - d), py - d), (px + (size - d), py - d), color, 1)
                    self.segment((px - (size - d), py + d), (px + (size - d), py + d), color, 1)
            else:  # ring
                for i in range(24):
                    a = 2 * math.pi * i / 24
                    self._dot(px + size * math.cos(a), py + size * math.sin(a), color, 1)

    def text(self, x, y, string, color=COLORS["axis"], scale=2, anchor="left"):
        width = len(string) * 4 * scale
        if anchor == "right":
            x -= width
        elif anchor == "centre":
            x -= width / 2
        for i, ch in enumerate(string):
            mask = _glyph_mask(ch)
            for r in range(5):
                for c in range(3):
                    if mask[r, c]:
                        x0 = int(x + (i * 4 + c) * scale)
                        y0 = int(y + r * scale)
                        if 0 <= x0 and x0 + scale <= self.width and 0 <= y0 and y0 + scale <= self.height:
                            self.pixels[y0:y0 + scale, x0:x0 + scale, :3] = color

    # Axes ------------------------------------------------------------------

    @staticmethod
    def _ticks(rng, log):
        lo, hi = rng
        if log:
            first, last = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
            ticks = [10.0**e for e in range(first, last + 1) if lo * 0.999 <= 10.0**e <= hi * 1.001]
            if len(ticks) < 3:
                ticks = sorted({m * 10.0**e for e in range(first, last + 1) for m in (1, 2, 5)
                                if lo * 0.999 <= m * 10.0**e <= hi * 1.001})
            return ticks
        raw = (hi - lo) / 6
        mag = 10 ** math.floor(math.log10(raw))
        step = min((m * mag for m in (1, 2, 5, 10) if m * mag >= raw), default=mag)
        start = math.ceil(lo / step) * step
        return [start + i * step for i in range(int((hi - start) / step) + 1)]

    @staticmethod
    def _label(value):
        if value == 0:
            return "0"
        if abs(value) >= 10000:
            return f"{value / 1000:g}K".replace("e+0", "E").replace("e+", "E")
        if abs(value) >= 1:
            return f"{value:g}"
        return f"{value:.3g}"

    def axes(self, x_title="", y_title=""):
        x0, x1 = self.left, self.width - self.right
        y0, y1 = self.top, self.height - self.bottom
        for t in self._ticks(self.x_range, self.x_log):
            px, _ = self.to_px(t, self.y_range[0])
            self.segment((px, y0), (px, y1), COLORS["grid"], 1)
            self.segment((px, y1), (px, y1 + 5), COLORS["axis"], 1)
            self.text(px, y1 + 9, self._label(t), anchor="centre")
        for t in self._ticks(self.y_range, self.y_log):
            _, py = self.to_px(self.x_range[0], t)
            self.segment((x0, py), (x1, py), COLORS["grid"], 1)
            self.segment((x0 - 5, py), (x0, py), COLORS["axis"], 1)
            self.text(x0 - 8, py - 5, self._label(t), anchor="right")
        self.segment((x0, y1), (x1, y1), COLORS["axis"], 2)
        self.segment((x0, y0), (x0, y1), COLORS["axis"], 2)
        if x_title:
            self.text((x0 + x1) / 2, self.height - 22, x_title, anchor="centre")
        if y_title:
            self.text(6, 6, y_title)

    def rgba(self):
        return self.pixels
