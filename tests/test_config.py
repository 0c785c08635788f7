"""Tests for multiswipt.config: defaults, presets, one-line errors, overrides, YAML round trip.

Malformed scenarios live in ``tests/data/bad_scenarios/``; each starts with a comment
``# expect: <substring of the one-line error>``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from multiswipt.config import (
    PRESETS,
    PhysicsConfig,
    RewardConfig,
    Scenario,
    ScenarioError,
    apply_overrides,
    load_scenario,
    parse_override,
    preset,
    read_scenario_file,
    scenario_from_dict,
    scenario_to_yaml,
)

BAD_DIR = Path(__file__).parent / "data" / "bad_scenarios"
BAD_FILES = sorted(BAD_DIR.glob("*.yaml"))


def expected_message(path: Path) -> str:
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("# expect: "):
            return line[len("# expect: ") :]
    raise AssertionError(f"{path.name} has no '# expect:' line")


def one_line_error(func, *args, **kwargs) -> str:
    with pytest.raises(ScenarioError) as info:
        func(*args, **kwargs)
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert msg.strip() == msg and msg
    return msg


# ------------------------------------------------------------------------------ defaults
def test_physics_defaults_equal_model_notes():
    p = PhysicsConfig()
    expected = {
        "altitude_m": 5.0,
        "slot_s": 1.0,
        "horizon_slots": 30,
        "max_speed_mps": 30.0,
        "carrier_hz": 2.4e9,
        "los_a": 4.88,
        "los_b": 0.43,
        "eta_los_db": 0.1,
        "eta_nlos_db": 21.0,
        "beamwidth_rad": math.pi / 6,
        "antenna_gain_constant": 2.28,
        "noise_density_dbm_per_hz": -174.0,
        "bandwidth_hz": 1e6,
        "uav_transmit_power_w": 40.0,
        "terminal_transmit_power_w": 0.1,
        "power_split": 0.8,
        "min_rate_bps": 22e6,
        "harvest_max_w": 0.024,
        "harvest_a": 150.0,
        "harvest_b_w": 0.014,
        "task_probability": 0.5,
        "task_bits": 1e3,
        "cycles_per_bit": 100.0,
        "uplink_overhead_bits": 100.0,
        "downlink_bits": 1e3,
        "downlink_overhead_bits": 100.0,
        "uav_cpu_hz": 5e9,
        "terminal_cpu_hz": 1e9,
        "capacitance": 1e-28,
        "cpu_exponent": 3.0,
        "reserve_j": 10e-6,
        "daily_drain_w": 50e-6,
        "battery_max_j": 800e-6,
        "battery_min_j": 5e-6,
        "blade_power_w": 79.86,
        "induced_power_w": 88.63,
        "tip_speed_mps": 120.0,
        "hover_induced_velocity_mps": 4.03,
        "fuselage_drag_ratio": 0.6,
        "air_density_kg_m3": 1.225,
        "rotor_solidity": 0.05,
        "rotor_disc_area_m2": 0.503,
    }
    for key, value in expected.items():
        assert getattr(p, key) == pytest.approx(value, rel=1e-12), key
    assert p.beam_radius_m == pytest.approx(5 * math.tan(math.pi / 6))


def test_reward_and_scenario_defaults():
    r = RewardConfig()
    assert (
        r.energy_weight,
        r.fairness_weight,
        r.bias_weight,
        r.bias_base,
        r.charging_bonus,
        r.out_of_bound_penalty,
    ) == (0.3, 1.0, 0.5, 50.0, 300.0, 800.0)
    sc = Scenario()
    assert sc.layout.kind == "paper" and sc.layout.area_m == (-20.0, -20.0, 20.0, 20.0)
    assert sc.layout.terminal_count == 5
    assert (sc.layout.battery_init_low_fraction, sc.layout.battery_init_high_fraction) == (
        0.25,
        0.75,
    )
    assert sc.fleet.n_uavs == 1 and sc.fleet.depot_m == (0.0, 0.0)
    assert sc.observation.mode == "paper"


def test_presets():
    assert set(PRESETS) >= {"paper", "paper_text"}
    paper = preset("paper")
    assert paper.physics == PhysicsConfig() and paper.physics.altitude_m == 5.0
    text = preset("paper_text")
    assert text.physics.altitude_m == 10.0
    assert text.physics.model_copy(update={"altitude_m": 5.0}) == PhysicsConfig()
    # a file may start from a preset and override single keys, which merge into the preset
    sc = scenario_from_dict({"preset": "paper_text", "physics": {"slot_s": 1.0}})
    assert sc.physics.altitude_m == 10.0
    sc = scenario_from_dict({"preset": "paper_text", "physics": {"altitude_m": 7.5}})
    assert sc.physics.altitude_m == 7.5
    # the preset dict itself is not mutated by use
    assert PRESETS["paper"] == {}
    msg = one_line_error(preset, "paper_v2")
    assert "preset" in msg and "paper_v2" in msg


# ------------------------------------------------------------------------------ malformed files
def test_there_are_enough_bad_scenarios():
    assert len(BAD_FILES) >= 10


@pytest.mark.parametrize("path", BAD_FILES, ids=[p.stem for p in BAD_FILES])
def test_bad_scenario_file(path):
    msg = one_line_error(load_scenario, path)
    assert expected_message(path) in msg
    assert msg.startswith(str(path)), msg


def test_missing_file_and_directory(tmp_path):
    missing = tmp_path / "nope.yaml"
    msg = one_line_error(load_scenario, missing)
    assert str(missing) in msg and "no such scenario file" in msg
    msg = one_line_error(load_scenario, tmp_path)
    assert "directory" in msg


def test_unreadable_encoding(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    msg = one_line_error(load_scenario, path)
    assert str(path) in msg and "cannot read" in msg


def test_empty_file_is_the_default_scenario(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("", encoding="utf-8")
    sc = load_scenario(path)
    assert sc.name == "empty"
    assert sc.physics == PhysicsConfig()


def test_top_level_not_a_mapping_from_dict():
    msg = one_line_error(scenario_from_dict, ["physics"], source="cli")
    assert msg.startswith("cli: ") and "mapping" in msg


def test_several_errors_are_summarised_on_one_line():
    msg = one_line_error(scenario_from_dict, {"physics": {"altitude_m": -1, "slot_s": -1}})
    assert "physics.altitude_m" in msg and "(and 1 more)" in msg


@pytest.mark.parametrize(
    "key", ["altitude_m", "max_speed_mps", "uav_transmit_power_w", "bandwidth_hz"]
)
def test_non_finite_parameters_are_rejected(key):
    msg = one_line_error(scenario_from_dict, {"physics": {key: math.inf}})
    assert f"physics.{key}" in msg


# ------------------------------------------------------------------------------ --set overrides
def test_parse_override():
    assert parse_override("train.steps=20000") == (["train", "steps"], 20000)
    assert parse_override("physics.beamwidth_rad=0.5") == (["physics", "beamwidth_rad"], 0.5)
    assert parse_override("layout.area_m=[0, 0, 10, 10]") == (["layout", "area_m"], [0, 0, 10, 10])
    assert parse_override("name=") == (["name"], None)
    # YAML 1.1 alone would read these as strings.
    assert parse_override("physics.uav_cpu_hz=5e9") == (["physics", "uav_cpu_hz"], 5e9)
    assert parse_override("physics.capacitance=1e-28") == (["physics", "capacitance"], 1e-28)
    assert parse_override("fleet.region_margin_m=1_000") == (["fleet", "region_margin_m"], 1000)


def test_overrides_apply_and_validate():
    base = {"name": "x", "physics": {"altitude_m": 5.0}}
    data = apply_overrides(
        base,
        ["physics.altitude_m=10", "fleet.n_uavs=2", "layout.kind=poisson", "layout.n_terminals=8"],
    )
    assert base == {"name": "x", "physics": {"altitude_m": 5.0}}  # input untouched
    sc = scenario_from_dict(data)
    assert sc.physics.altitude_m == 10.0 and sc.fleet.n_uavs == 2 and sc.layout.n_terminals == 8


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("physics.altitudee_m=5", "physics.altitudee_m: unknown key"),
        ("physik.altitude_m=5", "physik: unknown key"),
        ("physics.altitude_m=-1", "physics.altitude_m: Input should be greater than 0"),
        ("physics.altitude_m=high", "physics.altitude_m: Input should be a valid number"),
        ("physics.beamwidth_rad=3", "physics.beamwidth_rad"),
        ("physics.battery_min_j=0.001", "physics.battery_min_j"),
        ("fleet.n_uavs=9", "fleet.n_uavs"),
        ("physics.altitude_m.x=3", "physics.altitude_m"),
    ],
)
def test_bad_override_values(override, expected):
    data = apply_overrides({"name": "x"}, [override])
    msg = one_line_error(scenario_from_dict, data, source="x.yaml")
    assert expected in msg


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("physics", "--set 'physics': expected KEY.PATH=VALUE"),
        ("=5", "expected KEY.PATH=VALUE"),
        ("physics.altitude_m=[1,", "--set physics.altitude_m: value '[1,' is not valid YAML"),
        ("name.x=1", "--set name.x: name is not a section"),
    ],
)
def test_bad_override_syntax(override, expected):
    msg = one_line_error(apply_overrides, {"name": "x"}, [override])
    assert expected in msg


def test_load_scenario_with_overrides(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("physics:\n  altitude_m: 7.0\n", encoding="utf-8")
    sc = load_scenario(path, ["physics.slot_s=0.5", "reward.bias_weight=0.25"])
    assert (sc.physics.altitude_m, sc.physics.slot_s, sc.reward.bias_weight) == (7.0, 0.5, 0.25)
    msg = one_line_error(load_scenario, path, ["physics.slot_s=-1"])
    assert msg.startswith(str(path)) and "physics.slot_s" in msg


# ------------------------------------------------------------------------------ round trip
ROUND_TRIP = [
    preset("paper"),
    preset("paper_text"),
    scenario_from_dict(
        {
            "name": "blobs",
            "seed": 4,
            "layout": {
                "kind": "blobs",
                "area_m": [-60, -60, 60, 60],
                "blob_counts": [8, 6, 5, 3],
                "seed": 3,
            },
            "fleet": {"n_uavs": 4},
            "observation": {"mode": "rich", "max_terminals": 12},
            "eval": {"seeds": [3, 5]},
            "agent": {"hyperparameters": {"lr": 1e-3}},
        }
    ),
    scenario_from_dict(
        {
            "name": "explicit",
            "layout": {"kind": "explicit", "coords_m": [[0, 0], [3.5, -2], [10, 10]]},
        }
    ),
]


@pytest.mark.parametrize("sc", ROUND_TRIP, ids=[s.name for s in ROUND_TRIP])
def test_yaml_round_trip(sc, tmp_path):
    text = scenario_to_yaml(sc)
    assert scenario_from_dict(yaml.safe_load(text)) == sc
    path = tmp_path / "resolved.yaml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path) == sc
    assert read_scenario_file(path)["name"] == sc.name
    # every default is written out
    assert set(yaml.safe_load(text)["physics"]) == set(PhysicsConfig.model_fields)
