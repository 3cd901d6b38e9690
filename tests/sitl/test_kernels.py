"""The compiled kernels (``--kernels compiled``: sitl/kernels, autopilot/control/quad_kernels.py and
asv_kernels.py) against
the pure-Python reference, over 60 s of flight of seeded random cases for both classes.

Tolerance: TOL = 1e-9 (m, m/s, rad, rad/s, N, N m). The kernels are the reference's operations in
its order without fast-math, with the same C library's sin/cos (autopilot/kernels.py), so on one
machine they give the same numbers (0.0 difference measured); the tolerance leaves room for a numba
release that calls another libm for sin/cos (last-bit differences, 1e-16 relative, that the stable
closed loops keep from growing past ~1e-12 over 60 s) and fails on any real departure (a swapped
term or a different operation order shows at 1e-6 or more within seconds).
"""

from __future__ import annotations

import dataclasses
import math
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.control.asv import AsvController, SpeedMeasurement
from autopilot.control.asv_kernels import CompiledAsvController
from autopilot.control.quad import QuadController, QuadSetpoint, load_config
from autopilot.control.quad_kernels import CompiledQuadController, compiled_controller
from autopilot.firmware import make_firmware
from sitl.environment import Current, Wind
from sitl.kernels import resolve_kernels
from sitl.runner import SitlConfig, SitlRunner
from sitl.vehicles import make_vehicle

pytest.importorskip("numba")

TOL = 1e-9
SECONDS = 60.0
DT_S = 0.01


def _max_diff(a: list[tuple[float, ...]], b: list[tuple[float, ...]]) -> float:
    assert len(a) == len(b)
    return max(abs(x - y) for ra, rb in zip(a, b, strict=True) for x, y in zip(ra, rb, strict=True))


def _quad_setpoints(seed: int) -> list[QuadSetpoint]:
    """A new setpoint every second: every horizontal, vertical and yaw mode, at random."""
    rng = random.Random(seed)
    return [
        QuadSetpoint(
            horizontal=rng.choice(("velocity", "position", "attitude")),
            north_m=rng.uniform(-30, 30), east_m=rng.uniform(-30, 30),
            vn_mps=rng.uniform(-4, 4), ve_mps=rng.uniform(-4, 4),
            roll_rad=rng.uniform(-0.4, 0.4), pitch_rad=rng.uniform(-0.4, 0.4),
            vertical=rng.choice(("altitude", "climb_rate", "thrust")),
            down_m=rng.uniform(-20, -3), vd_mps=rng.uniform(-2, 2), thrust_n=rng.uniform(8, 25),
            yaw_mode=rng.choice(("angle", "rate")),
            yaw_rad=rng.uniform(-3.1, 3.1), yaw_rate_radps=rng.uniform(-2, 2),
        )
        for _ in range(int(SECONDS))
    ]


