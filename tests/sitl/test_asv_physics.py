"""MEDUSA 3-DOF hull (sitl.models.asv + sitl.vehicles.asv): physical facts with stated tolerances."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from autopilot import paramfile
from autopilot.paramfile import ParamError
from sitl import PARAMS_DIR
from sitl.environment import Current
from sitl.models.asv import AsvParams, derivatives, kinetic_energy_j
from sitl.vehicles import make_vehicle
from sitl.vehicles.asv import SimAsv

SETS = ["medusa", "medusa-cole2018"]


def run(sim: SimAsv, cmd: list[float], duration_s: float) -> None:
    for _ in range(round(duration_s / sim.physics_dt_s)):
        sim.step(cmd)


@pytest.mark.parametrize("name", SETS)
def test_terminal_surge_speed_is_where_thrust_equals_damping(name: str) -> None:
    """Equal thrust 2F: the speed settles at the positive root of 2F = -X_u u - X_uu u|u| (1e-4 m/s);
    no sway, no yaw."""
    sim = SimAsv.from_params(name)
    p = sim.params
    run(sim, [60.0, 60.0], 60.0)
    f_n = p.thruster.thrust_coeff_n_per_rpm2 * (p.thruster.rpm_per_pct * 60.0) ** 2
    assert abs(sim.thrusts_n[0] - f_n) < 1e-9
    a, b = -p.x_uu_kgpm, -p.x_u_kgps
    u_root = (-b + math.sqrt(b * b + 8.0 * a * f_n)) / (2.0 * a)
    assert abs(sim.x[3] - u_root) < 1e-4
    assert sim.x[4] == 0.0 and sim.x[5] == 0.0 and sim.x[1] == 0.0
    assert abs(sim.nav().ground_speed_mps - u_root) < 1e-4


@pytest.mark.parametrize("name", SETS)
def test_kinetic_energy_decays_monotonically_without_input(name: str) -> None:
    """Coriolis terms do no work and damping only removes energy: KE falls at every step."""
    sim = SimAsv.from_params(name)
    sim.set_body_velocity(1.0, 0.3, 0.5)
    energy = [kinetic_energy_j(sim.params, sim.x)]
    for _ in range(2000):
        sim.step([0.0, 0.0])
        energy.append(kinetic_energy_j(sim.params, sim.x))
    assert all(e1 < e0 for e0, e1 in zip(energy, energy[1:], strict=False))
    assert energy[-1] < 0.05 * energy[0]


def test_kinetic_energy_rate_equals_power_of_damping() -> None:
    """dT/dt = u tau_x + r tau_psi - (d_u u^2 + d_v v^2 + d_r r^2), to 1e-12 relative."""
    p = paramfile.load(AsvParams, PARAMS_DIR, "medusa")
    x = [0.0, 0.0, 0.3, 0.8, -0.2, 0.4]
    tau_x, tau_psi = 12.0, -1.5
    dx = derivatives(p, x, tau_x, tau_psi, Current())
    u, v, r = x[3:]
    dT = p.m_u_kg * u * dx[3] + p.m_v_kg * v * dx[4] + p.m_r_kgm2 * r * dx[5]
    d_u = -p.x_u_kgps - p.x_uu_kgpm * abs(u)
    d_v = -p.y_v_kgps - p.y_vv_kgpm * abs(v)
    d_r = -p.n_r_kgm2ps - p.n_rr_kgm2 * abs(r)
    expected = u * tau_x + r * tau_psi - (d_u * u * u + d_v * v * v + d_r * r * r)
    assert abs(dT - expected) < 1e-12 * abs(expected)


def test_vehicle_at_rest_in_the_water_drifts_with_the_current() -> None:
    """Starting at rest relative to the water it moves exactly at the current velocity (1e-9 m)."""
    current = Current(north_mps=0.3, east_mps=-0.2)
    sim = SimAsv.from_params("medusa", current=current, yaw_rad=1.0)
    run(sim, [0.0, 0.0], 60.0)
    nav = sim.nav()
    assert abs(nav.north_m - 18.0) < 1e-9 and abs(nav.east_m + 12.0) < 1e-9
    assert abs(nav.vn_mps - 0.3) < 1e-12 and abs(nav.ve_mps + 0.2) < 1e-12
    assert abs(nav.yaw_rad - 1.0) < 1e-12


def test_vehicle_at_rest_over_ground_is_carried_up_to_the_current_speed() -> None:
    """A hull held still over ground in a 0.4 m/s head current, then released, accelerates with the
    water: m_u u_r' = X_uu u_r|u_r| gives u_r(t) = u0 / (1 + |X_uu| |u0| t / m_u) exactly (1e-6 m/s)."""
    current = Current(north_mps=-0.4)
    sim = SimAsv.from_params("medusa", current=current)  # heading North, current from ahead
    sim.set_body_velocity(0.4, 0.0, 0.0)  # water-relative: the water flows past at 0.4 m/s
    assert abs(sim.nav().ground_speed_mps) < 1e-12
    p = sim.params
    run(sim, [0.0, 0.0], 120.0)
    u_exact = 0.4 / (1.0 + (-p.x_uu_kgpm) * 0.4 * 120.0 / p.m_u_kg)
    assert abs(sim.x[3] - u_exact) < 1e-6
    assert abs(sim.nav().vn_mps - (-0.4 + u_exact)) < 1e-6
    assert abs(sim.nav().vn_mps + 0.4) < 0.02  # within 5 % of the current speed after 2 min


