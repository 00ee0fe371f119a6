"""Typed errors of the ring-pack solver.

Physics code raises these; it never prints. The FMU adapter turns them into a
logged ``fmi2Discard``/``fmi2Error``; the twin logs them, stops cleanly and still
finishes its recording.
"""
from __future__ import annotations

import math

__all__ = ["RingPackError", "ModelFileError", "InputError", "ConvergenceError", "check_finite"]


class RingPackError(Exception):
    """Base class of every error the solver raises on purpose."""


class ModelFileError(RingPackError, ValueError):
    """A model file is missing, unreadable or has a key out of its allowed range.

    The message names the file, the key and the allowed range.
    """


class InputError(RingPackError, ValueError):
    """A run-time input (crank angle, pressure, temperature, flow) is not usable.

    The message names the quantity and its value.
    """


class ConvergenceError(RingPackError, RuntimeError):
    """The force balance (or an inner search) of one ring did not converge.

    Attributes
    ----------
    ring : int
        Ring number, 1 = top ring (0 when not tied to a pack ring).
    crank_angle : float
        Crank angle of the failed step. [rad]
    residual : float
        Relative force residual at the last iterate. [-]
    iterations : int
        Iterations spent before giving up. [-]
    """

    def __init__(self, message: str, ring: int = 0, crank_angle: float = math.nan,
                 residual: float = math.nan, iterations: int = 0):
        self.ring = int(ring)
        self.crank_angle = float(crank_angle)
        self.residual = float(residual)
        self.iterations = int(iterations)
        self.message = message
        super().__init__(
            f"{message} (ring {self.ring}, crank angle {math.degrees(self.crank_angle):.3f} deg, "
            f"relative residual {self.residual:.3e}, {self.iterations} iterations)"
        )


def check_finite(name: str, value: float, unit: str = "") -> float:
    """Return ``float(value)`` or raise :class:`InputError` naming the quantity.

    Parameters
    ----------
    name : str
        Name of the quantity, as the user knows it.
    value : float
        The value to check.
    unit : str
        Unit appended to the message. [-]
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v!r}{(' ' + unit) if unit else ''}")
    return v
