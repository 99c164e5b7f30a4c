"""What a calibration fits: published (or measured) statistics of the paper's protocol.

A targets file (``configs/targets/paper.toml``; format in docs/calibration.md) holds the
protocol's sizes and, per stage, the observed counts and rates. :class:`Targets` reads it
and turns it into the statistics of :data:`STATISTICS`, each a number in [0, 1] that a
simulated protocol produces too (:mod:`edgecut.calibrate.simulate`).
:meth:`Targets.from_store` takes them from a store of real recordings instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeInt,
    StrictBool,
    field_validator,
    model_validator,
)

from edgecut._file_errors import KeyProblem
from edgecut.calibrate.files import read_toml, validated

__all__ = ["STATISTICS", "Fruits", "Statistic", "Targets", "load_targets"]


@dataclass(frozen=True)
class Statistic:
    """One statistic of the protocol.

    Attributes:
        name: ``stage.quantity``.
        stage: The protocol stage that produces it.
        kind: ``"count"`` (a fraction of the stage's trials) or ``"rate"`` (a Table I rate,
            a statistic of the whole dataset and its random split).
        fitted: Whether a calibration fits it (the rest are predicted and shown beside
            the observed value: derived from fitted ones, or held out).
        label: What it is, for figures.
    """

    name: str
    stage: str
    kind: str
    fitted: bool
    label: str


STATISTICS: dict[str, Statistic] = {
    s.name: s
    for s in (
        Statistic("nominal.success", "nominal", "count", True, "nominal DMP: successes"),
        Statistic("nominal.stuck", "nominal", "count", True, "nominal DMP: stuck in the peel"),
        Statistic("nominal.torn", "nominal", "count", False, "nominal DMP: segments torn"),
        Statistic("dataset.success", "dataset", "count", True, "open-loop dataset: successes"),
        Statistic(
            "table1.validation_misclassification",
            "table1",
            "rate",
            True,
            "Table I: validation misclassification",
        ),
        Statistic(
            "table1.validation_sensitivity",
            "table1",
            "rate",
            True,
            "Table I: validation sensitivity",
        ),
        Statistic(
            "table1.validation_specificity",
            "table1",
            "rate",
            True,
            "Table I: validation specificity",
        ),
        Statistic("table1.test_sensitivity", "table1", "rate", True, "Table I: test sensitivity"),
        Statistic("table1.test_specificity", "table1", "rate", True, "Table I: test specificity"),
        Statistic(
            "table1.test_misclassification",
            "table1",
            "rate",
            False,
            "Table I: test misclassification",
        ),
        Statistic("closed_loop.success", "closed_loop", "count", True, "closed loop: successes"),
        Statistic(
            "closed_loop.early_peel_failures",
            "closed_loop",
            "count",
            True,
            "closed loop: stuck in the peel in the first second",
        ),
    )
}
"""Every statistic a targets file may give, by name. Table I's test misclassification is
fitted through its sensitivity and specificity (it is a function of them and the split),
and so is the validation misclassification where the validation confusion is given (else
it is fitted itself); the nominal run's torn count through its successes and stuck count."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Sizes(_Model):
    """The protocol's sizes that produced the targets (the simulation uses the same)."""

    nominal: int = Field(10, ge=1)
    dataset: int = Field(111, ge=4)
    n_test: int = Field(21, ge=1)
    n_folds: int = Field(10, ge=2)
    closed_loop: int = Field(50, ge=1)

    @model_validator(mode="after")
    def _check(self) -> Sizes:
        if self.n_test >= self.dataset - self.n_folds + 1:
            raise KeyProblem(
                "n_test",
                "n_test must leave at least n_folds training trials (the protocol's "
                f"cross-validation); got n_test={self.n_test}, dataset={self.dataset}, "
                f"n_folds={self.n_folds}",
            )
        return self


class Fruits(_Model):
    """How many fruits a stage's trials were cut from (its segments share a fruit).

    A stage left out (``None``) was cut as the simulated scenario cuts it (``[fruit]
    segments_per_fruit``): the observed count is assumed as clustered as the simulated one.
    """

    nominal: int | None = Field(None, ge=1)
    dataset: int | None = Field(None, ge=1)
    closed_loop: int | None = Field(None, ge=1)


class NominalTargets(_Model):
    """The nominal DMP on fresh fruits: counts by outcome."""

    success: int = Field(ge=0)
    stuck: int | None = Field(None, ge=0)
    torn: int | None = Field(None, ge=0)
    held_out: StrictBool = False


class DatasetTargets(_Model):
    """The open-loop dataset: successes."""

    success: int = Field(ge=0)
    held_out: StrictBool = False


