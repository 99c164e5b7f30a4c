"""Segments of one fruit: how alike their outcomes are, and what that does to a count.

The paper's closed loop was "50 trials of grapefruit scooping ... in a total of 12
different grapefruits": about four segments of each fruit, which share its radius, peel,
firmness and placement. Their outcomes are correlated, and a count of ``n`` such trials
varies more than a binomial one. In a fruit session (``[fruit] segments_per_fruit`` K > 1)
the simulator cuts trial ``i`` as segment ``i % K`` of fruit ``i // K``
(:func:`edgecut.seeding.trial_session`), so a simulated stage is clustered the same way.

- :func:`intraclass_correlation` estimates the correlation ``ρ`` of two segments' outcomes
  of one fruit from replicate stages, by the one-way analysis of variance (Fleiss,
  *Statistical Methods for Rates and Proportions*, 2nd ed., 1981, §13; for binary outcomes
  Ridout, Demétrio & Firth, "Estimating intraclass correlation for binary data",
  Biometrics 1999, who find this estimator among the best);
- :func:`design_effect` is the factor ``1 + (Σ m_i² / n - 1) ρ`` by which clustering in
  fruits of ``m_i`` segments multiplies a count's binomial variance (Kish, *Survey
  Sampling*, 1965, §5.4, for unequal clusters);
- :func:`count_sf` is ``P(X >= k)`` for such a count, a beta-binomial of the same variance;
- :func:`design_check` checks the design effect against the noise study's own spread.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from edgecut.calibrate.targets import STATISTICS, Targets
from edgecut.exceptions import InvalidValueError

__all__ = [
    "COUNT_OUTCOMES",
    "count_designs",
    "count_icc",
    "count_sf",
    "design_check",
    "design_effect",
    "even_clusters",
    "intraclass_correlation",
    "session_clusters",
]


def session_clusters(n: int, per_fruit: int) -> list[int]:
    """The fruits' segment counts of ``n`` trials cut ``per_fruit`` to a fruit, in order."""
    _check_sizes(n, per_fruit, "per_fruit")
    full, rest = divmod(int(n), int(per_fruit))
    return [int(per_fruit)] * full + ([rest] if rest else [])


def even_clusters(n: int, fruits: int) -> list[int]:
    """``n`` trials spread as evenly as can be over ``fruits`` fruits.

    A paper's "n trials in f fruits" does not give the split.
    """
    _check_sizes(n, fruits, "fruits")
    if fruits > n:
        raise InvalidValueError(f"fruits must be <= the trials ({n}); got {fruits}")
    base, extra = divmod(int(n), int(fruits))
    return [base + 1] * extra + [base] * (int(fruits) - extra)


def _check_sizes(n: int, k: int, name: str) -> None:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InvalidValueError(f"n must be an int >= 1; got {n!r}")
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise InvalidValueError(f"{name} must be an int >= 1; got {k!r}")


def design_effect(clusters: Sequence[int], icc: float) -> float:
    """``1 + (Σ m_i² / n - 1) ρ``: a clustered count's variance over the binomial one.

    ``clusters`` are the fruits' segment counts ``m_i`` (``n = Σ m_i``); one segment a
    fruit, or ``ρ = 0``, gives 1.
    """
    m = np.asarray(clusters, dtype=np.float64)
    if m.ndim != 1 or len(m) == 0 or np.any(m < 1):
        raise InvalidValueError(f"clusters must be segment counts >= 1; got {list(clusters)}")
    if not 0.0 <= icc <= 1.0:
        raise InvalidValueError(f"icc must be in [0, 1]; got {icc}")
    n = float(m.sum())
    return float(1.0 + (float((m * m).sum()) / n - 1.0) * icc)


