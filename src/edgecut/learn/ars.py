r"""Augmented random search (ARS): the learner, in numpy alone, on any episodic objective.

Mania, Guy & Recht, "Simple random search provides a competitive approach to
reinforcement learning" (NeurIPS 2018), algorithm 2 ("V2-t"): at iteration :math:`j`
draw :math:`N` directions :math:`\delta_k \sim \mathcal N(0, I)`, run the policies
:math:`\theta \pm \nu \delta_k`, keep the :math:`b` directions with the largest
:math:`\max(r_k^+, r_k^-)` and step

.. math::  \theta \leftarrow \theta + \frac{\alpha}{b\,\sigma_R}
           \sum_{k \in \text{top } b} (r_k^+ - r_k^-)\,\delta_k

with :math:`\sigma_R` the standard deviation of the :math:`2b` rewards kept (no step when
it is 0: every kept pair tied). The policy acts on the observation normalised by the
running mean and standard deviation of the states visited (:class:`RunningStats`, merged
in the order of the rollouts, so the same whatever ran them).

:class:`AugmentedRandomSearch` is ask and tell: :meth:`~AugmentedRandomSearch.ask` gives
the iteration's directions, drawn from ``SeedSequence([seed, iteration])`` alone, and
:meth:`~AugmentedRandomSearch.tell` takes their rewards. Who runs the rollouts, in what
order and on how many workers, is the caller's (:mod:`edgecut.learn.scoop`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from edgecut.exceptions import InvalidValueError, ShapeError

__all__ = ["AugmentedRandomSearch", "RunningStats"]


def _positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < 1:
        raise InvalidValueError(f"{name} must be an int >= 1; got {value!r}")
    return int(value)


def _positive(value: object, name: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value <= 0
    ):
        raise InvalidValueError(f"{name} must be a finite number > 0; got {value!r}")
    return float(value)


class AugmentedRandomSearch:
    """ARS V2-t's step on the parameters ``theta`` (the module docstring).

    Args:
        theta: The initial parameters (d,).
        directions: ``N``, directions per iteration.
        top: ``b``, the best directions the step uses (1..N); ``None`` for all.
        step_size: ``α``.
        noise: ``ν``, the perturbations' scale.
        seed: The directions' seed.

    Raises:
        InvalidValueError: If a size is not an int >= 1, ``top`` exceeds ``directions``,
            ``step_size`` or ``noise`` is not > 0, or ``theta`` is not finite.
        ShapeError: If ``theta`` is not a vector.
    """

    def __init__(
        self,
        theta: npt.ArrayLike,
        *,
        directions: int = 8,
        top: int | None = None,
        step_size: float = 0.02,
        noise: float = 0.03,
        seed: int = 0,
    ) -> None:
        t = np.array(theta, dtype=np.float64)
        if t.ndim != 1 or t.size == 0:
            raise ShapeError(f"theta must be a non-empty vector; got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise InvalidValueError(f"theta must be finite; got {t.tolist()}")
        self.directions = _positive_int(directions, "directions")
        self.top = self.directions if top is None else _positive_int(top, "top")
        if self.top > self.directions:
            raise InvalidValueError(
                f"top must be at most directions={self.directions}; got {self.top}"
            )
        self.step_size = _positive(step_size, "step_size")
        self.noise = _positive(noise, "noise")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidValueError(f"seed must be a non-negative int; got {seed!r}")
        self.seed = int(seed)
        self.theta = t
        self.iteration = 0
        self._asked: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        """The iteration's directions ``δ`` (N, d): the policies to run are ``θ ± ν δ_k``."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, self.iteration]))
        self._asked = rng.standard_normal((self.directions, self.theta.size))
        return self._asked.copy()

    def candidates(self, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(θ + ν δ, θ - ν δ)``, each (N, d)."""
        return self.theta + self.noise * deltas, self.theta - self.noise * deltas

    def tell(self, plus: npt.ArrayLike, minus: npt.ArrayLike) -> np.ndarray:
        """Take the rewards of ``θ + ν δ_k`` and ``θ - ν δ_k`` (N,) each; step; return ``θ``.

        Raises:
            StateError-like InvalidValueError: If :meth:`ask` was not called first, or a
                reward is not finite.
            ShapeError: If the rewards are not (N,).
        """
        if self._asked is None:
            raise InvalidValueError("tell() needs the directions of ask(): call ask() first")
        rp = np.asarray(plus, dtype=np.float64)
        rm = np.asarray(minus, dtype=np.float64)
        for r, name in ((rp, "plus"), (rm, "minus")):
            if r.shape != (self.directions,):
                raise ShapeError(f"{name} must have shape ({self.directions},); got {r.shape}")
            if not np.all(np.isfinite(r)):
                raise InvalidValueError(f"{name} must be finite; got {r.tolist()}")
        order = np.argsort(-np.maximum(rp, rm), kind="stable")[: self.top]
        kept = np.concatenate([rp[order], rm[order]])
        sigma = float(np.std(kept))
        if sigma > 0.0:
            step = (rp[order] - rm[order]) @ self._asked[order]
            self.theta = self.theta + (self.step_size / (self.top * sigma)) * step
        self._asked = None
        self.iteration += 1
        return self.theta.copy()


class RunningStats:
    """The running mean and standard deviation of states (d,), merged batch by batch.

    Batches merge by Chan, Golub & LeVeque's pairwise update ("Updating formulae and a
    pairwise algorithm for computing sample variances", 1979), in the order given: the
    same batches in the same order give the same statistics, to the bit.

    Args:
        dim: The states' dimension.
    """

    def __init__(self, dim: int) -> None:
        self.dim = _positive_int(dim, "dim")
        self.count = 0
        self.mean = np.zeros(self.dim)
        self._m2 = np.zeros(self.dim)

    def update(self, states: npt.ArrayLike) -> None:
        """Fold in a batch of states (n, d); non-finite rows are refused.

        Raises:
            ShapeError: If the batch is not (n, d).
            InvalidValueError: If it holds a non-finite number.
        """
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ShapeError(f"states must have shape (n, {self.dim}); got {x.shape}")
        if x.shape[0] == 0:
            return
        if not np.all(np.isfinite(x)):
            raise InvalidValueError("states must be finite")
        n = x.shape[0]
        mean = x.mean(axis=0)
        m2 = ((x - mean) ** 2).sum(axis=0)
        total = self.count + n
        delta = mean - self.mean
        self.mean = self.mean + delta * (n / total)
        self._m2 = self._m2 + m2 + delta**2 * (self.count * n / total)
        self.count = total

    def std(self, floor: float = 1e-6) -> np.ndarray:
        """The standard deviation (d,), at least ``floor``; ones before any state."""
        if self.count < 2:
            return np.ones(self.dim)
        return np.maximum(np.sqrt(self._m2 / self.count), floor)
