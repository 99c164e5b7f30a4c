"""What separates an observed statistic from a simulated one at the same parameters.

The observation ``z`` and the simulation ``f(θ)`` are two independent draws of the
protocol's sampling noise: the paper's fruits against the simulation's common fruits, each
with its own sizes. :class:`NoiseModel` gives the covariance of ``z - f(θ)`` at an
emulated mean, over all the fitted statistics jointly:

- **a count** (a fraction of a stage's ``n`` trials) is binomial on each side:
  ``p (1 - p) / n_obs + p (1 - p) / n_sim``;
- **two counts of one stage** (the nominal run's successes and stuck trials, of the same 10
  fruits) are two cells of one multinomial on each side: their covariance is
  ``-p_a p_b (1 / n_obs + 1 / n_sim)``, exact and analytic;
- **a Table I rate** has its split variance over the observed and the simulated splits
  and the dataset's variance on both sides;
- **the dataset's count and Table I's rates** (Table I is computed from that dataset and
  its three rates from one split) are correlated in a way no formula gives: the
  correlation is estimated from the noise study's replicate protocols
  (:func:`shrunk_correlation`), shrunk toward zero;
- statistics of different fruits (the nominal run against the dataset, the closed loop
  against either) are independent;
- in a fruit session (``[fruit] segments_per_fruit`` K > 1), the segments of one fruit
  are alike: each side's count variance is multiplied by its design effect
  (:mod:`edgecut.calibrate.clustering`), the simulated side's from its K, the observed
  side's from the fruits the targets file gives (``[fruits]``) or else the same K, both
  at the intraclass correlation estimated from the noise study's stages.

:func:`noise_model` builds it from the noise study; :func:`log_density` is the Gaussian
log-density under such a covariance, vectorised over many points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from edgecut.calibrate.clustering import count_designs
from edgecut.calibrate.simulate import vector
from edgecut.calibrate.targets import STATISTICS, Targets
from edgecut.exceptions import InvalidValueError

__all__ = [
    "SHARED_DATASET",
    "NoiseModel",
    "log_density",
    "noise_model",
    "shrunk_correlation",
]

SHARED_DATASET = ("dataset", "table1")
"""The stages whose statistics come from one dataset: their correlations are estimated."""

MIN_SHRINKAGE = 0.05
"""The least shrinkage of an estimated correlation toward 0 (its matrix's smallest
eigenvalue is then at least this: well conditioned whatever the replicates)."""


@dataclass(frozen=True)
class NoiseModel:
    """The covariance of observed minus simulated statistics at the same parameters.

    Each side's count variance is floored at half a trial of *its own* size: its ``p`` is
    clipped to ``[0.5 / n, 1 - 0.5 / n]`` with that side's ``n`` (a count of ``n`` trials
    resolves no probability finer than ``1 / n``; an emulated ``p`` of 0 or 1 would
    otherwise claim a noiseless count). For the covariance of two counts of one stage the
    clipped ``p`` are, besides, scaled down on that side if they add up to more than
    ``1 - 0.5 / n`` (the emulators of the cells are independent and need not add up to 1;
    a multinomial's cells do), which keeps its matrix positive definite; below that it is
    exactly ``-p_a p_b / n``. A rate's observed side is the simulated side's variance
    scaled by ``sim_trials / obs_trials`` (its dataset's sizes: a first-order ``1 / n``
    law; 1 when the sizes agree, as in a full calibration of the paper).

    Attributes:
        names: The ``k`` statistic names.
        stages: Per statistic, its protocol stage (``nominal``, ``dataset``, ...).
        kinds: Per statistic, ``"count"`` or ``"rate"``.
        obs_trials: Per statistic, the observed stage's trials (a rate: the observed
            dataset's).
        sim_trials: Per statistic, the simulated stage's trials (a rate: the simulated
            dataset's).
        split_var: Per rate statistic, the variance of one split's value (NaN for counts).
        dataset_var: Per rate statistic, the variance of the split mean over datasets
            (NaN for counts).
        obs_splits: Splits the observed rates average over.
        sim_splits: Splits the simulated rates average over.
        correlation: ``k x k``, the estimated correlations (shrunk; 1 on the diagonal,
            nonzero only between statistics of :data:`SHARED_DATASET`); empty: none.
        replicates: The replicate protocols the correlation was estimated from.
        shrinkage: The shrinkage toward 0 applied to it (1: none estimated).
        icc: Per statistic, the intraclass correlation of its outcome within a fruit (0
            for a rate, and for a count outside a fruit session); empty: all 0.
        obs_design: Per statistic, the observed count's design effect (1: binomial);
            empty: all 1.
        sim_design: Per statistic, the simulated count's design effect; empty: all 1.
    """

    names: Sequence[str]
    stages: Sequence[str]
    kinds: Sequence[str]
    obs_trials: Sequence[int]
    sim_trials: Sequence[int]
    split_var: Sequence[float]
    dataset_var: Sequence[float]
    obs_splits: int
    sim_splits: int
    correlation: Sequence[Sequence[float]] = field(default_factory=list)
    replicates: int = 0
    shrinkage: float = 1.0
    icc: Sequence[float] = ()
    obs_design: Sequence[float] = ()
    sim_design: Sequence[float] = ()

    def __post_init__(self) -> None:
        k = len(self.names)
        for name in ("stages", "kinds", "obs_trials", "sim_trials", "split_var", "dataset_var"):
            if len(getattr(self, name)) != k:
                raise InvalidValueError(
                    f"NoiseModel.{name} must have one entry per statistic ({k}); "
                    f"got {len(getattr(self, name))}"
                )
        for name in ("icc", "obs_design", "sim_design"):
            got = getattr(self, name)
            if len(got) not in (0, k):
                raise InvalidValueError(
                    f"NoiseModel.{name} must be empty or have one entry per statistic ({k}); "
                    f"got {len(got)}"
                )
        for name in ("obs_design", "sim_design"):
            if any(not d >= 1.0 for d in getattr(self, name)):
                raise InvalidValueError(
                    f"NoiseModel.{name} must be >= 1 (a design effect); got {getattr(self, name)}"
                )
        if any(kind not in ("count", "rate") for kind in self.kinds):
            raise InvalidValueError(f"NoiseModel.kinds must be 'count' or 'rate'; got {self.kinds}")
        trials = [*self.obs_trials, *self.sim_trials]
        if min(trials, default=1) < 1 or min(self.obs_splits, self.sim_splits) < 1:
            raise InvalidValueError(
                f"NoiseModel trials and splits must be >= 1; got trials {trials}, splits "
                f"{self.obs_splits} and {self.sim_splits}"
            )
        for j, kind in enumerate(self.kinds):
            sv, dv = self.split_var[j], self.dataset_var[j]
            if kind == "rate" and not (sv >= 0.0 and dv >= 0.0 and sv + dv > 0.0):
                raise InvalidValueError(
                    f"NoiseModel: rate {self.names[j]} needs split_var and dataset_var >= 0, "
                    f"not both 0; got {sv} and {dv}"
                )
        if len(self.correlation) == 0:
            return
        r = np.asarray(self.correlation, dtype=np.float64)
        if r.shape != (k, k) or not np.allclose(r, r.T) or not np.allclose(np.diag(r), 1.0):
            raise InvalidValueError(
                f"NoiseModel.correlation must be a symmetric {k} x {k} matrix with a unit "
                f"diagonal; got shape {r.shape}"
            )
        shared = self._shared()
        off = (r != 0.0) & ~np.eye(k, dtype=bool) & ~(shared[:, None] & shared[None, :])
        if off.any():
            i, j = np.argwhere(off)[0]
            raise InvalidValueError(
                f"NoiseModel.correlation may only join statistics of {SHARED_DATASET}; got "
                f"{r[i, j]:g} between {self.names[i]} and {self.names[j]}"
            )
        try:
            np.linalg.cholesky(r[np.ix_(shared, shared)])
        except np.linalg.LinAlgError:
            raise InvalidValueError(
                "NoiseModel.correlation must be positive definite; it is not"
            ) from None

    def _shared(self) -> np.ndarray:
        return np.array([s in SHARED_DATASET for s in self.stages], dtype=bool)

    def design(self, side: str, j: int) -> float:
        """Statistic ``j``'s design effect on ``side`` (``"obs"`` or ``"sim"``)."""
        got = self.obs_design if side == "obs" else self.sim_design
        return float(got[j]) if len(got) else 1.0

    def _sides(self, mean: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per side (observed, simulated): the (m, k) clipped ``p`` and variances."""
        sides = []
        for trials, splits, scale, side in (
            (self.obs_trials, self.obs_splits, True, "obs"),
            (self.sim_trials, self.sim_splits, False, "sim"),
        ):
            p = np.full_like(mean, np.nan)
            v = np.empty_like(mean)
            for j, kind in enumerate(self.kinds):
                n = trials[j]
                if kind == "count":
                    p[:, j] = np.clip(mean[:, j], 0.5 / n, 1.0 - 0.5 / n)
                    v[:, j] = p[:, j] * (1.0 - p[:, j]) / n
                    d = self.design(side, j)
                    if d != 1.0:  # the segments of one fruit are alike
                        v[:, j] *= d
                else:
                    f = self.sim_trials[j] / self.obs_trials[j] if scale else 1.0
                    v[:, j] = f * (self.split_var[j] / splits + self.dataset_var[j])
            sides.append((p, v))
        return sides

    def variance(self, mean: np.ndarray) -> np.ndarray:
        """(m, k) the variances at emulated means ``mean`` (m, k): the covariance's diagonal."""
        mean = np.atleast_2d(np.asarray(mean, dtype=np.float64))
        (_, v_obs), (_, v_sim) = self._sides(mean)
        return v_obs + v_sim

    def covariance(self, mean: np.ndarray) -> np.ndarray:
        """(m, k, k) the covariances at emulated means ``mean`` (m, k), positive definite."""
        mean = np.atleast_2d(np.asarray(mean, dtype=np.float64))
        m, k = mean.shape
        sides = self._sides(mean)
        total = sides[0][1] + sides[1][1]
        cov = np.zeros((m, k, k))
        idx = np.arange(k)
        cov[:, idx, idx] = total
        # Two counts of one stage: one multinomial on each side.
        for stage in dict.fromkeys(self.stages):
            cells = [j for j in range(k) if self.stages[j] == stage and self.kinds[j] == "count"]
            if len(cells) < 2:
                continue
            for (p, v), trials in zip(sides, (self.obs_trials, self.sim_trials), strict=True):
                q = p[:, cells]
                cap = 1.0 - 0.5 / trials[cells[0]]
                q = q * np.minimum(1.0, cap / q.sum(axis=1))[:, None]
                for a_i, a in enumerate(cells):
                    for b_i in range(a_i + 1, len(cells)):
                        b = cells[b_i]
                        qa, qb = q[:, a_i], q[:, b_i]
                        rho = -np.sqrt(qa * qb / ((1.0 - qa) * (1.0 - qb)))
                        c = rho * np.sqrt(v[:, a] * v[:, b])
                        cov[:, a, b] += c
                        cov[:, b, a] += c
        # The dataset's statistics: the estimated correlation on the total variances.
        if len(self.correlation):
            r = np.asarray(self.correlation, dtype=np.float64)
            s = np.sqrt(total)
            for a, b in np.argwhere(np.triu(r != 0.0, 1)):
                c = r[a, b] * s[:, a] * s[:, b]
                cov[:, a, b] = c
                cov[:, b, a] = c
        return cov


def log_density(residual: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """(m,) ``log N(r; 0, Σ)`` for residuals (m, k) and covariances (m, k, k).

    One batched Cholesky factorisation ``Σ = L Lᵀ``: ``-½ |L⁻¹ r|² - Σ log L_ii - k/2 log 2π``.
    """
    r = np.atleast_2d(np.asarray(residual, dtype=np.float64))
    low = np.linalg.cholesky(cov)
    y = np.linalg.solve(low, r[..., None])[..., 0]
    half_logdet = np.log(np.diagonal(low, axis1=1, axis2=2)).sum(axis=1)
    return (
        -0.5 * np.einsum("ij,ij->i", y, y) - half_logdet - 0.5 * r.shape[1] * math.log(2 * math.pi)
    )


def shrunk_correlation(y: np.ndarray, groups: Sequence[Any]) -> tuple[np.ndarray, float, int]:
    """The correlation of replicate statistics, pooled over groups, shrunk toward 0.

    Each group's rows (one model's replicate protocols) are centred on the group's own
    mean (the models' means differ; only the spread around them is noise), then pooled:
    ``n`` rows, ``n - g`` degrees of freedom. Rows with a NaN are dropped. The sample
    correlation ``r`` of 8-16 replicates is itself noisy (its standard error is about
    ``1 / sqrt(n)``), so it is shrunk toward the identity by the factor of Schäfer &
    Strimmer ("A shrinkage approach to large-scale covariance matrix estimation and
    implications for functional genomics", Stat. Appl. Genet. Mol. Biol. 2005; their target
    D, the correlations toward 0):
    ``λ = Σ_{i≠j} Var̂(r_ij) / Σ_{i≠j} r_ij²``, clipped to ``[MIN_SHRINKAGE, 1]``, with
    ``Var̂(r_ij)`` estimated from the rows' products of standardised values (``n / dof³``
    times their sum of squared deviations). It needs no tuning,
    estimates the shrinkage that minimises the expected squared error of the result
    (Ledoit & Wolf's), and keeps the matrix positive definite: ``(1 - λ) r + λ I`` has
    eigenvalues at least ``λ``.

    Args:
        y: (n, p) replicate statistics.
        groups: (n,) each row's group (its model).

    Returns:
        ``(correlation, shrinkage, rows)``: the (p, p) shrunk correlation, ``λ``, and the
        rows used. The identity with ``λ = 1`` when fewer than 2 degrees of freedom are
        left; a statistic that does not vary is uncorrelated with the rest.
    """
    y = np.asarray(y, dtype=np.float64)
    g = np.asarray(list(groups))
    if y.ndim != 2 or len(g) != y.shape[0]:
        raise InvalidValueError(
            f"y must be (n, p) with one group per row; got {y.shape} and {len(g)} groups"
        )
    p = y.shape[1]
    keep = np.all(np.isfinite(y), axis=1)
    y, g = y[keep], g[keep]
    n = y.shape[0]
    labels = list(dict.fromkeys(g.tolist()))
    dof = n - len(labels)
    if dof < 2 or p < 2:
        return np.eye(p), 1.0, n
    x = y.copy()
    for label in labels:
        rows = g == label
        x[rows] -= x[rows].mean(axis=0)
    sd = np.sqrt((x * x).sum(axis=0) / dof)
    live = sd > 1e-12 * np.maximum(1.0, np.abs(y).max(axis=0))
    xs = np.where(live, x / np.where(live, sd, 1.0), 0.0)
    w = xs[:, :, None] * xs[:, None, :]
    r = w.sum(axis=0) / dof
    var_r = n / dof**3 * ((w - w.mean(axis=0)) ** 2).sum(axis=0)
    off = ~np.eye(p, dtype=bool) & live[:, None] & live[None, :]
    r = np.clip(r, -1.0, 1.0)
    denom = float((r[off] ** 2).sum())
    lam = 1.0 if denom <= 0.0 else float(np.clip(var_r[off].sum() / denom, MIN_SHRINKAGE, 1.0))
    out = np.where(off, (1.0 - lam) * r, 0.0)
    np.fill_diagonal(out, 1.0)
    return out, lam, n


def noise_model(
    done: Sequence[dict],
    fitted: Sequence[str],
    targets: Targets,
    sizes: dict[str, int],
    settings: Any,
    *,
    pool: Sequence[dict] | None = None,
    per_fruit: int = 1,
) -> NoiseModel:
    """The noise model of one model from its noise study.

    Args:
        done: The model's replicate protocols (the runner's stored results: ``meta``,
            ``result``), each on fresh fruits at the model's prior centre.
        fitted: The fitted statistics' names, in the emulators' order.
        targets: The :class:`~edgecut.calibrate.targets.Targets` (the observed sizes and
            Table I's splits).
        sizes: The simulated protocol's sizes.
        settings: The calibration's settings (``splits``).
        pool: The replicates the correlation is estimated from: every model's, each
            centred on its own model's mean (``meta["model"]``). Default: ``done``.
        per_fruit: The simulated scenario's segments per fruit (``[fruit]
            segments_per_fruit``): above 1, each count's intraclass correlation is
            estimated from ``done``'s stage outcomes and both sides' design effects
            follow (:func:`~edgecut.calibrate.clustering.count_designs`).

    Returns:
        The split and dataset variances of Table I from ``done`` (an undefined Table I at
        the centre: the binomial bound ``0.25 / n``; the split variance at least
        ``(0.5 / n)²``, half a trial of the dataset, squared), the correlation of the
        :data:`SHARED_DATASET` statistics from ``pool``.
    """
    fitted = list(fitted)
    y = np.array([vector(r, fitted) for r in done], dtype=np.float64).reshape(-1, len(fitted))
    stages = [STATISTICS[n].stage for n in fitted]
    kinds = [STATISTICS[n].kind for n in fitted]
    sim_trials = [sizes["dataset"] if s in SHARED_DATASET else sizes[s] for s in stages]
    obs_trials = [targets.trials(n) for n in fitted]
    split_var: list[float] = []
    dataset_var: list[float] = []
    for j, n in enumerate(fitted):
        if kinds[j] != "rate":
            split_var.append(math.nan)
            dataset_var.append(math.nan)
            continue
        sv = [r["result"]["split_var"].get(n) for r in done]
        sv = [v for v in sv if v is not None and math.isfinite(v)]
        finite = y[np.isfinite(y[:, j]), j]
        if not sv or len(finite) < 2:
            # Undefined at the centre (no classifier): a binomial bound over the trials.
            split_var.append(0.25 / sizes["n_test"])
            dataset_var.append(0.25 / sizes["dataset"])
            continue
        # At least half a trial of the dataset, squared (every split alike gives 0).
        split = max(float(np.mean(sv)), 0.25 / sizes["dataset"] ** 2)
        split_var.append(split)
        dataset_var.append(max(float(np.var(finite, ddof=1)) - split / settings.splits, 0.0))
    obs_splits = targets.table1.splits if targets.table1 is not None else 1
    shared = [j for j, s in enumerate(stages) if s in SHARED_DATASET]
    correlation: list[list[float]] = []
    replicates, shrinkage = 0, 1.0
    if len(shared) >= 2:
        rows = list(done if pool is None else pool)
        ys = np.array([vector(r, fitted) for r in rows], dtype=np.float64)
        ys = ys.reshape(-1, len(fitted))[:, shared]
        groups = [r.get("meta", {}).get("model", "") for r in rows]
        sub, shrinkage, replicates = shrunk_correlation(ys, groups)
        full = np.eye(len(fitted))
        full[np.ix_(shared, shared)] = sub
        correlation = full.tolist()
    counts = [n for j, n in enumerate(fitted) if kinds[j] == "count"]
    designs = count_designs(done, counts, targets, sizes, per_fruit)
    icc = [designs[n][0] if n in designs else 0.0 for n in fitted]
    obs_design = [designs[n][1] if n in designs else 1.0 for n in fitted]
    sim_design = [designs[n][2] if n in designs else 1.0 for n in fitted]
    return NoiseModel(
        fitted,
        stages,
        kinds,
        obs_trials,
        sim_trials,
        split_var,
        dataset_var,
        obs_splits,
        settings.splits,
        correlation,
        replicates,
        shrinkage,
        icc,
        obs_design,
        sim_design,
    )
