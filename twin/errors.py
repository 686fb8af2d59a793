"""Exception classes and input checks of the twin.

Every public entry point of :mod:`twin` rejects bad input with one of these, with a
message that names the argument, what was expected and what was found.
"""
from __future__ import annotations

import numpy as np


class TwinInputError(ValueError):
    """An argument given to the twin is malformed or out of range."""


class TwinLimitError(TwinInputError):
    """A trajectory would break a physical limit of the bench (stroke, velocity, pressure)."""


def check_trajectory(name: str, x, *, Ts: float | None = None, ndim: int = 1) -> np.ndarray:
    """Return ``x`` as a float array, or raise naming ``name``.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    x : array_like, shape (N,) or (N, channels)
        Samples; time is axis 0 (the project's one time-series convention).
    Ts : float, optional, s
        Not checked here; present so callers document the rate they assume.
    ndim : int
        Expected number of dimensions.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim != ndim:
        raise TwinInputError(
            f"{name}: expected a {ndim}-D array with time on axis 0, found shape {a.shape}")
    if a.shape[0] < 2:
        raise TwinInputError(f"{name}: expected at least 2 samples, found {a.shape[0]}")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argwhere(bad)[0][0])
        raise TwinInputError(
            f"{name}: expected finite values, found {float(a.reshape(a.shape[0], -1)[k][0])!r} at sample {k}")
    return a


def check_positive(name: str, value: float, *, unit: str = "", allow_zero: bool = False) -> float:
    """Return ``value`` as float if it is finite and > 0 (or >= 0), else raise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TwinInputError(f"{name}: expected a number, found {value!r}") from None
    ok = np.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        rel = ">= 0" if allow_zero else "> 0"
        raise TwinInputError(f"{name}: expected a finite value {rel} {unit}".rstrip()
                             + f", found {value!r}")
    return v
