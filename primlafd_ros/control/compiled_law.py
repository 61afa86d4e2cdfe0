"""The impedance law (paper eq. 2, :mod:`.core.impedance`) with its 1 kHz arithmetic compiled.

:class:`CompiledImpedanceController` is :class:`~.core.impedance.ImpedanceController` — the same
gains (memoised at the policy's 10 Hz), the same clamps — whose per-cycle ``update`` runs in the
C extension ``primlafd_ros.control._impedance`` (one call instead of about twenty small numpy
operations; the numbers are in BENCHMARKS.md, issue 3). The extension is optional: where it was
not built (no C compiler at install time), or with ``PRIMLAFD_COMPILED_LAW=0`` in the
environment, :func:`impedance_controller` returns the numpy law itself. Both paths — the ROS
controller node and the in-process runner — get their law from here through
:func:`make_controller`.
"""
from __future__ import annotations

import os

import numpy as np

from primlafd_ros.core.control.impedance import ArmState, ImpedanceController, SupervisedController, Target
from primlafd_ros.core.skills.primitives import K_MAX
from primlafd_ros.core.control.safety import SafetyLimits

try:
    from primlafd_ros.control import _impedance
except ImportError:          # not built: the numpy law serves
    _impedance = None


def available() -> bool:
    """The compiled law was built and is not switched off (``PRIMLAFD_COMPILED_LAW=0``)."""
    return _impedance is not None and os.environ.get("PRIMLAFD_COMPILED_LAW", "1") != "0"


class CompiledImpedanceController(ImpedanceController):
    """``update(state, target, stiffness) -> torques`` of eq. 2, computed in C."""

    def __init__(self, stiffness_max, torque_limit, damping_ratio: float = 1.0):
        if _impedance is None:
            raise ImportError("primlafd_ros.control._impedance was not built (reinstall with a C compiler)")
        super().__init__(stiffness_max, torque_limit, damping_ratio)
        self.torque_limit = np.ascontiguousarray(self.torque_limit, dtype=float)

    def update(self, state: ArmState, target: Target, stiffness) -> np.ndarray:
        k, d = self.gains(state.task_inertia, target, stiffness)
        tau = np.empty(len(state.q))
        _impedance.torques(tau, state.jacobian, state.qd, state.position, state.rotation,
                           target.position, target.rotation, k, d, state.gravity, self.torque_limit)
        return tau


def impedance_controller(stiffness_max, torque_limit, damping_ratio: float = 1.0) -> ImpedanceController:
    """The compiled law where it is available, else the numpy one (same torques)."""
    cls = CompiledImpedanceController if available() else ImpedanceController
    return cls(stiffness_max, torque_limit, damping_ratio)


def make_controller(torque_limit, watchdog_timeout: float = 0.5, limits: SafetyLimits | None = None,
                    frame=None) -> SupervisedController:
    """The product's controller: eq. 2 with stiffness clamped to k_max (Table-1 maxima), its
    1 kHz arithmetic compiled where the extension was built (above), and with
    ``limits`` and the nominal hole pose ``frame``, the cell's safety limits (:mod:`.core.safety`)."""
    return SupervisedController(impedance_controller(K_MAX, torque_limit), K_MAX, watchdog_timeout, limits, frame)
