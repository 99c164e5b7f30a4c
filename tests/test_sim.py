"""The embedded simulator: fruit geometry, tissue law, and the environment as a Robot."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgecut.config import Scenario, scenario_from_dict
from edgecut.exceptions import (
    EdgecutError,
    InvalidValueError,
    ShapeError,
    SimulationDiverged,
    StateError,
)
from edgecut.robot import PR2_JOINT_NAMES, Robot, RobotState
from edgecut.sim import CuttingEnv, Fruit, FruitSampler, TissueModel
from edgecut.sim.checker import STATE_FIELDS, RobotCheckError, check_robot
from edgecut.sim.fruit import AIR, CLAMP_WIDTH, PEEL, PULP

SCENARIO = Scenario.default()
SAMPLER = FruitSampler.from_scenario(SCENARIO)
NOMINAL = SAMPLER.nominal()
N = len(PR2_JOINT_NAMES)
Z = np.array([0.0, 0.0, 1.0])


def scenario_with(**changes: object) -> Scenario:
    """The paper's scenario with dotted fields replaced, validated."""
    data = SCENARIO.to_dict()
    for dotted, value in changes.items():
        *parents, leaf = dotted.split("__")
        node = data
        for key in parents:
            node = node[key]
        node[leaf] = value
    return scenario_from_dict(data)


