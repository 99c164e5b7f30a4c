"""Many trials: per-trial seeds, local or Dask executors, crash-safe resume.

A campaign runs trial ``i = 0 .. n_trials - 1`` of a :class:`TrialSpec` with the seed
:func:`trial_seed(seed, i) <trial_seed>`: a trial depends only on the spec and its index,
never on the number of workers, the executor or the order trials finish in. The same
campaign seed gives the same fruits in an open-loop and a closed-loop campaign.

Each worker process builds its own :class:`~edgecut.sim.CuttingEnv`, DMP and controller
once (a per-process, per-thread cache keyed by :meth:`TrialSpec.key`) and runs the trials
handed to it; only the spec (a few kB) and the trial index travel to it. Finished trials
come back to the calling process, which writes each into the :class:`TrialStore` at once:
killing a campaign loses only the trials still running, and ``resume=True`` runs only the
indices the store lacks.

Executors (:mod:`edgecut.executors`): in-process for ``workers=1``; joblib's ``loky``
process pool for ``workers > 1``; a Dask cluster when ``scheduler`` is given (an address
``"tcp://host:8786"`` or a ``distributed.Client``), which needs ``pip install dask
distributed``. A fault ends a campaign with one error saying how many trials are stored
(:class:`CampaignError` when the executor stops, :class:`~edgecut.store.StoreWriteError`
when the store cannot be written); ``resume=True`` then runs the others.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from edgecut._keeper import Keeper, TrialResult, read_stored
from edgecut._progress import ProgressBar
from edgecut.config import Scenario
from edgecut.dmp import CartesianDMP
from edgecut.exceptions import EdgecutError, InvalidValueError
from edgecut.executors import ExecutorError, open_executor
from edgecut.seeding import fruit_rounds, segment_seed, trial_seed, trial_session
from edgecut.sim import CuttingEnv
from edgecut.store import TrialExistsError, TrialStore
from edgecut.trial import (
    Correction,
    Mode,
    TrialRecord,
    as_remembering,
    begin_segment,
    end_segment,
    run_trial,
)

__all__ = [
    "CampaignError",
    "TrialSpec",
    "fruit_rounds",
    "run_campaign",
    "run_campaign_trial",
    "segment_seed",
    "trial_seed",
    "trial_session",
    "watching",
]


class CampaignError(EdgecutError, RuntimeError):
    """A campaign did not run every trial: some failed, or its executor stopped.

    The message names the failed trials (index, seed and error), or what stopped (the
    Dask scheduler's address) with how many trials are stored and that ``resume=True``
    runs the others.

    Attributes:
        failures: Trial index to the error message of each failed trial.
    """

    def __init__(self, message: str, failures: dict[int, str] | None = None) -> None:
        super().__init__(message)
        self.failures = dict(failures or {})


def _callable_id(fn: Callable[..., Any] | None) -> Any:
    """A process-independent description of a factory (for the spec's key)."""
    if fn is None:
        return None
    if isinstance(fn, functools.partial):
        args = [_callable_id(a) if callable(a) else a for a in fn.args]
        kwargs = {k: _callable_id(v) if callable(v) else v for k, v in sorted(fn.keywords.items())}
        try:
            extra: Any = json.loads(json.dumps({"args": args, "kwargs": kwargs}, sort_keys=True))
        except (TypeError, ValueError):
            import pickle

            extra = hashlib.sha256(pickle.dumps((fn.args, sorted(fn.keywords.items())))).hexdigest()
        return {"partial": _callable_id(fn.func), "bound": extra}
    module = getattr(fn, "__module__", None)
    name = getattr(fn, "__qualname__", None) or type(fn).__qualname__
    return f"{module}.{name}"


@dataclass(frozen=True)
class TrialSpec:
    """Everything a worker needs to run any trial of a campaign; small and picklable.

    Args:
        scenario: The scenario; each worker builds ``CuttingEnv(scenario)``.
        dmp_dict: The nominal DMP, :meth:`edgecut.dmp.CartesianDMP.to_dict`; each worker
            rebuilds it with :meth:`~edgecut.dmp.CartesianDMP.from_dict`.
        controller_factory: ``None`` for open loop, else a picklable callable of no
            arguments (a module-level function, class or ``functools.partial`` of one)
            returning the controller; called once per worker.
        mode: ``"paper"`` or ``"continuous"`` (see :func:`edgecut.trial.run_trial`).
        seed: Campaign seed; ``None`` takes ``scenario.seed``.
        settle: Time (s) the goal is held after the path.
        ik_iterations: IK iterations per tick.
        posture_gain: Null-space posture gain of the IK.
        controller_name: Name recorded in the trials (default: the controller's class).

    Raises:
        InvalidValueError: If a field is out of range, or ``controller_factory`` is not
            callable.
        ModelFileError: If ``dmp_dict`` is not a fitted Cartesian DMP.
    """

    scenario: Scenario
    dmp_dict: dict[str, Any]
    controller_factory: Callable[[], Correction] | None = None
    mode: Mode = "paper"
    seed: int | None = None
    settle: float = 0.2
    ik_iterations: int = 2
    posture_gain: float = 0.0
    controller_name: str | None = None
    _key: str = field(default="", init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, Scenario):
            raise InvalidValueError(
                f"scenario must be an edgecut.config.Scenario; got {type(self.scenario).__name__}"
            )
        if self.mode not in ("paper", "continuous"):
            raise InvalidValueError(f"mode must be 'paper' or 'continuous'; got {self.mode!r}")
        seed = self.seed
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise InvalidValueError(f"seed must be a non-negative int or None; got {seed!r}")
        if self.controller_factory is not None and not callable(self.controller_factory):
            raise InvalidValueError(
                "controller_factory must be a callable returning a controller, or None; got "
                f"{type(self.controller_factory).__name__}"
            )
        if not (isinstance(self.settle, (int, float)) and 0.0 <= self.settle < 3600.0):
            raise InvalidValueError(f"settle must be in [0, 3600) s; got {self.settle!r}")
        if isinstance(self.ik_iterations, bool) or not isinstance(self.ik_iterations, int):
            raise InvalidValueError(f"ik_iterations must be an int; got {self.ik_iterations!r}")
        if self.ik_iterations < 1:
            raise InvalidValueError(f"ik_iterations must be >= 1; got {self.ik_iterations}")
        CartesianDMP.from_dict(self.dmp_dict)  # refuse a bad model here, not in a worker
        object.__setattr__(self, "dmp_dict", json.loads(json.dumps(self.dmp_dict)))
        text = json.dumps(self.description(), sort_keys=True)
        object.__setattr__(self, "_key", hashlib.sha256(text.encode()).hexdigest()[:16])

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario | None = None,
        *,
        controller_factory: Callable[[], Correction] | None = None,
        **kwargs: Any,
    ) -> TrialSpec:
        """The spec of the scenario's nominal DMP, fitted to its scripted demonstration.

        The DMP is a :class:`~edgecut.dmp.CartesianDMP` with the scenario's ``nominal``
        settings, fitted to ``CuttingEnv(scenario).demonstration()``.

        Args:
            scenario: The scenario; ``None`` for the paper's.
            controller_factory: See :class:`TrialSpec`.
            **kwargs: Other :class:`TrialSpec` fields.
        """
        scenario = Scenario.default() if scenario is None else scenario
        demo = CuttingEnv(scenario).demonstration()
        dmp = CartesianDMP(**scenario.nominal.model_dump()).fit(demo.t, demo.poses)
        return cls(scenario, dmp.to_dict(), controller_factory, **kwargs)

    @property
    def campaign_seed(self) -> int:
        """The campaign seed: ``seed``, else the scenario's."""
        return int(self.scenario.seed if self.seed is None else self.seed)

    def description(self) -> dict[str, Any]:
        """JSON-safe description of the campaign (what the store records and checks).

        The DMP enters as the SHA-256 of its JSON, the controller factory by its module
        and qualified name (and the arguments of a ``functools.partial``).
        """
        dmp_text = json.dumps(self.dmp_dict, sort_keys=True, allow_nan=True)
        out: dict[str, Any] = {
            "config_hash": self.scenario.config_hash(),
            "scenario": self.scenario.name,
            "seed": self.campaign_seed,
            "mode": self.mode,
            "dmp_sha256": hashlib.sha256(dmp_text.encode()).hexdigest(),
            "controller_factory": _callable_id(self.controller_factory),
            "controller_name": self.controller_name,
            "settle": float(self.settle),
            "ik_iterations": int(self.ik_iterations),
            "posture_gain": float(self.posture_gain),
            "seed_rule": "SeedSequence([seed, index]).generate_state(1, uint64) >> 1",
        }
        per_fruit = self.scenario.fruit.segments_per_fruit
        if per_fruit != 1:  # a fruit session's (K = 1 describes its campaigns as before)
            out["segments_per_fruit"] = per_fruit
            out["segment_rule"] = (
                "fruit index // K from trial_seed(seed, fruit); segment index % K from the "
                "fruit's seed (segment 0) or trial_seed(fruit_seed, segment)"
            )
        return out

    def key(self) -> str:
        """A 16-hex-digit hash of :meth:`description`: equal for equal campaigns."""
        return self._key


# --------------------------------------------------------------------------------------
# Workers
# --------------------------------------------------------------------------------------


class _Worker:
    """A worker's own simulator, DMP and controller for one spec."""

    def __init__(self, spec: TrialSpec) -> None:
        self.env = CuttingEnv(spec.scenario)
        self.dmp = CartesianDMP.from_dict(spec.dmp_dict)
        factory = spec.controller_factory
        self.controller = None if factory is None else factory()


_LOCAL = threading.local()
TrialWatcher = Callable[["TrialSpec", int, int, TrialRecord, "TrialStore | None"], None]
_WATCHERS: list[TrialWatcher] = []


@contextlib.contextmanager
def watching(watcher: TrialWatcher) -> Iterator[None]:
    """Within the block, ``watcher(spec, index, n_trials, record, store)`` per finished trial.

    Every :func:`run_campaign` in this process calls it for each trial that finishes (not
    those read back on resume, nor failed ones), once the trial is stored: a live view's
    hook. It observes: trials and stores are the same without it.
    """
    _WATCHERS.append(watcher)
    try:
        yield
    finally:
        _WATCHERS.remove(watcher)


def _worker_for(spec: TrialSpec) -> _Worker:
    cache: dict[str, _Worker] | None = getattr(_LOCAL, "workers", None)
    if cache is None:
        cache = _LOCAL.workers = {}
    worker = cache.get(spec.key())
    if worker is None:
        cache.clear()  # one campaign at a time per thread: free the last one's simulator
        worker = cache[spec.key()] = _Worker(spec)
    return worker


def run_campaign_trial(
    spec: TrialSpec, index: int, memory: dict[str, Any] | None = None
) -> TrialRecord:
    """Run trial ``index`` of a campaign, as a worker of :func:`run_campaign` would.

    Args:
        spec: The campaign.
        index: The trial index; its seed is ``trial_seed(spec.campaign_seed, index)``, or
            in a fruit session :func:`trial_session`'s.
        memory: For a controller that remembers the fruit
            (:class:`~edgecut.trial.Remembering`) in a fruit session, the memory the
            fruit's segment before this one left (its record's ``memory``); ``None`` for a
            fruit's first segment, and for every other controller.

    Returns:
        The trial's record, identical to the one a campaign stores.

    Raises:
        InvalidValueError: If ``memory`` is given for a fruit's first segment, or missing
            for a later segment of a remembering controller.
    """
    worker = _worker_for(spec)
    per_fruit = _per_fruit(spec)
    seed, segment = trial_session(spec.campaign_seed, per_fruit, index)
    remembering = as_remembering(worker.controller) if per_fruit > 1 else None
    if remembering is not None:
        assert segment is not None
        begin_segment(remembering, segment[1], memory, index)
    record = run_trial(
        worker.env,
        worker.dmp,
        worker.controller,
        seed=seed,
        mode=spec.mode,
        settle=spec.settle,
        ik_iterations=spec.ik_iterations,
        posture_gain=spec.posture_gain,
        controller_name=spec.controller_name,
        segment=segment,
    )
    if segment is not None:
        record.fruit_index = int(index) // per_fruit
    if remembering is not None:
        end_segment(remembering, record)
    return record


def _per_fruit(spec: TrialSpec) -> int:
    return int(spec.scenario.fruit.segments_per_fruit)


def _run_indexed(spec: TrialSpec, index: int, *memory: dict[str, Any] | None) -> TrialResult:
    try:
        return TrialResult(index, run_campaign_trial(spec, index, *memory), None)
    except EdgecutError as exc:  # a diverged trial must not stop the others
        seed, _ = trial_session(spec.campaign_seed, _per_fruit(spec), index)
        return TrialResult(index, None, f"seed {seed}: {type(exc).__name__}: {exc}")


def _remembers(spec: TrialSpec) -> bool:
    """Whether the campaign's controller carries a memory from segment to segment."""
    if _per_fruit(spec) == 1 or spec.controller_factory is None:
        return False
    return as_remembering(spec.controller_factory()) is not None


# --------------------------------------------------------------------------------------
# The campaign
# --------------------------------------------------------------------------------------


def run_campaign(
    spec: TrialSpec,
    n_trials: int,
    store: TrialStore | str | os.PathLike[str] | None = None,
    workers: int = 1,
    scheduler: Any = None,
    resume: bool = False,
    progress: bool = True,
    *,
    collect: bool = True,
) -> list[TrialRecord]:
    """Run trials ``0 .. n_trials - 1`` of ``spec``, storing each as soon as it finishes.

    Args:
        spec: The campaign.
        n_trials: Number of trials (>= 0).
        store: A :class:`TrialStore` or its directory (opened with the scenario's config
            hash and the spec's :meth:`~TrialSpec.description`); ``None`` keeps the trials
            in memory only.
        workers: Local worker processes (``loky``); 1 runs in this process.
        scheduler: A Dask scheduler address or ``distributed.Client``; overrides
            ``workers`` (the cluster's workers run the trials).
        resume: Run only the indices the store lacks (a store holding some of them is
            refused otherwise).
        progress: Show a rich progress bar (on stderr).
        collect: Return the records; ``False`` returns ``[]`` and leaves them in the store
            only (for campaigns too large for memory).

    Returns:
        The records of trials ``0 .. n_trials - 1`` in index order (those already stored
        are read back).

    Raises:
        InvalidValueError: If ``n_trials`` or ``workers`` is out of range.
        StoreMismatchError: If the store belongs to another scenario or campaign.
        TrialExistsError: If the store holds some of the trials and ``resume`` is false.
        CampaignError: If trials failed (diverged): all others are stored first. Or if
            the Dask scheduler cannot be reached (before the store is opened: nothing is
            created), or the executor stops mid-campaign (the scheduler gone, a local
            worker process killed): the message says how many trials are stored, and
            ``resume=True`` runs the others. A killed Dask worker is no error: the
            scheduler reruns its trials elsewhere.
        StoreWriteError: If a file of the store cannot be written (a full disk): the
            campaign stops there, the file is named, the trials stored before are intact,
            and ``resume=True`` (which first removes temporary files) runs the others.
    """
    if not isinstance(spec, TrialSpec):
        raise InvalidValueError(f"spec must be a TrialSpec; got {type(spec).__name__}")
    for name, value, low in (("n_trials", n_trials, 0), ("workers", workers, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InvalidValueError(f"{name} must be an int >= {low}; got {value!r}")
    n_trials, workers = int(n_trials), int(workers)
    try:  # connect first: a wrong scheduler address leaves no store behind
        executor = open_executor(workers, scheduler)
    except ExecutorError as exc:
        raise CampaignError(f"{exc}; nothing was run or stored") from None
    with executor:
        ts = _open_store(spec, store)
        done = [i for i in ts.indices() if i < n_trials] if ts is not None else []
        if done and not resume:
            assert ts is not None
            shown = ", ".join(map(str, done[:10])) + (", ..." if len(done) > 10 else "")
            raise TrialExistsError(
                f"store {str(ts.root)!r} already holds {len(done)} trial(s) of this campaign "
                f"({shown}); pass resume=True to run only the missing ones, or use a new store"
            )
        done_set = set(done)
        todo = [i for i in range(n_trials) if i not in done_set]
        if ts is not None:
            ts.remove_temporary_files()
        keeper = Keeper(ts, n_trials, len(done), keep=collect or ts is None)
        per_fruit = _per_fruit(spec)
        remembers = _remembers(spec)
        with ProgressBar(progress, n_trials, len(done)) as bar:
            for batch in fruit_rounds(todo, per_fruit) if remembers else [todo]:
                memories = None
                if remembers:  # each segment starts from the memory the one before left
                    memories, batch = keeper.memories(batch, per_fruit)
                with contextlib.closing(
                    executor.run(_run_indexed, spec, batch, memories)
                ) as finished:
                    try:
                        for res in finished:
                            keeper.take(res)
                            bar.advance(res.record)
                            for watcher in tuple(_WATCHERS):
                                if res.record is not None:
                                    watcher(spec, res.index, n_trials, res.record, ts)
                    except ExecutorError as exc:
                        raise CampaignError(keeper.stopped(exc), keeper.failures) from None
        keeper.sync()
    failures = keeper.failures
    if failures:
        lines = "; ".join(f"trial {i} ({msg})" for i, msg in sorted(failures.items()))
        raise CampaignError(
            f"{len(failures)} of {n_trials} trials failed and were not stored: {lines}", failures
        )
    if not collect:
        return []
    results = keeper.results
    return [results[i] if i in results else read_stored(ts, i) for i in range(n_trials)]


def _open_store(
    spec: TrialSpec, store: TrialStore | str | os.PathLike[str] | None
) -> TrialStore | None:
    if store is None or isinstance(store, TrialStore):
        if store is not None:
            store.bind(spec.scenario.config_hash(), spec.description())
        return store
    return TrialStore(
        Path(store), config_hash=spec.scenario.config_hash(), campaign=spec.description()
    )
