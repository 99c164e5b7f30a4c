"""Scenario configuration: the shipped file loads, bad values and keys are named."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import pytest

from edgecut.config import Scenario, default_config_path, load_scenario, scenario_from_dict
from edgecut.exceptions import ConfigError, EdgecutError

PAPER = default_config_path()
BASE = Scenario.default().to_dict()


def changed(path: str, value: Any) -> dict[str, Any]:
    """The paper's scenario as a dict with one dotted field replaced."""
    data = copy.deepcopy(BASE)
    *parents, leaf = path.split(".")
    node = data
    for key in parents:
        node = node[key]
    node[leaf] = value
    return data


def test_the_shipped_paper_scenario_loads() -> None:
    scenario = load_scenario(PAPER)
    assert scenario.name == "paper"
    assert scenario == Scenario.default() == load_scenario()
    assert scenario.fruit.radius.low > 0.0
    assert scenario.tissue.peel.toughness.median > scenario.tissue.pulp.toughness.median


def test_to_dict_round_trips() -> None:
    scenario = Scenario.default()
    again = scenario_from_dict(scenario.to_dict())
    assert again == scenario
    assert again.config_hash() == scenario.config_hash()


def test_to_dict_round_trips_infinite_bounds() -> None:
    scenario = scenario_from_dict(changed("outcome.hold_depth", {"mean": 0.003}))
    assert scenario.outcome.hold_depth.high == float("inf")
    assert scenario_from_dict(scenario.to_dict()) == scenario


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        # A negative radius.
        (
            "fruit.radius",
            {"mean": -0.06, "std": 0.0, "low": -0.07, "high": 0.07},
            r"radius\.mean must be > 0 m; got -0\.06",
        ),
        ("fruit.radius", {"mean": 0.06, "low": 0.08, "high": 0.09}, r"fruit\.radius.*mean"),
        # A peel thicker than the fruit.
        (
            "fruit.peel_thickness",
            {"mean": 0.08, "std": 0.0, "low": 0.07, "high": 0.09},
            r"peel_thickness\.high must be below radius\.low",
        ),
        # A stiffness (median) of zero.
        ("tissue.pulp.stiffness", {"median": 0.0}, r"tissue\.pulp\.stiffness\.median"),
        ("tissue.peel.toughness", {"median": -1.0}, r"tissue\.peel\.toughness\.median"),
        # Wrong types.
        ("sensor.noise_std", "abc", r"sensor\.noise_std.*valid number.*'abc'"),
        ("fruit.segments", 12.5, r"fruit\.segments.*integer"),
        ("fruit.center", [0.6, 0.0], r"field 'fruit\.center': too few items .*got \[0\.6, 0\.0\]"),
        # Not finite (an open bound of a Normal may be infinite).
        ("sensor.noise_std", float("inf"), r"field 'sensor\.noise_std': .*finite number; got inf"),
        ("fruit.radius", {"mean": 0.06, "std": float("inf")}, r"fruit\.radius\.std.*finite"),
        ("tissue.peel.toughness", {"median": float("nan")}, r"peel\.toughness\.median.*finite"),
        ("on_failure", "retry", r"on_failure"),
        # Out of range.
        ("sensor.noise_std", -0.1, r"sensor\.noise_std.*greater than or equal to 0"),
        ("physics.control_dt", 0.0015, r"control_dt must be a whole multiple of timestep"),
    ],
)
def test_bad_values_name_the_field(path: str, value: Any, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        scenario_from_dict(changed(path, value))


def test_unknown_keys_are_named() -> None:
    with pytest.raises(ConfigError, match=r"unknown key 'bogus'"):
        scenario_from_dict(changed("bogus", 1))
    with pytest.raises(ConfigError, match=r"unknown key 'tissue\.peel\.bogus'"):
        scenario_from_dict(changed("tissue.peel.bogus", 1))
    with pytest.raises(ConfigError, match=r"unknown key 'fruit\.radius\.average'"):
        scenario_from_dict(changed("fruit.radius", {**BASE["fruit"]["radius"], "average": 1}))


def test_an_unknown_key_comes_with_the_nearest_valid_keys_or_all_of_them() -> None:
    peel = BASE["tissue"]["peel"]
    with pytest.raises(
        ConfigError, match=r"'tissue\.peel\.fricton' .*nearest valid keys: friction\)"
    ):
        scenario_from_dict(changed("tissue.peel", {**peel, "fricton": 0.3}))
    with pytest.raises(
        ConfigError, match=r"'bogus' .*the valid keys: name, description, seed, fruit"
    ):
        scenario_from_dict(changed("bogus", 1))


def test_errors_are_value_errors_and_edgecut_errors() -> None:
    with pytest.raises(ValueError, match="unknown key") as info:
        scenario_from_dict(changed("bogus", 1))
    assert isinstance(info.value, EdgecutError)


# ---------------------------------------------------------------------- TOML files
def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scenario.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_unknown_keys_in_a_toml_file(tmp_path: Path) -> None:
    text = PAPER.read_text(encoding="utf-8")
    top = write(tmp_path, "colour = 'pink'\n" + text)
    with pytest.raises(ConfigError, match=rf"{re.escape(repr(str(top)))}.*unknown key 'colour'"):
        load_scenario(top)
    assert "[tissue.peel]\n" in text
    nested = write(tmp_path, text.replace("[tissue.peel]\n", "[tissue.peel]\nhardness = 3\n"))
    with pytest.raises(ConfigError, match=r"unknown key 'tissue\.peel\.hardness'"):
        load_scenario(nested)


def test_a_wrong_type_in_a_toml_file(tmp_path: Path) -> None:
    text = PAPER.read_text(encoding="utf-8")
    assert "[sensor]\n" in text
    p = write(tmp_path, text.replace("[sensor]\n", "[sensor]\nquantum_bits = 3\n"))
    with pytest.raises(ConfigError, match=r"unknown key 'sensor\.quantum_bits'"):
        load_scenario(p)
    p = write(tmp_path, re.sub(r"(?m)^segments = \d+$", 'segments = "twelve"', text))
    with pytest.raises(ConfigError, match=r"field 'fruit\.segments'.*'twelve'"):
        load_scenario(p)


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"scenario file '.*nowhere\.toml' does not exist"):
        load_scenario(tmp_path / "nowhere.toml")
    with pytest.raises(ConfigError, match=r"is not valid TOML"):
        load_scenario(write(tmp_path, "[fruit\nradius = 1\n"))