def intraclass_correlation(stages: Sequence[Sequence[bool]], per_fruit: int) -> float:
    """The correlation of two segments' outcomes of one fruit, pooled over replicate stages.

    Each stage is a sequence of binary outcomes in trial order, trial ``i`` a segment of
    fruit ``i // per_fruit``. Within each stage the fruits are compared with that stage's
    own mean (replicates at different parameters differ in their mean; only the spread
    around it is the fruits'); the sums of squares and their degrees of freedom are then
    pooled, and ``ρ = (MSB - MSW) / (MSB + (n₀ - 1) MSW)`` with ``n₀`` the pooled mean
    cluster size of unequal clusters (Fleiss 1981). Clipped to [0, 1]: a negative estimate
    (fruits less alike than chance) is read as none. With one segment a fruit, or no
    spread at all, it is 0.
    """
    _check_sizes(1, per_fruit, "per_fruit")
    if per_fruit == 1:
        return 0.0
    ssb = ssw = 0.0
    df_b = df_w = 0
    n0_num = 0.0
    for stage in stages:
        y = np.asarray(stage, dtype=np.float64)
        if y.ndim != 1:
            raise InvalidValueError(f"each stage must be a 1-D sequence of outcomes; got {y.shape}")
        if len(y) == 0:
            continue
        sizes = session_clusters(len(y), per_fruit)
        edges = np.cumsum([0, *sizes])
        means = np.array([y[a:b].mean() for a, b in zip(edges[:-1], edges[1:], strict=True)])
        m = np.asarray(sizes, dtype=np.float64)
        grand = y.mean()
        ssb += float((m * (means - grand) ** 2).sum())
        ssw += float(((y - np.repeat(means, sizes)) ** 2).sum())
        df_b += len(sizes) - 1
        df_w += len(y) - len(sizes)
        n0_num += len(y) - float((m * m).sum()) / len(y)
    if df_b < 1 or df_w < 1:
        return 0.0
    msb, msw = ssb / df_b, ssw / df_w
    n0 = n0_num / df_b
    denom = msb + (n0 - 1.0) * msw
    if denom <= 0.0:
        return 0.0
    return float(np.clip((msb - msw) / denom, 0.0, 1.0))


def count_sf(k: int, n: int, p: np.ndarray, design: float = 1.0) -> np.ndarray:
    """``P(X >= k)`` for a count ``X`` of ``n`` trials at rate ``p`` with design effect ``design``.

    ``design = 1``: the binomial. Above 1: the beta-binomial whose variance is the binomial
    one times ``design`` (its correlation ``(design - 1) / (n - 1)`` between any two trials;
    ``design`` at most ``n``, every trial alike).
    """
    from scipy.stats import betabinom, binom

    p = np.asarray(p, dtype=np.float64)
    if not 1.0 <= design <= n:
        raise InvalidValueError(f"design must be in [1, n = {n}]; got {design}")
    if design == 1.0 or n == 1:
        return np.asarray(binom.sf(k - 1, n, p))
    rho = (design - 1.0) / (n - 1.0)
    if rho >= 1.0:  # every trial alike: all succeed with probability p
        return np.where(k <= 0, 1.0, p)
    q = np.clip(p, 1e-12, 1.0 - 1e-12)
    s = 1.0 / rho - 1.0
    out = np.asarray(betabinom.sf(k - 1, n, q * s, (1.0 - q) * s))
    # The clip keeps a and b positive; at p exactly 0 or 1 the count is certain.
    return np.where(p <= 0.0, float(k <= 0), np.where(p >= 1.0, 1.0, out))


COUNT_OUTCOMES = {
    "success": "success",
    "stuck": "stuck_in_peel",
    "torn": "segment_torn",
    "early_peel_failures": "stuck_in_peel",
}
"""The trial outcome each count statistic counts, for its intraclass correlation. The
early peel failures' is the stuck one's (a stage's stored outcomes carry no times)."""