def unit_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random unit directions below the cut face (z < 0)."""
    d = rng.standard_normal((n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = -np.abs(d[:, 2])
    return d


# ---------------------------------------------------------------------- fruit
@pytest.mark.parametrize("seed", range(5))
def test_boundary_is_irregular_when_irregularity_positive(seed: int) -> None:
    irregularity = SCENARIO.fruit.boundary_irregularity
    assert irregularity > 0.0, "the paper scenario has an irregular boundary"
    fruit = SAMPLER.sample(np.random.default_rng(seed))
    r = fruit.boundary_radius(unit_directions(np.random.default_rng(100 + seed), 4000))
    # Not a sphere: the radius varies by about the configured RMS amplitude.
    assert r.std() > 0.3 * irregularity
    assert r.std() < 3.0 * irregularity
    assert np.all(r > 0.0) and np.all(r < fruit.radius)


@pytest.mark.parametrize("seed", range(5))
def test_boundary_is_smooth(seed: int) -> None:
    """Along great-circle arcs: slope bounded by Σ a ω, second differences O(δ²)."""
    fruit = SAMPLER.sample(np.random.default_rng(seed))
    omega = 2.0 * np.pi * fruit.wave_freqs
    slope = float(np.abs(fruit.wave_amps) @ omega)
    # The waves' own bound, plus the smooth clamp's: its second derivative is at most
    # 1 / (4 CLAMP_WIDTH) times the squared slope.
    curvature = float(np.abs(fruit.wave_amps) @ (omega**2 + omega)) + slope**2 / (4 * CLAMP_WIDTH)
    rng = np.random.default_rng(seed)
    delta = 1e-3  # rad
    for _ in range(20):
        a, b = unit_directions(rng, 2)
        b = b - (b @ a) * a
        b /= np.linalg.norm(b)
        s = np.arange(0.0, 0.5, delta)
        dirs = np.cos(s)[:, None] * a + np.sin(s)[:, None] * b
        dirs = dirs[dirs[:, 2] < 0.0]
        r = fruit.boundary_radius(dirs)
        assert np.all(np.abs(np.diff(r)) <= slope * delta * (1 + 1e-6) + 1e-15)
        assert np.all(np.abs(np.diff(r, 2)) <= curvature * delta**2 * (1 + 1e-6) + 1e-15)


def test_boundary_is_exactly_a_sphere_without_irregularity() -> None:
    sampler = FruitSampler.from_scenario(scenario_with(fruit__boundary_irregularity=0.0))
    rng = np.random.default_rng(0)
    for fruit in (sampler.sample(rng), sampler.sample(rng), NOMINAL):
        r = fruit.boundary_radius(unit_directions(rng, 500))
        assert np.array_equal(r, np.full(500, fruit.radius - fruit.peel_thickness))


def test_locate_codes_and_depth_sign() -> None:
    fruit = NOMINAL  # a sphere: boundary at R - p
    c, big_r, inner = fruit.center, fruit.radius, fruit.inner_radius
    down = np.array([0.3, -0.2, -0.9])
    down /= np.linalg.norm(down)
    points = np.array(
        [
            c + 0.5 * inner * down,  # deep in the pulp
            c + (inner - 0.001) * down,  # 1 mm inside the boundary
            c + (inner + 0.002) * down,  # 2 mm into the peel
            c + 1.1 * big_r * down,  # outside the skin
            c + np.array([0.01, 0.0, 0.001]),  # above the cut face
        ]
    )
    medium, depth = fruit.locate(points)
    assert medium.tolist() == [PULP, PULP, PEEL, AIR, AIR]
    assert depth[0] == pytest.approx(-0.5 * inner, abs=1e-12)
    assert depth[1] == pytest.approx(-0.001, abs=1e-12)
    assert depth[2] == pytest.approx(0.002, abs=1e-12)
    # One point as a (3,) array works too.
    m1, d1 = fruit.locate(points[2])
    assert m1.tolist() == [PEEL] and d1[0] == pytest.approx(0.002, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 50),
    depth=st.floats(0.001, 0.015),
    inset=st.floats(0.0, 0.005),
)
def test_rim_point_is_inset_inside_the_boundary(seed: int, depth: float, inset: float) -> None:
    fruit = SAMPLER.sample(np.random.default_rng(seed))
    p = fruit.rim_point(depth, inset, 0.08)
    rel = p - fruit.center
    r = float(np.linalg.norm(rel))
    assert rel[2] == pytest.approx(-depth, abs=1e-12)
    # In the segment's mid-plane, on the segment's side of the axis.
    horizontal = rel[:2] / np.linalg.norm(rel[:2])
    assert horizontal @ fruit.radial[:2] == pytest.approx(1.0, abs=1e-12)
    assert r == pytest.approx(fruit.edge_radius(rel, inset, 0.08), abs=1e-9)
    # The straight edge's ends, across the segment: the deeper one is `inset` inside.
    rho = float(np.linalg.norm(rel[:2]))
    half = 0.5 * min(max(2 * rho * np.sin(fruit.half_angle), 0.010), 0.08)
    across = np.cross([0.0, 0.0, 1.0], fruit.radial)
    ends, signed = fruit.locate(np.array([p + half * across, p - half * across]))
    assert float(signed.max()) == pytest.approx(-inset, abs=1e-9)
    if inset > 1e-6:
        assert np.all(ends == PULP)
        assert fruit.locate(p)[0][0] == PULP


# ---------------------------------------------------------------------- tissue
def blade_at(fruit: Fruit, theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Direction d at polar angle θ in the mid-plane and the blade axes e, n, c there.

    The edge lies across the segment (e horizontal), cutting along the scoop (c), so the
    side normal n = e × c is radial.
    """
    u = fruit.radial
    d = math.cos(theta) * u - math.sin(theta) * Z
    e = np.cross(Z, u)
    c = -math.sin(theta) * u - math.cos(theta) * Z
    return d, e, np.cross(e, c), c


def plain_fruit(**medium_changes: float) -> Fruit:
    """The nominal fruit with the same changes made to both media (e.g. no friction)."""
    return dataclasses.replace(
        NOMINAL,
        pulp=dataclasses.replace(NOMINAL.pulp, **medium_changes),
        peel=dataclasses.replace(NOMINAL.peel, **medium_changes),
    )


def model(fruit: Fruit) -> TissueModel:
    t = SCENARIO.tissue
    return TissueModel(
        fruit,
        reference_speed=t.reference_speed,
        n_samples=t.edge_samples,
        blade_length=0.08,
        side_probe=t.side_probe,
    )


THETA = 0.8  # rad below the cut face


def pulp_point(fruit: Fruit) -> np.ndarray:
    d, *_ = blade_at(fruit, THETA)
    return fruit.center + (fruit.inner_radius - 0.004) * d


def peel_point(fruit: Fruit) -> np.ndarray:
    d, *_ = blade_at(fruit, THETA)
    return fruit.center + (fruit.inner_radius + 0.5 * fruit.peel_thickness) * d


