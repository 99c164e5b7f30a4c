r"""A fruit-level belief about where the boundary runs: a few coefficients, updated per segment.

The segments of one fruit share its radius, its centre's placement, its peel's thickness and
the one boundary surface; the knife cuts every segment along the same demonstrated path
(the fruit is turned to bring the next segment to it, docs/simulator.md). Along that path
the boundary sits at an offset :math:`b(\phi)` from the nominal edge, measured along the
correction's direction (positive: toward the fruit's centre, away from the peel), that is
the same for every segment up to the segment's own irregularity. :class:`BoundaryBelief`
models it as

.. math::  b_k(\phi) = \sum_{j<J} (w_j + u_{k,j})\,P_j(2\phi - 1), \qquad
           w \sim N(\mu_0, \Sigma_0), \quad u_k \sim N(0, \Sigma_s)

with :math:`P_j` the Legendre polynomials (an offset, a tilt and a bow for ``J = 3``), the
fruit's coefficients :math:`w` and segment ``k``'s own deviation :math:`u_k`. A cut segment
gives a measurement of its own profile, :math:`\hat w_k = w + u_k + e_k`: the ridge
least-squares fit of the basis to the offsets at which the controller held the blade
(:func:`fit_profile`), with its noise folded into :math:`\Sigma_s`. The conjugate update
(a Gaussian random-effects model: Gelman et al., *Bayesian Data Analysis*, 3rd ed., 2013,
§5.4) is

.. math::  \Lambda_n = \Sigma_0^{-1} + n\,\Sigma_s^{-1}, \qquad
           \mu_n = \Lambda_n^{-1}\bigl(\Sigma_0^{-1}\mu_0
           + \Sigma_s^{-1}\textstyle\sum_k \hat w_k\bigr)

and the next segment's profile is predicted as :math:`N(\mu_n, \Lambda_n^{-1} + \Sigma_s)`.
Each step is exact, so the belief after ``n`` segments does not depend on their order
(``tests/test_memory.py`` checks it with hypothesis).

Nothing here imports MuJoCo or reads ground truth: the measurements are what the arm's own
corrections were.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.polynomial import legendre

from edgecut.exceptions import InvalidValueError, ShapeError

__all__ = ["BoundaryBelief", "basis", "fit_profile"]


def basis(phase: npt.ArrayLike, n_coef: int) -> np.ndarray:
    """(m, n_coef): the Legendre polynomials ``P_0 .. P_{n_coef-1}`` at ``2 phase - 1``."""
    x = 2.0 * np.atleast_1d(np.asarray(phase, dtype=np.float64)) - 1.0
    return np.stack([legendre.legval(x, np.eye(n_coef)[j]) for j in range(n_coef)], axis=1)


def fit_profile(
    phase: npt.ArrayLike, offset: npt.ArrayLike, n_coef: int, ridge: float = 1e-2
) -> np.ndarray | None:
    """The coefficients (n_coef,) of the profile through ``(phase, offset)``, or ``None``.

    Ridge least squares, ``(BᵀB + ridge·m·I)⁻¹ Bᵀy`` over the ``m`` finite points: the
    ridge keeps a short trace (a segment stuck early) from inventing a bow it never saw.
    ``None`` when fewer than two points are finite.

    Raises:
        ShapeError: If ``phase`` and ``offset`` differ in length.
    """
    p = np.atleast_1d(np.asarray(phase, dtype=np.float64))
    y = np.atleast_1d(np.asarray(offset, dtype=np.float64))
    if p.shape != y.shape or p.ndim != 1:
        raise ShapeError(
            f"phase and offset must be (m,) arrays of one length; got {p.shape} and {y.shape}"
        )
    keep = np.isfinite(p) & np.isfinite(y)
    m = int(keep.sum())
    if m < 2:
        return None
    b = basis(p[keep], n_coef)
    a = b.T @ b + float(ridge) * m * np.eye(n_coef)
    return np.asarray(np.linalg.solve(a, b.T @ y[keep]), dtype=np.float64)


def _as_matrix(value: Any, n: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1:
        if a.shape != (n,):
            raise ShapeError(f"{name} must have {n} standard deviations; got shape {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
            raise InvalidValueError(f"{name} must be finite and > 0; got {a.tolist()}")
        return np.diag(a * a)
    raise ShapeError(f"{name} must be a (n_coef,) vector of standard deviations; got {a.shape}")


@dataclass
class BoundaryBelief:
    """The fruit's boundary profile: the prior, the segments folded in, the prediction.

    Args:
        prior_std: (n_coef,) prior standard deviations of the fruit's coefficients (m).
        segment_std: (n_coef,) standard deviations (m) of a segment's own deviation from
            the fruit's profile, measurement noise included.
        prior_mean: (n_coef,) prior mean (m); ``None`` for zeros (the nominal path is on
            the boundary's expected place).

    Raises:
        ShapeError: If the vectors differ in length.
        InvalidValueError: If a standard deviation is not finite and > 0.
    """

    prior_std: Sequence[float]
    segment_std: Sequence[float]
    prior_mean: Sequence[float] | None = None
    sum_measured: np.ndarray = field(init=False)
    n_segments: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        n = len(self.prior_std)
        if n < 1:
            raise InvalidValueError("prior_std must hold at least one coefficient; got none")
        self._p0 = np.linalg.inv(_as_matrix(self.prior_std, n, "prior_std"))
        self._ps = np.linalg.inv(_as_matrix(self.segment_std, n, "segment_std"))
        mean = np.zeros(n) if self.prior_mean is None else np.asarray(self.prior_mean, float)
        if mean.shape != (n,) or not np.all(np.isfinite(mean)):
            raise InvalidValueError(f"prior_mean must be {n} finite numbers; got {mean.tolist()}")
        self._m0 = mean
        self.sum_measured = np.zeros(n)

    @property
    def n_coef(self) -> int:
        """Number of coefficients."""
        return int(len(self._m0))

    def reset(self) -> None:
        """Forget every segment: back to the prior (a new fruit)."""
        self.sum_measured = np.zeros(self.n_coef)
        self.n_segments = 0

    def add(self, measured: npt.ArrayLike) -> None:
        """Fold in one segment's measured coefficients (``fit_profile``'s).

        Raises:
            ShapeError: If ``measured`` is not (n_coef,).
            InvalidValueError: If it is not finite.
        """
        w = np.asarray(measured, dtype=np.float64)
        if w.shape != (self.n_coef,):
            raise ShapeError(f"measured must have shape ({self.n_coef},); got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise InvalidValueError(f"measured must be finite; got {w.tolist()}")
        self.sum_measured = self.sum_measured + w
        self.n_segments += 1

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mean, cov)`` of the fruit's coefficients given the segments so far."""
        precision = self._p0 + self.n_segments * self._ps
        cov = np.linalg.inv(precision)
        mean = cov @ (self._p0 @ self._m0 + self._ps @ self.sum_measured)
        return mean, cov

    def predict(self, phase: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The next segment's profile at ``phase``: ``(mean, std)`` (m), each (m,)."""
        mean, cov = self.posterior()
        cov = cov + np.linalg.inv(self._ps)
        b = basis(phase, self.n_coef)
        var = np.einsum("ij,jk,ik->i", b, cov, b)
        return b @ mean, np.sqrt(np.maximum(var, 0.0))

    def to_dict(self) -> dict[str, Any]:
        """The state a fruit's next segment needs (JSON-safe)."""
        return {"n_segments": int(self.n_segments), "sum_measured": self.sum_measured.tolist()}

    def load(self, state: dict[str, Any]) -> None:
        """Take up :meth:`to_dict`'s state.

        Raises:
            InvalidValueError: If a key is missing or of the wrong kind, naming it.
        """
        try:
            n = state["n_segments"]
            total = np.asarray(state["sum_measured"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidValueError(
                f"boundary belief state must have n_segments and sum_measured; got {state!r:.80}"
            ) from exc
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise InvalidValueError(f"n_segments must be an int >= 0; got {n!r}")
        if total.shape != (self.n_coef,) or not np.all(np.isfinite(total)):
            raise InvalidValueError(
                f"sum_measured must be {self.n_coef} finite numbers; got {total.tolist()}"
            )
        self.n_segments, self.sum_measured = n, total
