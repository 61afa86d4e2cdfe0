"""Where the plate is: its top face fitted to the centres of pressure the wrist sensor felt.

The insertion primitive (paper eq. 7) exits on the task's success condition, ||x_t - x_success||
< eps. The robot knows only the *nominal* hole pose, so it reads that condition as "the tip is
the task's depth below the plate's top face, and has stopped". Where the top face is comes from
touch: while the peg's flat end face presses on the plate (the Lissajous search, eq. 6), every
point where they touch lies on the plate, and so does their centre of pressure, which the F/T
wrench gives directly. About the tip, with the contact points r_i in the end face (tip-frame
z = 0), tau = sum r_i x F_i, so tau_x = sum y_i F_iz and tau_y = -sum x_i F_iz whatever the friction:

    c = (-tau_y / F_z, tau_x / F_z, 0)     (tip frame)

Only points that can be end-face contacts on the plate are kept: the centre of pressure inside
the end face's outline, the tip no lower below where it first touched than the steepest plate
can take it over the search's amplitude (a peg that has dropped into the hole during the search
presses on the hole's walls and rim instead). A plane fitted to them (least squares, no steeper than the hole-pose error allows, refitted
without its lowest point until every point lies within ``TRIM`` of it: a wrong point lies below
the plate, never above) gives the plate's height and tilt, so the depth is read along the plate's
normal from its true top face. Before this, the depth was the tip's drop since it first touched
the plate, which on a plate tilted against the peg counts the r sin(theta) by which the tip
stood above the plate then (up to 2 mm for a 30 mm peg at 8 deg): a peg jammed 2-4 mm short
of the seat read as seated. With no centre of pressure to go on (no torque reading) the
estimate is the level plane through the first touch, the old reading.
"""
from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Point, Polygon

MIN_NORMAL_FORCE = 1.0      # N: below this the centre of pressure is noise
SLOPE_PRIOR = 0.15          # the plate's slope, one standard deviation (~8.5 deg: +-6 deg per axis)
MAX_SLOPE = math.tan(math.radians(6.0)) * math.sqrt(2.0)   # the steepest the hole-pose error allows
POINT_NOISE = 1e-4          # m, one standard deviation of a centre-of-pressure height
TRIM = 5e-4                 # m: points further than this from the fit are dropped, and it refitted
BAND_MARGIN = 5e-4          # m: see PlateEstimate.band


def center_of_pressure(position: np.ndarray, rotation: np.ndarray, force: np.ndarray,
                       torque: np.ndarray, face: Polygon | None = None) -> np.ndarray | None:
    """The contact's centre of pressure on the peg's end face, in the frame of ``position``.

    ``force``, ``torque``: the contact wrench on the tool, the torque about the tip, both in
    the frame of ``position`` and ``rotation`` (the tip's pose). None when the face is not
    pressed (normal force below ``MIN_NORMAL_FORCE``) or when the point falls outside ``face``
    (the end face's outline in the tip frame): then the contact is not on the end face alone."""
    r = np.asarray(rotation)
    f, tau = r.T @ np.asarray(force), r.T @ np.asarray(torque)       # tip frame
    if f[2] < MIN_NORMAL_FORCE:
        return None
    c = np.array([-tau[1] / f[2], tau[0] / f[2], 0.0])
    if face is not None and not face.covers(Point(c[0], c[1])):
        return None
    return np.asarray(position) + r @ c


class PlateEstimate:
    """The plate's top face z = a x + b y + c, from points on it (one frame for all calls)."""

    def __init__(self, touch: np.ndarray, amplitude: float = 0.01, max_slope: float = MAX_SLOPE):
        """``touch``: the tip where it first felt the plate (eq. 5): the level plane through it
        until points say otherwise. ``amplitude``: the search's largest horizontal excursion
        from there (eq. 6's A, B), which sets how far the tip may sink and still be on the plate:
        ``band`` = max_slope * amplitude + BAND_MARGIN. ``max_slope``: the steepest the pose-error
        bound lets the plate be (``MAX_SLOPE``: the paper's 6 deg)."""
        self.touch = np.asarray(touch, dtype=float).copy()
        self.max_slope = float(max_slope)
        self.band = self.max_slope * float(amplitude) + BAND_MARGIN
        self.points: list[np.ndarray] = []
        self._coef: np.ndarray | None = None

    def add(self, point: np.ndarray | None, tip: np.ndarray) -> None:
        """A centre of pressure (or None), felt with the tip at ``tip``."""
        if point is not None and np.all(np.isfinite(point)) and self.touch[2] - tip[2] <= self.band:
            self.points.append(np.asarray(point, dtype=float))
            self._coef = None

    def _solve(self, pts: np.ndarray) -> np.ndarray:
        # least squares with a Gaussian prior on the slopes (zero mean, SLOPE_PRIOR), so that a
        # few points bunched together leave the plane level rather than arbitrary; and no steeper
        # than max_slope (the hole-pose error's largest tilt): a heavier prior until it is not
        x = np.c_[pts[:, :2], np.ones(len(pts))]
        xtx, xtz = x.T @ x, x.T @ pts[:, 2]

        def ridge(lam):
            return np.linalg.solve(xtx + np.diag([lam, lam, 0.0]), xtz)

        if self.max_slope <= 0:                 # a bound with no tilt: the level plane through the points
            return np.array([0.0, 0.0, float(np.mean(pts[:, 2]))])
        lam = (POINT_NOISE / SLOPE_PRIOR) ** 2
        coef = ridge(lam)
        if np.hypot(*coef[:2]) <= self.max_slope:
            return coef
        lo, hi = lam, lam
        while np.hypot(*ridge(hi)[:2]) > self.max_slope:
            hi *= 10.0
        for _ in range(40):                     # the slope's norm falls as the prior grows
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if np.hypot(*ridge(mid)[:2]) > self.max_slope else (lo, mid)
        return ridge(hi)

    @property
    def coefficients(self) -> np.ndarray:
        """(a, b, c) of z = a x + b y + c."""
        if self._coef is None:
            if not self.points:
                self._coef = np.array([0.0, 0.0, self.touch[2]])
            else:
                pts = np.vstack(self.points)
                keep = np.ones(len(pts), dtype=bool)
                coef = self._solve(pts)
                for _ in range(len(pts)):
                    residual = pts[:, 2] - np.c_[pts[:, :2], np.ones(len(pts))] @ coef
                    if np.max(np.abs(residual[keep])) <= TRIM or keep.sum() <= 3:
                        break
                    # wrong points lie below the plate (the peg already in the hole, pressing on
                    # its walls), never above it: drop the lowest and refit
                    keep[int(np.argmin(np.where(keep, residual, np.inf)))] = False
                    coef = self._solve(pts[keep])
                self._coef = coef
        return self._coef

    def depth(self, position: np.ndarray) -> float:
        """How far ``position`` lies below the plate's top face, along its normal (m)."""
        a, b, c = self.coefficients
        p = np.asarray(position)
        return float((a * p[0] + b * p[1] + c - p[2]) / np.sqrt(1.0 + a * a + b * b))