def edge_weight(fruit: Fruit, point: np.ndarray, tissue: TissueModel) -> float:
    """L: the length of edge in the segment at ``point``."""
    return min(fruit.edge_length(point), tissue.blade_length)


def test_setup_places_the_whole_edge_in_one_medium() -> None:
    fruit = NOMINAL
    _, e, n, c = blade_at(fruit, THETA)
    s_pulp = model(fruit).step(pulp_point(fruit), np.zeros(3), e, n, c, 1e-3)
    s_peel = model(fruit).step(peel_point(fruit), np.zeros(3), e, n, c, 1e-3)
    assert (s_pulp.medium, s_pulp.peel_fraction) == (PULP, 0.0)
    assert (s_peel.medium, s_peel.peel_fraction) == (PEEL, 1.0)


def test_pulp_force_well_below_peel_force_at_the_same_speed() -> None:
    fruit = NOMINAL
    _, e, n, c = blade_at(fruit, THETA)
    v = 0.01 * c  # pressing at 10 mm/s
    f_pulp = model(fruit).step(pulp_point(fruit), v, e, n, c, 1e-3).force
    f_peel = model(fruit).step(peel_point(fruit), v, e, n, c, 1e-3).force
    assert np.linalg.norm(f_peel) > 0.5
    assert np.linalg.norm(f_pulp) < 0.5 * np.linalg.norm(f_peel)
    # Both resist the motion.
    assert f_pulp @ c < 0.0 and f_peel @ c < 0.0


def test_fracture_only_while_the_edge_advances() -> None:
    fruit = plain_fruit(friction=0.0, viscosity=0.0)
    _, e, n, c = blade_at(fruit, THETA)
    p = pulp_point(fruit)
    tissue = model(fruit)
    length = edge_weight(fruit, p, tissue)
    speed = 0.01
    advancing = model(fruit).step(p, speed * c, e, n, c, 1e-3).force
    expected = -length * fruit.pulp.toughness * math.tanh(speed / tissue.v0) * c
    np.testing.assert_allclose(advancing, expected, rtol=1e-12, atol=1e-15)
    assert np.array_equal(model(fruit).step(p, -speed * c, e, n, c, 1e-3).force, np.zeros(3))
    for v in (speed * e, -speed * e, np.zeros(3)):  # sliding along the edge: v_c ~ 0
        assert np.linalg.norm(model(fruit).step(p, v, e, n, c, 1e-3).force) < 1e-12


@settings(max_examples=50, deadline=None)
@given(v_c=st.floats(1e-4, 0.05), xi=st.floats(0.0, 10.0), sign=st.sampled_from([-1.0, 1.0]))
def test_slicing_is_cheaper_than_pressing(v_c: float, xi: float, sign: float) -> None:
    """F_cut(ξ) = F_cut(0) / (1 + ξ²) at the same pressing speed, ξ = |v_e| / v_c."""
    fruit = plain_fruit(friction=0.0, viscosity=0.0)
    _, e, n, c = blade_at(fruit, THETA)
    p = pulp_point(fruit)
    pressing = model(fruit).step(p, v_c * c, e, n, c, 1e-3).force @ c
    slicing = model(fruit).step(p, v_c * c + sign * xi * v_c * e, e, n, c, 1e-3).force @ c
    assert pressing < 0.0
    assert slicing == pytest.approx(pressing / (1.0 + xi * xi), rel=1e-9)


def lateral_push(fruit: Fruit, point: np.ndarray, offset: float, steps: int = 200) -> tuple:
    """Move the blade sideways (along n) by ``offset`` in ``steps`` steps of 1 ms."""
    _, e, n, c = blade_at(fruit, THETA)
    tissue = model(fruit)
    dt = 1e-3
    v = (offset / (steps * dt)) * n
    sample = None
    for _ in range(steps):
        sample = tissue.step(point, v, e, n, c, dt)
    assert sample is not None
    return sample, tissue, n


