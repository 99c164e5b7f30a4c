r"""A learned policy and its file: a linear map of the normalised observation to an action.

.. math::  z = \mathrm{clip}\big((o - \mu) / \sigma,\ -Z, Z\big), \qquad
           u = \mathrm{squash}(b + w \cdot z) \in [-1, 1]

with :math:`o` the observation of :mod:`edgecut.control.observation` (17 entries),
:math:`\mu, \sigma` the observation's running mean and standard deviation over the states
the training visited (the normalisation of augmented random search, V2: Mania, Guy & Recht,
"Simple random search provides a competitive approach to reinforcement learning",
NeurIPS 2018), :math:`Z` = :data:`Z_CLIP` and the squash a clip to [-1, 1] or a tanh. ``u`` is
the ``"schedule"`` action of ``edgecut/Scoop-v0``: the offset is :math:`g u\,d(t)`, so the
weight 2 on ``belief`` with bias -1 (:math:`\mu = 0, \sigma = 1`) is the paper's law,
:math:`u = 2 (p - 0.5)`, to the bit.

A policy file is JSON (:meth:`LinearPolicy.save`, :func:`load_policy`); every key is
checked when it is read, and a bad one is refused in one line naming the file and the key.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from edgecut._file_errors import describe_errors
from edgecut.control.observation import OBSERVATION_NAMES
from edgecut.exceptions import InvalidValueError, ModelFileError, ShapeError

__all__ = [
    "POLICY_FORMAT",
    "Z_CLIP",
    "LinearPolicy",
    "load_policy",
    "shipped_policy",
]

POLICY_FORMAT = "edgecut-policy"
"""The ``format`` key of a policy file."""

POLICY_VERSION = 1
"""The ``format_version`` this edgecut writes and reads."""

Z_CLIP = 10.0
"""The normalised observation's bound: an entry beyond this many standard deviations is clipped."""

LIMIT = 1e6
"""Bound on |weight|, |bias| and |mean| in a file (so ``b + w · z`` is always finite)."""

Squash = Literal["clip", "tanh"]
N_OBS = len(OBSERVATION_NAMES)


