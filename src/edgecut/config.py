"""Scenario configuration: the fruit distributions, tissue, sensor, physics and seeds.

A scenario is a TOML file validated with pydantic. Every field has a unit in its name's
docstring and a default taken from ``configs/paper.toml``'s sources. An unknown key is an
error that names it; so is a value out of range (a negative radius, a peel thicker than
the fruit, a stiffness of zero).

Example:
    >>> from edgecut.config import Scenario
    >>> scenario = Scenario.default()
    >>> round(scenario.fruit.radius.mean, 4)  # the sourced world's posterior median (m)
    0.0608
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    Field,
    ValidationError,
    model_serializer,
    model_validator,
)

from edgecut._file_errors import describe_errors
from edgecut.distributions import LogNormal, Normal, StrictModel
from edgecut.exceptions import ConfigError

__all__ = [
    "Normal",
    "LogNormal",
    "FruitConfig",
    "MediumConfig",
    "TissueConfig",
    "SensorConfig",
    "OutcomeConfig",
    "PhysicsConfig",
    "DemonstrationConfig",
    "NominalConfig",
    "Scenario",
    "load_scenario",
    "default_config_path",
    "with_segments_per_fruit",
]


_Model = StrictModel


def _positive_normal(mean: float, std: float, low: float, high: float) -> Normal:
    return Normal(mean=mean, std=std, low=low, high=high)


class FruitConfig(_Model):
    """Geometry and placement of the half grapefruit, drawn per trial.

    Lengths in metres, angles in radians, in the arm's root frame ``torso_lift_link``.
    """

    center: tuple[float, float, float] = (0.62, -0.10, -0.30)
    """Nominal centre of the cut face (m): where the demonstration's fruit sat."""
    radius: Normal = _positive_normal(0.060, 0.0, 0.050, 0.075)
    """Outer radius of the fruit (m). Grapefruit 50-75 mm (reference README)."""
    peel_thickness: Normal = _positive_normal(0.009, 0.0, 0.006, 0.012)
    """Peel (flavedo + albedo) thickness (m). 6-12 mm (reference README)."""
    boundary_irregularity: float = Field(0.0, ge=0.0)
    """RMS amplitude (m) of the smooth random deviation of the pulp/peel boundary."""
    boundary_modes: int = Field(6, ge=1, le=64)
    """Number of low-order surface modes summed to make the boundary irregular."""
    placement_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Standard deviation (m) of the fruit's placement error in x, y, z."""
    firmness_sigma: float = Field(0.0, ge=0.0, le=2.0)
    """Log-standard deviation of the fruit's firmness (ripeness): one factor per fruit
    multiplying the toughness, stiffness and crush strength of pulp and peel alike, and
    dividing the peel's hold depth (a firmer peel grips the blade sooner)."""
    segments: int = Field(12, ge=4, le=24)
    """Number of segments of the fruit; the scooped wedge spans 2π / segments."""
    azimuth: float = np.pi
    """Azimuth (rad) of the scooped segment's mid-plane, measured in the root frame's x-y plane."""
    insertion_depth: float = Field(0.004, gt=0.0)
    """Depth (m) below the cut face at which the operator inserts the knife."""
    insertion_std: float = Field(0.0, ge=0.0)
    """Standard deviation (m) of the operator's radial placement of the knife at the rim."""
    start_margin: float = Field(0.002, ge=0.0)
    """Distance (m) inside the boundary at which the operator places the blade edge."""
    segments_per_fruit: int = Field(1, ge=1, le=24)
    """Segments cut in turn from each fruit (a fruit session, docs/simulator.md): trial
    ``i`` is segment ``i % K`` of fruit ``i // K``, at the azimuth ``azimuth + k 2π /
    segments`` of the fruit's own frame. 1 (the default): a fresh fruit per trial. At most
    ``segments``. Part of :meth:`Scenario.config_hash` unless it is 1."""

    @model_validator(mode="after")
    def _check(self) -> FruitConfig:
        if self.radius.mean <= 0.0:
            raise ValueError(f"radius.mean must be > 0 m; got {self.radius.mean}")
        if self.peel_thickness.mean <= 0.0:
            raise ValueError(f"peel_thickness.mean must be > 0 m; got {self.peel_thickness.mean}")
        if self.radius.low <= 0.0:
            raise ValueError(f"radius.low must be > 0 m; got {self.radius.low}")
        if self.peel_thickness.low <= 0.0:
            raise ValueError(f"peel_thickness.low must be > 0 m; got {self.peel_thickness.low}")
        if self.peel_thickness.high >= self.radius.low:
            raise ValueError(
                "peel_thickness.high must be below radius.low (a peel thicker than the fruit); "
                f"got peel_thickness.high={self.peel_thickness.high}, radius.low={self.radius.low}"
            )
        if any(s < 0 for s in self.placement_std):
            raise ValueError(f"placement_std must be >= 0; got {self.placement_std}")
        if self.segments_per_fruit > self.segments:
            raise ValueError(
                "segments_per_fruit must be <= segments (a fruit has no more segments to cut); "
                f"got segments_per_fruit={self.segments_per_fruit}, segments={self.segments}"
            )
        return self


