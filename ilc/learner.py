"""The learning loop: trials on any plant, the history of every iteration, a divergence
guard, progress, and saving/loading a learned input for replay (paper Fig. 16).

A *plant* is any object with a sample time ``Ts`` (s) and ``run(u)`` taking a setpoint
trajectory (ndarray (N,), m) and returning the measured output: an ndarray (N,) or an
object with ``.x_slave`` (the twin's Trial, the hardware adapter). Iteration 0 runs the
initial input u_0 (y_d itself unless an initial guess is given); iterations 1..J run the
inputs the law learned. Errors are e_j = y_d - y_j (measured).
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ILCInputError, check_int, check_number, check_signal


def measure(plant, u: np.ndarray) -> np.ndarray:
    """Run one trial on a duck-typed plant; return the measured output, shape (N,), m."""
    out = plant.run(u)
    y = getattr(out, "x_slave", out)
    y = np.asarray(y, dtype=float)
    if y.shape != u.shape:
        raise ILCInputError(f"plant.run: expected an output of shape {u.shape}, found {y.shape}")
    return y


def plant_Ts(plant) -> float:
    """The plant's sample time, checked."""
    if not (hasattr(plant, "run") and callable(plant.run)):
        raise ILCInputError(f"plant: expected an object with Ts and run(u), found {type(plant).__name__}")
    return check_number("plant.Ts", getattr(plant, "Ts", None), lo=0.0, lo_open=True, unit="s")


class DivergenceGuard:
    """Stops learning when the error grows, so the best input seen is kept.

    Learning stops after trial j when e_max_j > ``factor`` * (best e_max so far) for
    ``patience`` trials in a row, or when the error is not finite, or when the plant
    rejects the learned input (a limit error: stroke, velocity, pressure).

    Parameters
    ----------
    factor : float
        Growth over the best error that counts as divergence (> 1).
    patience : int
        Consecutive trials above the threshold before stopping (>= 1).
    """

    def __init__(self, factor: float = 1.3, patience: int = 2):
        self.factor = check_number("factor", factor, lo=1.0, lo_open=True)
        self.patience = check_int("patience", patience, lo=1)

    def check(self, e_max: list[float]) -> str | None:
        """Reason to stop after the last entry of ``e_max`` (m), or None."""
        if not np.isfinite(e_max[-1]):
            return f"error not finite at iteration {len(e_max) - 1}"
        if len(e_max) <= self.patience:
            return None
        best = min(e_max)
        tail = e_max[-self.patience:]
        if all(e > self.factor * best for e in tail):
            return (f"diverging: e_max above {self.factor:g} x best ({best * 1e6:.1f} um) for "
                    f"{self.patience} iterations")
        return None

    def __repr__(self):
        return f"DivergenceGuard(factor={self.factor:g}, patience={self.patience})"


@dataclass
class LearningResult:
    """History of one learning run. Arrays: axis 0 is the iteration j = 0..J, axis 1 time.

    Attributes
    ----------
    y_d : ndarray, shape (N,), m          target
    Ts : float, s
    u, y, e : ndarray, shape (J+1, N), m  input, measured output, error y_d - y
    e_max, e_rms : ndarray, shape (J+1,), m
    best_iteration : int                  iteration with the smallest e_max
    stopped : bool                        the divergence guard (or a plant limit) stopped learning
    reason : str
    law : dict                            law name and settings
    """

    y_d: np.ndarray
    Ts: float
    u: np.ndarray
    y: np.ndarray
    e: np.ndarray
    e_max: np.ndarray
    e_rms: np.ndarray
    best_iteration: int
    stopped: bool = False
    reason: str = "completed"
    law: dict = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        """Number of learning iterations run, J."""
        return len(self.e_max) - 1

    @property
    def u_learned(self) -> np.ndarray:
        """Input of the best trial, shape (N,), m."""
        return self.u[self.best_iteration]

    def iterations_to(self, threshold_m: float) -> int | None:
        """First iteration j whose e_max < threshold (m), or None."""
        hit = np.nonzero(self.e_max < threshold_m)[0]
        return int(hit[0]) if len(hit) else None

    def to_dict(self) -> dict:
        return {"e_max_m": [float(v) for v in self.e_max], "e_rms_m": [float(v) for v in self.e_rms],
                "best_iteration": self.best_iteration, "iterations": self.iterations,
                "iterations_to_100um": self.iterations_to(100e-6), "stopped": self.stopped,
                "reason": self.reason, "law": self.law}

    def summary(self) -> str:
        lines = [f"ILC {self.law.get('law', '?')}: {self.iterations} iterations, "
                 f"N = {len(self.y_d)} samples at {1 / self.Ts:.0f} Hz ({self.reason})",
                 "   j   e_max [um]   e_rms [um]"]
        for j, (a, b) in enumerate(zip(self.e_max, self.e_rms)):
            mark = "  <- best" if j == self.best_iteration else ""
            lines.append(f"  {j:2d}   {a * 1e6:10.1f}   {b * 1e6:10.1f}{mark}")
        it = self.iterations_to(100e-6)
        lines.append(f"  below 100 um from iteration: {it if it is not None else 'never'}")
        return "\n".join(lines)

    def save(self, path, meta: dict | None = None) -> Path:
        """Save the learned input for replay (see :func:`save_input`)."""
        m = {"law": self.law, "best_iteration": self.best_iteration,
             "e_max_m": float(self.e_max[self.best_iteration])}
        m.update(meta or {})
        return save_input(path, self.u_learned, self.y_d, self.Ts, meta=m)


