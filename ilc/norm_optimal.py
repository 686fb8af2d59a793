"""Norm-optimal ILC on the lifted system.

Each update minimises, for the model e_{j+1} = e_j - T_r (u_{j+1} - u_j)::

    J = w_e ||e_{j+1}||^2 + w_u ||u_{j+1}||^2 + w_du ||u_{j+1} - u_j||^2 + w_s ||Delta(u_{j+1} - u_j)||^2

whose minimiser is u_{j+1} = u_j + delta with
(w_e T_r^T T_r + (w_u + w_du) I + w_s Delta^T Delta) delta = w_e T_r^T e_j - w_u u_j.
With w_u = 0 the law is linear, L = (T_r^T T_r + (w_du I + w_s Delta^T Delta)/w_e)^{-1} T_r^T,
and e_j decreases monotonically for a correct model.
"""
from __future__ import annotations

import numpy as np

from .errors import ILCInputError, check_number
from .inversion import solve_regularised
from .laws import ILCLaw
from .lifted import LiftedModel


class NormOptimalILC(ILCLaw):
    """Norm-optimal ILC (lifted).

    Parameters
    ----------
    model : LiftedModel
        Lifted model over the trial length N.
    w_e : float
        Weight on the next error (> 0), 1/m^2.
    w_u : float
        Weight on the input (>= 0); leave 0 for position setpoints.
    w_du : float
        Weight on the input change (> 0 unless w_s > 0): larger is slower, more robust.
    w_s : float
        Weight on the change's first difference (smoothness, noise rejection).
    q : callable, optional
    """

    name = "norm-optimal"

    def __init__(self, model: LiftedModel, *, w_e: float = 1.0, w_u: float = 0.0,
                 w_du: float = 1e-3, w_s: float = 1e-1, q=None):
        super().__init__(q)
        if not isinstance(model, LiftedModel):
            raise ILCInputError(f"model: expected a LiftedModel, found {type(model).__name__}")
        self.model = model
        self.w_e = check_number("w_e", w_e, lo=0.0, lo_open=True)
        self.w_u = check_number("w_u", w_u, lo=0.0)
        self.w_du = check_number("w_du", w_du, lo=0.0)
        self.w_s = check_number("w_s", w_s, lo=0.0)
        if self.w_u + self.w_du == 0 and self.w_s == 0:
            raise ILCInputError("w_du, w_s: expected at least one > 0, found both 0")

    def _delta(self, e_j, u_j):
        rhs = self.model.apply_T(e_j)
        if self.w_u and u_j is not None:
            rhs = rhs - (self.w_u / self.w_e) * u_j
        return solve_regularised(self.model, rhs, (self.w_u + self.w_du) / self.w_e, self.w_s / self.w_e)

    def correction(self, e_j, u_j=None):
        e_j = np.asarray(e_j, dtype=float)
        if e_j.shape[0] != self.model.N:
            raise ILCInputError(f"e_j: expected {self.model.N} samples (the model's N), found {e_j.shape[0]}")
        if e_j.ndim == 2:
            return np.column_stack([self._delta(e_j[:, i], None) for i in range(e_j.shape[1])])
        return self._delta(e_j, u_j)

    def lifted(self, N: int) -> np.ndarray:
        if N != self.model.N:
            raise ILCInputError(f"N: expected the model's {self.model.N} samples, found {N}")
        T = self.model.dense()
        Dl = np.diff(np.eye(N), axis=0)
        M = T.T @ T + ((self.w_u + self.w_du) * np.eye(N) + self.w_s * Dl.T @ Dl) / self.w_e
        return np.linalg.solve(M, T.T)

    def frequency_response(self, w):
        G = self.model.frequency_response(w)
        wv = np.asarray(w, dtype=float)
        return np.conj(G) / (np.abs(G) ** 2 + ((self.w_u + self.w_du)
                                               + self.w_s * np.abs(1 - np.exp(-1j * wv)) ** 2) / self.w_e)

    def params(self):
        return {"law": self.name, "w_e": self.w_e, "w_u": self.w_u, "w_du": self.w_du, "w_s": self.w_s}
