"""Lifted (trial-domain) description of a linear plant, and ILC convergence analysis.

For a discrete LTI plant x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k sampled as in the
project's time-series convention (y[k] measured at t_k before u[k] acts), one trial of
N samples is y = T u + y_free with the lower-triangular Toeplitz matrix of Markov
parameters h[0] = D, h[m] = C A^{m-1} B::

    T[k, i] = h[k - i]  (k >= i)

Plants here start *at rest at u[0]* (like the twin), which adds the term
(g - s[k]) u[0] with the DC gain g and the step response s = T 1; it is linear in u, so
the trial map is y = T_r u with T_r = T + (g 1 - s) e_0^T (``rest_start=True``).

With a linear learning law u_{j+1} = u_j + L e_j and a fixed target the errors obey
e_{j+1} = (I - T_r L) e_j (:func:`predict_errors`). Learning converges monotonically in
the 2-norm if ||I - T_r L||_2 < 1 and asymptotically if its spectral radius is < 1;
for long trials the frequency-domain test max_w |Q(w)(1 - G(w) L(w))| < 1 applies to a
model or a measured frequency response (:func:`check_convergence`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import toeplitz

from .errors import ILCInputError, check_int, check_signal


def markov_parameters(A, B, C, D, N: int) -> np.ndarray:
    """Impulse response h, shape (N,): h[0] = D, h[m] = C A^{m-1} B (SISO)."""
    A, B, C, D = _check_abcd(A, B, C, D)
    N = check_int("N", N, lo=1)
    h = np.empty(N)
    h[0] = D[0, 0]
    x = B[:, 0].copy()
    c = C[0]
    for m in range(1, N):
        h[m] = c @ x
        x = A @ x
    return h


def _check_abcd(A, B, C, D):
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    D = np.asarray(D, dtype=float).reshape(C.shape[0], B.shape[1])
    if A.shape != (n, n):
        raise ILCInputError(f"A: expected a square matrix, found shape {A.shape}")
    if B.shape[1] != 1 or C.shape[0] != 1:
        raise ILCInputError(f"B, C: expected a SISO model (B (n,1), C (1,n)), found B {B.shape}, C {C.shape}")
    for nm, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise ILCInputError(f"{nm}: expected finite entries, found non-finite values")
    return A, B, C, D


class LiftedModel:
    """The trial map y = T_r u of a linear plant, applied fast (FFT) or as a matrix.

    Parameters
    ----------
    h : array_like, shape (N,)
        Markov parameters (impulse response), h[0] = D.
    dc_gain : float, optional
        Static gain g, needed for ``rest_start``; default sum of h (of the model's own
        full response when built with :meth:`from_state_space`).
    rest_start : bool
        The plant starts at rest at u[0] (the twin's convention); else at zero state.
    Ts : float, optional, s
    abcd : tuple, optional
        (A, B, C, D) for exact frequency responses.
    """

    def __init__(self, h, *, dc_gain: float | None = None, rest_start: bool = True,
                 Ts: float | None = None, abcd=None):
        self.h = check_signal("h", h, min_len=1)
        self.N = len(self.h)
        self.Ts = Ts
        self.abcd = abcd
        self.rest_start = bool(rest_start)
        self.dc_gain = float(np.sum(self.h)) if dc_gain is None else float(dc_gain)
        self.s = np.cumsum(self.h)                      # step response, s = T 1
        self.c = self.dc_gain - self.s                   # rest-start column
        self._nfft = 1 << int(np.ceil(np.log2(2 * self.N)))
        self._H = np.fft.rfft(self.h, self._nfft)

    @classmethod
    def from_state_space(cls, A, B, C, D, N: int, *, Ts: float | None = None,
                         rest_start: bool = True) -> "LiftedModel":
        """Lifted model of a discrete SISO state-space model over N samples."""
        A, B, C, D = _check_abcd(A, B, C, D)
        n = A.shape[0]
        try:
            g = float((C @ np.linalg.solve(np.eye(n) - A, B) + D)[0, 0])
        except np.linalg.LinAlgError:
            if rest_start:
                raise ILCInputError("A: expected no pole at z = 1 for a rest start (DC gain undefined)") from None
            g = float("nan")
        return cls(markov_parameters(A, B, C, D, N), dc_gain=g, rest_start=rest_start, Ts=Ts,
                   abcd=(A, B, C, D))

    # ---- the map and its transpose --------------------------------------------------
    def apply(self, u) -> np.ndarray:
        """y = T_r u, shape (N,)."""
        u = check_signal("u", u, n=self.N, min_len=1)
        y = np.fft.irfft(np.fft.rfft(u, self._nfft) * self._H, self._nfft)[: self.N]
        if self.rest_start:
            y = y + self.c * u[0]
        return y

    def apply_T(self, v) -> np.ndarray:
        """T_r^T v, shape (N,)."""
        v = np.asarray(v, dtype=float)
        r = np.fft.irfft(np.fft.rfft(v[::-1], self._nfft) * self._H, self._nfft)[: self.N][::-1]
        if self.rest_start:
            r = r.copy()
            r[0] += self.c @ v
        return r

    def dense(self) -> np.ndarray:
        """T_r as a matrix, shape (N, N)."""
        if self.N > 6000:
            raise ILCInputError(f"N: expected at most 6000 samples for a dense lifted matrix, found {self.N}")
        T = toeplitz(self.h, np.zeros(self.N))
        if self.rest_start:
            T[:, 0] += self.c
        return T

    def frequency_response(self, w) -> np.ndarray:
        """G(e^{jw}), w in rad/sample; exact from (A, B, C, D) if known, else from h."""
        w = np.asarray(w, dtype=float)
        if self.abcd is not None:
            A, B, C, D = self.abcd
            n = A.shape[0]
            out = np.empty(w.shape, complex)
            for i, wi in np.ndenumerate(w):
                out[i] = (C @ np.linalg.solve(np.exp(1j * wi) * np.eye(n) - A, B) + D)[0, 0]
            return out
        return np.exp(-1j * np.multiply.outer(w, np.arange(self.N))) @ self.h


def predict_errors(T: np.ndarray, L: np.ndarray, e0, iterations: int) -> np.ndarray:
    """Lifted prediction e_{j+1} = (I - T L) e_j.

    Parameters
    ----------
    T : ndarray, shape (N, N)
        Lifted plant (e.g. :meth:`LiftedModel.dense`).
    L : ndarray, shape (N, N)
        Lifted learning law (e.g. ``law.lifted(N)``).
    e0 : array_like, shape (N,), m
    iterations : int

    Returns
    -------
    E : ndarray, shape (iterations + 1, N), m; E[0] = e0.
    """
    T = np.asarray(T, dtype=float)
    L = np.asarray(L, dtype=float)
    e = check_signal("e0", e0)
    N = len(e)
    if T.shape != (N, N) or L.shape != (N, N):
        raise ILCInputError(f"T, L: expected shape ({N}, {N}), found {T.shape} and {L.shape}")
    M = np.eye(N) - T @ L
    E = [e]
    for _ in range(check_int("iterations", iterations, lo=0)):
        E.append(M @ E[-1])
    return np.array(E)


@dataclass
class ConvergenceReport:
    """Result of :func:`check_convergence`.

    Attributes
    ----------
    monotonic : bool
        Sufficient condition for monotonic decrease of the error (2-norm or frequency).
    norm : float
        ||I - T L||_2 (lifted) or max_w |Q (1 - G L)| (frequency), 1.
    spectral_radius : float
        rho(I - T L) (lifted only; nan otherwise), 1.
    worst_frequency_hz : float
        Frequency of the largest |Q(1 - G L)| (frequency test; nan for lifted), Hz.
    method : str
        "lifted" or "frequency".
    """

    monotonic: bool
    norm: float
    spectral_radius: float = float("nan")
    worst_frequency_hz: float = float("nan")
    method: str = "lifted"

    @property
    def converges(self) -> bool:
        """Asymptotic convergence (rho < 1) for the lifted test; the monotonic bound otherwise."""
        if np.isfinite(self.spectral_radius):
            return bool(self.spectral_radius < 1)
        return self.monotonic

    def summary(self) -> str:
        s = f"convergence ({self.method}): norm {self.norm:.4f}"
        if np.isfinite(self.spectral_radius):
            s += f", spectral radius {self.spectral_radius:.4f}"
        if np.isfinite(self.worst_frequency_hz):
            s += f", worst at {self.worst_frequency_hz:.3g} Hz"
        return s + (" -> monotonic" if self.monotonic else " -> NOT guaranteed monotonic")


def check_convergence(law, model=None, *, N: int | None = None, w=None, G_w=None,
                      Ts: float = 1e-3, q_w=None) -> ConvergenceReport:
    """Monotonic-convergence check of a linear law on a model or a measured FRF.

    Parameters
    ----------
    law : ILCLaw
        Has ``lifted(N)`` and ``frequency_response(w)``.
    model : LiftedModel, optional
        Lifted test: ||I - T_r L||_2 < 1 over ``N`` samples (default the model's N), on
        the reachable error subspace range(T_r) (the rest cannot change).
    w, G_w : array_like, optional
        Frequency test: angular frequencies (rad/sample) and the plant's complex
        frequency response there (e.g. measured); checks max |Q(1 - G L)| < 1.
    Ts : float, s
        For reporting the worst frequency in Hz.
    q_w : array_like, optional
        Q-filter magnitude at ``w`` (default: ``law.q.frequency_response(w)`` if any, else 1).
    """
    if model is not None:
        n = model.N if N is None else check_int("N", N, lo=2)
        if n > 3000:
            raise ILCInputError(f"N: expected at most 3000 samples for the lifted test, found {n}")
        sub = LiftedModel(model.h[:n], dc_gain=model.dc_gain, rest_start=model.rest_start)
        T = sub.dense()
        M = np.eye(n) - T @ law.lifted(n)
        # e_{j+1} - e_j lies in range(T): the part of e outside it (e.g. the sample that no
        # input reaches) stays constant, so judge convergence on the reachable subspace
        U, sv, _ = np.linalg.svd(T)
        Ur = U[:, sv > 1e-9 * sv[0]]
        M = Ur.T @ M @ Ur
        return ConvergenceReport(monotonic=bool(np.linalg.norm(M, 2) < 1),
                                 norm=float(np.linalg.norm(M, 2)),
                                 spectral_radius=float(np.max(np.abs(np.linalg.eigvals(M)))),
                                 method="lifted")
    if w is None or G_w is None:
        raise ILCInputError("model or (w, G_w): expected a LiftedModel or a frequency response, found neither")
    w = np.asarray(w, dtype=float)
    G_w = np.asarray(G_w, dtype=complex)
    if w.shape != G_w.shape or w.ndim != 1:
        raise ILCInputError(f"w, G_w: expected equal 1-D shapes, found {w.shape} and {G_w.shape}")
    if q_w is None:
        q_w = law.q.frequency_response(w) if getattr(law, "q", None) is not None else np.ones_like(w)
    mag = np.abs(np.asarray(q_w) * (1 - G_w * law.frequency_response(w)))
    k = int(np.argmax(mag))
    return ConvergenceReport(monotonic=bool(mag[k] < 1), norm=float(mag[k]),
                             worst_frequency_hz=float(w[k] / (2 * np.pi * Ts)), method="frequency")
