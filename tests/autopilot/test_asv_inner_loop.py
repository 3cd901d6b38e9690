"""ASV inner loops (autopilot.control.asv) on the simulated MEDUSA: report Fig. 7 / 8 figures."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autopilot import PARAMS_DIR, paramfile
from autopilot.control.asv import AsvController, AsvGains, CommandQuantiser, mix, pct_to_thrust, thrust_to_pct
from autopilot.nav import NavState
from autopilot.paramfile import ParamError
from sitl.environment import Current
from sitl.figures.asv import rise_time_s, step_response_figures
from sitl.vehicles.asv import SimAsv

# "No steady-state error": mean |error| over the last 5 s of the 25 s stair below 0.1 deg for the
# heading (the thrusters' 1 % resolution is ~0.2 N) and below 1 % of the 0.2 m/s step for the speed.
HEADING_SSE_TOL_DEG = 0.1
SPEED_SSE_TOL_MPS = 0.002


def nav_at(yaw_rad: float = 0.0, vn: float = 0.0, ve: float = 0.0, r: float = 0.0) -> NavState:
    return NavState(0.0, 0.0, 0.0, 0.0, vn, ve, 0.0, 0.0, 0.0, yaw_rad, 0.0, 0.0, r)


def closed_loop(sim: SimAsv, ctl: AsvController, heading_rad: float, speed_mps: float, duration_s: float,
                control_dt_s: float = 0.1) -> list[NavState]:
    per = round(control_dt_s / sim.physics_dt_s)
    out = []
    for _ in range(round(duration_s / control_dt_s)):
        cmd = ctl.update(sim.nav(), heading_rad, speed_mps, control_dt_s)
        for _ in range(per):
            sim.step(cmd)
        out.append(sim.nav())
    return out


def test_default_medusa_meets_the_report_step_figures() -> None:
    """Fig. 7: 10 deg heading step rises (10-90 %) in <= 10 s; Fig. 8: 0.2 m/s speed step in <= 8 s;
    both without steady-state error and with < 10 % overshoot."""
    fig = step_response_figures("medusa", "medusa")
    assert fig["heading_rise_s"] <= 10.0
    assert fig["heading_sse_deg"] < HEADING_SSE_TOL_DEG
    assert fig["heading_overshoot_pct"] < 10.0
    assert fig["speed_rise_s"] <= 8.0
    assert fig["speed_sse_mps"] < SPEED_SSE_TOL_MPS
    assert fig["speed_overshoot_pct"] < 10.0
    # Same response stepping down as up (report 4.2.1; hull symmetry): within 5 %.
    assert abs(fig["heading_down_rise_s"] - fig["heading_rise_s"]) < 0.05 * fig["heading_rise_s"]
    # Stopping from 0.2 m/s the signed-speed loop does not drive the boat astern (< 0.02 m/s).
    assert fig["speed_stop_reverse_mps"] < 0.02


def test_cole2018_set_is_stable_with_its_gains() -> None:
    fig = step_response_figures("medusa-cole2018", "medusa-cole2018")
    assert fig["heading_rise_s"] <= 10.0 and fig["heading_sse_deg"] < HEADING_SSE_TOL_DEG
    assert fig["speed_rise_s"] <= 8.0 and fig["speed_sse_mps"] < SPEED_SSE_TOL_MPS
    # A 90 deg turn at top speed settles: the Munk moment destabilises the bare hull most there.
    sim = SimAsv.from_params("medusa-cole2018")
    ctl = AsvController.from_params("medusa-cole2018")
    closed_loop(sim, ctl, 0.0, 1.0, 20.0)
    trace = closed_loop(sim, ctl, math.radians(90.0), 1.0, 30.0)
    assert all(abs(math.degrees(n.yaw_rad) - 90.0) < 0.5 for n in trace[-50:])


@pytest.mark.parametrize("speed_mps", [0.25, 1.0])
def test_medusa_large_turns_settle_at_other_speeds(speed_mps: float) -> None:
    """90 deg turn at low speed and at the 1 m/s top speed: within 0.5 deg after 25 s, < 10 % overshoot."""
    sim = SimAsv.from_params("medusa")
    ctl = AsvController.from_params("medusa")
    closed_loop(sim, ctl, 0.0, speed_mps, 30.0)
    trace = closed_loop(sim, ctl, math.radians(90.0), speed_mps, 30.0)
    yaw_deg = [math.degrees(n.yaw_rad) for n in trace]
    assert max(yaw_deg) < 99.0
    assert all(abs(y - 90.0) < 0.5 for y in yaw_deg[-50:])


def test_speed_reference_is_clipped_to_the_top_speed() -> None:
    sim = SimAsv.from_params("medusa")
    ctl = AsvController.from_params("medusa")
    assert ctl.gains.speed_max_mps == 1.0
    trace = closed_loop(sim, ctl, 0.0, 3.0, 40.0)
    assert all(abs(n.ground_speed_mps - 1.0) < 0.01 for n in trace[-50:])


def test_speed_is_held_over_ground_in_a_head_current() -> None:
    """Eq. 54 is ground speed: against a 0.3 m/s current the hull makes 0.8 m/s through the water."""
    sim = SimAsv.from_params("medusa", current=Current(north_mps=-0.3))
    ctl = AsvController.from_params("medusa")
    trace = closed_loop(sim, ctl, 0.0, 0.5, 60.0)
    assert all(abs(n.ground_speed_mps - 0.5) < 0.005 for n in trace[-50:])
    assert abs(sim.x[3] - 0.8) < 0.005


def test_mixer_signs_and_thrust_curve_inverse() -> None:
    """Positive u1 (yaw moment) -> more port thrust; % is the inverse of F = F_max (x/100)^2."""
    assert abs(thrust_to_pct(9.0, 36.0) - 50.0) < 1e-12
    assert thrust_to_pct(-9.0, 36.0) == -thrust_to_pct(9.0, 36.0)
    port, stbd = mix(1.0, 10.0, arm_m=0.15, thrust_max_n=36.0)
    assert port > stbd > 0.0
    f_p, f_s = 36.0 * (port / 100.0) ** 2, 36.0 * (stbd / 100.0) ** 2
    assert abs(f_p + f_s - 10.0) < 1e-9 and abs(0.15 * (f_p - f_s) - 1.0) < 1e-9
    # Saturation: the heading differential survives, the common (speed) part gives way.
    port, stbd = mix(6.0, 72.0, arm_m=0.15, thrust_max_n=36.0)
    f_p, f_s = (36.0 * math.copysign((x / 100.0) ** 2, x) for x in (port, stbd))
    assert port == 100.0 and abs(0.15 * (f_p - f_s) - 6.0) < 1e-9


def test_heading_error_is_wrapped_and_derivative_acts_on_yaw_rate() -> None:
    ctl = AsvController.from_params("medusa")
    ctl.update(nav_at(yaw_rad=math.radians(-179.0)), math.radians(179.0), 0.0, 0.1)
    assert ctl.u1_nm < 0.0  # the short way round, through +-180 deg
    e = math.radians(-2.0)  # inside the 2 deg integration zone, so one step of integral too
    assert abs(ctl.u1_nm - (ctl.gains.heading.kp * e + ctl.gains.heading.ki * e * 0.1)) < 1e-9
    ctl.reset()
    ctl.update(nav_at(r=0.1), 0.0, 0.0, 0.1)
    assert abs(ctl.u1_nm + ctl.gains.heading.kd * 0.1) < 1e-9


def test_reset_clears_the_integrators_and_bad_references_do_not_crash() -> None:
    ctl = AsvController.from_params("medusa")
    for _ in range(20):
        ctl.update(nav_at(vn=0.48), 0.01, 0.5, 0.1)
    ref = ctl.speed_ref_filtered_mps
    assert ref is not None and 0.48 < ref < 0.5  # filtered, starting from the measured 0.48
    assert ctl.speed_pid.integral != 0.0 and ctl.heading_pid.integral != 0.0
    ctl.reset()
    assert ctl.speed_pid.integral == 0.0 and ctl.heading_pid.integral == 0.0
    assert ctl.speed_ref_filtered_mps is None
    port, stbd = ctl.update(nav_at(yaw_rad=0.3), math.nan, math.inf, 0.1)
    assert math.isfinite(port) and math.isfinite(stbd) and abs(port) <= 100.0 and abs(stbd) <= 100.0


def test_rise_time_measurement() -> None:
    t = [0.1 * k for k in range(101)]
    y = [min(1.0, max(0.0, ti - 1.0)) for ti in t]  # ramp from t = 1 s to t = 2 s
    assert abs(rise_time_s(t, y, 0.0, 1.0) - 0.8) < 1e-9


def test_gain_sets_load() -> None:
    for name in ("medusa", "medusa-cole2018"):
        g = paramfile.load(AsvGains, PARAMS_DIR, name)
        assert g.heading.kp > 0.0 and g.speed.kp > 0.0 and g.speed_max_mps == 1.0
    assert paramfile.load(AsvGains, PARAMS_DIR, "medusa-cole2018").arm_m == 0.25


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("kp = 8.0", 'kp = "fast"', "heading.kp"),
        ("speed_max_mps = 1.0", "speed_max_mps = -1.0", "speed_max_mps"),
        ("thrust_max_n = 36.0", "", "thrust_max_n"),
    ],
)
def test_malformed_gain_file_names_the_field(tmp_path: Path, old: str, new: str, field: str) -> None:
    text = (PARAMS_DIR / "medusa.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ParamError, match=field.replace(".", r"\.")):
        paramfile.load_file(AsvGains, path)


@pytest.mark.parametrize("wanted_n", [0.1, -0.1, 3.3, 20.05])
def test_command_quantiser_delivers_the_wanted_mean_thrust(wanted_n: float) -> None:
    """Whole percent, nothing inside the 8.6 % dead-zone, yet the mean thrust over 10 s at 10 Hz is
    the wanted one within 1 % (a 0.1 N wish sits far inside the dead-zone's 0.29 N step)."""
    qz = CommandQuantiser(1.0, 8.6, 36.0)
    pct = thrust_to_pct(wanted_n, 36.0)
    sent = [qz(pct) for _ in range(100)]
    assert all(s == round(s) and (s == 0.0 or abs(s) >= 9.0) for s in sent)
    mean_n = sum(pct_to_thrust(s, 36.0) for s in sent) / len(sent)
    assert abs(mean_n - wanted_n) < 0.01 * abs(wanted_n)