class TableOneTargets(_Model):
    """Table I: the classifier's misclassification and its test confusion matrix."""

    splits: int = Field(1, ge=1)
    """Random splits the observed rates average over (the paper reports one)."""
    validation_misclassification: float | None = Field(None, ge=0.0, le=1.0)
    validation_confusion: (
        tuple[tuple[NonNegativeInt, NonNegativeInt], tuple[NonNegativeInt, NonNegativeInt]] | None
    ) = None
    """The pooled cross-validation confusion, laid out as ``test_confusion``."""
    test_misclassification: float | None = Field(None, ge=0.0, le=1.0)
    test_confusion: (
        tuple[tuple[NonNegativeInt, NonNegativeInt], tuple[NonNegativeInt, NonNegativeInt]] | None
    ) = None
    """Rows actual peel, actual pulp; columns predicted peel, predicted pulp."""
    test_sensitivity: float | None = Field(None, ge=0.0, le=1.0)
    """Given directly when there is no confusion matrix (a store's mean over splits)."""
    test_specificity: float | None = Field(None, ge=0.0, le=1.0)
    held_out: StrictBool = False

    @field_validator("test_confusion", "validation_confusion", mode="before")
    @classmethod
    def _shape(cls, v: Any) -> Any:
        rows = v if isinstance(v, (list, tuple)) else None
        if v is not None and (
            rows is None
            or len(rows) != 2
            or not all(isinstance(r, (list, tuple)) and len(r) == 2 for r in rows)
        ):
            raise ValueError(
                "must be 2 rows (actual peel, actual pulp) of 2 counts (predicted peel, "
                f"predicted pulp), [[tp, fn], [fp, tn]]; got {v!r}"
            )
        return v

    @model_validator(mode="after")
    def _check(self) -> TableOneTargets:
        for part in ("validation", "test"):
            c = getattr(self, f"{part}_confusion")
            if c is None:
                continue
            for row, label in enumerate(("actual peel", "actual pulp")):
                if sum(c[row]) == 0:
                    raise KeyProblem(
                        f"{part}_confusion[{row}]",
                        f"the row of {label} holds no sample (its rate is undefined); "
                        f"got {list(c[row])}",
                    )
            if part == "test":
                for name in ("test_sensitivity", "test_specificity"):
                    if getattr(self, name) is not None:
                        raise KeyProblem(
                            name,
                            "give test_confusion or test_sensitivity and test_specificity, "
                            f"not both; got both (test_confusion {[list(r) for r in c]})",
                        )
            given = getattr(self, f"{part}_misclassification")
            if given is not None:
                (tp, fn), (fp, tn) = c
                rate = (fn + fp) / (tp + fn + fp + tn)
                if abs(rate - given) > 0.005:
                    raise KeyProblem(
                        f"{part}_misclassification",
                        f"must agree with {part}_confusion's {rate:.4f} (to 0.005); got {given}",
                    )
        return self


class ClosedLoopTargets(_Model):
    """The paper's controller on fresh fruits: successes and early peel failures."""

    success: int = Field(ge=0)
    early_peel_failures: int | None = Field(None, ge=0)
    held_out: StrictBool = True