@pytest.mark.parametrize("name", SETS)
def test_turning_vehicle_slips_outward(name: str) -> None:
    """More port thrust turns to starboard (r > 0, yaw from North toward East) and the sway-yaw
    coupling makes the hull slip outward (v < 0); at steady turn m_u u r + d_v v = 0 (1e-6)."""
    sim = SimAsv.from_params(name)
    run(sim, [60.0, 40.0], 40.0)
    _, _, _, u, v, r = sim.x
    p = sim.params
    assert r > 0.05
    assert v < -1e-3
    d_v = -p.y_v_kgps - p.y_vv_kgpm * abs(v)
    assert abs(p.m_u_kg * u * r + d_v * v) < 1e-6
    assert sim.nav().r_radps == r


def test_halving_the_step_changes_a_60s_trajectory_by_under_1mm() -> None:
    """RK4 + exact thruster discretisation: h = 10 ms vs 5 ms differ by < 1 mm and 1e-4 rad over a
    60 s manoeuvre with a current (measured 0.08 mm)."""
    finals = []
    for dt in (0.01, 0.005):
        sim = SimAsv.from_params("medusa", physics_dt_s=dt, current=Current(0.2, 0.1))
        for k in range(round(60.0 / dt)):
            sim.step([70.0, 50.0] if k * dt < 30.0 else [40.0, 60.0])
        finals.append(sim.x)
    a, b = finals
    assert math.hypot(a[0] - b[0], a[1] - b[1]) < 1e-3
    assert abs(a[2] - b[2]) < 1e-4
    assert math.hypot(a[0], a[1]) > 10.0  # it did go somewhere


def test_nav_state_and_actuator_outputs() -> None:
    sim = SimAsv.from_params("medusa", north_m=5.0, east_m=-3.0, yaw_rad=math.radians(90.0))
    run(sim, [50.0, 50.0], 20.0)
    nav = sim.nav()
    assert nav.down_m == 0.0 and nav.vd_mps == 0.0 and nav.roll_rad == 0.0 and nav.pitch_rad == 0.0
    assert abs(nav.north_m - 5.0) < 1e-9 and nav.east_m > 0.0  # heading East
    assert abs(nav.time_s - 20.0) < 1e-12
    assert nav.ve_mps > 0.5 and abs(nav.vn_mps) < 1e-9
    port, stbd = sim.actuator_outputs()
    assert abs(port - 50.0) < 1e-6 and abs(stbd - 50.0) < 1e-6
    assert sim.tau == (sim.thrusts_n[0] + sim.thrusts_n[1], 0.0)


def test_runs_are_deterministic_and_bad_commands_do_not_crash() -> None:
    def once() -> list[float]:
        sim = SimAsv.from_params("medusa", current=Current(0.1, 0.05))
        for k in range(1000):
            sim.step([30.0 + (k % 7), math.nan if k % 50 == 0 else 20.0])
        return sim.x

    assert once() == once()
    sim = SimAsv.from_params("medusa")
    sim.step([math.inf, -math.inf])
    assert all(math.isfinite(v) for v in sim.x)
    with pytest.raises(ValueError, match="port_pct, stbd_pct"):
        sim.step([10.0])


