"""How probable a published count is: the held-out statistics emulated and simulated.

The closed loop (Table II) is held out of the fit but simulated in every wave, so an
emulator of its statistics covers the whole prior (:func:`held_out_emulators`). The
probability that a world gives at least the published count, ``P(X >= k | θ)`` with
``X ~ Binomial(n_obs, p)``, integrates over what the emulator does not know of ``p(θ)``
and over the common fruits' own draw (:func:`count_tail`); averaged over the prior's draws
or the posterior's samples it is the prior or posterior predictive probability of the
published count or more (:func:`tail_probabilities`). The simulated predictive, each draw a
whole protocol on fresh fruits, gives the same probability as a fraction of its draws,
with an exact binomial interval (:func:`predictive_tail`): the emulator's check.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from edgecut.calibrate.emulate import Emulator
from edgecut.calibrate.inflation import holdout_inflation
from edgecut.calibrate.priors import Priors
from edgecut.calibrate.simulate import vector
from edgecut.exceptions import InvalidValueError

__all__ = ["count_tail", "held_out_emulators", "predictive_tail", "tail_probabilities"]

_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(32)
_WEIGHTS = _WEIGHTS / _WEIGHTS.sum()


def count_tail(
    mean: np.ndarray,
    var: np.ndarray,
    n_obs: int,
    k_obs: int,
    n_sim: int,
    *,
    obs_design: float = 1.0,
    sim_design: float = 1.0,
) -> np.ndarray:
    """``P(X >= k_obs)`` for ``X ~ Binomial(n_obs, p)``, ``p ~ N(mean, var + p(1-p)/n_sim)``.

    ``mean`` and ``var`` (m,) are an emulator's mean and latent variance of a count
    fraction; ``p(1-p)/n_sim`` is the draw of the ``n_sim`` common fruits the emulator
    learned (what separates the common-fruits statistic from the world's own rate). ``p``
    is clipped to [0, 1]; the Gaussian is integrated by 32-point Gauss-Hermite quadrature.
    In a fruit session the segments of one fruit are alike: the common fruits' draw is
    ``sim_design`` times the binomial one, and ``X`` the beta-binomial whose variance is
    ``obs_design`` times the binomial's (:func:`~edgecut.calibrate.clustering.count_sf`).
    """
    from edgecut.calibrate.clustering import count_sf

    if n_obs < 1 or not 0 <= k_obs <= n_obs or n_sim < 1:
        raise InvalidValueError(
            f"need n_obs >= 1, 0 <= k_obs <= n_obs and n_sim >= 1; got n_obs={n_obs}, "
            f"k_obs={k_obs}, n_sim={n_sim}"
        )
    mean = np.asarray(mean, dtype=np.float64).ravel()
    var = np.asarray(var, dtype=np.float64).ravel()
    m = np.clip(mean, 0.0, 1.0)
    sd = np.sqrt(np.maximum(var, 0.0) + sim_design * m * (1.0 - m) / n_sim)
    p = np.clip(mean[:, None] + sd[:, None] * _NODES[None, :], 0.0, 1.0)
    return np.asarray(count_sf(k_obs, n_obs, p, obs_design) @ _WEIGHTS)


def held_out_emulators(
    sims: dict[str, list[dict]],
    names: list[str],
    seed: int,
    restarts: int,
    *,
    inflate: bool = True,
) -> dict[str, Emulator]:
    """Per model, an emulator of the held-out statistics ``names`` on all its simulations.

    Only simulations that ran the held-out stage count (every one does since the closed
    loop is simulated in the waves); a model with fewer than three has none. With
    ``inflate`` and more than one wave, its latent variance is inflated by the factor
    measured out of sample (:func:`~edgecut.calibrate.emulate.holdout_inflation`): an
    emulator of the same statistics on the waves before the last, predicting the last
    wave's simulations (where the posterior is), as history matching corrects its own.
    """
    out: dict[str, Emulator] = {}
    for m, runs in sims.items():
        rows = [r for r in runs if any(n in r["result"]["statistics"] for n in names)]
        if len(rows) < 3:
            continue
        x = np.array([r["meta"]["u"] for r in rows])
        y = np.array([vector(r, names) for r in rows])
        em = Emulator(x, y, names, seed=seed + 500, restarts=restarts)
        wave = np.array([int(r["meta"].get("wave", 1)) for r in rows])
        before = wave < wave.max()
        if inflate and before.sum() >= 3:
            earlier = Emulator(x[before], y[before], names, seed=seed + 500, restarts=restarts)
            em = em.inflated(holdout_inflation(earlier, x[~before], y[~before]))
        out[m] = em
    return out


def tail_probabilities(
    emulators: dict[str, Emulator],
    priors: Priors,
    valid: dict[str, Callable[[np.ndarray], bool]],
    posterior: Any,
    observed: dict[str, float],
    n_obs: int,
    n_sim: int,
    *,
    draws: int,
    seed: int,
    designs: dict[str, dict[str, tuple[float, float]]] | None = None,
) -> dict[str, dict[str, Any]]:
    """Per held-out count statistic, the prior's and the posterior's ``P(X >= observed)``.

    The prior: ``draws`` uniform points of each model's unit cube that make a valid
    scenario, the models at equal prior odds. The posterior: each model's samples and
    weights times its posterior probability. Both through the held-out emulators.
    ``designs`` gives, per model and statistic, its ``(observed, simulated)`` design
    effects in a fruit session (:func:`count_tail`); none given: 1, the binomial.
    """
    designs = designs or {}

    def tail(m: str, name: str, mean: np.ndarray, var: np.ndarray, k_obs: int) -> np.ndarray:
        d_obs, d_sim = designs.get(m, {}).get(name, (1.0, 1.0))
        return count_tail(mean, var, n_obs, k_obs, n_sim, obs_design=d_obs, sim_design=d_sim)

    rng = np.random.default_rng(np.random.SeedSequence([seed, 31]))
    out: dict[str, dict[str, Any]] = {}
    models = [m for m in priors.model_names if m in emulators]
    prior_x: dict[str, np.ndarray] = {}
    for m in models:
        u = rng.random((draws, len(priors.parameters(m))))
        prior_x[m] = u[[valid[m](x) for x in u]]
    for name in emulators[models[0]].names if models else []:
        if name not in observed:
            continue
        k_obs = int(round(observed[name] * n_obs))
        prior_p: list[float] = []
        per_model: dict[str, float] = {}
        for m in models:
            j = emulators[m].names.index(name)
            if len(prior_x[m]) == 0:
                continue
            mean, var = emulators[m].predict(prior_x[m])
            per_model[m] = float(np.mean(tail(m, name, mean[:, j], var[:, j], k_obs)))
            prior_p.append(per_model[m])
        post_p = 0.0
        post_models: dict[str, float] = {}
        for m, samples in posterior.samples.items():
            if m not in emulators:
                continue
            j = emulators[m].names.index(name)
            mean, var = emulators[m].predict(samples)
            sf = tail(m, name, mean[:, j], var[:, j], k_obs)
            post_models[m] = float(np.sum(sf * posterior.weights[m]))
            post_p += posterior.model_probability.get(m, 0.0) * post_models[m]
        out[name] = {
            "observed_count": k_obs,
            "trials": n_obs,
            "prior": float(np.mean(prior_p)) if prior_p else math.nan,
            "prior_by_model": per_model,
            "prior_draws": {m: int(len(prior_x[m])) for m in models},
            "posterior": post_p,
            "posterior_by_model": post_models,
        }
    return out


def predictive_tail(values: Sequence[float], observed: float, n_obs: int) -> dict[str, Any]:
    """How many simulated predictive draws reach the observed count, with a 95 % interval.

    ``values`` are count fractions of ``n_obs`` trials, one per draw; the interval is
    Clopper and Pearson's exact binomial one ("The use of confidence or fiducial limits
    illustrated in the case of the binomial", Biometrika 1934).
    """
    from scipy.stats import beta

    k_obs = int(round(observed * n_obs))
    hits = int(sum(1 for v in values if int(round(v * n_obs)) >= k_obs))
    n = len(values)
    if n == 0:
        return {"draws": 0, "reached": 0, "fraction": math.nan, "interval95": [math.nan] * 2}
    lo = 0.0 if hits == 0 else float(beta.ppf(0.025, hits, n - hits + 1))
    hi = 1.0 if hits == n else float(beta.ppf(0.975, hits + 1, n - hits))
    return {"draws": n, "reached": hits, "fraction": hits / n, "interval95": [lo, hi]}
