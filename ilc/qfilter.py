"""Zero-phase Q-filter for any learning law: u_{j+1} = Q(u_j + L e_j).

A Butterworth low-pass run forwards and backwards (``scipy.signal.filtfilt``) has zero
phase and magnitude |H(w)|^2. It stops learning above the cut-off, where the model is
poor or the sensor noise dominates, at the price of a residual error there:
the robust-monotonic condition becomes |Q(w)(1 - G(w) L(w))| < 1.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt, freqz

from .errors import ILCInputError, check_int, check_number


class ZeroPhaseQ:
    """Zero-phase low-pass Q-filter.

    Parameters
    ----------
    cutoff_hz : float, Hz
        Cut-off of the Butterworth prototype (0 < cutoff < Nyquist).
    Ts : float, s
        Sample period (1 ms at the control rate).
    order : int
        Butterworth order of one pass (the forward-backward filter has twice the
        attenuation slope).

    Examples
    --------
    >>> import numpy as np
    >>> q = ZeroPhaseQ(cutoff_hz=20.0, Ts=1e-3)
    >>> x = np.ones(500)
    >>> bool(np.allclose(q(x), 1.0))
    True
    """

    def __init__(self, cutoff_hz: float, Ts: float = 1e-3, order: int = 2):
        self.Ts = check_number("Ts", Ts, lo=0.0, lo_open=True, unit="s")
        nyq = 0.5 / self.Ts
        self.cutoff_hz = check_number("cutoff_hz", cutoff_hz, lo=0.0, lo_open=True, hi=nyq * 0.999, unit="Hz")
        self.order = check_int("order", order, lo=1)
        self.b, self.a = butter(self.order, self.cutoff_hz / nyq)

    def __call__(self, x) -> np.ndarray:
        """Q x along axis 0; shape of x (N,) or (N, m), N > 3 (order + 1)."""
        x = np.asarray(x, dtype=float)
        if x.shape[0] <= 3 * (self.order + 1):
            raise ILCInputError(f"x: expected more than {3 * (self.order + 1)} samples for the Q-filter, "
                                f"found {x.shape[0]}")
        return filtfilt(self.b, self.a, x, axis=0, padtype="odd")

    def frequency_response(self, w) -> np.ndarray:
        """|H(e^{jw})|^2 (real, zero phase), w in rad/sample."""
        _, H = freqz(self.b, self.a, worN=np.asarray(w, dtype=float))
        return np.abs(H) ** 2

    def lifted(self, N: int) -> np.ndarray:
        """Q as an N x N matrix (columns are the filtered unit vectors)."""
        return self(np.eye(check_int("N", N, lo=2)))

    def __repr__(self) -> str:
        return f"ZeroPhaseQ(cutoff_hz={self.cutoff_hz:g}, Ts={self.Ts:g}, order={self.order})"