class _PolicyFile(BaseModel):
    """The policy file's schema (every key required, none other allowed)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)

    format: Literal["edgecut-policy"]
    format_version: int
    observation: list[str]
    weights: list[float]
    bias: float
    mean: list[float]
    std: list[float]
    squash: Literal["clip", "tanh"]
    action: Literal["schedule"]
    direction: Literal["paper", "radial", "side_normal"]
    gain: float
    mode: Literal["paper"]
    provenance: dict[str, Any]

    @field_validator("format_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != POLICY_VERSION:
            raise ValueError(f"must be {POLICY_VERSION} (this edgecut's); got {v!r}")
        return v

    @field_validator("observation")
    @classmethod
    def _observation(cls, v: list[str]) -> list[str]:
        if tuple(v) != OBSERVATION_NAMES:
            raise ValueError(f"must be edgecut's observation, {list(OBSERVATION_NAMES)}; got {v!r}")
        return v

    @field_validator("weights", "mean")
    @classmethod
    def _bounded_vector(cls, v: list[float]) -> list[float]:
        if len(v) != N_OBS:
            raise ValueError(f"must hold {N_OBS} numbers (one per observation); got {len(v)}")
        if any(abs(x) > LIMIT for x in v):
            raise ValueError(f"must hold numbers within ±{LIMIT:g}; got {v!r}")
        return v

    @field_validator("std")
    @classmethod
    def _std(cls, v: list[float]) -> list[float]:
        if len(v) != N_OBS:
            raise ValueError(f"must hold {N_OBS} numbers (one per observation); got {len(v)}")
        if any(not 1e-12 <= x <= LIMIT for x in v):
            raise ValueError(f"must hold numbers in [1e-12, {LIMIT:g}]; got {v!r}")
        return v

    @field_validator("bias")
    @classmethod
    def _bias(cls, v: float) -> float:
        if abs(v) > LIMIT:
            raise ValueError(f"must be within ±{LIMIT:g}; got {v!r}")
        return v

    @field_validator("gain")
    @classmethod
    def _gain(cls, v: float) -> float:
        if not 0.0 < v <= 0.05:
            raise ValueError(f"must be in (0, 0.05] m; got {v!r}")
        return v


def _vector(value: npt.ArrayLike, name: str) -> np.ndarray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (N_OBS,):
        raise ShapeError(f"{name} must have shape ({N_OBS},); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidValueError(f"{name} must be finite; got {arr.tolist()}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class LinearPolicy:
    """``u = squash(bias + weights · clip((obs - mean) / std))`` (the module docstring).

    Attributes:
        weights: (17,) per normalised observation entry.
        bias: The constant term.
        mean: (17,) the observation's mean; zeros for none.
        std: (17,) the observation's standard deviation (> 0); ones for none.
        squash: ``"clip"`` (to [-1, 1]) or ``"tanh"``.
        direction: The schedule the action moves along (``"radial"``: the boundary normal).
        gain: The gain ``g`` (m) it was trained at.
        provenance: How it was made (the training's command, seed, sizes, cost).

    Raises:
        ShapeError: If a vector is not (17,).
        InvalidValueError: If a number is not finite or out of the file's bounds, ``std``
            is not positive, or ``squash`` or ``direction`` names nothing.
    """

    weights: np.ndarray
    bias: float = 0.0
    mean: np.ndarray = field(default_factory=lambda: np.zeros(N_OBS))
    std: np.ndarray = field(default_factory=lambda: np.ones(N_OBS))
    squash: Squash = "clip"
    direction: str = "radial"
    gain: float = 0.01
    provenance: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "weights", _vector(self.weights, "weights"))
        set_(self, "mean", _vector(self.mean, "mean"))
        set_(self, "std", _vector(self.std, "std"))
        if not math.isfinite(self.bias):
            raise InvalidValueError(f"bias must be finite; got {self.bias!r}")
        set_(self, "bias", float(self.bias))
        try:
            _PolicyFile.model_validate(self._json(), strict=False)
        except ValidationError as exc:
            raise InvalidValueError(
                "policy: " + "; ".join(describe_errors(exc, _PolicyFile))
            ) from None

    @classmethod
    def paper(cls, direction: str = "radial", gain: float = 0.01) -> LinearPolicy:
        """The paper's law as a policy: weight 2 on ``belief``, bias -1, no normalisation."""
        w = np.zeros(N_OBS)
        w[OBSERVATION_NAMES.index("belief")] = 2.0
        return cls(w, -1.0, direction=direction, gain=gain, provenance={"made": "paper's law"})

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """The normalised observation ``clip((obs - mean) / std, -Z, Z)`` (17,)."""
        with np.errstate(over="ignore"):  # a huge entry over a tiny std: clipped below
            z = (obs - self.mean) / self.std
        return np.clip(z, -Z_CLIP, Z_CLIP, out=z)

    def raw(self, obs: np.ndarray) -> float:
        """``bias + weights · z`` before the squash (NaN if ``obs`` is not finite)."""
        return float(self.weights @ self.normalise(obs)) + self.bias

    def __call__(self, obs: npt.ArrayLike) -> float:
        """The action ``u`` in [-1, 1] for one observation (17,); NaN if it is not finite."""
        o = np.asarray(obs, dtype=np.float64)
        if o.shape != (N_OBS,):
            raise ShapeError(f"observation must have shape ({N_OBS},); got {o.shape}")
        raw = self.raw(o)
        if not math.isfinite(raw):
            return math.nan
        if self.squash == "tanh":
            return math.tanh(raw)
        return min(max(raw, -1.0), 1.0)

    def with_parameters(
        self,
        theta: npt.ArrayLike,
        mean: npt.ArrayLike | None = None,
        std: npt.ArrayLike | None = None,
    ) -> LinearPolicy:
        """A copy with ``theta`` = ``(weights..., bias)`` (18,) (and new statistics)."""
        t = np.asarray(theta, dtype=np.float64)
        if t.shape != (N_OBS + 1,):
            raise ShapeError(f"theta must have shape ({N_OBS + 1},); got {t.shape}")
        return LinearPolicy(
            t[:N_OBS],
            float(t[N_OBS]),
            self.mean if mean is None else np.asarray(mean, dtype=np.float64),
            self.std if std is None else np.asarray(std, dtype=np.float64),
            self.squash,
            self.direction,
            self.gain,
            dict(self.provenance),
        )

    @property
    def parameters(self) -> np.ndarray:
        """``(weights..., bias)`` (18,): what a learner moves."""
        return np.append(self.weights, self.bias)

    def _json(self) -> dict[str, Any]:
        return {
            "format": POLICY_FORMAT,
            "format_version": POLICY_VERSION,
            "observation": list(OBSERVATION_NAMES),
            "weights": np.asarray(self.weights, dtype=np.float64).tolist(),
            "bias": float(self.bias),
            "mean": np.asarray(self.mean, dtype=np.float64).tolist(),
            "std": np.asarray(self.std, dtype=np.float64).tolist(),
            "squash": self.squash,
            "action": "schedule",
            "direction": self.direction,
            "gain": float(self.gain),
            "mode": "paper",
            "provenance": dict(self.provenance),
        }

    def to_dict(self) -> dict[str, Any]:
        """The policy file's content (JSON-safe)."""
        return self._json()

    def save(self, path: str | Path) -> Path:
        """Write the policy file (JSON, sorted keys); returns its path."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")
        return path

    @classmethod
    def from_dict(cls, data: Any, source: str = "policy") -> LinearPolicy:
        """A policy from a policy file's content, every key checked.

        Raises:
            ModelFileError: Naming ``source`` and each bad key: unknown or missing, of the
                wrong type, of the wrong length, not finite, out of bounds.
        """
        if not isinstance(data, Mapping):
            raise ModelFileError(
                f"{source}: expected a JSON object (a policy file); got {type(data).__name__}"
            )
        try:
            checked = _PolicyFile.model_validate(dict(data))
        except ValidationError as exc:
            raise ModelFileError(
                f"{source}: " + "; ".join(describe_errors(exc, _PolicyFile))
            ) from None
        return cls(
            np.array(checked.weights),
            checked.bias,
            np.array(checked.mean),
            np.array(checked.std),
            checked.squash,
            checked.direction,
            checked.gain,
            checked.provenance,
        )


def load_policy(path: str | Path) -> LinearPolicy:
    """Read a policy file (:meth:`LinearPolicy.save`), every key checked.

    Raises:
        ModelFileError: If it cannot be read, is not JSON or holds a bad key (named, with
            the file).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ModelFileError(f"policy file {path}: cannot read it ({exc.strerror})") from None
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except (json.JSONDecodeError, ValueError) as exc:
        raise ModelFileError(f"policy file {path}: not JSON ({exc})") from None
    return LinearPolicy.from_dict(data, f"policy file {path}")


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a policy file may hold")


@functools.cache
def shipped_policy(name: str) -> LinearPolicy:
    """The policy file ``name``: one of ``edgecut/control/policies/`` or a path, read once.

    Raises:
        ModelFileError: If it cannot be read or holds a bad key (named, with the file).
    """
    shipped = resources.files("edgecut.control") / "policies" / name
    with resources.as_file(shipped) as path:
        if path.is_file():
            return load_policy(path)
    return load_policy(name)
