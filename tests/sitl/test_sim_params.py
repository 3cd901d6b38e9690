"""The simulator's parameters in the SITL (in-process runner, no sockets): --defaults as ArduPilot's
defaults, --param-schedule at exact sim times, unknown names warned and ignored, faults acting on the
physics (a degraded thruster is slower by the model's own steady state; a weak rotor drops the quad),
disturbances reaching the vehicle, and the SIM_* values surviving a firmware reboot."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autopilot.parameters import ParameterTable, ParamSpec
from sitl.models.asv import terminal_surge_speed_mps
from sitl.paramfiles import read_defaults, read_schedule
from sitl.runner import SitlConfig, SitlRunner


def _runner(tmp_path: Path, vehicle: str = "asv", *, defaults: str = "", schedule: str = "") -> SitlRunner:
    files: dict[str, tuple[str, ...] | str | None] = {"defaults_files": (), "param_schedule": None}
    if defaults:
        (tmp_path / "d.parm").write_text(defaults)
        files["defaults_files"] = (str(tmp_path / "d.parm"),)
    if schedule:
        (tmp_path / "s.txt").write_text(schedule)
        files["param_schedule"] = str(tmp_path / "s.txt")
    config = SitlConfig(vehicle=vehicle, lockstep=True, tcp_port=-1, udp_out=(), state_dir="", **files)
    return SitlRunner(config)


@pytest.mark.parametrize(
    ("text", "reader", "expect"),
    [
        ("SIM_WIND_SPD\n", read_defaults, ":1: expected NAME VALUE"),
        ("# c\nSIM_WIND_SPD fast\n", read_defaults, ":2: VALUE 'fast' is not a number"),
        ("sim_wind 1\n", read_defaults, ":1: NAME 'sim_wind' is not a parameter name"),
        ("SIM_WIND_SPD nan\n", read_defaults, "is not finite"),
        ("10 SIM_WIND_SPD\n", read_schedule, ":1: expected T_S NAME VALUE"),
        ("-1 SIM_WIND_SPD 3\n", read_schedule, "T_S -1 is outside"),
        ("soon SIM_WIND_SPD 3\n", read_schedule, "T_S 'soon' is not a number"),
    ],
)
def test_bad_lines_name_file_line_and_field(tmp_path: Path, text: str, reader, expect: str) -> None:
    path = tmp_path / "f.parm"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        reader(str(path))
    assert str(path) in str(err.value) and expect in str(err.value)


def test_parm_formats_and_schedule_order(tmp_path: Path) -> None:
    path = tmp_path / "f.parm"
    path.write_text("SIM_WIND_SPD,5  # MAVProxy writes commas\nSIM_WIND_DIR   90\n\n")
    got = [(p.name, p.value) for p in read_defaults(str(path))]
    assert got == [("SIM_WIND_SPD", 5.0), ("SIM_WIND_DIR", 90.0)]
    path.write_text("20 A_B 1\n10 A_B 2\n10 C_D 3\n")
    got = [(p.time_s, p.name) for p in read_schedule(str(path))]
    assert got == [(10.0, "A_B"), (10.0, "C_D"), (20.0, "A_B")]


def test_set_default_is_a_default_not_a_saved_change() -> None:
    table = ParameterTable([ParamSpec("X_GAIN", 1.0, 0.0, 10.0)])
    assert table.set_default("X_GAIN", 4.0).accepted
    assert table.get("X_GAIN") == 4.0 and table.changed() == {}  # the state file keeps nothing
    table.set("X_GAIN", 6.0)
    assert table.changed() == {"X_GAIN": 6.0}
    table.set_default("X_GAIN", 3.0)  # a value already changed (a saved one) stays
    assert table.get("X_GAIN") == 6.0
    assert table.set_default("X_GAIN", 50.0).reason  # constrained to the range, and said so
    assert not table.set_default("NOPE", 1.0).accepted


def test_defaults_and_unknown_names(tmp_path: Path) -> None:
    r = _runner(tmp_path, defaults="SIM_WIND_SPD 4\nSIM_NOT_A_PARAM 1\nSIM_WIND_TURB 99\n",
                schedule="5 SIM_ALSO_UNKNOWN 1\n")
    p = r.firmware.params
    assert p.get("SIM_WIND_SPD") == 4.0 and p.changed() == {}
    assert p.get("SIM_WIND_TURB") == 20.0  # the range's top
    text = "\n".join(r.warnings)
    assert "SIM_NOT_A_PARAM" in text and "ignored" in text and "SIM_ALSO_UNKNOWN" in text
    assert "SIM_WIND_TURB 99 outside" in text
    assert r.disturbances.wind is not None  # the defaults configured the environment


def test_schedule_applies_at_the_exact_step(tmp_path: Path) -> None:
    r = _runner(tmp_path, schedule="0.25 SIM_ENGINE_MUL 0.5\n0.25 SIM_ENGINE_FAIL 3\n1 SIM_ENGINE_FAIL 0\n")
    p = r.firmware.params
    seen = []
    for _ in range(120):
        r.step()
        seen.append((round(r.sim_time_s, 6), p.get("SIM_ENGINE_FAIL")))
    # Set before the step that starts at 0.25 s (the 26th), reset before the one at 1.0 s.
    assert seen[24] == (0.25, 0.0) and seen[25] == (0.26, 3.0)
    assert seen[99] == (1.0, 3.0) and seen[100] == (1.01, 0.0)


def _asv_speed(r: SitlRunner, seconds: float) -> float:
    for _ in range(int(round(seconds / r.dt_s))):
        r.step()
    return r.vehicle.x[3]


def test_degraded_thrusters_are_slower_by_the_models_steady_state(tmp_path: Path) -> None:
    factor = 0.4
    r = _runner(tmp_path, schedule=f"60 SIM_ENGINE_MUL {factor}\n60 SIM_ENGINE_FAIL 3\n")
    r.firmware.update = lambda nav, dt: [60.0, 60.0]  # both thrusters held at 60 %: open loop
    healthy = _asv_speed(r, 60.0)
    thrust = sum(r.vehicle.thrusts_n)
    degraded = _asv_speed(r, 60.0)
    params = r.vehicle.params
    # The hull's terminal speed for the thrust it gets (surge damping balance): 60 s is > 10 time
    # constants, so within 0.5 %.
    assert healthy == pytest.approx(terminal_surge_speed_mps(params, thrust), rel=5e-3)
    assert degraded == pytest.approx(terminal_surge_speed_mps(params, factor * thrust), rel=5e-3)
    assert degraded < 0.8 * healthy


def test_weak_rotor_drops_the_quad(tmp_path: Path) -> None:
    r = _runner(tmp_path, "quad", schedule="0 SIM_ENGINE_MUL 0.5\n0 SIM_ENGINE_FAIL 1\n")
    hover = r.vehicle.params.hover_rotor_speed_radps
    r.vehicle.set_state([0.0, 0.0, -10.0] + [0.0] * 9, [hover] * 4)
    r.firmware.update = lambda nav, dt: [hover] * 4
    for _ in range(20):
        r.step()
    # Rotor 1 at half thrust: an eighth of the weight is missing, so the vehicle sinks at g/8 (eq. 35,
    # 10 % for the tilt it starts), and it leaves level (the pitch torque of eq. 45; the report's rotor
    # inertia precesses it at once into roll, so only the tilt's existence is asserted).
    qp = r.vehicle.params
    state = r.vehicle.state
    assert state[2] - (-10.0) == pytest.approx(0.5 * qp.gravity_mps2 / 8.0 * 0.2**2, rel=0.1)
    assert math.hypot(state[6], state[7]) > 1e-5


def test_disturbances_reach_the_vehicle_only_when_on(tmp_path: Path) -> None:
    r = _runner(tmp_path)
    r.firmware.update = lambda nav, dt: [0.0, 0.0]
    for _ in range(10):
        r.step()
    assert not r.disturbances.active and r.vehicle.current.north_mps == 0.0
    r.firmware.params.set("SIM_TIDE_SPEED", 0.2)
    r.firmware.params.set("SIM_TIDE_DIR", 90.0)  # from the east: flows west
    r.step()
    assert r.vehicle.current.east_mps == pytest.approx(-0.2) and abs(r.vehicle.current.north_mps) < 1e-12
    r.firmware.params.set("SIM_TIDE_SPEED", 0.0)
    r.firmware.params.set("SIM_WAVE_ENABLE", 3)
    r.firmware.params.set("SIM_WAVE_SS", 2)
    seen = []
    for _ in range(300):
        r.step()
        seen.append(r.vehicle.current.north_mps)
    # The waves come from the north (SIM_WAVE_DIR 0): their orbital velocity carries the hull north-south
    # (sea state 2: H_s 0.3 m at 2.7 s, so tenths of a m/s) and never east-west.
    assert 0.05 < max(abs(v) for v in seen) < 1.0 and abs(r.vehicle.current.east_mps) < 1e-9


def test_sim_parameters_survive_a_reboot(tmp_path: Path) -> None:
    r = _runner(tmp_path, defaults="SIM_WIND_SPD 3\n")
    r.firmware.params.set("SIM_TIDE_SPEED", 0.3)
    r.reboot()
    p = r.firmware.params
    assert p.get("SIM_TIDE_SPEED") == 0.3 and p.get("SIM_WIND_SPD") == 3.0
    assert p.spec("SIM_WIND_SPD").default == 3.0  # --defaults again on the new firmware


@pytest.mark.parametrize("vehicle", ["asv", "quad"])
def test_the_physics_is_bit_identical_while_everything_is_off(tmp_path: Path, vehicle: str) -> None:
    """The ideal preset's promise at the physics level: a runner with every SIM_* parameter at its default
    (given explicitly as --defaults, too) steps its vehicle exactly as a bare vehicle stepped alone."""
    from sitl.environment.params import ENVIRONMENT_SPECS
    from sitl.faults import FAULT_SPECS
    from sitl.vehicles import make_vehicle

    every_default = "".join(f"{s.name} {s.default:g}\n" for s in (*ENVIRONMENT_SPECS, *FAULT_SPECS))
    r = _runner(tmp_path, vehicle, defaults=every_default)
    bare = make_vehicle(vehicle, physics_dt_s=r.dt_s)
    if vehicle == "quad":
        hover = bare.params.hover_rotor_speed_radps
        command = [hover * 1.01, hover, hover * 0.99, hover]  # climbing and yawing: every state moves
        for v in (r.vehicle, bare):
            v.set_state([0.0, 0.0, -5.0] + [0.0] * 9, [hover] * 4)
    else:
        command = [70.0, 40.0]  # turning: every state moves
    r.firmware.update = lambda nav, dt: command
    for _ in range(500):
        r.step()
        bare.step(command)
    state = r.vehicle.x if vehicle == "asv" else r.vehicle.state
    assert list(state) == list(bare.x if vehicle == "asv" else bare.state)
    assert not r.disturbances.active