class Targets(_Model):
    """A targets file: the sizes and the observed statistics, stage by stage.

    A stage left out is neither simulated nor fitted. ``held_out`` marks a stage that is
    only predicted (the calibration's check).
    """

    name: str = "targets"
    source: str = ""
    sizes: Sizes = Sizes()
    fruits: Fruits = Fruits()
    """The fruits behind each stage's trials, where the source gives them."""
    nominal: NominalTargets | None = None
    dataset: DatasetTargets | None = None
    table1: TableOneTargets | None = None
    closed_loop: ClosedLoopTargets | None = None
    check: tuple[str, ...] = ()
    """Statistics the file gives that are predicted, never fitted, whatever their stage:
    the calibration's check when every stage is fitted (``closed_loop.early_peel_failures``)."""

    @model_validator(mode="after")
    def _check(self) -> Targets:
        given = self.observed()
        for i, name in enumerate(self.check):
            if name not in given:
                raise KeyProblem(
                    f"check[{i}]",
                    f"must name a statistic this file gives ({', '.join(given)}); got {name!r}",
                )
        s = self.sizes
        for stage in ("nominal", "dataset", "closed_loop"):
            f = getattr(self.fruits, stage)
            if f is not None and f > getattr(s, stage):
                raise KeyProblem(
                    f"fruits.{stage}",
                    f"{f} fruits exceed the stage's {getattr(s, stage)} trials (sizes.{stage})",
                )
        if self.nominal is not None:
            used = sum(
                v or 0 for v in (self.nominal.success, self.nominal.stuck, self.nominal.torn)
            )
            if used > s.nominal:
                raise KeyProblem(
                    "nominal",
                    f"success + stuck + torn = {used} exceeds sizes.nominal = {s.nominal}",
                )
        if self.dataset is not None and self.dataset.success > s.dataset:
            raise KeyProblem(
                "dataset.success", f"{self.dataset.success} exceeds sizes.dataset = {s.dataset}"
            )
        if self.table1 is not None and self.dataset is None:
            raise KeyProblem(
                "table1", "table1 needs the dataset stage it is computed on ([dataset])"
            )
        if self.closed_loop is not None:
            c = self.closed_loop
            if c.success > s.closed_loop:
                raise KeyProblem(
                    "closed_loop.success",
                    f"{c.success} exceeds sizes.closed_loop = {s.closed_loop}",
                )
            if (
                c.early_peel_failures is not None
                and c.early_peel_failures > s.closed_loop - c.success
            ):
                raise KeyProblem(
                    "closed_loop.early_peel_failures",
                    f"{c.early_peel_failures} exceeds the {s.closed_loop - c.success} failures "
                    "(sizes.closed_loop - closed_loop.success)",
                )
            if self.table1 is None:
                raise KeyProblem(
                    "closed_loop", "closed_loop needs the classifier of [table1] (and [dataset])"
                )
        return self

    def stages(self) -> tuple[str, ...]:
        """The protocol stages a simulation must run for these targets, in order."""
        given = [n for n in ("nominal", "dataset", "table1", "closed_loop") if getattr(self, n)]
        return tuple(given)

    def observed(self) -> dict[str, float]:
        """Every statistic the file gives, by name, as a number in [0, 1]."""
        s = self.sizes
        out: dict[str, float] = {}
        if self.nominal is not None:
            out["nominal.success"] = self.nominal.success / s.nominal
            if self.nominal.stuck is not None:
                out["nominal.stuck"] = self.nominal.stuck / s.nominal
            if self.nominal.torn is not None:
                out["nominal.torn"] = self.nominal.torn / s.nominal
        if self.dataset is not None:
            out["dataset.success"] = self.dataset.success / s.dataset
        t = self.table1
        if t is not None:
            if t.validation_misclassification is not None:
                out["table1.validation_misclassification"] = t.validation_misclassification
            if t.validation_confusion is not None:
                (tp, fn), (fp, tn) = t.validation_confusion
                out["table1.validation_sensitivity"] = tp / (tp + fn)
                out["table1.validation_specificity"] = tn / (tn + fp)
            if t.test_confusion is not None:
                (tp, fn), (fp, tn) = t.test_confusion
                out["table1.test_sensitivity"] = tp / (tp + fn) if tp + fn else math.nan
                out["table1.test_specificity"] = tn / (tn + fp) if tn + fp else math.nan
            else:
                if t.test_sensitivity is not None:
                    out["table1.test_sensitivity"] = t.test_sensitivity
                if t.test_specificity is not None:
                    out["table1.test_specificity"] = t.test_specificity
            if t.test_misclassification is not None:
                out["table1.test_misclassification"] = t.test_misclassification
        if self.closed_loop is not None:
            out["closed_loop.success"] = self.closed_loop.success / s.closed_loop
            if self.closed_loop.early_peel_failures is not None:
                out["closed_loop.early_peel_failures"] = (
                    self.closed_loop.early_peel_failures / s.closed_loop
                )
        return out

    def held_out(self, name: str) -> bool:
        """Whether statistic ``name`` is held out: its stage is, or ``check`` names it."""
        stage = getattr(self, STATISTICS[name].stage)
        return bool(stage is not None and stage.held_out) or name in self.check

    def fitted(self) -> list[str]:
        """The statistics a calibration fits: given, fitted by kind, and not held out.

        The validation misclassification is derived (a function of the validation
        sensitivity and specificity and the class balance) where those are given.
        """
        observed = self.observed()
        derived = (
            {"table1.validation_misclassification"}
            if "table1.validation_sensitivity" in observed
            else set()
        )
        return [
            n
            for n in observed
            if STATISTICS[n].fitted and n not in derived and not self.held_out(n)
        ]

    def fruits_of(self, name: str) -> int | None:
        """The fruits behind a count statistic's trials, if the file gives them."""
        stage = STATISTICS[name].stage
        return None if stage == "table1" else getattr(self.fruits, stage)

    def trials(self, name: str) -> int:
        """The number of trials behind a count statistic (its stage's size)."""
        stage = STATISTICS[name].stage
        return int(getattr(self.sizes, "dataset" if stage == "table1" else stage))

    def to_dict(self) -> dict[str, Any]:
        """The file's content, JSON-safe (what a calibration folder keeps)."""
        out = self.model_dump(mode="json", exclude_none=True)
        if not out.get("fruits"):  # none given: the plan of a calibration before the key
            out.pop("fruits", None)
        return out


def load_targets(path: str | Path) -> Targets:
    """Read a targets file (TOML); a :class:`ConfigError` names the file and the key."""
    return targets_from_dict(read_toml(path, "targets"), str(path))


def targets_from_dict(data: dict[str, Any], where: str = "targets") -> Targets:
    """Validate a targets mapping; errors name ``where`` and each bad key."""
    return validated(Targets, data, "targets", where)
