"""Plants that need no simulator: a discrete linear model (tests, reduced-order models).

A plant has ``Ts`` (s) and ``run(u) -> y`` (shapes (N,), m); see :mod:`ilc.learner`.
"""
from __future__ import annotations

import numpy as np

from .errors import ILCInputError, check_number, check_signal
from .lifted import _check_abcd


class LinearPlant:
    """x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k + noise, starting at rest at u[0].

    y[k] is measured at t_k before u[k] acts (the project's convention), with the state
    initialised at the equilibrium of u[0]: x_0 = (I - A)^{-1} B u[0].

    Parameters
    ----------
    A, B, C, D : array_like
        Discrete SISO model.
    Ts : float, s
    noise_m : float, m
        Standard deviation of white measurement noise.
    seed : int
        Seed of the noise generator.
    """

    def __init__(self, A, B, C, D, Ts: float = 1e-3, *, noise_m: float = 0.0, seed: int = 0):
        self.A, self.B, self.C, self.D = _check_abcd(A, B, C, D)
        self.Ts = check_number("Ts", Ts, lo=0.0, lo_open=True, unit="s")
        self.noise_m = check_number("noise_m", noise_m, lo=0.0, unit="m")
        self.rng = np.random.default_rng(seed)
        n = self.A.shape[0]
        try:
            self._x_ss = np.linalg.solve(np.eye(n) - self.A, self.B[:, 0])
        except np.linalg.LinAlgError:
            raise ILCInputError("A: expected no pole at z = 1 (rest start undefined)") from None

    def run(self, u) -> np.ndarray:
        u = check_signal("u", u)
        x = self._x_ss * u[0]
        A, b, c, dd = self.A, self.B[:, 0], self.C[0], self.D[0, 0]
        y = np.empty_like(u)
        for k, uk in enumerate(u):
            y[k] = c @ x + dd * uk
            x = A @ x + b * uk
        if self.noise_m:
            y = y + self.noise_m * self.rng.standard_normal(len(y))
        return y