def count_designs(
    done: Sequence[dict],
    names: Sequence[str],
    targets: Targets,
    sizes: dict[str, int],
    per_fruit: int,
) -> dict[str, tuple[float, float, float]]:
    """Per count statistic: its intraclass correlation and observed and simulated design effects.

    The simulated stage of ``sizes[stage]`` trials is cut ``per_fruit`` segments to a fruit;
    the observed one of the targets' trials over the fruits the targets file gives
    (``[fruits]``, spread evenly), or else cut as the simulated one. ``(0, 1, 1)`` with one
    segment a fruit.
    """
    out: dict[str, tuple[float, float, float]] = {}
    for n in names:
        rho = count_icc(done, n, per_fruit)
        if rho == 0.0:
            out[n] = (0.0, 1.0, 1.0)
            continue
        stage = STATISTICS[n].stage
        n_obs = targets.trials(n)
        fruits = targets.fruits_of(n)
        observed = (
            session_clusters(n_obs, per_fruit) if fruits is None else even_clusters(n_obs, fruits)
        )
        out[n] = (
            rho,
            design_effect(observed, rho),
            design_effect(session_clusters(int(sizes[stage]), per_fruit), rho),
        )
    return out


def count_icc(done: Sequence[dict], name: str, per_fruit: int) -> float:
    """The intraclass correlation of count statistic ``name``'s outcome within a fruit.

    From the stored stage outcomes of the replicates ``done`` (each ``result["outcomes"]``
    in trial order; :func:`~edgecut.calibrate.clustering.intraclass_correlation`); 0 with
    one segment a fruit or no replicate that ran the stage.
    """
    if per_fruit == 1:
        return 0.0
    stage, quantity = name.split(".", 1)
    outcome = COUNT_OUTCOMES[quantity]
    stages = [
        [o == outcome for o in r["result"]["outcomes"][stage]]
        for r in done
        if stage in r["result"].get("outcomes", {})
    ]
    return intraclass_correlation(stages, per_fruit)


def design_check(
    done: Sequence[dict],
    names: Sequence[str],
    sizes: dict[str, int],
    designs: dict[str, tuple[float, float, float]],
) -> dict[str, dict[str, Any]]:
    """The design effect's own check: the noise study's spread against the model's.

    The replicates ``done`` are whole protocols at one parameter set, each on fresh
    fruits, so the sample variance ``s²`` of a count fraction over them estimates the
    simulated side's variance, which the noise model says is ``d_sim p(1-p) / n_sim`` at
    their mean ``p``. ``(r - 1) s² / σ²`` is then about χ² with ``r - 1`` degrees of
    freedom: the model's variance passes when ``s² / σ²`` lies inside that law's central
    95 % (``interval95``, of the ratio). The binomial's ratio (``d = 1``) is given beside
    it, the check that clustering is needed at all. A count that no replicate (or every
    one) reached has no spread to check and is left out.
    """
    from scipy.stats import chi2

    out: dict[str, dict[str, Any]] = {}
    for n in names:
        stage = STATISTICS[n].stage
        vals = [
            float(r["result"]["statistics"][n])
            for r in done
            if r["result"]["statistics"].get(n) is not None
            and np.isfinite(r["result"]["statistics"][n])
        ]
        if len(vals) < 3:
            continue
        k = len(vals)
        p = float(np.mean(vals))
        s2 = float(np.var(vals, ddof=1))
        if s2 == 0.0 and p in (0.0, 1.0):  # every replicate 0 (or all): nothing to check
            continue
        binomial = max(p * (1.0 - p), 0.25 / sizes[stage] ** 2) / sizes[stage]
        d_sim = designs.get(n, (0.0, 1.0, 1.0))[2]
        lo, hi = (float(chi2.ppf(q, k - 1) / (k - 1)) for q in (0.025, 0.975))
        ratio = s2 / (d_sim * binomial)
        out[n] = {
            "replicates": k,
            "mean": p,
            "variance": s2,
            "model_variance": d_sim * binomial,
            "design_effect": d_sim,
            "ratio": ratio,
            "binomial_ratio": s2 / binomial,
            "interval95": [lo, hi],
            "inside": bool(lo <= ratio <= hi),
            "binomial_inside": bool(lo <= s2 / binomial <= hi),
        }
    return out
