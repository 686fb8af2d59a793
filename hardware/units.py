"""Drive units: master-piston metres to motor increments and back.

The stepper turns a spindle: one revolution moves the master piston by the spindle
lead (5 mm on the bench) and the drive counts ``increments_per_rev`` (10000) position
increments per revolution, so one increment is 0.5 um of piston travel. The figures
come from :class:`twin.params.Motor` (``lead_m``, ``increments_per_rev``) or from the
drive's own objects 0x6092 (feed constant) and 0x608F (encoder resolution).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import HardwareInputError


@dataclass(frozen=True)
class DriveUnits:
    """Conversion between piston position (m) and drive increments.

    Parameters
    ----------
    lead_m : float, m
        Piston travel per motor revolution (spindle lead).
    increments_per_rev : int
        Drive position increments per motor revolution.
    sign : int
        +1, or -1 if a positive increment moves the piston to negative x.

    Examples
    --------
    >>> u = DriveUnits(lead_m=5e-3, increments_per_rev=10000)
    >>> u.to_increments(0.01)
    20000
    >>> u.to_m(20000)
    0.01
    """

    lead_m: float = 5.0e-3
    increments_per_rev: int = 10000
    sign: int = 1

    def __post_init__(self):
        if not (np.isfinite(self.lead_m) and self.lead_m > 0):
            raise HardwareInputError(f"lead_m: expected a finite value > 0 m, found {self.lead_m!r}")
        n = self.increments_per_rev
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise HardwareInputError(
                f"increments_per_rev: expected an integer >= 1, found {n!r}")
        if self.sign not in (1, -1):
            raise HardwareInputError(f"sign: expected +1 or -1, found {self.sign!r}")

    @classmethod
    def from_motor(cls, motor) -> "DriveUnits":
        """From a :class:`twin.params.Motor` (or anything with ``lead_m`` and
        ``increments_per_rev``)."""
        return cls(float(motor.lead_m), int(motor.increments_per_rev))

    @property
    def m_per_increment(self) -> float:
        """Piston travel of one increment, m."""
        return self.lead_m / self.increments_per_rev

    def to_increments(self, x_m):
        """Metres to the nearest increment (int, or int64 array)."""
        if isinstance(x_m, float):
            return int(round(x_m / self.m_per_increment)) * self.sign
        q = np.rint(np.asarray(x_m, dtype=float) / self.m_per_increment) * self.sign
        return int(q) if q.ndim == 0 else q.astype(np.int64)

    def to_m(self, inc):
        """Increments to metres (float, or float array)."""
        if isinstance(inc, int):
            return inc * self.m_per_increment * self.sign
        x = np.asarray(inc, dtype=float) * self.m_per_increment * self.sign
        return float(x) if x.ndim == 0 else x

    def check_drive(self, encoder_increments: int, motor_revolutions: int,
                    feed_um: int, shaft_revolutions: int) -> None:
        """Compare with the drive's 0x608F/0x6092; raise naming the mismatch."""
        inc = encoder_increments / max(motor_revolutions, 1)
        lead = feed_um * 1e-6 / max(shaft_revolutions, 1)
        if abs(inc - self.increments_per_rev) > 1e-9 or abs(lead - self.lead_m) > 1e-12:
            raise HardwareInputError(
                f"units: expected the drive to count {self.increments_per_rev} increments per "
                f"revolution over a {self.lead_m * 1e3:g} mm lead, found {inc:g} increments "
                f"(0x608F) and {lead * 1e3:g} mm (0x6092)")
