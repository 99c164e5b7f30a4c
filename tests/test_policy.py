"""The learned policy: its file, its controller, the paper's law as a policy, to the bit."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from edgecut.config import load_scenario
from edgecut.control import (
    CONTROLLERS,
    OBSERVATION_NAMES,
    LinearPolicy,
    PolicyController,
    RadialSchedule,
    controller_spec,
    load_policy,
    make_controller,
    scenario_radial,
    shipped_policy,
)
from edgecut.control.observation import observation_bounds, observe
from edgecut.exceptions import InvalidValueError, ModelFileError, ShapeError
from edgecut.medium import MediumClassifier, SnapshotDataset
from edgecut.robot import Pose, RobotState
from edgecut.robot.knife import PARING_KNIFE
from edgecut.sim import CuttingEnv
from edgecut.trial import TrialRecord, run_trial

SCENARIO = load_scenario()
N = len(OBSERVATION_NAMES)
BELIEF = OBSERVATION_NAMES.index("belief")


@functools.cache
def _robot() -> CuttingEnv:
    return CuttingEnv(SCENARIO)


@functools.cache
def _dmp() -> Any:
    from edgecut.campaign import TrialSpec
    from edgecut.dmp import CartesianDMP

    return CartesianDMP.from_dict(TrialSpec.from_scenario(SCENARIO).dmp_dict)


@functools.cache
def _classifier_json() -> dict[str, Any]:
    """A classifier on a few open-loop trials run to their end (both labels present)."""
    robot = CuttingEnv(load_scenario(on_failure="continue"))
    records = [run_trial(robot, _dmp(), seed=s) for s in range(6)]
    assert len({r.label for r in records}) == 2
    return MediumClassifier().fit_dataset(SnapshotDataset.from_records(records)).to_dict()


def _bytes(rec: TrialRecord) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(rec):
        value = getattr(rec, f.name)
        if isinstance(value, np.ndarray):
            out[f.name] = (value.dtype.str, value.shape, value.tobytes())
        elif isinstance(value, dict):
            out[f.name] = {k: np.asarray(v).tobytes() for k, v in value.items()}
        else:
            out[f.name] = value
    return out


def _build(name: Any) -> Any:
    return make_controller(
        name,
        _classifier_json(),
        (-np.asarray(scenario_radial(SCENARIO))).tolist(),
        center=list(SCENARIO.fruit.center),
    )


def test_the_papers_law_as_a_policy_gives_paper_radials_trial_to_the_bit(tmp_path: Path) -> None:
    path = LinearPolicy.paper().save(tmp_path / "paper.json")
    spec = dataclasses.replace(controller_spec("ars"), policy=str(path))
    outcomes = set()
    for seed in (1, 3, 5):
        expected = run_trial(
            _robot(), _dmp(), _build("paper-radial"), seed=seed, controller_name="c"
        )
        got = run_trial(_robot(), _dmp(), _build(spec), seed=seed, controller_name="c")
        assert _bytes(got) == _bytes(expected)
        outcomes.add(got.outcome)
    assert len(outcomes) == 2  # both a success and a failure were compared


def test_the_controller_sees_the_gyms_observation() -> None:
    gym = pytest.importorskip("gymnasium")
    del gym
    from edgecut.gym import ScoopEnv

    env = ScoopEnv(SCENARIO, classifier=_classifier_json(), direction="radial")
    seen: list[np.ndarray] = []
    ctl = _build(dataclasses.replace(controller_spec("ars"), policy=_paper_file()))
    assert isinstance(ctl, PolicyController)
    original = ctl.observation

    def spy(*args: Any) -> Any:
        obs, d, b = original(*args)
        seen.append(obs)
        return obs, d, b

    ctl.observation = spy  # type: ignore[method-assign]
    run_trial(env.robot, env.dmp, ctl, seed=3)
    obs, _ = env.reset(seed=3)
    trace, done = [obs], False
    while not done:
        obs, _, done, _, _ = env.step(np.array([2.0 * (obs[BELIEF] - 0.5)]))
        trace.append(obs)
    assert len(seen) == len(trace) - 1  # the env's last observation is at the trial's end
    for a, b in zip(seen, trace, strict=False):
        assert a.tobytes() == b.tobytes()


@functools.cache
def _paper_file() -> str:
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="edgecut-policy-"))
    return str(LinearPolicy.paper().save(folder / "paper.json"))


def test_the_registry_ships_a_valid_ars_policy() -> None:
    spec = CONTROLLERS["ars"]
    assert spec.law == "policy" and spec.direction == "radial" and spec.mode == "paper"
    policy = shipped_policy("ars.json")
    assert policy.direction == "radial"
    assert "learner" in policy.provenance
    ctl = _build("ars")
    assert isinstance(ctl, PolicyController)
    rec = run_trial(_robot(), _dmp(), ctl, seed=2)
    assert np.all(np.isfinite(rec.offset))
    assert float(np.max(np.linalg.norm(rec.offset, axis=1))) <= 0.01 + 1e-12


def test_a_round_trip_keeps_every_key(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    p = LinearPolicy(
        rng.normal(size=N),
        0.3,
        rng.normal(size=N),
        rng.uniform(0.1, 2.0, N),
        squash="tanh",
        gain=0.008,
        provenance={"seed": 3, "note": "x"},
    )
    q = load_policy(p.save(tmp_path / "p.json"))
    assert q.to_dict() == p.to_dict()
    obs = rng.normal(size=N)
    assert q(obs) == p(obs)


def _file(tmp_path: Path, **change: Any) -> Path:
    data = LinearPolicy.paper().to_dict()
    for key, value in change.items():
        if value is _DROP:
            del data[key]
        else:
            data[key] = value
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


_DROP = object()


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"weigths": [0.0] * N}, r"unknown key 'weigths'.*nearest valid keys: weights"),
        ({"bias": _DROP}, r"field 'bias': Field required"),
        ({"bias": "1"}, r"field 'bias': Input should be a valid number"),
        ({"weights": [0.0] * 3}, r"field 'weights': must hold 17 numbers.*got 3"),
        ({"std": [1.0] * 16 + [0.0]}, r"field 'std': must hold numbers in \[1e-12"),
        ({"mean": [0.0] * 16 + [1e9]}, r"field 'mean': must hold numbers within"),
        ({"squash": "relu"}, r"field 'squash'"),
        ({"direction": "up"}, r"field 'direction'"),
        ({"gain": 0.5}, r"field 'gain': must be in \(0, 0.05\] m"),
        ({"format_version": 2}, r"field 'format_version': must be 1"),
        ({"observation": ["belief"]}, r"field 'observation': must be edgecut's observation"),
        ({"format": "edgecut-model"}, r"field 'format'"),
        ({"weights": [True] * N}, r"field 'weights\[0\]'"),
    ],
)
def test_a_bad_key_is_refused_in_one_line_naming_the_file_and_key(
    tmp_path: Path, change: dict[str, Any], match: str
) -> None:
    path = _file(tmp_path, **change)
    with pytest.raises(ModelFileError, match=match) as err:
        load_policy(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_nan_and_non_json_files_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    path.write_text(
        json.dumps(LinearPolicy.paper().to_dict()).replace('"bias": -1.0', '"bias": NaN')
    )
    with pytest.raises(ModelFileError, match=r"nan.json: not JSON \(NaN is not a number"):
        load_policy(path)
    (tmp_path / "junk.json").write_text("[1, 2")
    with pytest.raises(ModelFileError, match=r"junk.json: not JSON"):
        load_policy(tmp_path / "junk.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ModelFileError, match=r"list.json: expected a JSON object.*got list"):
        load_policy(tmp_path / "list.json")
    with pytest.raises(ModelFileError, match=r"missing.json: cannot read it"):
        load_policy(tmp_path / "missing.json")


def test_bad_policies_and_observations_are_refused() -> None:
    with pytest.raises(ShapeError, match=r"weights must have shape \(17,\); got \(3,\)"):
        LinearPolicy(np.zeros(3))
    with pytest.raises(InvalidValueError, match=r"weights must be finite"):
        LinearPolicy(np.full(N, np.nan))
    with pytest.raises(InvalidValueError, match=r"bias must be finite"):
        LinearPolicy(np.zeros(N), math.inf)
    with pytest.raises(InvalidValueError, match=r"policy: field 'squash'"):
        LinearPolicy(np.zeros(N), squash="relu")  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match=r"observation must have shape \(17,\); got \(2,\)"):
        LinearPolicy.paper()(np.zeros(2))
    with pytest.raises(ShapeError, match=r"theta must have shape \(18,\)"):
        LinearPolicy.paper().with_parameters(np.zeros(3))
    with pytest.raises(InvalidValueError, match=r"policy must be a LinearPolicy; got dict"):
        PolicyController({}, None, None, None, np.ones(7))  # type: ignore[arg-type]
    spec = dataclasses.replace(controller_spec("ars"), direction="paper")
    with pytest.raises(InvalidValueError, match=r"corrects along 'paper'.*trained along 'radial'"):
        _build(spec)
    spec = dataclasses.replace(controller_spec("ars"), mode="continuous")
    with pytest.raises(InvalidValueError, match=r"needs policy=FILE and mode='paper'"):
        _build(spec)


finite = st.floats(-1e300, 1e300, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    obs=arrays(np.float64, N, elements=finite),
    weights=arrays(np.float64, N, elements=st.floats(-1e6, 1e6)),
    bias=st.floats(-1e6, 1e6),
    mean=arrays(np.float64, N, elements=st.floats(-1e6, 1e6)),
    std=arrays(np.float64, N, elements=st.floats(1e-12, 1e6)),
    squash=st.sampled_from(["clip", "tanh"]),
)
def test_the_action_is_finite_and_within_one_for_any_finite_observation(
    obs: np.ndarray,
    weights: np.ndarray,
    bias: float,
    mean: np.ndarray,
    std: np.ndarray,
    squash: Any,
) -> None:
    u = LinearPolicy(weights, bias, mean, std, squash=squash)(obs)
    assert math.isfinite(u) and -1.0 <= u <= 1.0


class _Belief:
    def __init__(self, p: float) -> None:
        self.p = p

    def proba_one(self, effort: Any, time_index: Any) -> float:
        return self.p


def _state(effort: np.ndarray, stamp: int = 0) -> RobotState:
    return RobotState(0.1 * stamp, np.zeros(7), np.zeros(7), effort, Pose.identity(), stamp)


def _controller(p: float, force: Any = None) -> PolicyController:
    schedule = RadialSchedule(
        list(SCENARIO.fruit.center), gain=0.01, tool_point=PARING_KNIFE.edge_mid_in_tool
    )
    return PolicyController(
        LinearPolicy.paper(),
        _Belief(p),
        schedule,
        force or (lambda s: np.zeros(3)),
        np.full(7, 30.0),
        max_bad_ticks=2,
    )


def test_no_nan_reaches_a_command() -> None:
    nominal = np.array([0.05, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0])
    ctl = _controller(0.9)
    offset, belief = ctl.correct(3, 0.2, _state(np.ones(7), 1), nominal)
    assert np.all(np.isfinite(offset)) and belief == 0.9
    assert np.linalg.norm(offset) == pytest.approx(0.008)
    broken = _state(np.ones(7), 2)
    object.__setattr__(broken, "effort", np.full(7, np.nan))  # a sensor's NaN, past its check
    held, _ = ctl.correct(4, 0.3, broken, nominal)
    assert held.tobytes() == offset.tobytes() and ctl.abort_reason is None
    short = _state(np.ones(7), 3)
    object.__setattr__(short, "effort", np.ones(6))
    ctl.correct(5, 0.4, short, nominal)
    assert ctl.abort_reason is not None and "2 ticks in a row" in ctl.abort_reason
    assert [e["what"] for e in ctl.events] == ["held_correction", "held_correction", "abort"]
    for bad in (_controller(math.nan), _controller(0.5, lambda s: np.full(3, np.nan))):
        off, _ = bad.correct(3, 0.2, _state(np.ones(7), 1), nominal)
        assert np.all(np.isfinite(off))
    ctl.reset()
    assert ctl.events == [] and ctl.abort_reason is None and not ctl.offset.any()


def test_the_observation_is_clipped_to_its_bounds() -> None:
    low, high = observation_bounds(np.full(7, 10.0))
    obs = observe(
        np.full(7, 100.0), 30, 1.5, np.array([0.02, 0, 0]), 0.01, np.ones(3), 1e4, 2.0, low, high
    )
    assert obs.tolist() == [20.0] * 7 + [23.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 200.0, 1.0]
    obs = observe(np.zeros(7), 0, 0.0, np.zeros(3), 0.01, np.zeros(3), math.nan, 0.5, low, high)
    assert obs[OBSERVATION_NAMES.index("contact")] == 0.0