def test_make_vehicle_builds_the_asv() -> None:
    sim = make_vehicle("asv", physics_dt_s=0.02)
    assert sim.kind == "asv" and sim.physics_dt_s == 0.02
    assert isinstance(sim, SimAsv) and sim.params.mass_kg == 30.0
    with pytest.raises(ValueError, match="physics_dt_s"):
        SimAsv.from_params("medusa", physics_dt_s=-1.0)


def test_parameter_sets_load_with_the_published_values() -> None:
    isr = paramfile.load(AsvParams, PARAMS_DIR, "medusa")
    assert (isr.mass_kg, isr.iz_kgm2, isr.arm_m) == (30.0, 4.14, 0.15)
    assert (isr.m_u_kg, isr.m_v_kg, isr.m_r_kgm2) == (50.0, 60.0, 4.64)
    assert (isr.y_v_kgps, isr.x_uu_kgpm, isr.y_vv_kgpm, isr.n_rr_kgm2) == (-55.1, -27.5, -101.0, -6.23)
    assert isr.thruster.delay_s == 0.345 and isr.thruster.dead_zone_pct == 8.6
    cole = paramfile.load(AsvParams, PARAMS_DIR, "medusa-cole2018")
    assert (cole.mass_kg, cole.iz_kgm2, cole.arm_m) == (17.0, 1.0, 0.25)
    assert (cole.m_u_kg, cole.m_v_kg) == (37.0, 47.0) and abs(cole.m_r_kgm2 - 9.69) < 1e-12
    assert cole.m_u_kg - cole.m_v_kg == -10.0  # m_uv of the report's code


def _write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = (PARAMS_DIR / "medusa.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("mass_kg = 30.0", 'mass_kg = "heavy"', "mass_kg"),
        ("mass_kg = 30.0", "", "mass_kg"),
        ("y_v_kgps = -55.1", "y_v_kgps = 55.1", "y_v_kgps"),
        ("delay_s = 0.345", "delay_s = -0.1", "thruster.delay_s"),
        ("pole_radps = 7.2115", "pole_radps = 7.2115\npole_hz = 1.0", "pole_hz"),
    ],
)
def test_malformed_parameter_file_names_the_field(tmp_path: Path, old: str, new: str, field: str) -> None:
    with pytest.raises(ParamError, match=field.replace(".", r"\.")):
        paramfile.load_file(AsvParams, _write_variant(tmp_path, old, new))


def test_unknown_parameter_set_lists_the_available_ones() -> None:
    with pytest.raises(ParamError, match="medusa-cole2018"):
        SimAsv.from_params("medusa-typo")


def test_params_are_frozen() -> None:
    p = paramfile.load(AsvParams, PARAMS_DIR, "medusa")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass_kg = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(("pct", "stable"), [(31.0, True), (62.0, False)])
def test_munk_moment_makes_the_fast_hull_directionally_unstable(pct: float, stable: bool) -> None:
    """Linearised sway-yaw: det = d_v d_r - m_u (m_v - m_u) u^2 changes sign at
    u = sqrt(55.1 * 4.14 / (50 * 10)) = 0.675 m/s for the ISR hull. A 0.01 rad/s yaw kick with equal
    thrust dies out at 0.5 m/s (to < 10 % in 30 s) and grows into a turn at 1.0 m/s (> 10x)."""
    sim = SimAsv.from_params("medusa")
    p = sim.params
    u_crit = math.sqrt(-p.y_v_kgps * -p.n_r_kgm2ps / (p.m_u_kg * (p.m_v_kg - p.m_u_kg)))
    assert abs(u_crit - 0.675) < 1e-3
    sim.set_body_velocity(0.5 if stable else 1.0, 0.0, 0.0)
    run(sim, [pct, pct], 30.0)
    assert (sim.x[3] < u_crit) == stable
    sim.x[5] = 0.01
    run(sim, [pct, pct], 30.0)
    if stable:
        assert abs(sim.x[5]) < 0.001
    else:
        assert abs(sim.x[5]) > 0.1
