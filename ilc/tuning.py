"""The paper's tuning of the time shift: run a P-ILC with d = 0, measure the period T of
the oscillation that builds up, and set d = T / (4 Ts).

A P-ILC without shift excites the hose resonance (the phase of the plant there is
-90 deg and beyond, so the learning adds energy at that frequency); the oscillation that
grows over the iterations has the period T. A quarter-period shift advances the
correction by 90 deg, which is what makes the paper's PD-ILC converge.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ILCInputError, check_number, check_signal
from .laws import PILC
from .learner import ILCLearner, LearningResult


def oscillation_period(x, Ts: float, band_hz: tuple[float, float] = (0.5, 50.0)) -> float:
    """Period (s) of the largest spectral peak of ``x`` (shape (N,)) within ``band_hz``.

    The rate of x is analysed (flattens the 1/f content of friction steps); the peak is
    refined by parabolic interpolation on a 4x zero-padded Hann-windowed spectrum.
    """
    x = check_signal("x", x, min_len=8)
    Ts = check_number("Ts", Ts, lo=0.0, lo_open=True, unit="s")
    r = np.gradient(x, Ts)
    n = len(r)
    nfft = 1 << int(np.ceil(np.log2(4 * n)))
    S = np.abs(np.fft.rfft((r - r.mean()) * np.hanning(n), nfft))
    f = np.fft.rfftfreq(nfft, Ts)
    band = np.nonzero((f >= band_hz[0]) & (f <= band_hz[1]))[0]
    if len(band) < 3:
        raise ILCInputError(f"band_hz: expected a band resolvable with {n} samples, found {band_hz!r}")
    i = band[np.argmax(S[band])]
    if 0 < i < len(S) - 1:
        a, b, c = S[i - 1], S[i], S[i + 1]
        den = a - 2 * b + c
        off = 0.5 * (a - c) / den if den else 0.0
    else:
        off = 0.0
    return float(1.0 / ((i + off) * (f[1] - f[0])))


@dataclass
class ShiftTuning:
    """Result of :func:`tune_shift`.

    Attributes
    ----------
    T_s : float, s        period of the oscillation that built up
    d : int, samples      recommended shift round(T / (4 Ts))
    Ts : float, s
    learning : LearningResult   the P-ILC run with d = 0
    """

    T_s: float
    d: int
    Ts: float
    learning: LearningResult

    @property
    def frequency_hz(self) -> float:
        return 1.0 / self.T_s

    def summary(self) -> str:
        em = self.learning.e_max
        return (f"shift tuning: P-ILC (d = 0) e_max {em[0] * 1e6:.1f} -> min {em.min() * 1e6:.1f} -> "
                f"last {em[-1] * 1e6:.1f} um over {len(em) - 1} iterations; oscillation T = "
                f"{self.T_s:.3f} s ({self.frequency_hz:.2f} Hz) -> d = T/(4 Ts) = {self.d}")


def tune_shift(plant, y_d, *, kP: float = 0.2, iterations: int = 15,
               band_hz: tuple[float, float] = (0.5, 50.0)) -> ShiftTuning:
    """The paper's procedure for d.

    Parameters
    ----------
    plant : plant
    y_d : ndarray, shape (N,), m
    kP : float
        Gain of the P-ILC used to provoke the oscillation.
    iterations : int
        P-ILC iterations; the guard is off so the oscillation can grow (the run still
        stops if the plant rejects an input).
    band_hz : (float, float), Hz
        Where to look for the oscillation.
    """
    res = ILCLearner(PILC(kP=kP, d=0), iterations=iterations, guard=None).fit(plant, y_d).result_
    # the part of the error that built up during learning
    grown = res.e[-1] - res.e[res.best_iteration] if res.best_iteration < res.iterations else res.e[-1]
    T = oscillation_period(grown, res.Ts, band_hz)
    return ShiftTuning(T_s=T, d=max(0, int(round(T / (4 * res.Ts)))), Ts=res.Ts, learning=res)
