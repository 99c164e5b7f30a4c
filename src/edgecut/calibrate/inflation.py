"""The emulators' variance corrected out of sample: the factor new simulations ask.

An emulator's leave-one-out check at its fitted hyperparameters is optimistic: the
hyperparameters were fitted to the very points it leaves out, and with 64 simulations in
13-17 dimensions the maximum-likelihood fit drives the white noise to its bound and trusts
its smooth part too much (docs/calibration.md measures it on the sourced calibration:
refitted without the points it predicts, the first wave's emulators were 2.5-5 times
overconfident in mean square). So the latent variance of each statistic's emulator is
scaled by the factor that simulations it was not fitted to ask (:func:`variance_factor`):

- :func:`cv_inflation`, before any new simulation: ``folds``-fold cross-validation with
  the hyperparameters refitted on each fold's complement (Rasmussen & Williams, "Gaussian
  Processes for Machine Learning", 2006, §5.4.2: cross-validation for model selection;
  Bastos & O'Hagan 2009 on validating an emulator on runs it was not built from);
- :func:`holdout_inflation`, once the next wave is simulated: that wave's simulations,
  where the emulator is used next (Vernon, Goldstein & Bower 2010; Andrianakis et al.
  2015: each wave's emulators validated on runs held out of them).

Only what the emulator does not know is scaled (its latent variance), not the simulator's
own noise (its white-noise term), and never below 1.
"""

from __future__ import annotations

import numpy as np

from edgecut.calibrate.emulate import Emulator
from edgecut.exceptions import InvalidValueError

__all__ = ["MAX_INFLATION", "cv_inflation", "holdout_inflation", "variance_factor"]

MAX_INFLATION = 1e6
"""The largest variance factor :func:`variance_factor` gives."""


def variance_factor(e2: np.ndarray, var: np.ndarray, white: np.ndarray) -> float:
    """The smallest ``c >= 1`` with ``mean(e2 / (c var + white)) <= 1``.

    ``e2`` (n,) are squared prediction errors on points the emulator was not fitted to,
    ``var`` (n,) its latent variances there and ``white`` (n,) its white-noise variances:
    the mean squared standardised error of Bastos & O'Hagan ("Diagnostics for Gaussian
    process emulators", Technometrics 2009) brought to its expectation, 1. 1 when it is
    already at most 1 or there are no points; at most :data:`MAX_INFLATION`. The root of
    the decreasing ``c -> mean(...) - 1`` is found by Brent's method.

    Raises:
        InvalidValueError: If the three are not of one length, or hold a negative or
            non-finite value.
    """
    from scipy.optimize import brentq

    e2, var, white = (np.asarray(a, dtype=np.float64).ravel() for a in (e2, var, white))
    if not (len(e2) == len(var) == len(white)):
        raise InvalidValueError(
            f"e2, var and white must be of one length; got {len(e2)}, {len(var)} and {len(white)}"
        )
    arrays = np.concatenate([e2, var, white])
    if not np.all(np.isfinite(arrays)) or np.any(arrays < 0.0):
        raise InvalidValueError("e2, var and white must be finite and >= 0")
    if len(e2) == 0:
        return 1.0

    def excess(c: float) -> float:
        with np.errstate(divide="ignore"):
            return float(np.mean(e2 / (c * var + white))) - 1.0

    if excess(1.0) <= 0.0:
        return 1.0
    if excess(MAX_INFLATION) >= 0.0:
        return MAX_INFLATION
    return float(brentq(excess, 1.0, MAX_INFLATION, xtol=1e-10, rtol=1e-10))


def holdout_inflation(emulator: Emulator, x_new: np.ndarray, y_new: np.ndarray) -> np.ndarray:
    """(k,) per statistic, the factor on the fitted latent variance new simulations ask.

    :func:`variance_factor` of the emulator's errors at its fitted variance on the
    simulations ``(x_new, y_new)`` it was not trained on (the next wave's); 1 for a
    statistic without an emulator or without a finite value.

    Raises:
        InvalidValueError: If ``x_new`` or ``y_new`` have other shapes than the emulator's.
    """
    x_new, y_new = emulator.check_new(x_new, y_new)
    mean, var = emulator.predict_fitted(x_new)
    white = emulator.noise_var
    out = np.ones(len(emulator.names))
    for j, has in enumerate(emulator.emulated):
        ok = np.isfinite(y_new[:, j])
        if has and ok.any():
            e2 = (y_new[ok, j] - mean[ok, j]) ** 2
            out[j] = variance_factor(e2, var[ok, j], np.full(int(ok.sum()), white[j]))
    return out


def cv_inflation(
    x: np.ndarray,
    y: np.ndarray,
    names: list[str],
    *,
    folds: int = 4,
    seed: int = 0,
    restarts: int = 1,
) -> np.ndarray:
    """(k,) per statistic, the factor ``folds``-fold cross-validation asks of an emulator.

    The rows of ``(x, y)`` are dealt into ``folds`` folds in turn (row ``i`` to fold
    ``i mod folds``); each fold is predicted by an :class:`Emulator` fitted, hyperparameters
    and all, on the others (seed ``seed``, ``restarts``), and the errors of every fold are
    pooled into one :func:`variance_factor` per statistic, on each fold's emulator's
    variances. 1 for a statistic no fold's emulator predicts.

    Raises:
        InvalidValueError: If ``folds`` is under 2 or above the rows, or the shapes differ.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0] or y.shape[1] != len(names):
        raise InvalidValueError(
            f"x must be (n, d) and y (n, {len(names)}); got {x.shape} and {y.shape}"
        )
    if not 2 <= folds <= x.shape[0]:
        raise InvalidValueError(f"folds must be in [2, {x.shape[0]}] (the rows); got {folds}")
    fold = np.arange(x.shape[0]) % folds
    k = len(names)
    parts: list[list[np.ndarray]] = [[] for _ in range(3 * k)]
    for f in range(folds):
        test = fold == f
        em = Emulator(x[~test], y[~test], names, seed=seed, restarts=restarts)
        mean, var = em.predict_fitted(x[test])
        for j, has in enumerate(em.emulated):
            ok = np.isfinite(y[test, j])
            if not has or not ok.any():
                continue
            parts[3 * j].append((y[test, j][ok] - mean[ok, j]) ** 2)
            parts[3 * j + 1].append(var[ok, j])
            parts[3 * j + 2].append(np.full(int(ok.sum()), em.noise_var[j]))
    out = np.ones(k)
    for j in range(k):
        if parts[3 * j]:
            out[j] = variance_factor(*(np.concatenate(parts[3 * j + i]) for i in range(3)))
    return out
