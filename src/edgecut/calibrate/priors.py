"""The uncertain parameters a calibration infers, their priors, and the models compared.

A priors file (``configs/priors/paper.toml``; format in docs/calibration.md) lists the
discrete **models** (each a set of scenario overrides: ``wall`` and ``foam`` tissue laws)
and the **parameters**: each a dotted path into the scenario (``tissue.peel.toughness.median``),
a range ``[low, high]`` on a ``log`` or ``linear`` scale, its unit and its source, and the
models it belongs to. A calibration works in the unit cube: ``u = 0`` is ``low``, ``u = 1``
``high``, uniform in ``log(value)`` on the log scale (a log-uniform prior).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from edgecut.calibrate.files import read_toml, validated
from edgecut.config import Scenario, scenario_from_dict
from edgecut.exceptions import ConfigError, InvalidValueError

__all__ = ["Parameter", "Priors", "load_priors"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Parameter(_Model):
    """One uncertain parameter: where it lives in the scenario, its prior and its source."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    path: str
    low: float
    high: float
    scale: Literal["log", "linear"] = "log"
    unit: str = ""
    source: str = ""
    models: tuple[str, ...] = ()
    """The models it belongs to (empty: every model)."""

    @model_validator(mode="after")
    def _check(self) -> Parameter:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"{self.name}: needs finite low < high; got [{self.low}, {self.high}]")
        if self.scale == "log" and self.low <= 0.0:
            raise ValueError(f"{self.name}: a log scale needs low > 0; got {self.low}")
        return self

    def from_unit(self, u: float) -> float:
        """The value at ``u`` in [0, 1] (``low`` and ``high`` exactly at the ends)."""
        if u == 0.0 or u == 1.0:
            return float(self.low if u == 0.0 else self.high)
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + u * math.log(self.high / self.low)))
        return float(self.low + u * (self.high - self.low))

    def to_unit(self, value: float) -> float:
        """``u`` of ``value`` (inverse of :meth:`from_unit`)."""
        if self.scale == "log":
            return float(math.log(value / self.low) / math.log(self.high / self.low))
        return float((value - self.low) / (self.high - self.low))


class ModelChoice(_Model):
    """One discrete model: a description and the scenario overrides that make it."""

    description: str = ""
    scenario: dict[str, Any] = Field(default_factory=dict)


