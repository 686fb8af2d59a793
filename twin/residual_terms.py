"""Vocabulary of extra force terms on the slave piston (the SINDy fallback's output).

A repaired twin may carry ``residual.terms = {name: coefficient}``: an extra force on
the slave piston, evaluated every control step by the plant,

    F_res = sum_i  c_i * phi_i(x_master, x_slave, v_master, v_slave)      [N]

with each basis function ``phi_i`` named below. The coefficient's unit is N divided by
the unit of the term. Positions are from mid-stroke (m), velocities in m/s.

=====================  ===============================  ==================
term name              phi                              coefficient unit
=====================  ===============================  ==================
``1``                  1                                N
``x_slave``            x_s                              N/m
``x_slave^2``          x_s^2                            N/m^2
``x_slave^3``          x_s^3                            N/m^3
``v_slave``            v_s                              N s/m
``v_slave^2``          v_s^2                            N s^2/m^2
``v_slave^3``          v_s^3                            N s^3/m^3
``v_slave|v_slave|``   v_s |v_s|                        N s^2/m^2
``sign(v_slave)``      sign(v_s)  (0 at v = 0)          N
``tanh(v_slave/1mm)``  tanh(v_s / 1e-3 m/s)             N
``x_slave*v_slave``    x_s v_s                          N s/m^2
``x_slave|v_slave|``   x_s |v_s|                        N s/m^2
``sin(x_slave/10mm)``  sin(x_s / 0.01 m)                N
``x_master``           x_m                              N/m
``v_master``           v_m                              N s/m
``x_master-x_slave``   x_m - x_s                        N/m
``v_master-v_slave``   v_m - v_s                        N s/m
=====================  ===============================  ==================

The sign convention is that of the slave joint: a positive force pushes the slave
towards positive x. :func:`residual_force` is called from the plant's step loop, so it
works on plain Python floats and is cheap; :func:`term_values` evaluates the same
functions on arrays (used by the sparse regression in :mod:`twin.sindy`).

Examples
--------
>>> residual_force({"x_slave": -4.1e3, "1": 2.0}, 0.0, 0.01, 0.0, 0.0)
-39.0
"""
from __future__ import annotations

import math

import numpy as np

from .errors import TwinInputError

#: name -> (unit of the coefficient, physical reading)
TERMS: dict[str, tuple[str, str]] = {
    "1": ("N", "constant force (offset, gravity on an inclined axis, load pre-load)"),
    "x_slave": ("N/m", "position spring (air spring of the load, hose pulling to a rest)"),
    "x_slave^2": ("N/m^2", "asymmetric position spring"),
    "x_slave^3": ("N/m^3", "hardening spring (end-of-stroke cushion)"),
    "v_slave": ("N s/m", "viscous damping"),
    "v_slave^2": ("N s^2/m^2", "direction-asymmetric quadratic drag"),
    "v_slave^3": ("N s^3/m^3", "cubic damping"),
    "v_slave|v_slave|": ("N s^2/m^2", "turbulent (quadratic) drag"),
    "sign(v_slave)": ("N", "Coulomb friction"),
    "tanh(v_slave/1mm)": ("N", "smoothed Coulomb friction (1 mm/s scale)"),
    "x_slave*v_slave": ("N s/m^2", "position-dependent damping"),
    "x_slave|v_slave|": ("N s/m^2", "position-dependent friction"),
    "sin(x_slave/10mm)": ("N", "cogging / ripple with 2 pi 10 mm period"),
    "x_master": ("N/m", "spring to the master position"),
    "v_master": ("N s/m", "damping against the master velocity"),
    "x_master-x_slave": ("N/m", "extra coupling stiffness master-slave"),
    "v_master-v_slave": ("N s/m", "extra coupling damping master-slave"),
}


def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


# each entry: f(xm, xs, vm, vs) -> float, on plain Python floats
_SCALAR = {
    "1": lambda xm, xs, vm, vs: 1.0,
    "x_slave": lambda xm, xs, vm, vs: xs,
    "x_slave^2": lambda xm, xs, vm, vs: xs * xs,
    "x_slave^3": lambda xm, xs, vm, vs: xs * xs * xs,
    "v_slave": lambda xm, xs, vm, vs: vs,
    "v_slave^2": lambda xm, xs, vm, vs: vs * vs,
    "v_slave^3": lambda xm, xs, vm, vs: vs * vs * vs,
    "v_slave|v_slave|": lambda xm, xs, vm, vs: vs * abs(vs),
    "sign(v_slave)": lambda xm, xs, vm, vs: _sign(vs),
    "tanh(v_slave/1mm)": lambda xm, xs, vm, vs: math.tanh(vs * 1e3),
    "x_slave*v_slave": lambda xm, xs, vm, vs: xs * vs,
    "x_slave|v_slave|": lambda xm, xs, vm, vs: xs * abs(vs),
    "sin(x_slave/10mm)": lambda xm, xs, vm, vs: math.sin(xs * 100.0),
    "x_master": lambda xm, xs, vm, vs: xm,
    "v_master": lambda xm, xs, vm, vs: vm,
    "x_master-x_slave": lambda xm, xs, vm, vs: xm - xs,
    "v_master-v_slave": lambda xm, xs, vm, vs: vm - vs,
}

