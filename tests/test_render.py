"""Offscreen pictures: fruit meshes, the visual world, a still and a GIF of a short trial."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest

from edgecut.dmp import CartesianDMP
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.robot import PR2_JOINT_NAMES
from edgecut.sim import CuttingEnv, Fruit
from edgecut.sim.render import FruitRenderer, RenderingUnavailable, render_still, render_trial
from edgecut.sim.visual import CAMERA_NAME, build_visual_spec, fruit_meshes
from edgecut.trial import TrialRecord, run_trial

Image = pytest.importorskip("PIL.Image", reason="writing images needs Pillow")


@pytest.fixture(scope="module")
def env() -> CuttingEnv:
    return CuttingEnv()


@pytest.fixture(scope="module")
def start(env: CuttingEnv) -> tuple[Fruit, np.ndarray]:
    state = env.reset(seed=0)
    assert env.fruit is not None
    return env.fruit, np.array(state.q)


@pytest.fixture(scope="module")
def egl(start: tuple[Fruit, np.ndarray]) -> Iterator[None]:
    """MUJOCO_GL=egl for this module; skip it when no EGL context can be made."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MUJOCO_GL", "egl")
        try:
            FruitRenderer(start[0], width=32, height=32).close()
        except RenderingUnavailable as exc:
            pytest.skip(f"EGL offscreen rendering is unavailable here: {exc}")
        yield


def reddish(image: np.ndarray) -> float:
    """Fraction of pixels in the pulp's and the segment's red (not the board's brown)."""
    rgb = image.astype(np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return float(np.mean((r > 90) & (r > 1.6 * g) & (r > 1.4 * b)))


def check_picture(image: np.ndarray, shape: tuple[int, int]) -> None:
    assert image.shape == (*shape, 3) and image.dtype == np.uint8
    assert image.std() > 20.0, "the picture is blank"
    assert reddish(image) > 0.02, "the fruit's pulp does not show"


# ---------------------------------------------------------------------- geometry
def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


@pytest.mark.parametrize("cutaway", [True, False])
def test_fruit_meshes_follow_the_fruit(start: tuple[Fruit, np.ndarray], cutaway: bool) -> None:
    fruit = start[0]
    meshes = {m.name: m for m in fruit_meshes(fruit, cutaway=cutaway)}
    expected = {"peel_outer", "boundary", "top_pulp", "top_segment", "top_peel"}
    if cutaway:
        expected |= {"section_pulp", "section_segment", "section_peel"}
    assert set(meshes) == expected
    for m in meshes.values():
        assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)
        assert np.all(m.vertices[:, 2] <= fruit.center[2] + 1e-12)  # cut face up
        assert np.all(np.linalg.norm(face_normals(m.vertices, m.faces), axis=1) > 0.0)
    rel = meshes["peel_outer"].vertices - fruit.center
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), fruit.radius, rtol=1e-12)
    # The boundary mesh is the irregular surface r_b(d), not a sphere.
    rel = meshes["boundary"].vertices - fruit.center
    r = np.linalg.norm(rel, axis=1)
    np.testing.assert_allclose(r, fruit.boundary_radius(rel / r[:, None]), rtol=1e-12)
    assert r.std() > 1e-4
    # Outward faces on the domes, up on the cut face.
    for name in ("peel_outer", "boundary"):
        m = meshes[name]
        centroid = m.vertices[m.faces].mean(axis=1) - fruit.center
        assert np.all(np.sum(face_normals(m.vertices, m.faces) * centroid, axis=1) > 0.0)
    for name in ("top_pulp", "top_segment", "top_peel"):
        m = meshes[name]
        assert np.all(face_normals(m.vertices, m.faces)[:, 2] > 0.0)


def test_the_section_faces_the_camera_and_shows_the_boundary(
    start: tuple[Fruit, np.ndarray],
) -> None:
    fruit = start[0]
    meshes = {m.name: m for m in fruit_meshes(fruit, cutaway=True)}
    v = np.cross([0.0, 0.0, 1.0], fruit.radial)  # the mid-plane's normal, toward the camera
    for name in ("section_pulp", "section_segment", "section_peel"):
        m = meshes[name]
        np.testing.assert_allclose((m.vertices - fruit.center) @ v, 0.0, atol=1e-12)
        assert np.all(face_normals(m.vertices, m.faces) @ v > 0.0)
    # The segment's section lies on the segment's side of the axis.
    seg = meshes["section_segment"].vertices - fruit.center
    assert np.all(seg @ fruit.radial >= -1e-12)
    # The pulp section's rim is the boundary curve.
    rim = meshes["section_pulp"].vertices[1:] - fruit.center
    r = np.linalg.norm(rim, axis=1)
    np.testing.assert_allclose(r, fruit.boundary_radius(rim / r[:, None]), rtol=1e-12)


def test_fruit_meshes_refuse_a_coarse_grid(start: tuple[Fruit, np.ndarray]) -> None:
    with pytest.raises(InvalidValueError, match="n_theta must be >= 2"):
        fruit_meshes(start[0], n_theta=1)