def test_sideways_yields_in_pulp_and_holds_in_peel_at_depth() -> None:
    fruit = plain_fruit(friction=0.0, viscosity=0.0)
    p_pulp, p_peel = pulp_point(fruit), peel_point(fruit)
    tissue = model(fruit)
    l_pulp, l_peel = edge_weight(fruit, p_pulp, tissue), edge_weight(fruit, p_peel, tissue)
    # Where each would yield: the pulp at Y / k; the peel at (Y + Y' depth) / k, with
    # depth summed over the K edge samples (each of weight L / K).
    k_samples = SCENARIO.tissue.edge_samples
    e = blade_at(fruit, THETA)[1]
    spread = np.linspace(-0.5, 0.5, k_samples) * l_peel
    _, depth = fruit.locate(p_peel + np.outer(spread, e))
    tear = l_peel / k_samples * fruit.peel.yield_per_depth * float(np.maximum(depth, 0.0).sum())
    y_crush = l_peel * fruit.peel.yield_force + tear  # pressing outward into intact albedo
    y_back = l_peel * fruit.pulp.yield_force + tear  # moving back toward the pulp
    k_peel = l_peel * fruit.peel.stiffness
    y_pulp, k_pulp = l_pulp * fruit.pulp.yield_force, l_pulp * fruit.pulp.stiffness
    # The peel is far stiffer sideways (nearly rigid) and crushes at a far higher force.
    assert k_peel > 10.0 * k_pulp
    assert y_crush > 10.0 * y_pulp
    offset = 2.0 * max(y_pulp / k_pulp, y_crush / k_peel)  # past every yield point

    # n points toward the centre (the pulp): +offset moves the blade inward.
    s_pulp, _, n = lateral_push(fruit, p_pulp, offset)
    assert -(s_pulp.force @ n) == pytest.approx(y_pulp, rel=1e-9)  # yielded: at the yield force
    assert y_pulp < 1.0  # a fraction of a newton
    assert s_pulp.lateral_offset == pytest.approx(y_pulp / k_pulp, rel=1e-9)  # stopped growing

    s_out, _, n = lateral_push(fruit, p_peel, -offset)  # deeper into the peel: crushing it
    assert s_out.force @ n == pytest.approx(y_crush, rel=1e-9)
    s_back, _, n = lateral_push(fruit, p_peel, offset)  # back toward the pulp: tearing out
    assert -(s_back.force @ n) == pytest.approx(y_back, rel=1e-9)
    assert y_back < 0.5 * y_crush
    # The intact albedo crushes only past anything the arm can push (tens of newtons), and
    # under such a push it gives a fraction of a millimetre.
    assert y_crush > 100.0
    assert 50.0 / k_peel < 1e-3


def test_a_flat_pressed_on_the_albedo_from_the_pulp_stays_out_of_it() -> None:
    """The crush strength is the wall a blade pushed sideways toward the peel meets."""
    fruit = plain_fruit(friction=0.0, viscosity=0.0)
    d, *_ = blade_at(fruit, THETA)
    near = fruit.center + (fruit.inner_radius - 0.0008) * d  # 0.8 mm inside the boundary
    tissue = model(fruit)
    length = edge_weight(fruit, near, tissue)
    sample, tissue, n = lateral_push(fruit, near, -0.004)  # 4 mm outward, in 0.2 s
    pushing_back = sample.force @ n  # the albedo pushes the blade back toward the pulp
    assert pushing_back > 20.0 * length * fruit.pulp.yield_force
    assert pushing_back > 50.0  # more than the arm can push: the blade stops at the albedo
    assert pushing_back < length * fruit.peel.yield_force  # elastic: not crushed


def test_peel_holds_more_rigidly_with_depth() -> None:
    """The sideways yield force in the peel grows with the edge's depth in it."""
    fruit = plain_fruit(friction=0.0, viscosity=0.0)
    d, *_ = blade_at(fruit, THETA)
    forces = []
    for depth in (0.2, 0.5, 0.8):
        p = fruit.center + (fruit.inner_radius + depth * fruit.peel_thickness) * d
        sample, _, n = lateral_push(fruit, p, 0.02)  # far past any yield point
        forces.append(-(sample.force @ n))
    assert forces[0] < forces[1] < forces[2]