_ARRAY = {
    "1": lambda xm, xs, vm, vs: np.ones_like(xs),
    "x_slave": lambda xm, xs, vm, vs: xs,
    "x_slave^2": lambda xm, xs, vm, vs: xs ** 2,
    "x_slave^3": lambda xm, xs, vm, vs: xs ** 3,
    "v_slave": lambda xm, xs, vm, vs: vs,
    "v_slave^2": lambda xm, xs, vm, vs: vs ** 2,
    "v_slave^3": lambda xm, xs, vm, vs: vs ** 3,
    "v_slave|v_slave|": lambda xm, xs, vm, vs: vs * np.abs(vs),
    "sign(v_slave)": lambda xm, xs, vm, vs: np.sign(vs),
    "tanh(v_slave/1mm)": lambda xm, xs, vm, vs: np.tanh(vs * 1e3),
    "x_slave*v_slave": lambda xm, xs, vm, vs: xs * vs,
    "x_slave|v_slave|": lambda xm, xs, vm, vs: xs * np.abs(vs),
    "sin(x_slave/10mm)": lambda xm, xs, vm, vs: np.sin(xs * 100.0),
    "x_master": lambda xm, xs, vm, vs: xm,
    "v_master": lambda xm, xs, vm, vs: vm,
    "x_master-x_slave": lambda xm, xs, vm, vs: xm - xs,
    "v_master-v_slave": lambda xm, xs, vm, vs: vm - vs,
}

assert set(_SCALAR) == set(TERMS) == set(_ARRAY)


def check_terms(terms: dict) -> dict[str, float]:
    """Validate a ``{term name: coefficient}`` dict; return it with float values.

    Raises
    ------
    TwinInputError
        An unknown term name or a non-finite coefficient.
    """
    if not isinstance(terms, dict):
        raise TwinInputError(f"residual.terms: expected a dict {{term: coefficient}}, "
                             f"found {type(terms).__name__}")
    out = {}
    for name, c in terms.items():
        if name not in TERMS:
            raise TwinInputError(
                f"residual.terms: expected term names from {sorted(TERMS)}, found {name!r}")
        try:
            c = float(c)
        except (TypeError, ValueError):
            raise TwinInputError(f"residual.terms[{name!r}]: expected a number, found {c!r}") from None
        if not math.isfinite(c):
            raise TwinInputError(f"residual.terms[{name!r}]: expected a finite number, found {c!r}")
        out[name] = c
    return out


def compile_terms(terms: dict) -> list[tuple[float, object]]:
    """Pre-resolve ``terms`` into ``[(coefficient, function)]`` for a step loop."""
    return [(c, _SCALAR[name]) for name, c in check_terms(terms).items() if c != 0.0]


def residual_force(terms, x_master: float, x_slave: float, v_master: float,
                   v_slave: float) -> float:
    """Extra force on the slave piston, N.

    Parameters
    ----------
    terms : dict {str: float} or list from :func:`compile_terms`
        Term names (table in the module docstring) and coefficients; a compiled list is
        faster in a loop (no name look-ups).
    x_master, x_slave : float, m
    v_master, v_slave : float, m/s

    Returns
    -------
    float, N
    """
    if isinstance(terms, dict):
        F = 0.0
        for name, c in terms.items():
            F += c * _SCALAR[name](x_master, x_slave, v_master, v_slave)
        return F
    F = 0.0
    for c, f in terms:
        F += c * f(x_master, x_slave, v_master, v_slave)
    return F


def term_values(names, x_master, x_slave, v_master, v_slave) -> np.ndarray:
    """Evaluate terms on arrays.

    Parameters
    ----------
    names : sequence of str
    x_master, x_slave : ndarray, shape (N,), m
    v_master, v_slave : ndarray, shape (N,), m/s

    Returns
    -------
    ndarray, shape (N, len(names)), unit of each term
    """
    cols = []
    for n in names:
        if n not in _ARRAY:
            raise TwinInputError(f"names: expected term names from {sorted(TERMS)}, found {n!r}")
        cols.append(np.asarray(_ARRAY[n](x_master, x_slave, v_master, v_slave), dtype=float))
    return np.column_stack(cols) if cols else np.empty((len(np.atleast_1d(x_slave)), 0))


def describe(name: str, coefficient: float) -> str:
    """A readable term with units, e.g. ``force ~ -4.1e+03 N/m x_slave``."""
    unit = TERMS[name][0]
    return f"force ~ {coefficient:+.3g} {unit} {name}" if name != "1" else \
        f"force ~ {coefficient:+.3g} N"


def make_residual_force(terms: dict):
    """A closure ``F(x_master, x_slave, v_master, v_slave) -> float`` (N) for ``terms``.

    This is what the plant calls from its step loop: the names are resolved once, so a
    call costs a few hundred nanoseconds.
    """
    compiled = compile_terms(terms)
    if len(compiled) == 1:
        (c0, f0), = compiled

        def F1(xm, xs, vm, vs):
            return c0 * f0(xm, xs, vm, vs)
        return F1

    def F(xm, xs, vm, vs):
        total = 0.0
        for c, f in compiled:
            total += c * f(xm, xs, vm, vs)
        return total
    return F