def test_visual_world_has_the_physics_kinematics(
    env: CuttingEnv, start: tuple[Fruit, np.ndarray]
) -> None:
    fruit, q = start
    model = build_visual_spec(fruit, env.knife).compile()
    assert model.camera(CAMERA_NAME).id >= 0
    assert model.geom("blade").id >= 0 and model.geom("fruit_boundary").id >= 0
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    data = mujoco.MjData(model)
    for name, value in zip(PR2_JOINT_NAMES, q, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
    mujoco.mj_forward(model, data)
    tool = env.arm.fk(q)
    np.testing.assert_allclose(data.site("r_gripper_tool_frame").xpos, tool.position, atol=1e-12)


# ---------------------------------------------------------------------- pictures
@pytest.mark.usefixtures("egl")
def test_still_is_not_blank_and_shows_the_fruit(
    tmp_path: Path, start: tuple[Fruit, np.ndarray]
) -> None:
    fruit, q = start
    path = render_still(fruit, q, tmp_path / "pics" / "still.png", width=200, height=150)
    assert path == tmp_path / "pics" / "still.png" and path.is_file()
    image = np.asarray(Image.open(path).convert("RGB"))
    check_picture(image, (150, 200))
    whole = np.asarray(
        Image.open(
            render_still(fruit, q, tmp_path / "whole.png", width=200, height=150, cutaway=False)
        ).convert("RGB")
    )
    check_picture(whole, (150, 200))
    assert not np.array_equal(image, whole)


@pytest.mark.usefixtures("egl")
def test_the_knife_moves_in_the_picture(start: tuple[Fruit, np.ndarray]) -> None:
    fruit, q = start
    with FruitRenderer(fruit, width=160, height=120) as renderer:
        a = renderer.render(q)
        again = renderer.render(q)
        moved = q.copy()
        moved[PR2_JOINT_NAMES.index("r_wrist_flex_joint")] += 0.15
        b = renderer.render(moved)
    assert np.array_equal(a, again)
    assert np.mean(np.any(a != b, axis=2)) > 0.002


@pytest.fixture(scope="module")
def short_trial(env: CuttingEnv) -> tuple[Fruit, TrialRecord]:
    demo = env.demonstration()
    k = int(round(0.6 * len(demo.t) / demo.t[-1]))  # the first 0.6 s
    dmp = CartesianDMP(n_basis=30, scaling="robust").fit(demo.t[:k], demo.poses[:k])
    record = run_trial(env, dmp, seed=1, settle=0.05)
    assert env.fruit is not None
    return env.fruit, record


@pytest.mark.usefixtures("egl")
def test_trial_gif_is_not_blank(tmp_path: Path, short_trial: tuple[Fruit, TrialRecord]) -> None:
    fruit, record = short_trial
    stride = 10
    path = render_trial(fruit, record, tmp_path / "trial.gif", stride=stride, width=160, height=120)
    gif = Image.open(path)
    # Every stride-th tick, and the last one (the captions keep frames distinct).
    expected = len(range(0, record.n_ticks, stride)) + (1 if (record.n_ticks - 1) % stride else 0)
    assert gif.n_frames == expected
    assert gif.size == (160, 120)
    frames = []
    for i in (0, gif.n_frames - 1):
        gif.seek(i)
        frames.append(np.asarray(gif.convert("RGB")))
    for frame in frames:
        check_picture(frame, (120, 160))
    assert not np.array_equal(frames[0], frames[1])


@pytest.mark.usefixtures("egl")
def test_bad_arguments_are_refused(
    tmp_path: Path, start: tuple[Fruit, np.ndarray], short_trial: tuple[Fruit, TrialRecord]
) -> None:
    fruit, q = start
    with pytest.raises(InvalidValueError, match=r"render_still path must end in one of"):
        render_still(fruit, q, tmp_path / "still.gif")
    with pytest.raises(InvalidValueError, match=r"render_trial path must end in one of \['.gif'\]"):
        render_trial(short_trial[0], short_trial[1], tmp_path / "trial.mp4")
    with pytest.raises(ShapeError, match=r"q must have shape \(7,\)"):
        render_still(fruit, q[:6], tmp_path / "still.png")
    with pytest.raises(InvalidValueError, match=r"width must be in \[16, 4096\]"):
        render_still(fruit, q, tmp_path / "still.png", width=0)
    with pytest.raises(InvalidValueError, match="fps must be a number"):
        render_trial(short_trial[0], short_trial[1], tmp_path / "trial.gif", fps=0)
    with pytest.raises(InvalidValueError, match="stride must be an int >= 1"):
        render_trial(short_trial[0], short_trial[1], tmp_path / "trial.gif", stride=0)
    with pytest.raises(InvalidValueError, match="fruit must be a Fruit"):
        FruitRenderer("grapefruit")  # type: ignore[arg-type]
    with FruitRenderer(fruit, width=32, height=32) as renderer:
        with pytest.raises(ShapeError, match="trail_media must have shape"):
            renderer.render(q, trail=np.zeros((3, 3)), trail_media=np.zeros(2))
    with pytest.raises(InvalidValueError, match="closed FruitRenderer"):
        renderer.render(q)