def test_the_peel_grips_a_deeper_blade_harder() -> None:
    """Friction on the flats grows with the edge's depth in the peel (clamping per depth)."""
    base = plain_fruit(viscosity=0.0, toughness=0.0, clamping_per_depth=0.0)
    gripping = dataclasses.replace(
        base, peel=dataclasses.replace(base.peel, clamping_per_depth=3.0e5)
    )
    d, e, n, c = blade_at(base, THETA)
    v = 0.01 * c
    extra = []
    for depth in (0.2, 0.5, 0.8):
        p = base.center + (base.inner_radius + depth * base.peel_thickness) * d
        tissue = model(base)
        length = edge_weight(base, p, tissue)
        k_samples = SCENARIO.tissue.edge_samples
        spread = np.linspace(-0.5, 0.5, k_samples) * length
        _, depths = base.locate(p + np.outer(spread, e))
        plain = -(tissue.step(p, v, e, n, c, 1e-3).force @ c)
        gripped = -(model(gripping).step(p, v, e, n, c, 1e-3).force @ c)
        expected = (
            (length / k_samples * base.peel.friction * 3.0e5 * float(np.maximum(depths, 0).sum()))
            * 0.01
            / math.sqrt(0.01**2 + tissue.v0**2)
        )
        assert gripped - plain == pytest.approx(expected, rel=1e-9)
        extra.append(gripped - plain)
    assert extra[0] < extra[1] < extra[2]


@settings(max_examples=30, deadline=None)
@given(v=st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3))
def test_zero_force_in_air(v: list[float]) -> None:
    fruit = NOMINAL
    _, e, n, c = blade_at(fruit, THETA)
    for point in (
        fruit.center + np.array([0.0, 0.0, 0.01]),  # above the cut face
        fruit.center + 1.3 * fruit.radius * blade_at(fruit, THETA)[0],  # outside the skin
    ):
        sample = model(fruit).step(point, np.array(v), e, n, c, 1e-3)
        assert np.array_equal(sample.force, np.zeros(3))
        assert sample.medium == AIR


def lipschitz_bound(fruit: Fruit, point: np.ndarray, dt: float) -> float:
    """A bound on |dF/dv| at a point whose edge is all in one medium (see tissue's docstring)."""
    tissue = model(fruit)
    medium, _ = fruit.locate(point)
    props = fruit.pulp if medium[0] == PULP else fruit.peel
    length = edge_weight(fruit, point, tissue)
    g = length * props.toughness
    # The clamping grows with depth in the peel, at most the peel's full (irregular) thickness.
    clamping = props.clamping + props.clamping_per_depth * 2.0 * fruit.peel_thickness
    muq = length * props.friction * clamping
    return (2.0 * g + muq) / tissue.v0 + length * props.viscosity + length * props.stiffness * dt


@settings(max_examples=60, deadline=None)
@given(
    v=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    dv=st.lists(st.floats(-1e-4, 1e-4), min_size=3, max_size=3),
    in_peel=st.booleans(),
)
def test_force_is_continuous_in_velocity(v: list[float], dv: list[float], in_peel: bool) -> None:
    fruit = NOMINAL
    _, e, n, c = blade_at(fruit, THETA)
    point = peel_point(fruit) if in_peel else pulp_point(fruit)
    dt = 1e-3
    v1 = np.array(v)
    v2 = v1 + np.array(dv)
    f1 = model(fruit).step(point, v1, e, n, c, dt).force
    f2 = model(fruit).step(point, v2, e, n, c, dt).force
    bound = lipschitz_bound(fruit, point, dt)
    assert np.linalg.norm(f2 - f1) <= bound * np.linalg.norm(v2 - v1) * (1 + 1e-6) + 1e-12


def test_force_is_continuous_as_the_edge_stops() -> None:
    fruit = NOMINAL
    _, e, n, c = blade_at(fruit, THETA)
    p = pulp_point(fruit)
    for eps in (1e-6, 1e-8):
        for slide in (0.0, 0.01):
            ahead = model(fruit).step(p, eps * c + slide * e, e, n, c, 1e-3).force
            back = model(fruit).step(p, -eps * c + slide * e, e, n, c, 1e-3).force
            assert np.linalg.norm(ahead - back) <= lipschitz_bound(fruit, p, 1e-3) * 2 * eps


