"""``rgb_array`` picture of the SLIP runner (numpy only): ground, leg, mass, recent COG trace.

The COG trace is rebuilt from the per-step records (``layout.RECORD``): the flight
phases are the exact ballistic parabolas between apex, touchdown and take-off; the stance
phase is the quadratic through touchdown, the lowest point (placed above the foot) and
take-off, an approximation (the stance trajectory is not stored).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..model.layout import PARAMS, RECORD, STATE

WIDTH_PX = 600
HEIGHT_PX = 400
FRAME_SHAPE = (HEIGHT_PX, WIDTH_PX, 3)
"""Shape of a rendered frame: (height, width, RGB), dtype uint8."""

SKY = (245, 247, 250)
GROUND = (150, 140, 125)
TRACE = (70, 110, 200)
FOOT = (60, 60, 60)
LEG = (40, 40, 40)
MASS = (200, 60, 50)
MASS_RADIUS_PX = 14.0


class _Canvas:
    """A tiny raster: world metres -> pixels, discs and thick segments by distance masks."""

    def __init__(self, x_left_m: float, y_bottom_m: float, px_per_m: float):
        self.img = np.empty(FRAME_SHAPE, dtype=np.uint8)
        self.img[:] = SKY
        self.x0 = x_left_m
        self.y0 = y_bottom_m
        self.s = px_per_m

    def px(self, x_m: float, y_m: float) -> tuple[float, float]:
        """(column, row) of a world point; row 0 is the top of the image."""
        return (x_m - self.x0) * self.s, HEIGHT_PX - 1 - (y_m - self.y0) * self.s

    def fill_below(self, y_m: float, color: tuple[int, int, int]) -> None:
        row = int(round(self.px(0.0, y_m)[1]))
        self.img[max(row, 0):] = color

    def segment(self, a: tuple[float, float], b: tuple[float, float], color: tuple[int, int, int],
                width_px: float) -> None:
        (c0, r0), (c1, r1) = self.px(*a), self.px(*b)
        pad = width_px / 2 + 1
        cmin, cmax = int(max(min(c0, c1) - pad, 0)), int(min(max(c0, c1) + pad, WIDTH_PX - 1))
        rmin, rmax = int(max(min(r0, r1) - pad, 0)), int(min(max(r0, r1) + pad, HEIGHT_PX - 1))
        if cmin > cmax or rmin > rmax:
            return
        rr, cc = np.mgrid[rmin:rmax + 1, cmin:cmax + 1]
        dc, dr = c1 - c0, r1 - r0
        L2 = dc * dc + dr * dr
        t = np.clip(((cc - c0) * dc + (rr - r0) * dr) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(cc.shape)
        d2 = (cc - c0 - t * dc) ** 2 + (rr - r0 - t * dr) ** 2
        self.img[rr[d2 <= (width_px / 2) ** 2], cc[d2 <= (width_px / 2) ** 2]] = color

    def polyline(self, pts: np.ndarray, color: tuple[int, int, int], width_px: float) -> None:
        for a, b in zip(pts[:-1], pts[1:]):
            self.segment((a[0], a[1]), (b[0], b[1]), color, width_px)

    def disc(self, center: tuple[float, float], radius_px: float, color: tuple[int, int, int]) -> None:
        self.segment(center, center, color, 2 * radius_px)


def _flight(x0: float, y0: float, x1: float, y1: float, apex_at_start: bool, n: int = 12) -> np.ndarray:
    """Ballistic arc between two points with the apex (vy = 0) at the start or at the end."""
    u = np.linspace(0.0, 1.0, n)
    x = x0 + (x1 - x0) * u
    y = y0 - (y0 - y1) * u**2 if apex_at_start else y1 - (y1 - y0) * (1.0 - u) ** 2
    return np.stack([x, y], axis=1)


def step_trace(rec: np.ndarray, prev_apex: tuple[float, float] | None, l0_m: float, g: float) -> np.ndarray:
    """COG points (x, y) of one recorded step: flight from ``prev_apex`` (if known) to
    touchdown, stance through the lowest point, flight from take-off to the apex."""
    r = RECORD.as_dict(rec)
    td_x, td_y = r["touchdown_x_m"], r["touchdown_height_m"]
    ax, ay, vx = r["apex_x_m"], r["apex_height_m"], r["apex_speed_mps"]
    dt = r["apex_time_s"] - r["liftoff_time_s"]
    lo_x, lo_y = ax - vx * dt, ay - 0.5 * g * dt * dt
    foot_x = td_x + l0_m * math.sin(r["theta_rad"])
    parts = []
    if prev_apex is not None:
        parts.append(_flight(prev_apex[0], prev_apex[1], td_x, td_y, True))
    xs = np.array([td_x, foot_x, lo_x])
    ys = np.array([td_y, r["min_height_m"], lo_y])
    if np.all(np.diff(xs) > 0):
        xq = np.linspace(td_x, lo_x, 12)
        parts.append(np.stack([xq, np.polyval(np.polyfit(xs, ys, 2), xq)], axis=1))
    else:
        parts.append(np.stack([xs, ys], axis=1))
    parts.append(_flight(lo_x, lo_y, ax, ay, False))
    return np.concatenate(parts)


def render_runner(history: Sequence[np.ndarray], state: np.ndarray, params: np.ndarray) -> np.ndarray:
    """A (400, 600, 3) uint8 frame of the runner at its current apex ``state`` (``layout.STATE``) with the COG trace of the recorded steps ``history`` (oldest first)."""
    par, st = PARAMS.as_dict(params), STATE.as_dict(state)
    l0, g = par["l0_m"], par["g_mps2"]
    x, y, th = st["x_m"], st["y_m"], st["theta_rad"]
    if not all(math.isfinite(v) for v in (x, y, th, l0)):
        x, y, th = 0.0, l0, 0.0
    s = HEIGHT_PX / (1.7 * l0)
    cv = _Canvas(x - 0.7 * WIDTH_PX / s, -0.15 * l0, s)
    cv.fill_below(0.0, GROUND)
    prev = None
    for rec in history:
        pts = step_trace(rec, prev, l0, g)
        cv.polyline(pts, TRACE, 2.5)
        r = RECORD.as_dict(rec)
        foot_x = r["touchdown_x_m"] + l0 * math.sin(r["theta_rad"])
        cv.segment((foot_x - 0.03, 0.0), (foot_x + 0.03, 0.0), FOOT, 4.0)
        prev = (r["apex_x_m"], r["apex_height_m"])
    foot = (x + l0 * math.sin(th), y - l0 * math.cos(th))
    cv.segment((x, y), foot, LEG, 5.0)
    cv.disc((x, y), MASS_RADIUS_PX, MASS)
    return cv.img


class HumanWindow:
    """``render_mode="human"``: the frames of :func:`render_runner` in a pygame window, at the
    env's ``render_fps`` (pygame comes with the ``human`` extra: ``pip install "sliprun[human]"``).
    The window opens at the first frame and closes with :meth:`close`."""

    def __init__(self, fps: float):
        self.pygame = require_pygame()
        self.fps = float(fps)
        self.screen = None
        self.clock = None

    def show(self, frame: np.ndarray) -> None:
        pg = self.pygame
        if self.screen is None:
            pg.init()
            pg.display.init()
            pg.display.set_caption("SlipRun")
            self.screen = pg.display.set_mode((WIDTH_PX, HEIGHT_PX))
            self.clock = pg.time.Clock()
        pg.event.pump()
        surface = pg.surfarray.make_surface(np.ascontiguousarray(np.transpose(frame, (1, 0, 2))))
        self.screen.blit(surface, (0, 0))
        pg.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        if self.screen is not None:
            self.pygame.display.quit()
            self.pygame.quit()
            self.screen = None


def require_pygame():
    """The pygame module, or ValueError in one line saying how to install it."""
    try:
        import pygame
    except ImportError:
        raise ValueError('render_mode="human" needs pygame: pip install "sliprun[human]" (or pip install pygame)'
                         ) from None
    return pygame
