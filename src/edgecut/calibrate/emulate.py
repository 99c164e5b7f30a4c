"""Gaussian-process emulators of the statistics, and history matching's implausibility.

One scikit-learn :class:`~sklearn.gaussian_process.GaussianProcessRegressor` per statistic
over the unit cube of a model's parameters (Matérn 5/2 with one length scale per
parameter, plus a white-noise term for what the simulator's own randomness leaves in the
statistics). The implausibility of a parameter set for statistic ``k`` is
``I_k = |z_k - E[f_k]| / sqrt(Var_em,k + Var_obs,k)`` (Vernon, Goldstein & Bower, "Galaxy
formation: a Bayesian uncertainty analysis", 2010; Andrianakis et al. 2015); a parameter
set is ruled out when its largest ``I_k`` exceeds 3 (Pukelsheim's three-sigma rule, as
those papers use it). The implausibility is the per-statistic (marginal) maximum, as in
Vernon et al. 2010: history matching asks whether any one statistic is out of reach, and
leaves the statistics' correlations (:meth:`NoiseModel.covariance`) to the likelihood.
Waves nest (:func:`not_ruled_out`): a point survives only if every wave's emulator keeps
it, each later wave refocusing on what the earlier ones left (Vernon et al. 2010;
Andrianakis et al., "Bayesian history matching of complex infectious disease models using
emulation", PLoS Comput. Biol. 2015).

Two checks of an emulator out of sample (Bastos & O'Hagan, "Diagnostics for Gaussian
process emulators", Technometrics 2009): :meth:`Emulator.loo_check`, the closed-form
leave-one-out predictive at the fitted hyperparameters, and :meth:`Emulator.holdout_check`
on simulations it was not trained on (the next wave's).

The leave-one-out check is optimistic where it matters: the hyperparameters were fitted to
the points it leaves out, and the next wave looks only where the statistics come near the
observed ones, a region that holds a few of the earlier simulations (docs/calibration.md
measures it). So an emulator's latent variance is corrected out of sample
(:mod:`edgecut.calibrate.inflation`: by cross-validation with refitted hyperparameters
when it is fitted, by the next wave's simulations once they exist) and the correction is
carried into the implausibility, the nested waves and the likelihood
(:meth:`Emulator.inflated`).
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from edgecut.calibrate.noise import NoiseModel, log_density
from edgecut.exceptions import InvalidValueError

__all__ = [
    "CUTOFF",
    "Emulator",
    "emulated_loglik",
    "NoiseModel",
    "gaussian_loglik",
    "implausibility",
    "not_ruled_out",
    "synthetic_loglik",
    "z_summary",
]

CUTOFF = 3.0
"""Implausibility past which a parameter set is ruled out."""


class Emulator:
    """Independent GP emulators of ``k`` statistics over a ``d``-dimensional unit cube.

    Args:
        x: (n, d) simulated points in [0, 1]^d.
        y: (n, k) their statistics (NaN rows are dropped per statistic).
        names: The ``k`` statistic names.
        seed: Seed of the optimiser's restarts.
        restarts: Restarts of the hyperparameter optimiser from random starts.
        kernel: The kernel to fit instead of the default, of the same form
            (``ConstantKernel * Matern(nu=2.5) + WhiteKernel``); bounds ``"fixed"`` fix
            its hyperparameters.
    """

    def __init__(
        self,
        x: np.ndarray,
        y: np.ndarray,
        names: Sequence[str],
        seed: int = 0,
        restarts: int = 2,
        *,
        kernel: Any = None,
    ) -> None:
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0] or y.shape[1] != len(names):
            raise InvalidValueError(
                f"x must be (n, d) and y (n, {len(names)}); got {x.shape} and {y.shape}"
            )
        if kernel is not None:
            _check_kernel(kernel)
        self.names = list(names)
        self.dim = x.shape[1]
        self._gps: list[Any] = []
        self._white: list[float] = []
        self._fast: dict[int, tuple[Any, ...]] = {}
        self._inflation = np.ones(y.shape[1])
        for j in range(y.shape[1]):
            keep = np.isfinite(y[:, j])
            if keep.sum() < 3:
                # Too few simulations define it (Table I needs both outcomes in the
                # dataset): an uninformative emulator, uniform on [0, 1].
                self._gps.append(None)
                self._white.append(0.0)
                continue
            default = ConstantKernel(1.0, (1e-3, 1e2)) * Matern(
                length_scale=np.full(self.dim, 0.5), length_scale_bounds=(0.05, 50.0), nu=2.5
            ) + WhiteKernel(0.1, (1e-4, 1.0))
            gp = GaussianProcessRegressor(
                kernel=default if kernel is None else kernel,
                normalize_y=True,
                n_restarts_optimizer=restarts,
                random_state=seed + j,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                gp.fit(x[keep], y[keep, j])
            self._gps.append(gp)
            scale = float(np.atleast_1d(gp._y_train_std)[0]) ** 2
            self._white.append(float(gp.kernel_.k2.noise_level) * scale)
            matern = gp.kernel_.k1
            ls = np.asarray(matern.k2.length_scale, dtype=np.float64)
            xt = np.asarray(gp.X_train_, dtype=np.float64) / ls
            self._fast[j] = (
                float(matern.k1.constant_value),
                (ls, xt, (xt * xt).sum(1)),
                np.asarray(gp.alpha_, dtype=np.float64).ravel(),
                np.linalg.inv(gp.L_),
                float(np.atleast_1d(gp._y_train_std)[0]),
                float(np.atleast_1d(gp._y_train_mean)[0]),
            )

    @property
    def noise_var(self) -> np.ndarray:
        """(k,) the simulator noise each emulator learned (its white-noise variance)."""
        return np.array(self._white)

    @property
    def emulated(self) -> np.ndarray:
        """(k,) whether each statistic has an emulator (too few finite values: none)."""
        return np.array([gp is not None for gp in self._gps])

    @property
    def inflation(self) -> np.ndarray:
        """(k,) the factors on the latent variance (1: the variance as fitted)."""
        return self._inflation.copy()

    def inflated(self, factor: np.ndarray | Sequence[float]) -> Emulator:
        """This emulator with its latent variance multiplied by ``factor`` (k,), each >= 1.

        The fitted GPs are shared, not refitted; the factors replace any this emulator had
        (they multiply the variance as fitted). :mod:`edgecut.calibrate.inflation`
        estimates them.

        Raises:
            InvalidValueError: If ``factor`` is not ``k`` finite numbers >= 1.
        """
        f = np.asarray(factor, dtype=np.float64)
        k = len(self.names)
        if f.shape != (k,) or not np.all(np.isfinite(f)) or np.any(f < 1.0):
            raise InvalidValueError(
                f"factor must be {k} finite numbers >= 1 (one per statistic); got "
                f"{np.array2string(np.atleast_1d(f), precision=4)}"
            )
        out = copy.copy(self)
        out._inflation = f.copy()
        return out

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(mean, var)``, each (m, k): the latent function's mean and variance at ``x``.

        ``var`` excludes the learned white noise: it is what the emulator does not know,
        not what the simulator's randomness adds (the :class:`NoiseModel` counts that). It
        is the fitted variance times :attr:`inflation`.
        """
        means, vars_ = self.predict_fitted(x)
        return means, vars_ * self._inflation

    def predict_fitted(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` at the fitted variance (without :attr:`inflation`)."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        means = np.empty((x.shape[0], len(self._gps)))
        vars_ = np.empty_like(means)
        for j, gp in enumerate(self._gps):
            if gp is None:
                means[:, j], vars_[:, j] = 0.5, 1.0 / 12.0
                continue
            # GaussianProcessRegressor.predict's arithmetic, without its input checks (this
            # runs once per particle in ABC-SMC): Matérn 5/2 cross-covariance, the mean from
            # alpha_, the latent variance c - |L^-1 k*|^2 (no white noise), de-normalised.
            c, scaled, alpha, l_inv, std, mu = self._fast[j]
            xs = x / scaled[0]
            d2 = (xs * xs).sum(1)[:, None] + scaled[2][None, :] - 2.0 * xs @ scaled[1].T
            d = np.sqrt(np.maximum(d2, 0.0)) * math.sqrt(5.0)
            k_star = c * (1.0 + d + d * d / 3.0) * np.exp(-d)
            means[:, j] = (k_star @ alpha) * std + mu
            v = k_star @ l_inv.T
            vars_[:, j] = np.maximum((c - np.einsum("ij,ij->i", v, v)) * std * std, 1e-10)
        return means, vars_

    def loo_predictive(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per statistic with an emulator: ``(y, mean, var)`` of its leave-one-out predictive.

        For each training point ``i``, the GP's prediction of ``y_i`` from the other points
        at the fitted hyperparameters, in closed form (Rasmussen & Williams, "Gaussian
        Processes for Machine Learning", 2006, §5.4.2, eq. 5.12):
        ``mean_i = y_i - [K⁻¹y]_i / [K⁻¹]_ii``, ``var_i = 1 / [K⁻¹]_ii``, with ``K`` the
        training covariance including the white noise (and scikit-learn's jitter), on the
        normalised ``y`` the GP was fitted to, then de-normalised. ``var_i`` is the
        variance of a new simulation there: latent plus white noise.
        """
        from scipy.linalg import cho_solve

        out = {}
        for j, gp in enumerate(self._gps):
            if gp is None:
                continue
            n = gp.L_.shape[0]
            k_inv = cho_solve((gp.L_, True), np.eye(n))
            d = np.diag(k_inv)
            alpha = np.asarray(gp.alpha_, dtype=np.float64).ravel()
            y_n = np.asarray(gp.y_train_, dtype=np.float64).ravel()
            std = float(np.atleast_1d(gp._y_train_std)[0])
            mu = float(np.atleast_1d(gp._y_train_mean)[0])
            mean = (y_n - alpha / d) * std + mu
            out[self.names[j]] = (y_n * std + mu, mean, std * std / d)
        return out

    def loo_check(self) -> dict[str, dict[str, float]]:
        """Per statistic with an emulator: its leave-one-out standardised errors' summary.

        ``z_i = (y_i - mean_i) / sqrt(var_i)`` of :meth:`loo_predictive`; see
        :func:`z_summary` for what is reported. A good emulator has ``within_2`` near 0.95
        and ``mean_z2`` near 1; an overconfident one (too short a noise, too smooth a fit)
        has ``mean_z2`` well above 1, however well it interpolates its training points.
        """
        return {
            name: z_summary((y - mean) / np.sqrt(var))
            for name, (y, mean, var) in self.loo_predictive().items()
        }

    def holdout_check(self, x_new: np.ndarray, y_new: np.ndarray) -> dict[str, dict[str, float]]:
        """Per statistic with an emulator: the summary of its errors on new simulations.

        ``z = (y - E[f]) / sqrt(Var_em + white)`` at points the emulator was not trained on
        (the next wave's simulations): the variance of a new simulation, the latent
        function's (times :attr:`inflation`) plus the simulator noise the emulator learned.
        NaN values are left out, and so is a statistic left with none.

        Args:
            x_new: (m, d) unit points.
            y_new: (m, k) their simulated statistics.
        """
        x_new, y_new = self.check_new(x_new, y_new)
        mean, var = self.predict(x_new)
        z = (y_new - mean) / np.sqrt(var + self.noise_var)
        out = {}
        for j, gp in enumerate(self._gps):
            ok = np.isfinite(z[:, j])
            if gp is not None and ok.any():
                out[self.names[j]] = z_summary(z[ok, j])
        return out

    def check_new(self, x_new: np.ndarray, y_new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x_new, y_new)`` as float arrays, (m, d) and (m, k), or an error naming both shapes."""
        x_new = np.atleast_2d(np.asarray(x_new, dtype=np.float64))
        y_new = np.atleast_2d(np.asarray(y_new, dtype=np.float64))
        k = len(self.names)
        if x_new.shape[1] != self.dim or y_new.shape != (x_new.shape[0], k):
            raise InvalidValueError(
                f"x_new must be (m, {self.dim}) and y_new (m, {k}); got {x_new.shape} and "
                f"{y_new.shape}"
            )
        return x_new, y_new


def z_summary(z: np.ndarray) -> dict[str, float]:
    """``within_2``, ``within_3``: the fractions of ``|z|`` under 2 and 3; ``mean_z2``; ``n``.

    For standard normal errors 0.954, 0.997 and 1 (Bastos & O'Hagan 2009).
    """
    z = np.asarray(z, dtype=np.float64)
    return {
        "within_2": float(np.mean(np.abs(z) < 2.0)),
        "within_3": float(np.mean(np.abs(z) < 3.0)),
        "mean_z2": float(np.mean(z * z)),
        "n": int(z.size),
    }


def _check_kernel(kernel: Any) -> None:
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, Product, Sum, WhiteKernel

    ok = (
        isinstance(kernel, Sum)
        and isinstance(kernel.k1, Product)
        and isinstance(kernel.k1.k1, ConstantKernel)
        and isinstance(kernel.k1.k2, Matern)
        and kernel.k1.k2.nu == 2.5
        and isinstance(kernel.k2, WhiteKernel)
    )
    if not ok:
        raise InvalidValueError(
            f"kernel must be ConstantKernel * Matern(nu=2.5) + WhiteKernel; got {kernel}"
        )


def implausibility(
    emulator: Emulator,
    observed: np.ndarray,
    noise: NoiseModel,
    x: np.ndarray,
    chunk: int = 4096,
) -> np.ndarray:
    """(m,) the largest implausibility over the statistics at each point of ``x``.

    The marginal one (Vernon et al. 2010): each statistic against its own variance,
    ``Var_em,k + Var_obs,k``; the maximum over the statistics.
    """
    x = np.atleast_2d(x)
    out = np.empty(x.shape[0])
    for i in range(0, x.shape[0], chunk):
        mean, var = emulator.predict(x[i : i + chunk])
        total = var + noise.variance(mean)
        out[i : i + chunk] = np.max(np.abs(observed - mean) / np.sqrt(total), axis=1)
    return out


def not_ruled_out(
    emulators: Sequence[Emulator],
    observed: np.ndarray,
    noise: NoiseModel,
    x: np.ndarray,
    chunk: int = 4096,
) -> np.ndarray:
    """(m,) whether every wave's emulator keeps each point of ``x`` (implausibility < 3).

    The intersection of the waves' not-ruled-out spaces: a later wave's emulator, trained
    where the earlier ones left room, judges only there; a point it never saw simulations
    near stays ruled out by the wave that did (Vernon et al. 2010's refocusing). Each
    emulator is evaluated only at the points the earlier ones kept.
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    keep = np.ones(x.shape[0], dtype=bool)
    for em in emulators:
        idx = np.flatnonzero(keep)
        if len(idx) == 0:
            break
        keep[idx] = implausibility(em, observed, noise, x[idx], chunk) < CUTOFF
    return keep


def synthetic_loglik(
    emulator: Emulator,
    observed: np.ndarray,
    noise: NoiseModel,
    x: np.ndarray,
    chunk: int = 8192,
) -> np.ndarray:
    """(m,) the emulated Gaussian synthetic log-likelihood at each point of ``x``.

    ``log N(z; E[f], Σ)`` with ``Σ = diag(Var_em) + noise.covariance(E[f])``: the emulators'
    uncertainty (independent per statistic) plus the joint noise of the observation and
    the simulation (:class:`NoiseModel`).
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    out = np.empty(x.shape[0])
    for i in range(0, x.shape[0], chunk):
        mean, var = emulator.predict(x[i : i + chunk])
        out[i : i + chunk] = emulated_loglik(observed, mean, var, noise)
    return out


def emulated_loglik(
    observed: np.ndarray, mean: np.ndarray, var: np.ndarray, noise: NoiseModel
) -> np.ndarray:
    """(m,) :func:`synthetic_loglik` from an emulator's ``(mean, var)``, each (m, k)."""
    cov = noise.covariance(mean)
    idx = np.arange(mean.shape[1])
    cov[:, idx, idx] += var
    return log_density(observed - mean, cov)


def gaussian_loglik(
    emulator: Emulator, observed: np.ndarray, noise: NoiseModel
) -> Callable[[np.ndarray], float]:
    """The emulated synthetic log-likelihood at one ``x`` (:func:`synthetic_loglik`)."""

    def loglik(x: np.ndarray) -> float:
        return float(synthetic_loglik(emulator, observed, noise, x)[0])

    return loglik
