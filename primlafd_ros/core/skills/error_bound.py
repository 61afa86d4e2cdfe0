"""What the bound on the hole-pose error (the user's ``--pose-error MM,DEG``: uniform +-MM on x, y,
z and +-DEG on roll, pitch, yaw, paper §4.1 at 5 mm, 6 deg) tells the default preset's primitives.

The robot's belief is the nominal (or estimated) hole frame; the true hole is T_nominal T_delta
with every component of delta inside the bound. In the nominal frame, then:

- the plate's top face passes through the true hole origin (|x|, |y|, |z| <= e) with a normal
  tilted at most ``sqrt(2) * theta`` (roll and pitch together), so under a peg whose end face
  reaches ``radius`` from the tip, held over the nominal axis, the plate is nowhere higher than
  :meth:`ErrorBound.plate_top` and nowhere lower than :meth:`ErrorBound.plate_bottom` at the tip;
- a tip below the lowest the plate can be has passed the plate: the peg is in the hole (the move
  until contact hands it to the insertion, exit ``entered``), and read against the lowest the
  hole's origin can be (:meth:`ErrorBound.seat_reference`) its depth is never more than the
  true one, so a seat called from it is a seat;
- the opening lies within :meth:`ErrorBound.search_reach` of the nominal axis on x and y, so the
  search need not sweep wider, and the yaw error is at most ``theta`` (eq. 6's phi).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PAPER_TRANSLATION = 0.005               # m per axis, paper §4.1
PAPER_ROTATION = math.radians(6.0)      # rad per axis, paper §4.1
APPROACH_MARGIN = 0.002                 # m of free space between the approach and the highest plate
ENTRY_MARGIN = 0.001                    # m below the lowest plate before a tip counts as in the hole
SLIDE_MAX_RISE = 0.0005                 # m: the most the plate's tilt may lift a face edge for a slide
SEARCH_MARGIN = 0.0005                  # m the search reaches beyond the opening's farthest offset


@dataclass(frozen=True)
class ErrorBound:
    """+-``translation`` (m) on x, y, z and +-``rotation`` (rad) on roll, pitch, yaw."""

    translation: float = PAPER_TRANSLATION
    rotation: float = PAPER_ROTATION

    def __post_init__(self):
        for name, v, unit in (("translation", self.translation, "m"), ("rotation", self.rotation, "rad")):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"pose error {name} must be a finite number >= 0 {unit}, got {v!r}")
        if self.rotation >= math.radians(30.0):
            raise ValueError(f"pose error rotation must be below 30 deg, got {math.degrees(self.rotation):g} deg")

    @classmethod
    def parse(cls, text: str) -> "ErrorBound":
        """``MM,DEG`` (the command line's ``--pose-error``): +-MM mm on x, y, z, +-DEG deg on roll, pitch, yaw."""
        parts = str(text).split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            mm, deg = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"pose error {text!r}: give MM,DEG (e.g. 5,6: +-5 mm and +-6 deg per axis)") from None
        return cls.from_units(mm, deg)

    @classmethod
    def from_units(cls, mm: float, deg: float) -> "ErrorBound":
        """From mm and deg (a skill file's, a training configuration's)."""
        for name, v in (("mm", mm), ("deg", deg)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"pose error {name} must be a finite number >= 0, got {v!r}")
        return cls(float(mm) / 1e3, math.radians(float(deg)))

    @property
    def mm(self) -> float:
        """+- mm (to 1e-9: 6 deg read back from radians is 6, not 6.000000000000001)."""
        return round(self.translation * 1e3, 9)

    @property
    def deg(self) -> float:
        return round(math.degrees(self.rotation), 9)

    def text(self) -> str:
        """``MM,DEG`` as :meth:`parse` reads it."""
        return f"{self.mm:g},{self.deg:g}"

    @property
    def max_slope(self) -> float:
        """The steepest the plate can be (roll and pitch both at the bound)."""
        return math.tan(self.rotation) * math.sqrt(2.0)

    def plate_top(self, radius: float) -> float:
        """The highest the plate's top face can be (task-frame z) under an end face of ``radius``
        centred on the nominal axis: the origin's height e plus the slope over the farthest
        point, the origin up to sqrt(2) e away and the face's rim ``radius`` further."""
        return self.translation + self.max_slope * (math.sqrt(2.0) * self.translation + radius)

    def plate_bottom(self) -> float:
        """The lowest the plate's top face can be at the nominal axis (task-frame z)."""
        return -(self.translation + self.max_slope * math.sqrt(2.0) * self.translation)

    def approach_height(self, radius: float) -> float:
        """Eq. 4's target height: ``APPROACH_MARGIN`` above :meth:`plate_top`."""
        return self.plate_top(radius) + APPROACH_MARGIN

    def entry_floor(self) -> float:
        """A tip below this (task-frame z) has passed the plate: ``ENTRY_MARGIN`` under :meth:`plate_bottom`."""
        return self.plate_bottom() - ENTRY_MARGIN

    def seat_reference(self) -> np.ndarray:
        """A point of the level plane the insertion reads its depth from after an entry that never
        touched the plate: the lowest the hole's origin can be. The true origin is on the plate at
        height e_z >= -e, and a tip d into a hole whose axis is tilted by t stands at e_z - d cos t,
        so the depth read, d cos t - e - e_z, is never more than d: a seat called from it is a
        seat. A seated peg reads at most 2 e + d (1 - cos t) short, so it is called while that is
        within the task's tolerance (a tenth of the paper's error: ~1 mm of 1.5-2 mm)."""
        return np.array([0.0, 0.0, -self.translation])

    def search_reach(self) -> float:
        """How far (m, on x and on y) the opening can lie from the nominal axis at the plate: the
        origin's offset, the plate's tilt over its height error, and ``SEARCH_MARGIN``."""
        return self.translation + self.translation * math.tan(self.rotation) + SEARCH_MARGIN

    def overlaps(self, radius: float, inradius: float) -> bool:
        """Whether the error is small enough that the end face always overlaps the opening and the
        plate bears it flat: the opening's centre, up to sqrt(2) :meth:`search_reach` from the
        tip, within the face's ``inradius``, and the plate's tilt lifting the face's rim
        (``radius``) by no more than ``SLIDE_MAX_RISE``. Then the plate bears the face on the
        part outside the opening and the centre of pressure points away from it (the search
        slides the other way, :meth:`.primitives.LissajousSearch.narrow`)."""
        return self.slide_length() < inradius and radius * self.max_slope <= SLIDE_MAX_RISE

    def slide_length(self) -> float:
        """The farthest the opening's centre can lie from the tip (m): sqrt(2) :meth:`search_reach`."""
        return math.sqrt(2.0) * self.search_reach()
