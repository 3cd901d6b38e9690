"""Quadcopter inner loops (autopilot/control/quad.py) on the default model, against the report's
figures (section 4.4: Fig. 10-13)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from autopilot import paramfile
from autopilot.control.quad import QuadAirframe, QuadController, QuadSetpoint, load_config, mix, yaw_headroom
from sitl.figures.quad import simulate, step_response_figures
from sitl.vehicles.quad import SimQuad


@pytest.fixture(scope="module")
def figures() -> dict[str, float]:
    return step_response_figures()


def test_position_steps_settle_like_fig_11(figures: dict[str, float]) -> None:
    # Report: a 1 m step in both horizontal axes "respond[s] in a steady way in 4 s"; the later
    # Y-only step gives "a small disturbance" in X.
    assert figures["position_north_settle_s"] <= 4.0
    assert figures["position_east_settle_s"] <= 4.0
    assert figures["position_east2_settle_s"] <= 4.0
    assert figures["position_north_disturbance_m"] < 0.1
    assert figures["position_altitude_dev_m"] < 0.05


def test_climb_settles_like_fig_12(figures: dict[str, float]) -> None:
    assert figures["climb_settle_s"] <= 5.0
    assert figures["climb_overshoot_m"] < 0.05
    assert figures["climb_horizontal_drift_m"] < 0.01


def test_attitude_steps_settle_like_fig_13(figures: dict[str, float]) -> None:
    for axis in ("roll", "pitch", "yaw"):
        assert figures[f"{axis}_settle_s"] <= 2.0, axis
    assert abs(figures["roll_overshoot_rad"]) < 0.05


def test_velocity_mode_tracks_a_speed_like_fig_10() -> None:
    # 0.5 m/s along 30 deg (eq. 59 with U_ref 0.5, psi_ref pi/6), yaw held at pi/6.
    vn, ve = 0.5 * math.cos(math.pi / 6), 0.5 * math.sin(math.pi / 6)
    log = simulate(lambda t: QuadSetpoint(horizontal="velocity", vn_mps=vn, ve_mps=ve, down_m=-10.0,
                                          yaw_rad=math.pi / 6), 15.0, down_m=-10.0)
    late = [s for s in log if s.time_s >= 10.0]
    assert max(abs(s.vn_mps - vn) for s in late) < 0.01
    assert max(abs(s.ve_mps - ve) for s in late) < 0.01
    assert max(abs(s.down_m + 10.0) for s in log) < 0.2  # dip while tilting into the step (0.13 m)


def test_climb_rate_and_yaw_rate_modes() -> None:
    log = simulate(lambda t: QuadSetpoint(vertical="climb_rate", vd_mps=-0.5, yaw_mode="rate",
                                          yaw_rate_radps=0.3), 10.0, down_m=-5.0)
    late = [s for s in log if s.time_s >= 5.0]
    assert max(abs(s.vd_mps + 0.5) for s in late) < 0.02
    assert max(abs(s.r_radps - 0.3) for s in late) < 0.02
    assert max(math.hypot(s.north_m, s.east_m) for s in log) < 0.1  # position hold at the origin


def test_takeoff_from_the_ground_and_land_again() -> None:
    quad = SimQuad.from_params()
    cfg = load_config()
    ctrl = QuadController(cfg.gains, cfg.airframe)
    for k in range(1500):
        sp = QuadSetpoint(down_m=-3.0 if k < 700 else 0.5)  # below ground: it must sit down and stay
        quad.step(ctrl.update(quad.nav(), sp, 0.01))
        if k == 600:
            assert not quad.landed and abs(quad.nav().down_m + 3.0) < 0.05
    assert quad.landed and quad.nav().down_m == 0.0


def test_mixer_respects_rotor_limits_and_yaw_headroom() -> None:
    airframe = load_config().airframe
    w = mix(airframe, 43.5, 6.25, 6.25, 2.25)
    assert all(0.0 <= wi <= 925.0 for wi in w)
    # Full yaw on top of a large roll demand: the headroom leaves roll intact (no rotor clamps).
    u4 = yaw_headroom(airframe, 15.0, 4.0, 0.0, 2.25)
    assert 0.0 <= u4 < 2.25
    ws = mix(airframe, 15.0, 4.0, 0.0, u4)
    assert all(0.0 <= wi <= 925.0 for wi in ws)
    kt, arm = airframe.thrust_coeff, airframe.arm_m
    assert kt * arm * (ws[3] ** 2 - ws[1] ** 2) == pytest.approx(4.0, rel=1e-9)


def test_deterministic_and_reset() -> None:
    cfg = load_config()

    def run(ctrl: QuadController) -> list[tuple[float, ...]]:
        quad = SimQuad.from_params(down_m=-5.0)
        out = []
        for k in range(300):
            sp = QuadSetpoint(north_m=1.0 if k > 50 else 0.0, down_m=-5.0, yaw_rad=0.4)
            quad.step(ctrl.update(quad.nav(), sp, 0.01))
            out.append(quad.state)
        return out

    ctrl = QuadController(cfg.gains, cfg.airframe)
    first = run(ctrl)
    ctrl.reset()
    assert run(ctrl) == first  # bit-identical after reset
    assert run(QuadController(cfg.gains, cfg.airframe)) == first


def test_bad_setpoints_and_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="horizontal"):
        QuadSetpoint(horizontal="hover")
    with pytest.raises(ValueError, match="yaw_mode"):
        QuadSetpoint(yaw_mode="heading")
    with pytest.raises(ValueError, match="down_m"):
        QuadSetpoint(down_m=math.nan)
    airframe = load_config().airframe
    with pytest.raises(ValueError, match="mass_kg"):
        dataclasses.replace(airframe, mass_kg=0.0)
    with pytest.raises(paramfile.ParamError, match="airframe"):
        paramfile.from_mapping(type(load_config()), {"gains": {}}, "x.toml")
    assert isinstance(airframe, QuadAirframe)
