"""The mission's [environment] table: presets as data, the parameters each vehicle's SITL boots with
(preset < [environment.params] < [vehicles.environment.params]), faults as timed parameter changes,
and --environment replacing the preset."""

from __future__ import annotations

import tomllib

import pytest

from groundstation.cli import build_parser
from groundstation.mission.presets import GNSS_ENABLE_PARAM, presets
from groundstation.mission.reader import parse_mission
from tests.groundstation.bad_inputs import DEMO


def _mission(extra: str, vehicle_env: str = ""):
    text = DEMO
    if vehicle_env:
        text = text.replace("instance = 0", "instance = 0\n[vehicles.environment]\n" + vehicle_env, 1)
    return parse_mission(tomllib.loads(text + "\n" + extra), "<test>")


def test_presets() -> None:
    table = presets()
    assert list(table) == ["ideal", "calm", "moderate", "rough"]
    assert table["ideal"] == {}  # today's behaviour: the SITL's own defaults
    for name in ("calm", "moderate", "rough"):
        assert table[name]["AHRS_EKF_TYPE"] == 3
    # Harder presets are harder in every disturbance; calm is the RTK grade.
    for key in ("SIM_WIND_SPD", "SIM_WIND_TURB", "SIM_TIDE_SPEED", "SIM_WAVE_SS"):
        assert table["calm"][key] < table["moderate"][key] < table["rough"][key], key
    assert table["calm"]["SIM_GPS1_FIXTYPE"] == 6 and table["moderate"]["SIM_GPS1_FIXTYPE"] == 3  # RTK, 3D


def test_no_environment_table_is_ideal() -> None:
    m = _mission("")
    assert m.environment.preset == "ideal" and m.environment.faults == ()
    assert all(m.sitl_defaults(v.id) == {} for v in m.vehicles)  # nothing written, nothing passed


def test_precedence_and_preset_override() -> None:
    m = _mission('[environment]\npreset = "calm"\nparams = { SIM_WIND_SPD = 4.0, SIM_ENV_SEED = 3 }\n',
                 "params = { SIM_WIND_SPD = 1.0 }")
    first, second = m.vehicles[0].id, m.vehicles[1].id
    assert m.sitl_defaults(first)["SIM_WIND_SPD"] == 1.0  # the vehicle's own
    assert m.sitl_defaults(second)["SIM_WIND_SPD"] == 4.0  # the mission's
    assert m.sitl_defaults(second)["SIM_TIDE_SPEED"] == presets()["calm"]["SIM_TIDE_SPEED"]
    rough = m.with_preset("rough")
    assert rough.sitl_defaults(second)["SIM_TIDE_SPEED"] == presets()["rough"]["SIM_TIDE_SPEED"]
    assert rough.sitl_defaults(second)["SIM_ENV_SEED"] == 3  # overrides stay over the new preset
    args = build_parser().parse_args(["run", "m.toml", "--environment", "moderate"])
    assert args.environment == "moderate"


def test_faults_become_timed_parameter_changes() -> None:
    m = _mission(
        "[[environment.faults]]\nat_s = 30.0\nvehicle = \"asv1\"\nkind = \"gnss_outage\"\nduration_s = 20.0\n"
        "[[environment.faults]]\nat_s = 10.0\nvehicle = \"asv1\"\nkind = \"thruster_degraded\"\n"
        "factor = 0.5\n"
        "thruster = \"starboard\"\nduration_s = 5.0\n"
        "[[environment.faults]]\nat_s = 12.0\nvehicle = \"quad1\"\nkind = \"rotor_degraded\"\nmotor = 3\n"
        "factor = 0.7\n"
    )
    assert m.fault_changes() == [
        (10.0, "asv1", "SIM_ENGINE_MUL", 0.5),
        (10.0, "asv1", "SIM_ENGINE_FAIL", 2.0),  # bit 1: the starboard thruster
        (12.0, "quad1", "SIM_ENGINE_MUL", 0.7),
        (12.0, "quad1", "SIM_ENGINE_FAIL", 4.0),  # bit 2: rotor 3
        (15.0, "asv1", "SIM_ENGINE_FAIL", 0.0),
        (30.0, "asv1", GNSS_ENABLE_PARAM, 0.0),
        (50.0, "asv1", GNSS_ENABLE_PARAM, 1.0),
    ]


def test_a_gnss_outage_may_overlap_a_degraded_thruster() -> None:
    m = _mission(
        "[[environment.faults]]\nat_s = 10.0\nvehicle = \"asv1\"\nkind = \"gnss_outage\"\nduration_s = 20.0\n"
        "[[environment.faults]]\nat_s = 15.0\nvehicle = \"asv1\"\nkind = \"thruster_degraded\"\n"
        "factor = 0.5\n"
    )
    assert len(m.environment.faults) == 2


@pytest.mark.parametrize("preset", ["ideal", "calm", "moderate", "rough"])
def test_every_preset_reads(preset: str) -> None:
    assert _mission(f'[environment]\npreset = "{preset}"\n').environment.preset == preset
