"""Physical facts of the quadcopter model (sitl/models/quad.py, sitl/models/rotor.py and
sitl/vehicles/quad.py)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from autopilot import paramfile
from autopilot.control.quad import QuadController, QuadSetpoint, load_config, mix
from sitl import PARAMS_DIR
from sitl.environment import Wind
from sitl.models.quad import QuadParams, control_inputs, derivatives, rotation_body_to_ned
from sitl.vehicles import make_vehicle
from sitl.vehicles.quad import SimQuad

G = 9.81


@pytest.fixture(scope="module")
def params() -> QuadParams:
    return paramfile.load(QuadParams, PARAMS_DIR, "quad-cole2018")


def _run(quad: SimQuad, rotors: list[float], seconds: float) -> None:
    for _ in range(round(seconds / quad.physics_dt_s)):
        quad.step(rotors)


def test_parameters_are_the_reports(params: QuadParams) -> None:
    assert (params.mass_kg, params.arm_m, params.thrust_coeff, params.drag_torque_coeff) == (
        1.4, 0.56, 1.3328e-5, 1.3858e-6)
    assert (params.drag_x, params.drag_y, params.drag_z) == (0.16481, 0.31892, 1.1e-6)
    inertia = (params.jx_kgm2, params.jy_kgm2, params.jz_kgm2, params.rotor_inertia_kgm2)
    assert inertia == (0.05, 0.05, 0.24, 0.044)
    assert (params.rotor_speed_min_radps, params.rotor_speed_max_radps) == (0.0, 925.0)
    with pytest.raises(paramfile.ParamError, match="quad-cole2018"):
        paramfile.load(QuadParams, PARAMS_DIR, "no-such-quad")


def test_hover_thrust_equals_weight(params: QuadParams) -> None:
    w = params.hover_rotor_speed_radps
    assert w == pytest.approx(507.56, abs=0.01)  # docs/reference/report-code.md: hover ~507 rad/s
    assert control_inputs(params, [w] * 4)[0] == pytest.approx(params.mass_kg * G, rel=1e-12)
    quad = SimQuad(params, down_m=-10.0)
    quad.rotors.reset([w] * 4)
    _run(quad, [w] * 4, 20.0)
    nav = quad.nav()
    assert abs(nav.down_m + 10.0) < 1e-9 and abs(nav.vd_mps) < 1e-9
    assert not quad.landed
    assert quad.actuator_outputs() == pytest.approx((w, w, w, w), abs=1e-12)


def test_closed_loop_hover_holds_altitude_on_hover_rotor_speed(params: QuadParams) -> None:
    cfg = load_config()
    ctrl = QuadController(cfg.gains, cfg.airframe)
    quad = SimQuad(params, down_m=-5.0)
    sp = QuadSetpoint(down_m=-5.0)
    for _ in range(1000):
        quad.step(ctrl.update(quad.nav(), sp, 0.01))
    assert abs(quad.nav().down_m + 5.0) < 0.01
    for w in quad.actuator_outputs():
        assert w == pytest.approx(params.hover_rotor_speed_radps, abs=0.5)


def test_zero_thrust_falls_at_g(params: QuadParams) -> None:
    quad = SimQuad(params, down_m=-100.0)
    _run(quad, [0.0] * 4, 3.0)
    nav = quad.nav()
    # K_dz = 1.1e-6 kg/s: drag changes a 3 s fall by ~1e-6 relative.
    assert nav.vd_mps == pytest.approx(G * 3.0, rel=1e-5)
    assert nav.down_m == pytest.approx(-100.0 + 0.5 * G * 9.0, rel=1e-5)
    assert (nav.north_m, nav.east_m) == (0.0, 0.0)


@pytest.mark.parametrize("yaw_rad", [0.0, math.pi / 6])
def test_kinetic_energy_decays_without_input(params: QuadParams, yaw_rad: float) -> None:
    # No gravity so that only drag acts; level, rotors stopped, initial velocity in all three axes.
    p = dataclasses.replace(params, gravity_mps2=0.0)
    quad = SimQuad(p, down_m=-50.0, yaw_rad=yaw_rad)
    quad.set_state([0, 0, -50.0, 3.0, -2.0, 1.0, 0, 0, yaw_rad, 0, 0, 0])

    def ke() -> float:
        s = quad.state
        return 0.5 * p.mass_kg * (s[3] ** 2 + s[4] ** 2 + s[5] ** 2)

    last = ke()
    for _ in range(2000):
        quad.step([0.0] * 4)
        now = ke()
        assert now < last
        last = now
    if yaw_rad == 0.0:
        # Level, body axes = NED axes: each velocity decays as exp(-K t/m).
        s = quad.state
        assert s[3] == pytest.approx(3.0 * math.exp(-p.drag_x * 20.0 / p.mass_kg), rel=1e-8)
        assert s[4] == pytest.approx(-2.0 * math.exp(-p.drag_y * 20.0 / p.mass_kg), rel=1e-8)


def test_rotation_stays_orthonormal_and_momentum_is_conserved(params: QuadParams) -> None:
    # Torque-free tumbling for 60 s (no gravity, rotors stopped): R must stay orthonormal and the
    # world-frame angular momentum and the rotational energy must be conserved.
    p = dataclasses.replace(params, gravity_mps2=0.0)
    quad = SimQuad(p, down_m=-50.0)
    quad.set_state([0, 0, -50.0, 0, 0, 0, 0.0, 0.0, 0.0, 1.0, 0.5, 3.0])
    jx, jy, jz = p.jx_kgm2, p.jy_kgm2, p.jz_kgm2

    def momentum() -> tuple[list[float], float]:
        s = quad.state
        r = rotation_body_to_ned(s[6], s[7], s[8])
        hb = (jx * s[9], jy * s[10], jz * s[11])
        hg = [sum(r[i][k] * hb[k] for k in range(3)) for i in range(3)]
        energy = 0.5 * (jx * s[9] ** 2 + jy * s[10] ** 2 + jz * s[11] ** 2)
        return hg, energy

    h0, e0 = momentum()
    for k in range(6000):
        quad.step([0.0] * 4)
        if k % 100 == 0:
            s = quad.state
            r = rotation_body_to_ned(s[6], s[7], s[8])
            for i in range(3):
                for j in range(3):
                    dot = sum(r[i][k2] * r[j][k2] for k2 in range(3))
                    assert abs(dot - (1.0 if i == j else 0.0)) < 1e-12
    h1, e1 = momentum()
    assert max(abs(a - b) for a, b in zip(h0, h1, strict=True)) < 1e-6 * math.hypot(*h0)
    assert e1 == pytest.approx(e0, rel=1e-5)
    assert quad.state[8] > 100.0  # it really spun: many yaw turns


def test_gyroscopic_torque_sign_and_size(params: QuadParams) -> None:
    # Rotors 1, 3 (spinning about -z_B) faster than 2, 4: with q > 0 the rotors' momentum gives
    # p-dot = +J_r*Omega*q/Jx (no roll torque from thrust: w2 = w4).
    w = [600.0, 400.0, 600.0, 400.0]
    x = [0, 0, -10, 0, 0, 0, 0, 0, 0, 0.0, 0.2, 0.0]
    d = derivatives(params, x, w, Wind())
    omega = 600.0 - 400.0 + 600.0 - 400.0
    assert d[9] == pytest.approx(params.rotor_inertia_kgm2 * omega * 0.2 / params.jx_kgm2, rel=1e-12)
    # Yaw torque of the same speeds: K_d (w1^2 - w2^2 + w3^2 - w4^2) / Jz.
    assert d[11] == pytest.approx(params.drag_torque_coeff * 2 * (600.0**2 - 400.0**2) / params.jz_kgm2)


def _fly_box(params: QuadParams, physics_dt_s: float, corners: list[tuple[float, float, float, float]]
             ) -> list[tuple[float, float, float]]:
    """60 s closed loop from hover at 5 m around ``corners`` (north, east, down, yaw), 10 s each; the
    controller runs at 0.01 s whatever the physics step. Positions every 0.5 s."""
    cfg = load_config()
    quad = SimQuad(params, physics_dt_s=physics_dt_s, down_m=-5.0)
    quad.rotors.reset([params.hover_rotor_speed_radps] * 4)
    ctrl = QuadController(cfg.gains, cfg.airframe)
    sub = round(0.01 / physics_dt_s)
    out = []
    for k in range(6000):
        n, e, d, yaw = corners[(k // 1000) % len(corners)]
        cmd = ctrl.update(quad.nav(), QuadSetpoint(north_m=n, east_m=e, down_m=d, yaw_rad=yaw), 0.01)
        for _ in range(sub):
            quad.step(cmd)
        if k % 50 == 49:
            nav = quad.nav()
            out.append((nav.north_m, nav.east_m, nav.down_m))
    return out


def test_halving_the_step_changes_a_60s_trajectory_little(params: QuadParams) -> None:
    # Default model, 4 m box legs with climbs at yaw 0: halving the physics step (0.01 ->
    # 0.005 s) moves the trajectory by less than 2 mm (measured 0.6 mm).
    box = [(0.0, 0.0, -5.0, 0.0), (4.0, 0.0, -6.0, 0.0), (4.0, 4.0, -4.0, 0.0), (0.0, 4.0, -5.0, 0.0)]
    a, b = _fly_box(params, 0.01, box), _fly_box(params, 0.005, box)
    assert max(math.dist(pa, pb) for pa, pb in zip(a, b, strict=True)) < 2e-3
    assert math.dist(a[-1], box[1][:3]) < 0.05  # and it did fly the box (60 s ends on leg 2)


def test_halving_the_step_with_yaw_manoeuvres_needs_a_small_rotor_inertia(params: QuadParams) -> None:
    # With yaw steps the rotor-speed difference Omega is large, and the report's J_r = 0.044 kg m^2
    # turns the gyroscopic coupling into an undamped nutation at several hundred rad/s, far above
    # the 100 Hz controller: trajectories then depend on the step at the 0.1 m level (documented in
    # docs/quad-step-response.md). With a rotor-sized J_r the same flight agrees to 1 um.
    box = [(0.0, 0.0, -5.0, 0.0), (4.0, 0.0, -6.0, 0.5), (4.0, 4.0, -4.0, 1.5), (0.0, 4.0, -5.0, -2.0)]
    small = dataclasses.replace(params, rotor_inertia_kgm2=6e-5)
    a, b = _fly_box(small, 0.01, box), _fly_box(small, 0.005, box)
    assert max(math.dist(pa, pb) for pa, pb in zip(a, b, strict=True)) < 1e-6
    assert math.dist(a[-1], box[1][:3]) < 0.05


def test_mixer_round_trip(params: QuadParams) -> None:
    airframe = load_config().airframe
    cases = [(13.734, 0.0, 0.0, 0.0), (20.0, 1.5, -2.0, 0.5), (10.0, -0.7, 0.9, -0.4), (25.0, 2.0, 1.0, 0.8)]
    for u in cases:
        w = mix(airframe, *u)
        assert all(0.0 < wi < 925.0 for wi in w)
        assert control_inputs(params, w) == pytest.approx(u, rel=1e-9, abs=1e-12)
    # Saturated: each w^2 clamped to [0, 925^2].
    w = mix(airframe, 43.5, 6.25, -6.25, 2.25)
    assert all(0.0 <= wi <= 925.0 for wi in w) and min(w) == 0.0 and max(w) == 925.0


def test_wind_drifts_an_unattended_hover_downwind(params: QuadParams) -> None:
    wind = Wind(north_mps=2.0, east_mps=-1.0)
    quad = SimQuad(params, down_m=-20.0, wind=wind)
    w = params.hover_rotor_speed_radps
    quad.rotors.reset([w] * 4)
    _run(quad, [w] * 4, 30.0)
    nav = quad.nav()
    # Level and at yaw 0 the drag is K (wind - v): v -> wind with time constant m/K.
    m = params.mass_kg
    assert nav.vn_mps == pytest.approx(2.0 * (1.0 - math.exp(-params.drag_x * 30.0 / m)), rel=1e-6)
    assert nav.ve_mps == pytest.approx(-1.0 * (1.0 - math.exp(-params.drag_y * 30.0 / m)), rel=1e-6)
    assert nav.north_m > 30.0 and nav.east_m < -20.0
    assert abs(nav.down_m + 20.0) < 1e-6


def test_the_ground_holds_a_landed_vehicle(params: QuadParams) -> None:
    quad = SimQuad(params)
    assert quad.landed
    w = params.hover_rotor_speed_radps
    for rotors in ([0.0] * 4, [0.9 * w] * 4, [0.9 * w, 0.8 * w, 0.9 * w, 0.95 * w]):
        _run(quad, rotors, 3.0)
        nav = quad.nav()
        assert quad.landed and nav.down_m == 0.0 and nav.vd_mps == 0.0
        assert (nav.north_m, nav.east_m, nav.roll_rad, nav.pitch_rad) == (0.0, 0.0, 0.0, 0.0)
    _run(quad, [1.1 * w] * 4, 1.0)
    assert not quad.landed and quad.nav().down_m < -0.5
    # Fall back: it stops at the ground and does not sink below it.
    _run(quad, [0.0] * 4, 3.0)
    assert quad.landed and quad.nav().down_m == 0.0
    with pytest.raises(ValueError, match="down_m"):
        SimQuad(params, down_m=1.0)


def test_rotor_limits_lag_and_bad_commands(params: QuadParams) -> None:
    quad = SimQuad.from_params(down_m=-10.0)
    quad.step([2000.0, -5.0, math.nan, 500.0])
    assert quad.actuator_outputs() == (925.0, 0.0, 0.0, 500.0)
    with pytest.raises(ValueError, match="4 rotor speeds"):
        quad.step([500.0] * 3)
    tau = params.motor_time_constant_s
    lagged = SimQuad.from_params(down_m=-10.0, motor_lag=True)
    _run(lagged, [600.0] * 4, tau)
    assert lagged.actuator_outputs()[0] == pytest.approx(600.0 * (1.0 - math.exp(-1.0)), rel=1e-9)


def test_make_vehicle_builds_the_quad() -> None:
    v = make_vehicle("quad", physics_dt_s=0.01, down_m=-3.0)
    assert v.kind == "quad" and v.physics_dt_s == 0.01 and v.nav().altitude_m == 3.0
