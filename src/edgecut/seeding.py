"""Seeds of trials: per-trial seeds, a fruit session's fruit and segments, and their order.

Every trial of a campaign depends only on the campaign seed and its index
(:func:`trial_seed`), never on the number of workers or the order trials finish in. In a
fruit session (``[fruit] segments_per_fruit`` K > 1) the index names a fruit and one of
its segments (:func:`trial_session`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from edgecut.exceptions import InvalidValueError

__all__ = ["fruit_rounds", "segment_seed", "trial_seed", "trial_session"]


def trial_seed(campaign_seed: int, index: int) -> int:
    """The seed of trial ``index`` of a campaign.

    ``np.random.SeedSequence([campaign_seed, index]).generate_state(1, np.uint64)``
    shifted right by one bit: a non-negative 63-bit int (it fits Parquet's int64), well
    mixed, so neighbouring indices or campaign seeds give unrelated trials.

    Args:
        campaign_seed: The campaign seed (>= 0).
        index: The trial index (>= 0).

    Returns:
        The trial seed, in ``[0, 2**63)``.
    """
    for name, value in (("campaign_seed", campaign_seed), ("index", index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise InvalidValueError(f"{name} must be a non-negative int; got {value!r}")
    state = np.random.SeedSequence([int(campaign_seed), int(index)]).generate_state(1, np.uint64)
    return int(state[0]) >> 1


def segment_seed(fruit_seed: int, segment: int) -> int:
    """The seed of segment ``segment``'s own draws in a fruit session.

    The fruit's own seed for segment 0 (so a session's first segment is the trial a fresh
    fruit of that seed gives, to the bit), ``trial_seed(fruit_seed, segment)`` after it.

    Args:
        fruit_seed: The fruit's seed (>= 0).
        segment: The segment's index within its fruit (>= 0).
    """
    seed = trial_seed(fruit_seed, segment)  # checks both
    return int(fruit_seed) if segment == 0 else seed


def trial_session(
    campaign_seed: int, per_fruit: int, index: int
) -> tuple[int, tuple[int, int] | None]:
    """The seed of trial ``index`` and, in a fruit session, its ``(fruit_seed, segment)``.

    With ``per_fruit`` (``[fruit] segments_per_fruit``) K = 1,
    ``(trial_seed(campaign_seed, index), None)``. With K > 1, trial ``index`` is segment
    ``k = index % K`` of fruit ``f = index // K``: the fruit is drawn from
    ``trial_seed(campaign_seed, f)`` (the fruit a K = 1 campaign draws for its trial ``f``)
    and the segment's own draws from :func:`segment_seed`.
    """
    if per_fruit == 1:
        return trial_seed(campaign_seed, index), None
    fruit, k = divmod(int(index), int(per_fruit))
    fruit_seed = trial_seed(campaign_seed, fruit)
    return segment_seed(fruit_seed, k), (fruit_seed, k)


def fruit_rounds(todo: Sequence[int], per_fruit: int) -> list[list[int]]:
    """The order a remembering controller's trials run in: rounds of one segment per fruit.

    Round ``r`` holds, for every fruit with ``r + 1`` or more segments left in ``todo``,
    its ``r``-th: a segment runs only after the fruit's segment before it (whose memory it
    starts from) has finished, and the fruits run side by side. The result depends on
    ``todo`` alone, never on the number of workers.

    Args:
        todo: The trial indices still to run (trial ``i`` is segment ``i % per_fruit`` of
            fruit ``i // per_fruit``).
        per_fruit: Segments per fruit (>= 1).
    """
    by_fruit: dict[int, list[int]] = {}
    for i in sorted(int(i) for i in todo):
        by_fruit.setdefault(i // per_fruit, []).append(i)
    depth = max((len(v) for v in by_fruit.values()), default=0)
    return [[v[r] for v in by_fruit.values() if len(v) > r] for r in range(depth)]