# ---------------------------------------------------------------------- environment
@pytest.fixture(scope="module")
def env() -> CuttingEnv:
    return CuttingEnv()


def short_run(env: CuttingEnv, seed: int, n_steps: int = 15) -> dict[str, np.ndarray]:
    """Reset, then step toward a small joint ramp; every state's arrays stacked."""
    state = env.reset(seed=seed)
    q0 = np.array(state.q)
    states = [state]
    for k in range(1, n_steps + 1):
        target = q0 + 0.004 * k / n_steps * np.where(np.arange(N) % 2 == 0, 1.0, -1.0)
        states.append(env.step(target))
    return {
        "t": np.array([s.t for s in states]),
        "q": np.array([s.q for s in states]),
        "dq": np.array([s.dq for s in states]),
        "effort": np.array([s.effort for s in states]),
        "tool": np.array([s.tool_pose.as_array() for s in states]),
        "stamp": np.array([s.stamp for s in states]),
    }


def test_same_seed_gives_bit_identical_trajectories(env: CuttingEnv) -> None:
    a = short_run(env, seed=7)
    short_run(env, seed=8)  # an episode in between must not leak into the next
    b = short_run(env, seed=7)
    c = short_run(CuttingEnv(), seed=7)  # nor does the instance matter
    for key in a:
        assert np.array_equal(a[key], b[key]), key
        assert np.array_equal(a[key], c[key]), key


def test_different_seeds_give_different_trials(env: CuttingEnv) -> None:
    a = short_run(env, seed=1)
    fruit_a = env.fruit
    b = short_run(env, seed=2)
    assert fruit_a is not None and env.fruit is not None
    assert fruit_a.radius != env.fruit.radius
    assert not np.array_equal(a["q"], b["q"])
    assert not np.array_equal(a["effort"], b["effort"])


def test_state_shapes_time_and_stamps(env: CuttingEnv) -> None:
    run = short_run(env, seed=3, n_steps=5)
    assert run["q"].shape == run["dq"].shape == run["effort"].shape == (6, N)
    assert run["tool"].shape == (6, 7)
    assert run["stamp"].tolist() == list(range(6))
    np.testing.assert_allclose(np.diff(run["t"]), env.control_dt, rtol=1e-9)
    assert isinstance(env, Robot)


def test_q_target_of_wrong_shape_or_not_finite_is_refused(env: CuttingEnv) -> None:
    state = env.reset(seed=0)
    with pytest.raises(ShapeError, match=r"q_target must have shape \(7,\).*got shape \(6,\)"):
        env.step(np.zeros(6))
    with pytest.raises(ShapeError, match="q_target"):
        env.step(np.zeros((7, 1)))
    bad = np.array(state.q)
    bad[2] = np.nan
    with pytest.raises(InvalidValueError, match="q_target must be finite"):
        env.step(bad)
    bad[2] = np.inf
    with pytest.raises(InvalidValueError, match="q_target"):
        env.step(bad)
    with pytest.raises(InvalidValueError, match="q_target"):
        env.step(["a"] * 7)
    # Nothing was sent: the next valid step is the first.
    assert env.step(state.q).stamp == 1


def test_target_beyond_limits_is_clipped_and_counted(env: CuttingEnv) -> None:
    state = env.reset(seed=0)
    upper = np.asarray(env.arm.upper)
    joint = PR2_JOINT_NAMES.index("r_shoulder_lift_joint")
    target = np.array(state.q)
    target[joint] = upper[joint] + 1.0
    env.step(target)
    assert env.clipped_targets == 1
    for _ in range(4):
        state = env.step(target)
    assert env.clipped_targets == 5
    assert state.q[joint] <= upper[joint] + 1e-3
    env.step(state.q)
    assert env.clipped_targets == 5  # a target inside the limits is not counted
    env.reset(seed=0)
    assert env.clipped_targets == 0


def test_step_before_reset_raises_state_error() -> None:
    fresh = CuttingEnv()
    with pytest.raises(StateError, match=r"before reset\(\)"):
        fresh.step(np.zeros(N))
    with pytest.raises(StateError, match="reset"):
        fresh.finish(fresh.arm.fk(np.zeros(N)))


