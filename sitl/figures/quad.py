"""Quadcopter step responses of the report's section 4.4 (Fig. 11, 12, 13), measured on our model.

``step_response_figures()`` runs the three scenarios with the default parameter sets
(``sitl/params/quad-cole2018.toml`` physics, ``autopilot/params/quad-cole2018.toml`` gains) at
0.01 s and returns the figures; the tests and docs/quad-step-response.md use them. Settling time
is measured from the step until the response last leaves a band of +-5 % of the step size around
the new reference, within the window before the next step (inf if it has not settled by then).

Run ``python -m sitl.figures.quad`` to print them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.control.quad import QuadController, QuadSetpoint, load_config
from autopilot.nav import NavState
from autopilot.pid import wrap_pi
from sitl.vehicles.quad import SimQuad

DT_S = 0.01
BAND = 0.05  # settling band, fraction of the step
YAW_REF_RAD = math.pi / 6  # the Matlab sims' psi_des (docs/reference/report-code.md §3)


def simulate(
    setpoint_at: Callable[[float], QuadSetpoint],
    duration_s: float,
    *,
    down_m: float = 0.0,
    yaw_rad: float = 0.0,
    vehicle: SimQuad | None = None,
    controller: QuadController | None = None,
) -> list[NavState]:
    """Closed loop: the controller and the physics both at DT_S, from hover at ``down_m`` (or
    resting on the ground at down_m = 0). Returns the NavState after every step (first = initial)."""
    quad = vehicle or SimQuad.from_params(physics_dt_s=DT_S, down_m=down_m, yaw_rad=yaw_rad)
    if vehicle is None and down_m < 0.0:
        w = quad.params.hover_rotor_speed_radps
        quad.rotors.reset([w, w, w, w])
    if controller is None:
        cfg = load_config()
        controller = QuadController(cfg.gains, cfg.airframe)
    log = [quad.nav()]
    for _ in range(round(duration_s / DT_S)):
        nav = log[-1]
        quad.step(controller.update(nav, setpoint_at(nav.time_s), DT_S))
        log.append(quad.nav())
    return log


def settling_time(
    log: list[NavState], value: Callable[[NavState], float], t_step: float, t_end: float, target: float,
    step_size: float,
) -> float:
    """Seconds from ``t_step`` until ``value`` stays within BAND * |step_size| of ``target``."""
    tol = BAND * abs(step_size)
    last_out = None
    end_seen = False
    for s in log:
        if s.time_s < t_step - 1e-9:
            continue
        if s.time_s > t_end + 1e-9:
            end_seen = True
            break
        if abs(value(s) - target) > tol:
            last_out = s.time_s
    if not end_seen and log[-1].time_s < t_end - 1e-9:
        return math.inf
    if last_out is None:
        return 0.0
    if last_out >= t_end - DT_S - 1e-9:
        return math.inf
    return last_out + DT_S - t_step


def _max_dev(
    log: list[NavState], value: Callable[[NavState], float], t0: float, t1: float, ref: float
) -> float:
    return max(abs(value(s) - ref) for s in log if t0 <= s.time_s <= t1)


def position_steps() -> dict[str, float]:
    """Fig. 11: hover at 10 m, yaw pi/6; at 5 s north and east step by 1 m; at 10 s east steps to 2 m."""
    def sp(t: float) -> QuadSetpoint:
        n = 1.0 if t >= 5.0 else 0.0
        e = 2.0 if t >= 10.0 else n
        return QuadSetpoint(horizontal="position", north_m=n, east_m=e, down_m=-10.0, yaw_rad=YAW_REF_RAD)

    log = simulate(sp, 20.0, down_m=-10.0, yaw_rad=YAW_REF_RAD)
    return {
        "position_north_settle_s": settling_time(log, lambda s: s.north_m, 5.0, 10.0, 1.0, 1.0),
        "position_east_settle_s": settling_time(log, lambda s: s.east_m, 5.0, 10.0, 1.0, 1.0),
        "position_north_overshoot_m": max(s.north_m for s in log if 5.0 <= s.time_s <= 10.0) - 1.0,
        "position_east2_settle_s": settling_time(log, lambda s: s.east_m, 10.0, 20.0, 2.0, 1.0),
        "position_north_disturbance_m": _max_dev(log, lambda s: s.north_m, 10.0, 20.0, 1.0),
        "position_altitude_dev_m": _max_dev(log, lambda s: s.down_m, 0.0, 20.0, -10.0),
    }


def climb_step() -> dict[str, float]:
    """Fig. 12: from rest on the ground at the origin, altitude reference 1 m (down = -1 m)."""
    def sp(t: float) -> QuadSetpoint:
        return QuadSetpoint(horizontal="position", down_m=-1.0, yaw_rad=0.0)

    log = simulate(sp, 10.0, down_m=0.0)
    return {
        "climb_settle_s": settling_time(log, lambda s: s.down_m, 0.0, 10.0, -1.0, 1.0),
        "climb_overshoot_m": max(-s.down_m for s in log) - 1.0,
        "climb_horizontal_drift_m": max(math.hypot(s.north_m, s.east_m) for s in log),
    }


def attitude_steps() -> dict[str, float]:
    """Fig. 13: hover at 50 m with altitude hold, attitude mode; roll pi/4 at 5 s, pitch pi/4 at
    10 s, yaw pi/4 at 15 s, each held."""
    step = math.pi / 4

    def sp(t: float) -> QuadSetpoint:
        return QuadSetpoint(
            horizontal="attitude",
            roll_rad=step if t >= 5.0 else 0.0,
            pitch_rad=step if t >= 10.0 else 0.0,
            down_m=-50.0,
            yaw_rad=step if t >= 15.0 else 0.0,
        )

    log = simulate(sp, 20.0, down_m=-50.0)
    return {
        "roll_settle_s": settling_time(log, lambda s: s.roll_rad, 5.0, 10.0, step, step),
        "pitch_settle_s": settling_time(log, lambda s: s.pitch_rad, 10.0, 15.0, step, step),
        "yaw_settle_s": settling_time(
            log, lambda s: wrap_pi(s.yaw_rad - step) + step, 15.0, 20.0, step, step
        ),
        "roll_overshoot_rad": max(s.roll_rad for s in log if 5.0 <= s.time_s <= 10.0) - step,
        "pitch_step_roll_dev_rad": _max_dev(log, lambda s: s.roll_rad, 10.0, 15.0, step),
        "yaw_step_roll_dev_rad": _max_dev(log, lambda s: s.roll_rad, 15.0, 20.0, step),
        "yaw_step_pitch_dev_rad": _max_dev(log, lambda s: s.pitch_rad, 15.0, 20.0, step),
    }


def step_response_figures() -> dict[str, float]:
    """All measured figures of Fig. 11-13 (seconds, metres, radians as the keys say)."""
    out: dict[str, float] = {}
    out.update(position_steps())
    out.update(climb_step())
    out.update(attitude_steps())
    return out


if __name__ == "__main__":
    for key, value in step_response_figures().items():
        print(f"{key:32s} {value:10.4f}")