class Priors(_Model):
    """A priors file: the models compared and the parameters inferred."""

    name: str = "priors"
    models: dict[str, ModelChoice] = Field(default_factory=lambda: {"default": ModelChoice()})
    parameter: tuple[Parameter, ...]

    @model_validator(mode="after")
    def _check(self) -> Priors:
        names = [p.name for p in self.parameter]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"parameter names must be unique; repeated: {dup}")
        if not self.models:
            raise ValueError("models must name at least one model")
        for p in self.parameter:
            unknown = [m for m in p.models if m not in self.models]
            if unknown:
                raise ValueError(f"{p.name}: models {unknown} are not among {sorted(self.models)}")
        for m in self.models:
            if not self.parameters(m):
                raise ValueError(f"model {m!r} has no parameter to infer")
        return self

    @property
    def model_names(self) -> list[str]:
        """The models, in file order."""
        return list(self.models)

    def parameters(self, model: str) -> list[Parameter]:
        """The parameters of ``model``, in file order."""
        return [p for p in self.parameter if not p.models or model in p.models]

    def values(self, model: str, u: np.ndarray) -> dict[str, float]:
        """The parameter values (natural units) of unit-cube point ``u`` of ``model``."""
        params = self.parameters(model)
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (len(params),) or not np.all((u >= 0.0) & (u <= 1.0)):
            raise InvalidValueError(
                f"u must be {len(params)} numbers in [0, 1] for model {model!r}; got {u.tolist()}"
            )
        return {p.name: p.from_unit(float(x)) for p, x in zip(params, u, strict=True)}

    def unit(self, model: str, values: dict[str, float]) -> np.ndarray:
        """The unit-cube point of ``values`` (inverse of :meth:`values`)."""
        return np.array([p.to_unit(values[p.name]) for p in self.parameters(model)])

    def scenario(self, base: Scenario, model: str, values: dict[str, float]) -> Scenario:
        """``base`` with ``model``'s overrides and every parameter of ``values`` set."""
        return self.scenario_factory(base, model)(values)

    def scenario_factory(
        self, base: Scenario, model: str
    ) -> Callable[[dict[str, float]], Scenario]:
        """:meth:`scenario` of ``base`` and ``model`` for many ``values``, merged once.

        The posterior's validity check builds a scenario per draw (tens of thousands):
        ``base`` with ``model``'s overrides is merged once here, and each call copies it,
        sets the parameters and validates the result, as :meth:`scenario` does.
        """
        merged = base.to_dict()
        _merge(merged, copy.deepcopy(self.models[model].scenario))
        params = [(p.path, p.name) for p in self.parameters(model)]
        paths = [path.split(".")[:-1] for path, _ in params]

        def build(values: dict[str, float]) -> Scenario:
            data = _copy_paths(merged, paths)
            for path, name in params:
                _set_path(data, path, values[name], name)
            try:
                return scenario_from_dict(data)
            except ConfigError as exc:
                raise ConfigError(f"priors {self.name!r}, model {model!r}: {exc}") from None

        return build

    def to_dict(self) -> dict[str, Any]:
        """The file's content, JSON-safe."""
        return self.model_dump(mode="json")


def _copy_paths(tree: dict[str, Any], paths: list[list[str]]) -> dict[str, Any]:
    """``tree`` with a fresh dict at the root and along each of ``paths`` (its tables).

    Everything else is shared with ``tree``: :func:`_set_path` then sets the parameters in
    the fresh tables only (a list value is replaced, never changed in place), so ``tree``
    stays as it was, at a fraction of a deep copy's cost.
    """
    out = dict(tree)
    fresh = {id(out)}
    for keys in paths:
        node = out
        for k in keys:
            child = node.get(k)
            if not isinstance(child, dict):
                break  # _set_path names what is missing
            if id(child) not in fresh:
                child = node[k] = dict(child)
                fresh.add(id(child))
            node = child
    return out


def _merge(into: dict[str, Any], update: dict[str, Any]) -> None:
    for k, v in update.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = v


def _set_path(data: dict[str, Any], path: str, value: float, name: str) -> None:
    node: Any = data
    keys = path.split(".")
    for k in keys[:-1]:
        if not isinstance(node, dict) or k not in node or not isinstance(node[k], dict):
            raise ConfigError(
                f"parameter {name!r}: path {path!r} does not lead to a scenario value "
                f"(no table {k!r}); a model's overrides may have to create it"
            )
        node = node[k]
    last = keys[-1]
    if last not in node:
        raise ConfigError(f"parameter {name!r}: path {path!r} names no scenario value ({last!r})")
    old = node[last]
    if isinstance(old, list):  # a per-axis value: the first axis's, the others in proportion
        if not old or not all(isinstance(x, (int, float)) for x in old) or old[0] == 0:
            raise ConfigError(
                f"parameter {name!r}: path {path!r} holds {old!r}; a list must be numbers "
                "with a non-zero first one"
            )
        node[last] = [value * x / old[0] for x in old]
    elif isinstance(old, (int, float)) and not isinstance(old, bool):
        node[last] = value
    else:
        raise ConfigError(
            f"parameter {name!r}: path {path!r} holds {type(old).__name__}, not a number"
        )


def load_priors(path: str | Path) -> Priors:
    """Read a priors file (TOML); a :class:`ConfigError` names the file and the key."""
    return validated(Priors, read_toml(path, "priors"), "priors", str(path))