def test_reset_refuses_a_bad_seed(env: CuttingEnv) -> None:
    for seed in (-1, 1.5, True, "0"):
        with pytest.raises(InvalidValueError, match="seed must be a non-negative int"):
            env.reset(seed=seed)  # type: ignore[arg-type]


def test_robot_state_carries_no_ground_truth(env: CuttingEnv) -> None:
    assert tuple(f.name for f in dataclasses.fields(RobotState)) == STATE_FIELDS
    state = env.reset(seed=0)
    assert type(state) is RobotState
    assert set(vars(state)) == set(STATE_FIELDS)


def outcome_thresholds_at(end: str) -> Scenario:
    """The paper's scenario with every outcome threshold fixed at its ``low`` or ``high``."""
    data = SCENARIO.to_dict()
    for value in data["outcome"].values():
        if isinstance(value, dict) and {"mean", "low", "high"} <= set(value):
            value["mean"] = value[end]
            value["std"] = 0.0
    return scenario_from_dict(data)


def test_states_do_not_depend_on_ground_truth_only_parameters() -> None:
    """Fruits with other hold depths and tear margins give bit-identical states."""
    env_low, env_high = (
        CuttingEnv(outcome_thresholds_at("low")),
        CuttingEnv(outcome_thresholds_at("high")),
    )
    a, b = short_run(env_low, seed=4), short_run(env_high, seed=4)
    assert env_low.fruit is not None and env_high.fruit is not None
    assert env_low.fruit.hold_depth < env_high.fruit.hold_depth
    assert env_low.fruit.tear_margin < env_high.fruit.tear_margin
    assert env_low.fruit.radius == env_high.fruit.radius
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_outcome_thresholds_act_on_ground_truth_only(env: CuttingEnv) -> None:
    """A fruit torn at any pulp margin fails at once; the states stay the same."""
    a = short_run(env, seed=5, n_steps=3)
    assert env.outcome is None
    state = env.reset(seed=5)
    assert env.fruit is not None
    env.fruit = dataclasses.replace(env.fruit, tear_margin=0.0)
    q0 = np.array(state.q)
    states = [state]
    for k in range(1, 4):
        states.append(env.step(q0 + 0.004 * k / 3 * np.where(np.arange(N) % 2 == 0, 1.0, -1.0)))
    assert env.outcome is not None and env.outcome.kind == "segment_torn"
    assert "inside the pulp" in env.outcome.reason
    assert np.array_equal(np.array([s.q for s in states]), a["q"][:4])
    assert np.array_equal(np.array([s.effort for s in states]), a["effort"][:4])


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # NaN state
def test_diverging_physics_raises_naming_the_seed(env: CuttingEnv) -> None:
    """The env's own check: with MuJoCo's auto-reset off, NaN reaches the joint state."""
    state = env.reset(seed=5)
    env.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    try:
        env.data.qvel[0] = np.nan
        with pytest.raises(SimulationDiverged, match="trial seed 5"):
            env.step(state.q)
    finally:
        env.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # NaN state
def test_diverging_physics_raises_with_default_options() -> None:
    fresh = CuttingEnv()
    state = fresh.reset(seed=5)
    fresh.data.qvel[0] = np.nan
    with pytest.raises(SimulationDiverged, match="trial seed 5"):
        fresh.step(state.q)


# ---------------------------------------------------------------------- checker
def test_check_robot_passes_on_the_env(env: CuttingEnv) -> None:
    check_robot(env, seed=0, n_steps=10)


class _Wrapper:
    """A Robot that delegates to a CuttingEnv; subclasses break one promise each."""

    def __init__(self, inner: CuttingEnv) -> None:
        self.inner = inner
        self.arm = inner.arm
        self.control_dt = inner.control_dt

    def reset(self, *, seed: int | None = None) -> RobotState:
        return self.inner.reset(seed=seed)

    def step(self, q_target: object) -> RobotState:
        return self.inner.step(q_target)  # type: ignore[arg-type]