class MediumConfig(_Model):
    """Mechanical properties of one medium (pulp or peel), each drawn per trial.

    The force law that uses them is documented in :mod:`edgecut.sim.tissue`.
    """

    toughness: LogNormal
    """Fracture toughness (J/m² = N/m): cutting force per metre of edge in the medium."""
    stiffness: LogNormal
    """Lateral stiffness (N/m per metre of edge): resistance to moving the blade sideways."""
    yield_force: LogNormal
    """Lateral yield force (N per metre of edge) at zero depth: past it the tissue tears."""
    yield_per_depth: float = Field(0.0, ge=0.0)
    """Growth of the lateral yield force with penetration depth (N per metre of edge per m)."""
    friction: float = Field(0.3, ge=0.0, le=2.0)
    """Knife-flesh friction coefficient (0.2-0.6, reference README)."""
    clamping: float = Field(gt=0.0)
    """Normal force per metre of edge (N/m) with which the tissue clamps the blade flats."""
    clamping_per_depth: float = Field(0.0, ge=0.0)
    """Growth of the clamping force with the edge's depth in the medium (N per metre of edge
    per m): the flat's area in contact grows with depth, so a blade deep in the peel is
    gripped harder."""
    viscosity: float = Field(ge=0.0)
    """Viscous drag per metre of edge (N·s/m²)."""
    modulus: LogNormal | None = None
    """Compressive Young's modulus (Pa) of the medium as a crushable foam; the peel's is
    used by ``[tissue] albedo = "foam"`` (docs/simulator.md)."""
    crush_stress: LogNormal | None = None
    """Compressive crush (plateau) stress (Pa) of the medium as a foam; the peel's is used
    by ``[tissue] albedo = "foam"``."""


class TissueConfig(_Model):
    """Both media and the slicing law shared by them."""

    pulp: MediumConfig
    peel: MediumConfig
    reference_speed: float = Field(0.005, gt=0.0)
    """Speed (m/s) over which the cutting and friction forces rise from zero (smoothing)."""
    edge_samples: int = Field(5, ge=1, le=32)
    """Points along the blade edge where the medium is evaluated."""
    boundary_gradient: float = Field(0.0, ge=0.0, le=20.0)
    """Extra toughness of the pulp at the boundary, relative to its own (``A``)."""
    gradient_length: float = Field(0.002, gt=0.0, le=0.02)
    """Decay length (m) of the pulp's extra toughness into the pulp (``λ``)."""
    side_probe: float = Field(0.001, gt=0.0, le=0.01)
    """Distance (m) beside the blade's flat at which the medium it compresses is probed."""
    deflection: float = Field(0.0, ge=0.0, le=50.0)
    """Interface wedge load: the force of the peel on an edge cutting into it, toward the
    pulp, relative to the peel's fracture force on that edge (``κ``)."""
    albedo: Literal["wall", "foam"] = "wall"
    """The peel's sideways law: ``"wall"`` takes ``[tissue.peel] stiffness`` and
    ``yield_force`` per metre of edge as given; ``"foam"`` derives them from the peel's
    ``modulus`` and ``crush_stress`` (a crushable foam layer under the blade's flat)."""
    slot_relaxation: float = Field(0.0, ge=0.0, le=0.1)
    """Slot relaxation length ``ℓ_s`` (m): the lateral offset relaxes as the edge advances,
    ``exp(-s / ℓ_s)`` over a distance ``s`` cut (0: it never does, the wall law)."""
    bearing: bool = False
    """The straight flat behind the edge bears on the albedo on a curved path (its offset
    from the slot ``s² / 2R`` at a distance ``s`` behind the edge)."""
    blade_stiffness: float = Field(0.0, ge=0.0)
    """Lateral stiffness (N/m) of the blade at its edge, ``3 EI / l³``, in series with the
    tissue (0: a rigid blade)."""
    deformed_boundary: bool = False
    """Judge the edge's depth in the peel (its medium, ``stuck_in_peel``) against the
    boundary as the blade's lateral offset displaces it, not the undeformed one."""

    @model_validator(mode="after")
    def _check(self) -> TissueConfig:
        if self.albedo == "foam" and (self.peel.modulus is None or self.peel.crush_stress is None):
            raise ValueError(
                'albedo = "foam" needs [tissue.peel] modulus and crush_stress (Pa); got '
                f"modulus={self.peel.modulus}, crush_stress={self.peel.crush_stress}"
            )
        if self.peel.toughness.median <= self.pulp.toughness.median:
            raise ValueError(
                "peel.toughness.median must exceed pulp.toughness.median (the albedo is "
                f"tougher than the pulp); got peel={self.peel.toughness.median}, "
                f"pulp={self.pulp.toughness.median}"
            )
        return self