class ILCLearner:
    """Iterative learning on a plant (estimator pattern: ``fit`` returns self).

    Parameters
    ----------
    law : ILCLaw
        Has ``update(u_j, e_j)``.
    iterations : int
        Learning iterations J (trials 1..J after trial 0).
    initial : ndarray or object with ``initial_input(y_d)``, optional
        Initial guess u_0 (paper: the inverted model); default u_0 = y_d.
    guard : DivergenceGuard or None, optional
        Default ``DivergenceGuard()``; ``None`` disables it.
    u_limits : (float, float), optional, m
        Allowed setpoint range; the target must lie inside and learned inputs are
        clipped to it.
    max_samples : int, optional
        Longest target accepted (default: ``plant.max_samples`` if the plant has one).
    du_max : float, optional, m
        Largest setpoint change per sample (motor velocity x Ts); learned inputs are
        rate limited to it (forward pass from u[0]).
    pin_start : bool
        Keep u[0] = y_d[0]: plants that start at rest at u[0] then start where the
        target does, and the learning shapes the first samples instead.
    progress : bool
        Show a tqdm bar on stderr.

    Attributes
    ----------
    result_ : LearningResult
    u_learned_ : ndarray, shape (N,), m
    """

    def __init__(self, law, *, iterations: int = 10, initial=None, guard="default",
                 u_limits: tuple[float, float] | None = None, max_samples: int | None = None,
                 du_max: float | None = None, pin_start: bool = False, progress: bool = False):
        if not hasattr(law, "update"):
            raise ILCInputError(f"law: expected an object with update(u_j, e_j), found {type(law).__name__}")
        self.law = law
        self.iterations = check_int("iterations", iterations, lo=0)
        self.initial = initial
        self.guard = DivergenceGuard() if isinstance(guard, str) and guard == "default" else guard
        if u_limits is not None:
            lo, hi = (check_number("u_limits[0]", u_limits[0], unit="m"),
                      check_number("u_limits[1]", u_limits[1], unit="m"))
            if not lo < hi:
                raise ILCInputError(f"u_limits: expected (low, high) with low < high, found {u_limits!r}")
            u_limits = (lo, hi)
        self.u_limits = u_limits
        self.max_samples = None if max_samples is None else check_int("max_samples", max_samples, lo=2)
        self.du_max = None if du_max is None else check_number("du_max", du_max, lo=0.0, lo_open=True, unit="m")
        self.pin_start = bool(pin_start)
        self.progress = bool(progress)
        self._y0 = None

    def _check_target(self, plant, y_d) -> np.ndarray:
        y_d = check_signal("y_d", y_d)
        n_max = self.max_samples or getattr(plant, "max_samples", None)
        if n_max is not None and len(y_d) > n_max:
            raise ILCInputError(f"y_d: expected at most {n_max} samples (the plant's limit), found {len(y_d)}")
        if self.u_limits is not None:
            lo, hi = self.u_limits
            k = int(np.argmax((y_d < lo) | (y_d > hi)))
            if y_d[k] < lo or y_d[k] > hi:
                raise ILCInputError(f"y_d: expected a target within the stroke [{lo:g}, {hi:g}] m, found "
                                    f"{y_d[k]:.6g} m at sample {k}")
        return y_d

    def _u0(self, y_d) -> np.ndarray:
        if self.initial is None:
            return y_d.copy()
        if hasattr(self.initial, "initial_input"):
            u0 = self.initial.initial_input(y_d)
        else:
            u0 = self.initial
        return self._clip(check_signal("initial", u0, n=len(y_d)))

    def _clip(self, u):
        u = np.clip(u, *self.u_limits) if self.u_limits is not None else np.asarray(u, dtype=float)
        if self.pin_start and self._y0 is not None:
            u = u.copy()
            u[0] = self._y0
        if self.du_max is not None:
            u = rate_limit(u, self.du_max)
        return u

    def fit(self, plant, y_d) -> "ILCLearner":
        """Learn the input that makes ``plant`` follow ``y_d`` (shape (N,), m)."""
        Ts = plant_Ts(plant)
        y_d = self._check_target(plant, y_d)
        self._y0 = float(y_d[0])
        u_j = u_ref = self._u0(y_d)
        U, Y, E, emax, erms = [], [], [], [], []
        reason, stopped = "completed", False
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=self.iterations + 1, desc="ILC", unit="trial", file=sys.stderr, leave=False)
        try:
            for j in range(self.iterations + 1):
                try:
                    y_j = measure(plant, u_j)
                except ValueError as exc:
                    if j == 0:
                        raise
                    reason, stopped = f"plant rejected u_{j}: {exc}", True
                    break
                e_j = y_d - y_j
                U.append(u_j); Y.append(y_j); E.append(e_j)
                emax.append(float(np.max(np.abs(e_j)))); erms.append(float(np.sqrt(np.mean(e_j ** 2))))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(e_max_um=f"{emax[-1] * 1e6:.1f}")
                if self.guard is not None and (why := self.guard.check(emax)):
                    reason, stopped = why, True
                    break
                if j < self.iterations:
                    u_j = self._clip(self.law.update(u_j, e_j, u_ref=u_ref))
                    if not np.all(np.isfinite(u_j)):
                        reason, stopped = f"law produced non-finite u_{j + 1}", True
                        break
        finally:
            if bar is not None:
                bar.close()
        emax_a = np.array(emax)
        best = int(np.nanargmin(emax_a))
        params = self.law.params() if hasattr(self.law, "params") else {"law": type(self.law).__name__}
        self.result_ = LearningResult(y_d=y_d, Ts=Ts, u=np.array(U), y=np.array(Y), e=np.array(E),
                                      e_max=emax_a, e_rms=np.array(erms), best_iteration=best,
                                      stopped=stopped, reason=reason, law=params)
        self.u_learned_ = self.result_.u_learned
        return self