class _Unseeded(_Wrapper):
    def __init__(self, inner: CuttingEnv) -> None:
        super().__init__(inner)
        self.rng = np.random.default_rng()

    def step(self, q_target: object) -> RobotState:
        s = super().step(q_target)
        return dataclasses.replace(s, effort=s.effort + 1e-3 * self.rng.standard_normal(N))


@dataclasses.dataclass(frozen=True, eq=False)
class _LeakyState(RobotState):
    medium: str = "pulp"


class _Leaky(_Wrapper):
    def step(self, q_target: object) -> RobotState:
        s = super().step(q_target)
        fields = {f: getattr(s, f) for f in STATE_FIELDS}
        return _LeakyState(**fields, medium=self.inner.truth.medium)  # type: ignore[union-attr]


class _StaleStamp(_Wrapper):
    def step(self, q_target: object) -> RobotState:
        return dataclasses.replace(super().step(q_target), stamp=0)


class _Lenient(_Wrapper):
    def step(self, q_target: object) -> RobotState:
        target = np.asarray(q_target, dtype=np.float64)[:N]
        return super().step(np.nan_to_num(target))


class _WrongPose(_Wrapper):
    def step(self, q_target: object) -> RobotState:
        s = super().step(q_target)
        moved = type(s.tool_pose)(s.tool_pose.position + 0.01, s.tool_pose.quaternion)
        return dataclasses.replace(s, tool_pose=moved)


@pytest.mark.parametrize(
    ("wrapper", "message"),
    [
        (_Unseeded, "bit-identical"),
        (_Leaky, "ground truth|fields"),
        (_StaleStamp, "stamp"),
        (_Lenient, "accepted a q_target"),
        (_WrongPose, "arm.fk"),
    ],
)
def test_check_robot_catches_broken_robots(
    env: CuttingEnv, wrapper: type[_Wrapper], message: str
) -> None:
    with pytest.raises(RobotCheckError, match=message):
        check_robot(wrapper(env), seed=0, n_steps=5)


def test_check_robot_refuses_what_is_not_a_robot() -> None:
    with pytest.raises(RobotCheckError, match=r"not a Robot: it lacks \['arm', 'control_dt'"):
        check_robot(object())
    with pytest.raises(ValueError, match="n_steps must be an int >= 2"):
        check_robot(object(), n_steps=1)
    assert issubclass(RobotCheckError, EdgecutError) and issubclass(RobotCheckError, AssertionError)


def test_peel_deflects_an_advancing_edge_toward_the_pulp() -> None:
    fruit = NOMINAL
    _, e, n, c = blade_at(fruit, THETA)
    p = peel_point(fruit)
    v = 0.01 * c
    t = SCENARIO.tissue
    kw = dict(reference_speed=t.reference_speed, n_samples=t.edge_samples, blade_length=0.08)
    plain = TissueModel(fruit, **kw).step(p, v, e, n, c, 1e-3)
    bent = TissueModel(fruit, deflection=4.0, **kw).step(p, v, e, n, c, 1e-3)
    extra = bent.force - plain.force
    inward = (fruit.center - p) / np.linalg.norm(fruit.center - p)
    assert plain.peel_fraction == 1.0
    # Along the side normal only, toward the centre, kappa * G_peel * L * tanh(v / v0).
    np.testing.assert_allclose(np.cross(extra, n), 0.0, atol=1e-12)
    assert extra @ inward > 0.0
    length = edge_weight(fruit, p, TissueModel(fruit, **kw))
    expected = 4.0 * fruit.peel.toughness * length * math.tanh(0.01 / t.reference_speed)
    np.testing.assert_allclose(abs(extra @ n), expected * abs(n @ inward), rtol=1e-9)
    # Nothing in the pulp, nothing while the edge does not advance.
    q = pulp_point(fruit)
    np.testing.assert_array_equal(
        TissueModel(fruit, deflection=4.0, **kw).step(q, v, e, n, c, 1e-3).force,
        TissueModel(fruit, **kw).step(q, v, e, n, c, 1e-3).force,
    )
    np.testing.assert_array_equal(
        TissueModel(fruit, deflection=4.0, **kw).step(p, -v, e, n, c, 1e-3).force,
        TissueModel(fruit, **kw).step(p, -v, e, n, c, 1e-3).force,
    )