class SensorConfig(_Model):
    """The effort sensor: the PID's commanded effort plus noise, offset and quantisation.

    The PID commands an effort every physics step (1 kHz); a ``RobotState`` reports the
    sample of the last physics step of its control period.
    """

    noise_std: float = Field(0.0, ge=0.0)
    """White noise (N·m) per sample."""
    offset_std: float = Field(0.0, ge=0.0)
    """Standard deviation (N·m) of the per-trial constant offset of each joint."""
    quantum: float = Field(0.0, ge=0.0)
    """Quantisation step (N·m); 0 turns it off."""


class OutcomeConfig(_Model):
    """Thresholds that decide a trial's outcome from the ground truth."""

    hold_depth: Normal = _positive_normal(0.003, 0.0, 0.001, 0.010)
    """Peel penetration (m) past which the peel holds the blade: ``stuck_in_peel``."""
    tear_margin: Normal = _positive_normal(0.015, 0.0, 0.005, 0.030)
    """Depth (m) inside the pulp past which the segment is cut through: ``segment_torn``."""
    left_margin: Normal = _positive_normal(0.005, 0.0, 0.002, 0.015)
    """Mean depth (m) inside the pulp over the cut past which most of the segment is left on
    the membrane: ``segment_torn`` when the path ends."""
    goal_tolerance: float = Field(0.010, gt=0.0)
    """Distance (m) from the path's end within which the cut counts as completed."""
    hold: Literal["instant", "integral"] = "instant"
    """When the peel holds the blade (:mod:`edgecut.sim.hold`): past ``hold_depth`` at once, or
    once ``∫ max(0, depth - hold_onset) dt`` (m s) exceeds ``hold_depth × hold_time``."""
    hold_time: float = Field(0.5, gt=0.0)
    """Time (s) at ``hold_depth`` past the onset that builds an integral hold."""
    hold_onset: float = Field(0.0, ge=0.0)
    """Peel depth (m) under which the integral hold's engagement does not build."""
    hold_relaxation: float = Field(1.0, gt=0.0)
    """Time constant (s) of the engagement's relaxation while the edge is above the onset."""
    release: bool = False
    """Whether a held blade is released again (its engagement under ``release_fraction`` of
    the threshold), ``stuck_in_peel`` only if still held at the path's end."""
    release_fraction: float = Field(0.5, ge=0.0, lt=1.0)
    """Fraction of the hold's threshold under which a held blade is released."""
    hold_limit: float | None = Field(None, gt=0.0)
    """Longest hold (s) of a blade released again; ``None``: only the path's end decides."""

    @model_serializer(mode="wrap")
    def _dump(self, handler: Any) -> dict[str, Any]:
        # The mechanisms' keys only when one differs from its default: a scenario without
        # them dumps, and hashes, as it did before they existed.
        data: dict[str, Any] = handler(self)
        fields = type(self).model_fields
        if all(getattr(self, k) == fields[k].default for k in _MECHANISM_KEYS):
            for k in _MECHANISM_KEYS:
                data.pop(k, None)
        return data


