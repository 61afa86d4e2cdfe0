"""The simulated cell's 1 kHz MuJoCo calls in C (the extension ``primlafd_ros.sim._cycle``).

Each 1 ms cycle of an episode calls MuJoCo five times and does some twenty small-array numpy
operations around those calls (the torque clamp, the NaN check, the F/T sensor's weight
compensation and low-pass, the arm model's copies); on this project's machines those cost more
than the physics on the lighter scenes (numbers in BENCHMARKS.md, issue 3). With the extension
built, :class:`~.simulator.Simulator`, :class:`~.ft_sensor.ForceTorqueSensor` and
:class:`~.arm_model.MujocoArmModel` make one C call each per cycle instead, calling the very
libmujoco that the ``mujoco`` package loaded (function pointers through ctypes, on the
``_address`` of its MjModel / MjData). The Python paths stay, and are what runs where the
extension was not built (no C compiler at install time) or with ``PRIMLAFD_COMPILED_CYCLE=0``;
test_compiled_cycle.py checks that both give the same states.

The C side declares the five functions' signatures itself (no MuJoCo header): those of MuJoCo
4.0, the version setup.py pins; a new MuJoCo major version means checking them again.

Not covered: a MuJoCo *error* (not a warning) raised inside a C call cannot become a Python
exception on this path; the scenes here never raise one (MuJoCo's contact and arena overflows
are warnings), and the Python path is one environment variable away.
"""
from __future__ import annotations

import ctypes
import glob
import os

import mujoco

try:
    from primlafd_ros.sim import _cycle
except ImportError:          # not built: the Python paths serve
    _cycle = None

_NAMES = ("mj_step", "mj_kinematics", "mj_comPos", "mj_jacSite", "mj_rne")
_functions: dict | None = None


def _load_functions() -> dict:
    """Addresses of the MuJoCo functions in the library the ``mujoco`` package loaded ({} if none)."""
    here = os.path.dirname(mujoco.__file__)
    for path in sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib"))):
        try:
            lib = ctypes.CDLL(path)       # already loaded by mujoco: the same library instance
            return {n: ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in _NAMES}
        except (OSError, AttributeError):
            continue
    return {}


def functions() -> dict | None:
    """``{name: address}`` of the MuJoCo functions the C cycle calls, or None where it cannot run
    (not built, switched off with ``PRIMLAFD_COMPILED_CYCLE=0``, or no libmujoco found)."""
    global _functions
    if _cycle is None or os.environ.get("PRIMLAFD_COMPILED_CYCLE", "1") == "0":
        return None
    if _functions is None:
        _functions = _load_functions()
    return _functions or None


def available() -> bool:
    return functions() is not None


def module():
    """The extension module (only when :func:`available`)."""
    return _cycle
