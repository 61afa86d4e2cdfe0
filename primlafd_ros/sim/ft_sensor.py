"""The ATI Mini45 signal chain: tool-weight compensation and a 50 Hz low-pass, as a real F/T
pipeline does (the raw contact force chatters +-2-3 N while sliding, ARCHITECTURE.md, "Measured facts").

Published convention: the wrench the environment applies to the tool, at the sensor origin, in
the sensor frame (z along the flange axis, toward the peg), with the tool's own weight removed.
"""
from __future__ import annotations

import math

import numpy as np

from primlafd_ros.sim import compiled_cycle


class ButterworthLowPass:
    """Second-order Butterworth low-pass (bilinear transform), one per channel."""

    def __init__(self, cutoff_hz: float, sample_hz: float, channels: int = 6):
        if not 0 < cutoff_hz < sample_hz / 2:
            raise ValueError(f"cutoff {cutoff_hz} Hz must lie in (0, {sample_hz / 2}) Hz")
        k = math.tan(math.pi * cutoff_hz / sample_hz)
        norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
        self.b = np.array([k * k, 2 * k * k, k * k]) * norm
        self.a = np.array([2 * (k * k - 1), 1 - math.sqrt(2.0) * k + k * k]) * norm
        b, a = self.b, self.a
        # one step of the transposed direct form II as a matrix: [y; z0'; z1'] = M [x; z0; z1]
        self._m = np.array([[b[0], 1.0, 0.0], [b[1] - a[0] * b[0], -a[0], 1.0], [b[2] - a[1] * b[0], -a[1], 0.0]])
        self._s = np.zeros((3, channels))     # [x; z0; z1]
        self._z = self._s[1:]

    def reset(self, value: np.ndarray) -> None:
        """Start at steady state on ``value`` (no start-up transient)."""
        v = np.asarray(value, dtype=float)
        # steady state of the transposed direct form II for constant input v
        self._z[0] = v * (1.0 - self.b[0])
        self._z[1] = v * (self.b[2] - self.a[1])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        s = self._s
        s[0] = x
        out = self._m @ s
        s[1:] = out[1:]
        return out[0]


class ForceTorqueSensor:
    """Turns MuJoCo's force/torque sensor reading into the published wrench.

    MuJoCo's ``force``/``torque`` sensors report the interaction between the tool subtree and
    its parent at the sensor site, in the site frame. In static equilibrium
    ``reading = -(contact + weight)``, so ``contact = -reading - weight`` where ``weight`` is
    the tool's gravity wrench about the site, computed once from the model's tool mass and
    centre of mass and rotated into the current sensor frame every step.
    """

    def __init__(self, tool_mass: float, tool_com_in_sensor: np.ndarray, gravity: np.ndarray,
                 cutoff_hz: float, sample_hz: float):
        self.tool_mass = float(tool_mass)
        self.com = np.asarray(tool_com_in_sensor, dtype=float)
        self.gravity = np.asarray(gravity, dtype=float)
        self._weight = self.tool_mass * self.gravity
        cx, cy, cz = self.com
        # [force; torque about the sensor origin] = W f, with f the weight in the sensor frame
        self._w = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -cz, cy], [cz, 0, -cx], [-cy, cx, 0]], float)
        self.filter = ButterworthLowPass(cutoff_hz, sample_hz)
        self.wrench = np.zeros(6)
        self._compiled = compiled_cycle.module() if compiled_cycle.available() else None

    def weight_in_sensor(self, r_world_sensor: np.ndarray) -> np.ndarray:
        return self._w @ (self._weight @ r_world_sensor)      # W (R^T weight)

    def contact(self, reading: np.ndarray, r_world_sensor: np.ndarray) -> np.ndarray:
        """Unfiltered contact wrench from one reading."""
        return -np.asarray(reading) - self.weight_in_sensor(r_world_sensor)

    def reset(self, reading: np.ndarray, r_world_sensor: np.ndarray) -> np.ndarray:
        self.wrench = self.contact(reading, r_world_sensor)
        self.filter.reset(self.wrench)
        return self.wrench

    def update(self, reading: np.ndarray, r_world_sensor: np.ndarray) -> np.ndarray:
        """One sample: the filtered contact wrench (a new array; the C path writes the same
        arithmetic into a copy)."""
        if self._compiled is not None and reading.flags.c_contiguous and r_world_sensor.flags.c_contiguous:
            wrench = self.wrench.copy()
            self._compiled.ft_update(reading, r_world_sensor, self._w, self._weight, self.filter._m,
                                     self.filter._s, wrench)
            self.wrench = wrench
        else:
            self.wrench = self.filter(self.contact(reading, r_world_sensor))
        return self.wrench
