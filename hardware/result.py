"""The result of one trial over CAN (the plant seam's return value)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .timing import TimingStats


@dataclass
class CanTrial:
    """What one trial over CAN measured. Time is axis 0; SI units.

    Attributes
    ----------
    t : ndarray, shape (N,), s          k Ts
    u : ndarray, shape (N,) or (N, n), m   setpoints sent (one column per node)
    x_master, x_slave : ndarray, like u, m   interferometers (0x2100), at t_k before u[k]
    x_motor : ndarray, like u, m        drive position actual value (0x6064)
    statusword : ndarray, like u, int
    valid : ndarray, like u, bool       all TPDOs of the sample arrived (else the previous
                                        value is held)
    timing : TimingStats
    safety : list of SafetyReport
    recording : Path or None
    """

    t: np.ndarray
    u: np.ndarray
    x_master: np.ndarray
    x_slave: np.ndarray
    x_motor: np.ndarray
    statusword: np.ndarray
    valid: np.ndarray
    timing: TimingStats
    safety: list = field(default_factory=list)
    recording: Path | None = None
    node_ids: tuple = (1,)

    @property
    def Ts(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def e(self) -> np.ndarray:
        """Tracking error of the slave, e = u - x_slave, m."""
        return self.u - self.x_slave

    def metrics(self) -> dict:
        e = self.e
        return {"max_deviation_m": float(np.max(np.abs(e))),
                "rms_deviation_m": float(np.sqrt(np.mean(e ** 2))),
                "samples": int(len(self.t)), "invalid_samples": int(np.sum(~self.valid)),
                "recording": str(self.recording) if self.recording else None,
                "timing": self.timing.to_dict()}

    def summary(self) -> str:
        m = self.metrics()
        return "\n".join([
            f"CAN trial: {len(self.t)} samples ({len(self.t) * self.Ts:.2f} s), nodes {self.node_ids}",
            f"  slave deviation: max {m['max_deviation_m'] * 1e3:.3f} mm, "
            f"rms {m['rms_deviation_m'] * 1e3:.3f} mm; invalid samples {m['invalid_samples']}",
            self.timing.summary(),
            f"  recording: {self.recording}"])
