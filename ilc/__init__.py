"""Iterative learning control: numpy/scipy only, no simulator.

Laws (:mod:`ilc.laws`: the paper's P/D/PD-ILC of eq. (3); :mod:`ilc.inversion`;
:mod:`ilc.norm_optimal`), a zero-phase Q-filter (:mod:`ilc.qfilter`), the lifted system
and convergence checks (:mod:`ilc.lifted`), the paper's shift tuning
(:mod:`ilc.tuning`) and the learning loop (:mod:`ilc.learner`). A plant is any object
with ``Ts`` and ``run(u)`` returning an ndarray or an object with ``.x_slave``.

Time-series convention: 1-D arrays sampled at ``Ts``; u[k] acts over [t_k, t_k+1),
y[k] is measured at t_k before u[k] acts; e_j = y_d - y_j.
"""
from .errors import ILCInputError
from .inversion import InversionILC, solve_regularised
from .laws import DILC, ILCLaw, PDILC, PILC, gaussian_kernel, pd_correction, smooth
from .learner import (DivergenceGuard, ILCLearner, LearnedInput, LearningResult, ReplayResult,
                      learn, load_input, rate_limit, replay, save_input)
from .lifted import ConvergenceReport, LiftedModel, check_convergence, markov_parameters, predict_errors
from .norm_optimal import NormOptimalILC
from .plants import LinearPlant
from .qfilter import ZeroPhaseQ
from .tuning import ShiftTuning, oscillation_period, tune_shift

__all__ = ["ConvergenceReport", "DILC", "DivergenceGuard", "ILCInputError",
           "ILCLaw", "ILCLearner", "InversionILC", "LearnedInput", "LearningResult", "LiftedModel",
           "LinearPlant", "NormOptimalILC", "PDILC", "PILC", "ReplayResult", "ShiftTuning",
           "ZeroPhaseQ", "check_convergence", "gaussian_kernel", "learn", "load_input",
           "markov_parameters", "oscillation_period", "pd_correction", "predict_errors", "replay",
           "save_input", "smooth", "solve_regularised", "tune_shift"]