def test_overrides_replace_top_level_fields() -> None:
    scenario = load_scenario(PAPER, seed=3, name="other")
    assert (scenario.seed, scenario.name) == (3, "other")
    with pytest.raises(ConfigError, match=r"field 'seed'"):
        load_scenario(PAPER, seed=-1)


# ---------------------------------------------------------------------- hash
def test_config_hash_is_stable() -> None:
    h = Scenario.default().config_hash()
    assert re.fullmatch(r"[0-9a-f]{16}", h)
    assert load_scenario(PAPER).config_hash() == h
    assert scenario_from_dict(copy.deepcopy(BASE)).config_hash() == h


def test_config_hash_changes_with_any_value() -> None:
    h = Scenario.default().config_hash()
    assert load_scenario(PAPER, seed=BASE["seed"] + 1).config_hash() != h
    radius = {**BASE["fruit"]["radius"], "std": BASE["fruit"]["radius"]["std"] + 0.001}
    assert scenario_from_dict(changed("fruit.radius", radius)).config_hash() != h
    noise = BASE["sensor"]["noise_std"] + 0.01
    assert scenario_from_dict(changed("sensor.noise_std", noise)).config_hash() != h


def test_a_scenario_extends_another_changing_only_what_it_lists(tmp_path: Path) -> None:
    from edgecut.config import load_scenario

    (tmp_path / "variant.toml").write_text(
        'extends = "paper.toml"\nname = "variant"\n[sensor]\nnoise_std = 0.2\n'
    )
    paper = load_scenario()
    variant = load_scenario(tmp_path / "variant.toml")
    assert variant.name == "variant"
    assert variant.sensor.noise_std == 0.2
    assert variant.sensor.offset_std == paper.sensor.offset_std
    assert variant.tissue == paper.tissue
    (tmp_path / "child.toml").write_text('extends = "variant.toml"\n[sensor]\nquantum = 0.0\n')
    child = load_scenario(tmp_path / "child.toml")
    assert (child.sensor.noise_std, child.sensor.quantum) == (0.2, 0.0)


