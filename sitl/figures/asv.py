"""Heading and speed step responses of SimAsv + AsvController, measured as the report's Fig. 7 / 8.

Fig. 7: heading steps of 10 deg every 25 s (rise time 10 s in the report); Fig. 8: speed steps of
0.2 m/s every 25 s (rise time 8 s). Here one step of each: heading 0 -> 10 deg while holding the
nominal 0.5 m/s, and speed 0 -> 0.2 m/s on a constant heading. Deterministic (no noise).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from autopilot.control.asv import AsvController, signed_ground_speed_mps
from sitl.vehicles.asv import SimAsv

HEADING_STEP_RAD = math.radians(10.0)
SPEED_STEP_MPS = 0.2
NOMINAL_SPEED_MPS = 0.5
WINDOW_S = 25.0  # one stair of the report's staircase
SETTLE_S = 30.0  # before the heading step, to reach the nominal speed
STEADY_TAIL_S = 5.0  # steady-state error: mean |error| over the last 5 s of the window


def rise_time_s(t_s: Sequence[float], y: Sequence[float], y0: float, y1: float) -> float:
    """10-90 % rise time of ``y`` from ``y0`` to ``y1`` (linear interpolation); inf if never reached."""
    span = y1 - y0

    def crossing(frac: float) -> float:
        level = y0 + frac * span
        for i in range(1, len(y)):
            a = (y[i - 1] - level) * math.copysign(1.0, span)
            b = (y[i] - level) * math.copysign(1.0, span)
            if a < 0.0 <= b:
                return t_s[i - 1] + (t_s[i] - t_s[i - 1]) * (-a) / (b - a)
        return math.inf

    return crossing(0.9) - crossing(0.1)


def overshoot_pct(y: Sequence[float], y0: float, y1: float) -> float:
    """Peak beyond the target as a percentage of the step (0 if none)."""
    span = y1 - y0
    peak = max((v - y0) / span for v in y)
    return max(0.0, 100.0 * (peak - 1.0))


def _run(
    sim: SimAsv,
    ctl: AsvController,
    duration_s: float,
    control_dt_s: float,
    heading_ref_rad: float,
    speed_ref_mps: float,
) -> tuple[list[float], list[float], list[float]]:
    """Closed loop for ``duration_s``; returns sample times, yaw [rad], signed ground speed [m/s]."""
    per_control = max(1, round(control_dt_s / sim.physics_dt_s))
    dt_c = per_control * sim.physics_dt_s
    t, yaw, speed = [], [], []
    for _ in range(round(duration_s / dt_c)):
        nav = sim.nav()
        cmd = ctl.update(nav, heading_ref_rad, speed_ref_mps, dt_c)
        for _ in range(per_control):
            sim.step(cmd)
        nav = sim.nav()
        t.append(nav.time_s)
        yaw.append(nav.yaw_rad)
        speed.append(signed_ground_speed_mps(nav))
    return t, yaw, speed


def step_response_figures(
    sim_params: str = "medusa",
    gains: str = "medusa",
    *,
    physics_dt_s: float = 0.01,
    control_dt_s: float = 0.1,
) -> dict[str, float]:
    """Run both step tests; rise times [s], overshoots [% of step], steady-state errors [deg, m/s].

    Keys: heading_rise_s, heading_overshoot_pct, heading_sse_deg, heading_down_rise_s (10 -> 0 deg),
    speed_rise_s, speed_overshoot_pct, speed_sse_mps, speed_stop_reverse_mps (largest astern speed
    after the reference drops from 0.2 m/s to 0).
    """
    # Heading step at the nominal speed.
    sim = SimAsv.from_params(sim_params, physics_dt_s=physics_dt_s)
    ctl = AsvController.from_params(gains)
    _run(sim, ctl, SETTLE_S, control_dt_s, 0.0, NOMINAL_SPEED_MPS)
    t, yaw, _ = _run(sim, ctl, WINDOW_S, control_dt_s, HEADING_STEP_RAD, NOMINAL_SPEED_MPS)
    tail = [abs(HEADING_STEP_RAD - v) for ti, v in zip(t, yaw, strict=True) if ti > t[-1] - STEADY_TAIL_S]
    heading_rise = rise_time_s(t, yaw, 0.0, HEADING_STEP_RAD)
    heading_os = overshoot_pct(yaw, 0.0, HEADING_STEP_RAD)
    heading_sse = math.degrees(sum(tail) / len(tail))
    # ... and back down: the report notes the response is the same both ways (hull symmetry).
    t, yaw, _ = _run(sim, ctl, WINDOW_S, control_dt_s, 0.0, NOMINAL_SPEED_MPS)
    heading_down_rise = rise_time_s(t, yaw, HEADING_STEP_RAD, 0.0)

    # Speed step from rest on a constant heading.
    sim = SimAsv.from_params(sim_params, physics_dt_s=physics_dt_s)
    ctl = AsvController.from_params(gains)
    t, _, speed = _run(sim, ctl, WINDOW_S, control_dt_s, 0.0, SPEED_STEP_MPS)
    tail = [abs(SPEED_STEP_MPS - v) for ti, v in zip(t, speed, strict=True) if ti > t[-1] - STEADY_TAIL_S]
    speed_rise = rise_time_s(t, speed, 0.0, SPEED_STEP_MPS)
    speed_os = overshoot_pct(speed, 0.0, SPEED_STEP_MPS)
    # Stop from 0.2 m/s: the report's boat reversed at low speed here (Fig. 8).
    _, _, stop = _run(sim, ctl, WINDOW_S, control_dt_s, 0.0, 0.0)
    return {
        "heading_rise_s": heading_rise,
        "heading_overshoot_pct": heading_os,
        "heading_sse_deg": heading_sse,
        "heading_down_rise_s": heading_down_rise,
        "speed_rise_s": speed_rise,
        "speed_overshoot_pct": speed_os,
        "speed_sse_mps": sum(tail) / len(tail),
        "speed_stop_reverse_mps": max(0.0, -min(stop)),
    }
