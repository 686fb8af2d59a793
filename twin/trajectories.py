"""Target and setpoint trajectories for the axis, sampled at the control rate.

All return a 1-D array of positions (m), sample k at t = k Ts, starting at rest.
"""
from __future__ import annotations

import numpy as np

from .errors import TwinInputError, check_positive


def time_axis(duration_s: float, Ts: float) -> np.ndarray:
    """Sample times k Ts of a trajectory lasting ``duration_s`` (s), shape (N,), N >= 2."""
    check_positive("duration_s", duration_s, unit="s")
    check_positive("Ts", Ts, unit="s")
    n = int(round(duration_s / Ts))
    if n < 2:
        raise TwinInputError(f"duration_s: expected at least 2 samples of {Ts:g} s, found {duration_s!r}")
    return np.arange(n) * Ts


def sine(stroke_m: float = 0.05, frequency_hz: float = 0.2, duration_s: float | None = None,
         Ts: float = 1e-3) -> np.ndarray:
    """u(t) = -(stroke/2) cos(2 pi f t): a sine of peak-to-peak ``stroke_m`` about mid-stroke
    that starts at rest at its lowest point. Default duration: two periods."""
    check_positive("stroke_m", stroke_m, unit="m")
    check_positive("frequency_hz", frequency_hz, unit="Hz")
    t = time_axis(2.0 / frequency_hz if duration_s is None else duration_s, Ts)
    return -0.5 * stroke_m * np.cos(2 * np.pi * frequency_hz * t)


def breathing(amplitude_m: float = 0.02, period_s: float = 5.0, n: int = 2,
              duration_s: float | None = None, Ts: float = 1e-3,
              start: str = "inhale") -> np.ndarray:
    """Lujan's breathing curve z(t) = z0 - b cos^(2n)(pi t / tau), centred on mid-stroke.

    Parameters
    ----------
    amplitude_m : float, m
        Peak-to-peak amplitude b.
    period_s : float, s
        Breathing period tau (0.2 Hz: 5 s).
    n : int
        Shape exponent (1..4); larger n gives longer exhale dwell.
    start : {"inhale", "exhale"}
        Where t = 0 falls: at the sharp end-inhale turn (z0 - b; the curve then leaves
        rest with a finite acceleration), or half a period later at the end-exhale dwell
        (z0; velocity, acceleration and jerk all vanish there), where a breathing cycle
        naturally begins.
    """
    if start not in ("inhale", "exhale"):
        raise TwinInputError(f"start: expected 'inhale' or 'exhale', found {start!r}")
    check_positive("amplitude_m", amplitude_m, unit="m")
    check_positive("period_s", period_s, unit="s")
    if not isinstance(n, (int, np.integer)) or not 1 <= n <= 6:
        raise TwinInputError(f"n: expected an integer in 1..6, found {n!r}")
    t = time_axis(period_s if duration_s is None else duration_s, Ts)
    if start == "exhale":
        t = t + period_s / 2
    return amplitude_m / 2 - amplitude_m * np.cos(np.pi * t / period_s) ** (2 * n)


def smooth_move(distance_m: float = 0.15, move_s: float = 2.0, dwell_s: float = 1.0,
                Ts: float = 1e-3, start_m: float | None = None) -> np.ndarray:
    """A minimum-jerk move over ``distance_m`` in ``move_s``, with ``dwell_s`` of rest
    before and after (paper Fig. 14: 150 mm). Centred on mid-stroke by default."""
    check_positive("distance_m", abs(distance_m), unit="m")
    check_positive("move_s", move_s, unit="s")
    check_positive("dwell_s", dwell_s, unit="s", allow_zero=True)
    x0 = -distance_m / 2 if start_m is None else start_m
    t = time_axis(move_s + 2 * dwell_s, Ts)
    s = np.clip((t - dwell_s) / move_s, 0.0, 1.0)
    return x0 + distance_m * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
