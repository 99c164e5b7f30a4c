"""Scenario files: reading a TOML file and its ``extends`` chain into a checked scenario.

:func:`load_scenario` reads a file (a variant may start from another, ``extends``),
:func:`scenario_from_dict` checks a parsed one, :func:`config_dir` and
:func:`default_config_path` find the shipped scenarios. The schema is
:mod:`edgecut.config.schema`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from edgecut._file_errors import describe_errors
from edgecut.config.schema import Scenario
from edgecut.exceptions import ConfigError

__all__ = ["config_dir", "default_config_path", "load_scenario", "scenario_from_dict"]


def default_config_path() -> Path:
    """Path of the shipped ``paper.toml`` (in the wheel, or ``configs/`` of a source tree)."""
    return config_dir() / "paper.toml"


def config_dir() -> Path:
    """The folder of the shipped scenario files."""
    packaged = Path(__file__).parents[1] / "configs"  # edgecut/configs, in a wheel
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[3] / "configs"  # the source tree's configs/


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