_MECHANISM_KEYS = (
    "hold hold_time hold_onset hold_relaxation release release_fraction hold_limit".split()
)


class PhysicsConfig(_Model):
    """Physics and control timing."""

    timestep: float = Field(0.001, gt=0.0, le=0.01)
    """MuJoCo timestep (s); the PR2's joint PID runs once per physics step (1 kHz)."""
    control_dt: float = Field(0.01, gt=0.0)
    """Period (s) of ``step(q_target)``: a whole multiple of ``timestep``."""
    spring_residual: tuple[float, float] = (0.0, 0.0)
    """Residual gravity torque (N·m) of the imperfect counterbalance on shoulder lift and elbow."""

    @model_validator(mode="after")
    def _check(self) -> PhysicsConfig:
        ratio = self.control_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                "control_dt must be a whole multiple of timestep; "
                f"got control_dt={self.control_dt}, timestep={self.timestep}"
            )
        return self


class DemonstrationConfig(_Model):
    """The scripted kinesthetic demonstration on the nominal fruit."""

    duration: float = Field(5.0, gt=0.5)
    """Duration (s) of the scoop."""
    rate: float = Field(100.0, gt=1.0)
    """Recording rate (Hz)."""
    tremor_std: float = Field(0.0002, ge=0.0)
    """Amplitude (m) of the hand's physiological tremor (8-12 Hz)."""
    end_angle: float = Field(np.pi / 2, gt=0.5, le=np.pi / 2 + 0.3)
    """Polar angle (rad, from the cut face) at which the scoop ends: π/2 is under the axis."""
    margin: float = Field(0.002, ge=0.0)
    """Distance (m) inside the nominal boundary that the demonstrator keeps."""


class NominalConfig(_Model):
    """The nominal DMP fitted to the demonstration (:class:`edgecut.dmp.CartesianDMP`).

    Its fields are the DMP's keyword arguments: ``CartesianDMP(**nominal.model_dump())``.
    """

    n_basis: int = Field(30, ge=2, le=500)
    """Basis functions per dimension."""
    scaling: Literal["paper", "none", "robust"] = "robust"
    """Spatial scaling of the forcing term. The demonstration barely moves along the blade
    axis, so the paper's ``x (g - y0)`` factor would divide by almost zero there;
    ``"robust"`` applies it only where the demonstration moves."""
    method: Literal["lwr", "ridge"] = "lwr"
    """Weight regression: locally weighted regression as in the paper, or ridge."""
    smoothing_window: int = Field(31, ge=3)
    """Samples per local polynomial fit of the derivatives: 0.3 s at 100 Hz, longer than a
    period of the hand's 8-12 Hz tremor, whose accelerations would otherwise dominate."""


class ControlConfig(_Model):
    """Which closed-loop controller the protocol runs beside the paper's."""

    controller: str = "robust"
    """A name of :data:`edgecut.control.CONTROLLERS`: the improved controller that
    ``edgecut reproduce`` runs on the paper controller's fruits (Table II's third row), or
    ``"none"`` to run the paper's only. ``--controller`` on the command line overrides it.
    The schema sits below the registry and takes any string; whoever runs the scenario
    refuses an unknown name first (:func:`edgecut.control.check_scenario_controller`)."""


