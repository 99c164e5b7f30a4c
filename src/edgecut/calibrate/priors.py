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
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator, model_validator

from edgecut._file_errors import KeyProblem
from edgecut.calibrate.files import read_toml, validated
from edgecut.config import Scenario, scenario_from_dict
from edgecut.exceptions import ConfigError, InvalidValueError

__all__ = ["Parameter", "Priors", "load_priors"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Parameter(_Model):
    """One uncertain parameter: where it lives in the scenario, its prior and its source."""

    name: str
    """Lower-case letters, digits and underscores, from a letter (a CSV column's name)."""
    path: str
    """The dotted path of a scenario value (a real number, or a per-axis list of numbers)."""
    low: float
    high: float
    scale: Literal["log", "linear"] = "log"
    unit: str = ""
    source: str = ""
    models: tuple[str, ...] = ()
    """The models it belongs to (empty: every model)."""
    outside_sources: StrictBool = False
    """The range reaches past what its sources support (a widened priors file): then
    ``source_low``, ``source_high`` (the sourced range) and ``why`` are required, and the
    posterior says how much of its mass lies beyond the sources (docs/calibration.md)."""
    source_low: float | None = None
    source_high: float | None = None
    why: str = ""
    """Why the range leaves its sources (the mechanism or the number that asks for it)."""
    moves: tuple[str, ...] = ()
    """Dotted paths of scenario values that move in proportion with this one: each is
    multiplied by the parameter's value over the scenario's value at ``path`` (a truncated
    normal's ``std``, ``low`` and ``high`` beside its ``mean``, so that the fruit-to-fruit
    spread and the bounds follow the calibrated mean)."""

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not re.fullmatch(r"[a-z][a-z0-9_]*", v):
            raise ValueError(
                "must be lower-case letters, digits and underscores, starting with a letter "
                f"(such as 'peel_friction'); got {v!r}"
            )
        return v

    @field_validator("path")
    @classmethod
    def _path(cls, v: str) -> str:
        return _dotted(v)

    @field_validator("moves")
    @classmethod
    def _moves(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        for path in v:
            _dotted(path)
        if len(set(v)) != len(v):
            raise ValueError(f"each path once; got {list(v)}")
        return v

    @model_validator(mode="after")
    def _check(self) -> Parameter:
        for key in ("low", "high"):
            if not math.isfinite(getattr(self, key)):
                raise KeyProblem(key, f"must be a finite number; got {getattr(self, key)}")
        if not self.low < self.high:
            raise KeyProblem(
                "high", f"must exceed low = {self.low} (parameter {self.name!r}); got {self.high}"
            )
        if self.scale == "log" and self.low <= 0.0:
            raise KeyProblem(
                "low",
                f'a log scale needs low > 0 (parameter {self.name!r}; or scale = "linear"); '
                f"got {self.low}",
            )
        sourced = (self.source_low, self.source_high)
        if not self.outside_sources:
            if sourced != (None, None) or self.why:
                raise KeyProblem(
                    "outside_sources",
                    "source_low, source_high and why declare a range past its sources; "
                    f"expected outside_sources = true with them (parameter {self.name!r})",
                )
            return self
        for key, value in (("source_low", self.source_low), ("source_high", self.source_high)):
            if value is None or not math.isfinite(value):
                raise KeyProblem(
                    key,
                    f"a range outside its sources needs the sourced range (parameter "
                    f"{self.name!r}); got {value}",
                )
        assert self.source_low is not None and self.source_high is not None
        if not self.low <= self.source_low < self.source_high <= self.high:
            raise KeyProblem(
                "source_low",
                f"the sourced range must lie inside [low, high] = [{self.low}, {self.high}] "
                f"(parameter {self.name!r}); got [{self.source_low}, {self.source_high}]",
            )
        if self.widening <= 1.0:
            raise KeyProblem(
                "outside_sources",
                f"[low, high] = [{self.low}, {self.high}] is the sourced range itself "
                f"(parameter {self.name!r}); expected a wider one, or outside_sources = false",
            )
        if not self.why.strip():
            raise KeyProblem("why", f"say why the range leaves its sources ({self.name!r})")
        return self

    @property
    def widening(self) -> float:
        """How far past its sources the range reaches (1 for a sourced parameter).

        The larger of ``high / source_high`` and ``source_low / low`` on a log scale; on a
        linear one, the larger reach past each end as a multiple of the sourced width.
        """
        if not self.outside_sources or self.source_low is None or self.source_high is None:
            return 1.0
        if self.scale == "log":
            return max(self.high / self.source_high, self.source_low / self.low)
        width = self.source_high - self.source_low
        return max((self.high - self.source_low) / width, (self.source_high - self.low) / width)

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
        if not self.parameter:
            raise KeyProblem("parameter", "needs at least one [[parameter]]; got none")
        first: dict[str, int] = {}
        for j, p in enumerate(self.parameter):
            i = first.setdefault(p.name, j)
            if i != j:
                raise KeyProblem(
                    f"parameter[{j}].name",
                    f"names must be unique; got {p.name!r}, the name of parameter[{i}] too",
                )
        if not self.models:
            raise KeyProblem("models", "must name at least one model; got none")
        for j, p in enumerate(self.parameter):
            unknown = [m for m in p.models if m not in self.models]
            if unknown:
                raise KeyProblem(
                    f"parameter[{j}].models",
                    f"each must be one of the models {', '.join(self.models)} (parameter "
                    f"{p.name!r}); got {unknown}",
                )
        for j, p in enumerate(self.parameter):
            for i, q in enumerate(self.parameter[:j]):
                shared = [m for m in self.models if _belongs(p, m) and _belongs(q, m)]
                if q.path == p.path and shared:
                    raise KeyProblem(
                        f"parameter[{j}].path",
                        f"{p.path!r} is set by parameter[{i}] ({q.name!r}) too, in model "
                        f"{shared[0]!r}: one value, one parameter",
                    )
        for m in self.models:
            if not self.parameters(m):
                raise KeyProblem(f"models.{m}", f"model {m!r} has no parameter to infer")
        return self

    @property
    def model_names(self) -> list[str]:
        """The models, in file order."""
        return list(self.models)

    def parameters(self, model: str) -> list[Parameter]:
        """The parameters of ``model``, in file order."""
        return [p for p in self.parameter if _belongs(p, model)]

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

    def merged(self, base: Scenario, model: str) -> dict[str, Any]:
        """``base`` as a dictionary with ``model``'s scenario overrides merged in.

        A copy, not validated (:meth:`scenario_factory` validates what it builds).
        """
        tree = base.to_dict()
        _merge(tree, copy.deepcopy(self.models[model].scenario))
        return tree

    def segments_per_fruit(self, base: Scenario, model: str) -> int:
        """``model``'s ``[fruit] segments_per_fruit`` on ``base`` (no parameter moves it)."""
        return int(self.merged(base, model).get("fruit", {}).get("segments_per_fruit", 1))

    def scenario_factory(
        self, base: Scenario, model: str
    ) -> Callable[[dict[str, float]], Scenario]:
        """:meth:`scenario` of ``base`` and ``model`` for many ``values``, merged once.

        The posterior's validity check builds a scenario per draw (tens of thousands):
        ``base`` with ``model``'s overrides is merged once here, and each call copies it,
        sets the parameters and validates the result, as :meth:`scenario` does.
        """
        merged = self.merged(base, model)
        params = [(p.path, p.name) for p in self.parameters(model)]
        # Each moved value: (path, parameter, the parameter's base value, its own base).
        moved = [
            (path, p.name, _first(merged, p.path), _first(merged, path))
            for p in self.parameters(model)
            for path in p.moves
        ]
        paths = [path.split(".")[:-1] for path, _ in params] + [
            path.split(".")[:-1] for path, *_ in moved
        ]

        def build(values: dict[str, float]) -> Scenario:
            data = _copy_paths(merged, paths)
            for path, name in params:
                _set_path(data, path, values[name], name)
            for path, name, base_value, own in moved:
                _set_path(data, path, own * values[name] / base_value, name)
            try:
                return scenario_from_dict(data)
            except ConfigError as exc:
                raise ConfigError(f"priors {self.name!r}, model {model!r}: {exc}") from None

        return build

    def to_dict(self) -> dict[str, Any]:
        """The file's content, JSON-safe."""
        return self.model_dump(mode="json")


def _dotted(v: str) -> str:
    if not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*", v):
        raise ValueError(
            f"must be the dotted keys of a scenario value (such as 'tissue.peel.friction'); "
            f"got {v!r}"
        )
    return v


def _first(tree: dict[str, Any], path: str) -> float:
    """The scenario's number at ``path`` (a per-axis list's first), non-zero.

    Raises:
        ConfigError: If ``path`` names no number, or a zero (nothing to move in proportion).
    """
    node: Any = tree
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            raise ConfigError(f"path {path!r} names no scenario value")
        node = node[key]
    value = node[0] if isinstance(node, list) and node else node
    if not isinstance(value, (int, float)) or isinstance(value, bool) or value == 0:
        raise ConfigError(f"path {path!r} holds {node!r}; expected a non-zero number")
    return float(value)


def _belongs(p: Parameter, model: str) -> bool:
    return not p.models or model in p.models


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