def _fly_quad(kernels: str, seed: int) -> tuple[list[tuple[float, ...]], int]:
    rng = random.Random(seed + 1000)
    quad = make_vehicle("quad", "quad-cole2018", kernels=kernels, down_m=-10.0,
                        wind=Wind(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-0.5, 0.5)))
    cfg = load_config("quad-cole2018")
    ctl = (CompiledQuadController if kernels == "compiled" else QuadController)(cfg.gains, cfg.airframe)
    setpoints = _quad_setpoints(seed)
    trace, most_substeps = [], 1
    for k in range(round(SECONDS / DT_S)):
        quad.step(ctl.update(quad.nav(), setpoints[k // 100], DT_S))
        trace.append(quad.state + ctl.last_u + ctl.last_rotor_speeds)
        most_substeps = max(most_substeps, quad.last_substeps)
    return trace, most_substeps


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_quad_physics_and_inner_loops_match_the_reference(seed: int) -> None:
    ref, ref_substeps = _fly_quad("python", seed)
    fast, fast_substeps = _fly_quad("compiled", seed)
    assert _max_diff(ref, fast) <= TOL
    assert fast_substeps == ref_substeps
    assert any(abs(v) > 1.0 for v in ref[-1][:3])  # it flew somewhere: the case is not trivial


def _fly_asv(kernels: str, seed: int) -> list[tuple[float, ...]]:
    rng = random.Random(seed)
    asv = make_vehicle("asv", "medusa", kernels=kernels, current=Current(rng.uniform(-0.3, 0.3),
                                                                          rng.uniform(-0.3, 0.3)))
    ctl = AsvController.from_params("medusa")
    refs = [(rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 1.0)) for _ in range(int(SECONDS / 5))]
    trace = []
    for k in range(round(SECONDS / DT_S)):
        heading, speed = refs[k // 500]
        if k == 2000:  # a degraded thruster (sitl.faults) for the rest of the flight, on odd seeds
            asv.set_thrust_factors((0.4, 1.0) if seed % 2 else None)
        port, stbd = ctl.update(asv.nav(), heading, speed, DT_S)
        if k % 700 == 350:  # a bad command now and then: non-finite counts as 0, beyond 100 % saturates
            port, stbd = rng.choice(((math.nan, stbd), (port, math.inf), (250.0, -250.0)))
        asv.step((port, stbd))
        trace.append(tuple(asv.x) + asv.tau + asv.thrusts_n + asv.actuator_outputs())
    return trace


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_asv_physics_matches_the_reference(seed: int) -> None:
    ref = _fly_asv("python", seed)
    assert _max_diff(ref, _fly_asv("compiled", seed)) <= TOL
    assert math.hypot(ref[-1][0], ref[-1][1]) > 5.0  # it went somewhere


def _asv_gains(seed: int):
    """MEDUSA's gains with every option of the loops drawn at random: both speed measurements, the
    reference filter and its feed-forward on or off, command rounding on or off (with or without a
    dead zone), a derivative filter on the speed loop, random limits."""
    rng = random.Random(seed)
    g = AsvController.from_params("medusa").gains
    speed = dataclasses.replace(g.speed, kd=rng.choice((0.0, rng.uniform(0, 5))),
                                d_filter_s=rng.choice((0.0, rng.uniform(0.01, 0.5))),
                                i_zone=rng.choice((math.inf, rng.uniform(0.05, 0.5))),
                                i_limit=rng.choice((math.inf, rng.uniform(5, 40))))
    heading = dataclasses.replace(g.heading, ki=rng.choice((0.0, rng.uniform(0.05, 1.0))),
                                  i_zone=rng.choice((math.inf, rng.uniform(0.02, 0.5))))
    return dataclasses.replace(
        g, heading=heading, speed=speed,
        speed_measurement=rng.choice(tuple(SpeedMeasurement)).value,
        speed_ref_filter_s=rng.choice((0.0, rng.uniform(0.3, 3.0))),
        ff_mass_kg=rng.choice((0.0, rng.uniform(10, 60))),
        drag_lin_kgps=rng.uniform(0, 5),
        command_quantum_pct=rng.choice((0.0, 1.0, rng.uniform(0.3, 3.0))),
        command_dead_zone_pct=rng.choice((0.0, 8.6)),
    )


def _fly_asv_loops(compiled: bool, seed: int) -> list[tuple[float, ...]]:
    """60 s of the ASV's loops on the (reference) hull: references changing every 2 s, some of them
    non-finite or outside [0, speed_max], a reset now and then (as the firmware does on arming and mode
    changes), in a random current."""
    rng = random.Random(seed + 2000)
    asv = make_vehicle("asv", "medusa", current=Current(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)))
    gains = _asv_gains(seed)
    ctl = (CompiledAsvController if compiled else AsvController)(gains)
    trace = []
    for k in range(round(SECONDS / DT_S)):
        if k % 200 == 0:
            heading = rng.choice((rng.uniform(-4.0, 4.0), rng.uniform(-4.0, 4.0), math.nan))
            speed = rng.choice((rng.uniform(-0.2, 1.3), rng.uniform(0.0, 1.0), math.inf))
            if rng.random() < 0.15:
                ctl.reset()
        port, stbd = ctl.update(asv.nav(), heading, speed, DT_S)
        asv.step((port, stbd))
        ref = ctl.speed_ref_filtered_mps
        trace.append(tuple(asv.x) + (port, stbd, ctl.u1_nm, ctl.u2_n, math.nan if ref is None else ref))
    return trace


@pytest.mark.parametrize("seed", range(6))
def test_asv_loops_match_the_reference(seed: int) -> None:
    ref = _fly_asv_loops(False, seed)
    fast = _fly_asv_loops(True, seed)
    # NaN (no filtered reference yet) must sit where the reference has it; nan != nan, so compare as 0.
    assert [math.isnan(r[-1]) for r in ref] == [math.isnan(r[-1]) for r in fast]
    strip = [[tuple(0.0 if math.isnan(x) else x for x in row) for row in t] for t in (ref, fast)]
    assert _max_diff(*strip) <= TOL
    assert math.hypot(ref[-1][0], ref[-1][1]) > 5.0  # it went somewhere
    assert max(abs(r[6]) for r in ref) > 20.0  # the thrusters were driven hard, not idling


def test_asv_loop_cases_cover_every_option() -> None:
    """The generator above reaches every branch of the loops (so a twin that differs in one shows), and
    the twin reads every field of the gains: a field added to the reference fails here until the twin
    and this generator follow it."""
    from autopilot.control.asv import AsvGains
    from autopilot.control.asv_kernels import GAINS_FIELDS
    from autopilot.control.pid_kernel import PID_FIELDS
    from autopilot.pid import PidGains

    assert {f.name for f in dataclasses.fields(AsvGains)} == set(GAINS_FIELDS)
    assert tuple(f.name for f in dataclasses.fields(PidGains)) == PID_FIELDS
    cases = [_asv_gains(seed) for seed in range(6)]
    assert {c.speed_measurement for c in cases} == {m.value for m in SpeedMeasurement}
    assert {c.speed_ref_filter_s > 0.0 for c in cases} == {True, False}
    assert {c.command_quantum_pct > 0.0 for c in cases} == {True, False}
    assert any(c.command_dead_zone_pct > 0.0 and c.command_quantum_pct > 0.0 for c in cases)
    assert any(c.speed.d_filter_s > 0.0 and c.speed.kd > 0.0 for c in cases)


def _fly_firmware(kind: str, kernels: str) -> list[tuple[float, ...]]:
    """The firmware in GUIDED (velocity + yaw setpoints at 10 Hz, as the ground station sends them),
    as the SITL runner composes it: the firmware's own mode logic around the kernels."""
    fw = make_firmware(kind)
    if kernels == "compiled":
        fw.controller = compiled_controller(fw.controller)
    sim = make_vehicle(kind, None, kernels=kernels)
    nav = sim.nav()
    for _ in range(250):  # 2.5 s: the firmware's estimate comes up before it may arm
        sim.step(fw.update(nav, DT_S))
        nav = sim.nav()
    fw.set_mode(fw.guided_mode)
    assert fw.arm() == mavlink.MAV_RESULT_ACCEPTED
    if kind == "quad":
        fw.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, 8.0))
    trace = []
    for k in range(round(SECONDS / DT_S)):
        if k >= 1000 and k % 10 == 0:  # after 10 s of take-off / standing
            yaw = 0.2 + 0.002 * k
            fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, 0x09C7, (0, 0, 0),
                              (1.5 * math.cos(yaw), 1.5 * math.sin(yaw), 0.0), yaw, 0.0)
            fw.outbox.clear()
        sim.step(fw.update(nav, DT_S))
        nav = sim.nav()
        fw.observe(nav)
        trace.append((nav.north_m, nav.east_m, nav.down_m, nav.vn_mps, nav.ve_mps, nav.yaw_rad)
                     + tuple(sim.actuator_outputs()))
    return trace


