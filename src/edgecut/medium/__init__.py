"""Medium classification: Pr(peel) from the arm's joint efforts (the paper's sections V, VI).

- :class:`SnapshotDataset`: effort snapshots of many trials (24 x 7 each), their labels
  and, from the simulator, the per-snapshot ground truth.
- Feature maps (:func:`make_feature_map`, :data:`FEATURE_MAPS`): ``"paper"`` (7 efforts
  and the time index), ``"residual"`` (residuals against the expected trace of a
  successful trial), ``"window"`` (the last few snapshots).
- :class:`MediumClassifier`: scikit-learn estimator, ``StandardScaler`` +
  ``LogisticRegression(C=1/lambda)``; :meth:`~MediumClassifier.proba_one` is the
  control-loop path; JSON save/load.
- Belief filters (:func:`make_filter`): :class:`HMMFilter`, :class:`LogOddsFilter`,
  :class:`PassThroughFilter`; :class:`OnlineMedium` ties classifier, window and filter.
- Evaluation: :func:`paper_protocol` (Table I), :func:`evaluate`, :func:`select_C`,
  :func:`detection_latency`.

In the control loop::

    online = classifier.online(HMMFilter(0.05, prior=classifier.peel_prior_))  # or None
    online.reset()                     # at the start of each trial
    p = online.update(state.effort, time_index)   # Pr(peel) for the correction
"""

from __future__ import annotations

from edgecut.medium.classifier import MediumClassifier, OnlineMedium
from edgecut.medium.dataset import N_SNAPSHOTS, XY, SnapshotDataset, SummaryStatistics
from edgecut.medium.evaluation import (
    CSelection,
    Evaluation,
    Fold,
    ProtocolResult,
    evaluate,
    grouped_kfold,
    paper_protocol,
    select_C,
    trial_beliefs,
)
from edgecut.medium.features import (
    FEATURE_MAPS,
    MEDIUM_NAMES,
    FeatureMap,
    PaperFeatures,
    ResidualFeatures,
    WindowFeatures,
    make_feature_map,
)
from edgecut.medium.filters import (
    FILTERS,
    BeliefFilter,
    HMMFilter,
    LogOddsFilter,
    PassThroughFilter,
    make_filter,
)
from edgecut.medium.io import FORMAT, FORMAT_VERSION
from edgecut.medium.metrics import (
    Confusion,
    DetectionLatency,
    Metrics,
    Reliability,
    compute_metrics,
    detection_latency,
    reliability,
    table_markdown,
)
from edgecut.medium.rows import LABELS, window_rows

__all__ = [
    "FEATURE_MAPS",
    "FILTERS",
    "FORMAT",
    "FORMAT_VERSION",
    "LABELS",
    "MEDIUM_NAMES",
    "N_SNAPSHOTS",
    "XY",
    "BeliefFilter",
    "CSelection",
    "Confusion",
    "DetectionLatency",
    "Evaluation",
    "FeatureMap",
    "Fold",
    "HMMFilter",
    "LogOddsFilter",
    "MediumClassifier",
    "Metrics",
    "OnlineMedium",
    "PaperFeatures",
    "PassThroughFilter",
    "ProtocolResult",
    "Reliability",
    "ResidualFeatures",
    "SnapshotDataset",
    "SummaryStatistics",
    "WindowFeatures",
    "compute_metrics",
    "detection_latency",
    "evaluate",
    "grouped_kfold",
    "make_feature_map",
    "make_filter",
    "paper_protocol",
    "reliability",
    "select_C",
    "table_markdown",
    "trial_beliefs",
    "window_rows",
]