def rate_limit(u, du_max: float) -> np.ndarray:
    """Forward-pass rate limit: |u[k+1] - u[k]| <= du_max, starting from u[0]. Shape (N,), m."""
    u = np.asarray(u, dtype=float)
    out = np.empty_like(u)
    prev = out[0] = u[0]
    for k in range(1, len(u)):
        prev = min(max(u[k], prev - du_max), prev + du_max)
        out[k] = prev
    return out


def learn(plant, y_d, law, **kwargs) -> LearningResult:
    """Functional form: ``ILCLearner(law, **kwargs).fit(plant, y_d).result_``."""
    return ILCLearner(law, **kwargs).fit(plant, y_d).result_


# ---- learned inputs: save, load, replay -----------------------------------------------------
@dataclass
class LearnedInput:
    """A learned input with its target. u, y_d: shape (N,), m; Ts in s."""

    u: np.ndarray
    y_d: np.ndarray
    Ts: float
    meta: dict = field(default_factory=dict)


def save_input(path, u, y_d, Ts: float, meta: dict | None = None) -> Path:
    """Write a learned input to ``path`` (.npz with u, y_d, Ts and JSON metadata)."""
    u = check_signal("u", u)
    y_d = check_signal("y_d", y_d, n=len(u))
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    np.savez(path, u=u, y_d=y_d, Ts=float(Ts), meta=json.dumps(meta or {}, default=str))
    return path


def load_input(path) -> LearnedInput:
    """Read a file written by :func:`save_input`."""
    path = Path(path)
    if not path.is_file():
        raise ILCInputError(f"path: expected a learned-input .npz file, found no file at {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            return LearnedInput(u=z["u"].copy(), y_d=z["y_d"].copy(), Ts=float(z["Ts"]),
                                meta=json.loads(str(z["meta"])))
    except (KeyError, ValueError, OSError) as exc:
        raise ILCInputError(f"path: expected a learned-input file (u, y_d, Ts, meta), {path}: {exc}") from None


@dataclass
class ReplayResult:
    """Replays of a fixed input. e_max, e_rms: shape (n,), m; y: shape (n, N), m."""

    e_max: np.ndarray
    e_rms: np.ndarray
    y: np.ndarray

    def summary(self) -> str:
        return (f"replay x{len(self.e_max)}: e_max {self.e_max.min() * 1e6:.1f} .. "
                f"{self.e_max.max() * 1e6:.1f} um (mean {self.e_max.mean() * 1e6:.1f}), "
                f"e_rms mean {self.e_rms.mean() * 1e6:.1f} um")


def replay(plant, learned, n: int = 10, y_d=None) -> ReplayResult:
    """Run a learned input ``n`` times without learning (paper Fig. 16).

    Parameters
    ----------
    plant : plant
    learned : LearnedInput or ndarray, shape (N,), m
    n : int
    y_d : ndarray, optional
        Target (required if ``learned`` is an array).
    """
    Ts = plant_Ts(plant)
    if isinstance(learned, LearnedInput):
        if abs(learned.Ts - Ts) > 1e-9 * Ts:
            raise ILCInputError(f"learned.Ts: expected the plant's {Ts:g} s, found {learned.Ts:g} s")
        u, y_d = learned.u, learned.y_d
    else:
        u = check_signal("learned", learned)
        if y_d is None:
            raise ILCInputError("y_d: expected the target when replaying a bare array, found None")
    y_d = check_signal("y_d", y_d, n=len(u))
    n = check_int("n", n, lo=1)
    Y = np.array([measure(plant, u) for _ in range(n)])
    E = y_d - Y
    return ReplayResult(e_max=np.abs(E).max(axis=1), e_rms=np.sqrt((E ** 2).mean(axis=1)), y=Y)