class Scenario(_Model):
    """Everything that defines a simulated trial distribution."""

    name: str = "paper"
    description: str = ""
    seed: int = Field(0, ge=0)
    """Campaign seed; trial seeds derive from (seed, trial index)."""
    fruit: FruitConfig = FruitConfig()
    tissue: TissueConfig
    sensor: SensorConfig = SensorConfig()
    outcome: OutcomeConfig = OutcomeConfig()
    physics: PhysicsConfig = PhysicsConfig()
    demonstration: DemonstrationConfig = DemonstrationConfig()
    nominal: NominalConfig = NominalConfig()
    on_failure: Literal["abort", "continue"] = "abort"
    """What a trial does once it fails: stop, or run the path to its end (dataset collection)."""
    control: ControlConfig = ControlConfig()
    """The protocol's choice of controller; not part of :meth:`config_hash` (it does not
    change which trials a store holds)."""

    @classmethod
    def default(cls) -> Scenario:
        """The paper's scenario, ``configs/paper.toml``."""
        return load_scenario(default_config_path())

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary of every resolved field."""
        return json.loads(self.model_dump_json())

    def config_hash(self) -> str:
        """SHA-256 (hex, 16 chars) of the resolved trial distribution (all but ``control``).

        ``[fruit] segments_per_fruit`` enters only when it is not 1, so a scenario of one
        segment per fruit hashes as it did before the key existed (its stores still match).
        """
        data = self.to_dict()
        data.pop("control", None)
        if data["fruit"].get("segments_per_fruit") == 1:
            del data["fruit"]["segments_per_fruit"]
        text = json.dumps(data, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def with_segments_per_fruit(scenario: Scenario, k: int) -> Scenario:
    """``scenario`` with ``[fruit] segments_per_fruit = k``, validated.

    Raises:
        ConfigError: If ``k`` is not an int in ``1 .. [fruit] segments``.
    """
    if isinstance(k, bool) or not isinstance(k, int | np.integer):
        raise ConfigError(f"segments_per_fruit must be an int; got {k!r}")
    data = {**scenario.fruit.model_dump(), "segments_per_fruit": int(k)}
    try:
        fruit = FruitConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError("; ".join(describe_errors(exc, FruitConfig, ("fruit",)))) from None
    return scenario.model_copy(update={"fruit": fruit})


def default_config_path() -> Path:
    """Path of the shipped ``paper.toml`` (in the wheel, or ``configs/`` of a source tree)."""
    return config_dir() / "paper.toml"


def config_dir() -> Path:
    """The folder of the shipped scenario files."""
    packaged = Path(__file__).parent / "configs"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "configs"


def _format_validation_error(exc: ValidationError, source: str) -> str:
    return f"invalid scenario {source}: " + "; ".join(describe_errors(exc, Scenario))


def load_scenario(path: str | Path | None = None, **overrides: Any) -> Scenario:
    """Load and validate a scenario TOML file.

    A file may start from another: ``extends = "paper.toml"`` (a path relative to the file,
    or the name of a shipped scenario) loads that one first and merges this file's tables
    into it key by key, so a variant lists only what it changes.

    Args:
        path: The TOML file; ``None`` loads the packaged paper scenario.
        **overrides: Top-level fields to replace after loading (for example ``seed=3``).

    Returns:
        The validated :class:`Scenario`.

    Raises:
        ConfigError: If the file is missing or unreadable (a folder, not UTF-8), not TOML,
            has an unknown key or a bad value, or its ``extends`` chain is missing, names a
            folder or loops.
    """
    p = default_config_path() if path is None else Path(path)
    data = _read_toml(p, chain=())
    data.update(overrides)
    return scenario_from_dict(data, source=repr(str(p)))


def _read_toml(p: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    """The parsed file with its ``extends`` chain merged in."""
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        where = f" (extended by {str(chain[-1])!r})" if chain else ""
        raise ConfigError(f"scenario file {str(p)!r} does not exist{where}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"scenario file {str(p)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"scenario file {str(p)!r} is not valid TOML: nested too deep") from None
    except OSError as exc:  # a folder, no permission...
        where = f" (extended by {str(chain[-1])!r})" if chain else ""
        raise ConfigError(f"cannot read scenario file {str(p)!r}{where}: {exc}") from None
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(f"scenario file {str(p)!r}: extends must be a file name; got {parent!r}")
    try:
        base_path = p.parent / parent
        if not base_path.exists() and (config_dir() / parent).exists():
            base_path = config_dir() / parent
        resolved = base_path.resolve()
        is_dir = base_path.is_dir()
    except (OSError, ValueError) as exc:  # a NUL byte, a name too long
        raise ConfigError(f"scenario file {str(p)!r}: extends {parent!r}: {exc}") from None
    if is_dir:
        raise ConfigError(f"scenario file {str(p)!r}: extends {parent!r} is a folder, not a file")
    if resolved in chain or resolved == p.resolve():
        raise ConfigError(f"scenario file {str(p)!r}: extends {parent!r} loops back to itself")
    base = _read_toml(base_path, chain=(*chain, p.resolve()))
    return _merge(base, data)


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def scenario_from_dict(data: dict[str, Any], *, source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a dictionary (the parsed TOML)."""
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_validation_error(exc, source)) from None
    return scenario