@pytest.mark.parametrize("kind", ["quad", "asv"])
def test_the_firmware_flies_the_same_with_either_kernels(kind: str) -> None:
    ref = _fly_firmware(kind, "python")
    assert _max_diff(ref, _fly_firmware(kind, "compiled")) <= TOL
    assert math.hypot(ref[-1][0], ref[-1][1]) > 5.0  # it went somewhere


def test_unknown_kernels_are_refused_with_the_fix() -> None:
    with pytest.raises(ValueError, match=r"--kernels 'fast' unknown; use 'auto' or 'python' or 'compiled'"):
        SitlConfig("quad", kernels="fast")
    with pytest.raises(ValueError, match="--kernels"):
        make_vehicle("asv", None, kernels="numba")


def test_auto_compiles_the_quad_and_keeps_the_asv_on_the_reference() -> None:
    assert resolve_kernels("auto", "quad") == "compiled" and resolve_kernels("auto", "asv") == "python"
    assert resolve_kernels("python", "quad") == "python"
    assert resolve_kernels("compiled", "toy") == "python"  # a plug-in class has no compiled physics
    quad = SitlRunner(SitlConfig("quad", lockstep=True, tcp_port=-1, udp_out=(), state_dir=""))
    try:
        assert type(quad.firmware.controller) is CompiledQuadController
        assert quad.vehicle.kernels == "compiled"
    finally:
        quad.endpoint.close()


@pytest.mark.parametrize("clock", ["lockstep", "speedup", "realtime"])
def test_long_runs_launch_every_kernel_compiled(clock: str) -> None:
    """The ground station asks its SITLs for every compiled kernel from COMPILED_KERNELS_AFTER_S of
    sim time on (where the ASV's repay their start-up, docs/performance.md), and leaves `auto` below."""
    from types import SimpleNamespace

    from groundstation.run.bringup import COMPILED_KERNELS_AFTER_S, BringUp

    def args(duration_s: float | None, mission_s: float) -> list[str]:
        opt = SimpleNamespace(duration_s=duration_s, clock=clock, speedup=10.0)
        up = BringUp(SimpleNamespace(duration_s=mission_s), opt, {}, None, SimpleNamespace(frame_ms=100),
                     lambda *_: None)
        return up._sitl_clock_args()

    long_s = COMPILED_KERNELS_AFTER_S
    assert args(None, long_s)[-2:] == ["--kernels", "compiled"]
    assert "--kernels" not in args(None, long_s - 0.1)
    assert "--kernels" not in args(10.0, 740.0)  # --duration overrides the mission's
    assert args(long_s, 10.0)[-2:] == ["--kernels", "compiled"]
