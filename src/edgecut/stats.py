"""Small statistics of trial outcomes: Wilson intervals and the exact McNemar test."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from edgecut.exceptions import InvalidValueError

__all__ = ["Z95", "wilson_interval", "mcnemar_exact"]

Z95 = 1.959964
"""Standard normal quantile of a two-sided 95 % interval."""


def _check_count(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise InvalidValueError(f"{name} must be a non-negative int; got {value!r}")
    return int(value)


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    r"""Wilson score interval of a binomial proportion.

    .. math::
        \frac{\hat p + z^2 / 2n \pm z \sqrt{\hat p (1 - \hat p) / n + z^2 / 4n^2}}
             {1 + z^2 / n}, \qquad \hat p = k / n

    Args:
        k: Successes, ``0 <= k <= n``.
        n: Trials; ``n = 0`` gives the uninformative ``(0, 1)``.
        z: Standard normal quantile (1.959964 for 95 %).

    Returns:
        ``(low, high)`` in [0, 1].

    Raises:
        InvalidValueError: If ``k`` or ``n`` is not a non-negative int, ``k > n`` or
            ``z <= 0``.
    """
    k = _check_count(k, "k")
    n = _check_count(n, "n")
    if k > n:
        raise InvalidValueError(f"k must be <= n; got k={k}, n={n}")
    if not (isinstance(z, int | float) and math.isfinite(z) and z > 0):
        raise InvalidValueError(f"z must be a positive number; got {z!r}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denom
    # The interval contains p exactly (at k = 0 or k = n rounding would leave it a ulp out).
    return min(p, max(0.0, center - half)), max(p, min(1.0, center + half))


def mcnemar_exact(b: int, c: int) -> float:
    r"""Two-sided exact McNemar test on the discordant pairs of a paired comparison.

    Under the null hypothesis each of the ``b + c`` discordant pairs is equally likely to
    go either way, so ``b ~ Binomial(b + c, 1/2)`` and
    :math:`p = \min(1, 2 \Pr[X \le \min(b, c)])`.

    Args:
        b: Pairs where the reference (open loop) failed and the other controller succeeded.
        c: Pairs where the reference succeeded and the other failed.

    Returns:
        The p-value (1 without discordant pairs).

    Raises:
        InvalidValueError: If ``b`` or ``c`` is not a non-negative int.
    """
    b = _check_count(b, "b")
    c = _check_count(c, "c")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1))
    return min(1.0, 2.0 * tail / 2.0**n)