def test_a_missing_or_looping_extends_is_one_clear_error(tmp_path: Path) -> None:
    from edgecut.config import load_scenario
    from edgecut.exceptions import ConfigError

    (tmp_path / "orphan.toml").write_text('extends = "nowhere.toml"\n')
    with pytest.raises(ConfigError, match="nowhere.toml.*does not exist.*orphan.toml"):
        load_scenario(tmp_path / "orphan.toml")
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ConfigError, match="loops"):
        load_scenario(tmp_path / "a.toml")


@pytest.mark.parametrize(
    "name", ["harder_placement", "harder_thin_peel", "harder_stiff_pulp", "harder_noisy"]
)
def test_the_shipped_harder_scenarios_load_and_differ_from_the_paper(name: str) -> None:
    from edgecut.config import config_dir, load_scenario

    s = load_scenario(config_dir() / f"{name}.toml")
    assert s.name == name
    assert s.config_hash() != load_scenario().config_hash()


def test_the_control_table_holds_a_name_the_registry_checks() -> None:
    # The schema sits below the registry of controllers: it keeps the name, and whoever
    # runs the scenario checks it (tests/test_control.py, tests/test_protocol.py).
    assert Scenario.default().control.controller == "robust"
    assert scenario_from_dict(changed("control.controller", "servo-raw")).control.controller == (
        "servo-raw"
    )
    assert scenario_from_dict(changed("control.controller", "none")).control.controller == "none"
    with pytest.raises(ConfigError, match=r"control\.controller.*string"):
        scenario_from_dict(changed("control.controller", 3))


def test_the_control_table_does_not_change_the_trial_distributions_hash() -> None:
    other = scenario_from_dict(changed("control.controller", "paper-filtered"))
    assert other.config_hash() == Scenario.default().config_hash()
    assert other.to_dict()["control"] == {"controller": "paper-filtered"}


def test_every_shipped_scenario_file_loads_and_the_paper_consistent_ones_say_what_they_are() -> (
    None
):
    from edgecut.config import config_dir

    root = config_dir()
    scenarios = [
        p
        for p in sorted(root.rglob("*.toml"))
        if p.relative_to(root).parts[0] not in ("priors", "targets", "robots")
    ]
    assert len(scenarios) >= 20
    for path in scenarios:
        load_scenario(path)  # raises, naming the file, if one does not
    consistent = [
        root / "paper-consistent.toml",
        *sorted((root / "paper-consistent").glob("*.toml")),
    ]
    assert len(consistent) >= 10  # the chosen draw, the representative, 8 posterior draws
    assert "predictive draw p095, CHOSEN" in consistent[0].read_text(encoding="utf-8")
    names = set()
    for path in consistent:
        text = path.read_text(encoding="utf-8")
        assert text.startswith("# The paper-consistent world (issue 28), labelled for what it is.")
        assert "# Conditioned on: targets 'paper-all'" in text
        assert "priors 'mechanisms'" in text
        names.add(load_scenario(path).name)
    assert len(names) == len(consistent)  # no two worlds of one name
