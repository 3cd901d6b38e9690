"""Speed-profile transitions at segment boundaries: when and how a vehicle changes its feed-forward speed so
that its progress theta stays on the schedule through the switch (pure; used by the agent, and through
:func:`plan_profile`'s progress model by its neighbours' predictors).

The schedule asks for a speed step at each boundary (u_k on segment k, u_n on the next). A speed loop
with lag cannot step, and theta weighs a metre by 1 / u_k before the boundary and by 1 / u_n after it,
so a lag that is only anticipated (the step sent one lag early) still leaves the vehicle ahead after a
slow-down (behind after a speed-up), by as much as 1.8 s for a drop from 0.5 to 0.09 m/s on an inner lane.
The transition here is a bang-bang one of a first-order speed loop: the command overshoots to
c = u_n + (u_n - u_k) (within 0 and the class's top speed) for P = tau ln((u_k - c) / (u_n - c)), the time
the loop's exponential takes from u_k to u_n, and then goes to u_n, which the loop then holds with no
further transient; it starts L before the boundary, L chosen on the loop's model (first order +
dead time, the reference's rate limit) so that the largest theta error through the switch is the
smallest. On that model the peak error of the 0.5 -> 0.09 m/s drop falls from 1.9 s (step one lag
early) to 0.3-0.4 s, and that of ordinary steps (+-30 %) to a few hundredths of a second.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

from groundstation.coordination.prediction import ProgressModel, SwitchCurve
from groundstation.coordination.schedule import Timetable

_DT_S = 0.05  # model step [s]
_SETTLE_S = 12.0  # model run after the boundary [s]


@dataclass(frozen=True)
class Transition:
    """Start ``lead_s`` of schedule before a boundary: command ``pulse_mps`` for ``pulse_s``, then the new
    segment's speed."""

    lead_s: float
    pulse_s: float
    pulse_mps: float


@dataclass(frozen=True)
class SpeedLoop:
    """The model of a vehicle's speed loop: first order + dead time, behind a rate-limited reference."""

    time_constant_s: float
    dead_time_s: float
    ramp_mps2: float
    max_speed_mps: float


def _simulate(loop: SpeedLoop, u_k: float, u_n: float, t: Transition) -> Iterator[tuple[float, float]]:
    """(time, theta - schedule) [s] through the boundary (at t = 0) on the model, every model step."""
    dt = _DT_S
    tau = max(loop.time_constant_s, 1e-6)
    delay = [u_k] * max(0, int(round(loop.dead_time_s / dt)))
    ramp = loop.ramp_mps2 * dt if math.isfinite(loop.ramp_mps2) else math.inf
    time = -t.lead_s - 1.0
    x = u_k * time  # on schedule before the transition: at the boundary (x = 0) at time 0
    v = ref = u_k
    while time < _SETTLE_S:
        if time < -t.lead_s:
            target = u_k
        elif time < -t.lead_s + t.pulse_s:
            target = t.pulse_mps
        else:
            target = u_n
        ref = min(max(target, ref - ramp), ref + ramp)
        delay.append(ref)
        applied = delay.pop(0)
        v += dt / (tau + dt) * (applied - v)
        x += v * dt
        time += dt
        theta = x / u_k if x < 0.0 else x / u_n
        yield time, theta - time


def _peak_error(loop: SpeedLoop, u_k: float, u_n: float, t: Transition) -> float:
    """Largest |theta - schedule| [s] through the boundary (at t = 0) on the model."""
    return max(abs(e) for _, e in _simulate(loop, u_k, u_n, t))


def switch_curve(loop: SpeedLoop, u_k: float, u_n: float, t: Transition, boundary_s: float) -> SwitchCurve:
    """The model's theta error through the boundary at schedule time ``boundary_s``: what a neighbour's
    predictor adds to 1 s/s while it does not hear the vehicle (groundstation.coordination.prediction)."""
    points = list(_simulate(loop, u_k, u_n, t))
    return SwitchCurve(boundary_s, points[0][0], _DT_S, tuple(e for _, e in points))


def matched_loop(
    dead_time_s: float, time_constant_s: float, ramp_mps2: float, max_speed_mps: float,
    match_speed_loop: tuple[float, float] | None,
) -> tuple[SpeedLoop, float, float]:
    """The speed loop a vehicle's speed profile is planned on, and the (dead time, lag) [s] its
    feed-forward is shaped by: its own loop, slowed to the fleet's slowest ``match_speed_loop`` (dead
    time, time constant) so every vehicle follows a change of the profile alike. The rate limit acts on
    the reference after the shaping lag, whose output it rarely limits: a shaped vehicle's model has none."""
    slow_dead, slow_tau = match_speed_loop or (dead_time_s, time_constant_s)
    slow_dead = max(slow_dead, dead_time_s)
    slow_tau = max(slow_tau, time_constant_s)
    extra_dead, extra_tau = slow_dead - dead_time_s, slow_tau - time_constant_s
    shaped = extra_dead > 0.0 or extra_tau > 0.0
    loop = SpeedLoop(slow_tau, slow_dead, math.inf if shaped else ramp_mps2, max_speed_mps)
    return loop, extra_dead, extra_tau


def plan_profile(loop: SpeedLoop, timetable: Timetable) -> tuple[list[Transition], ProgressModel]:
    """Every boundary's transition of ``timetable``'s speed profile, and the progress model they give."""
    speeds = timetable.speeds_mps
    transitions = [plan(loop, speeds[b - 1], speeds[b]) for b in range(1, len(speeds))]
    curves = tuple(
        switch_curve(loop, speeds[b - 1], speeds[b], tr, timetable.starts_s[b])
        for b, tr in enumerate(transitions, start=1)
        if abs(speeds[b] - speeds[b - 1]) > 1e-9
    )
    return transitions, ProgressModel(curves)


def plan(loop: SpeedLoop, u_k: float, u_n: float) -> Transition:
    """The transition from ``u_k`` to ``u_n`` [m/s] (see the module docstring)."""
    if abs(u_n - u_k) <= 1e-9:
        return Transition(0.0, 0.0, u_n)
    # Overshoot by the step itself, within [0, top speed]: a reference jump of twice the step is one the
    # rate limit lets through quickly, and the loop reaches u_n after tau ln 2.
    c = min(max(2.0 * u_n - u_k, 0.0), loop.max_speed_mps)
    if (u_n - c) * (u_k - c) > 0.0:
        pulse = max(0.0, loop.time_constant_s * math.log((u_k - c) / (u_n - c)))
    else:
        pulse = 0.0  # u_n at the limit itself: a plain step
    best = None
    lag = loop.time_constant_s + loop.dead_time_s
    # A coarse scan of the lead around the loop's lag, then a finer one around the best.
    for step, span in ((0.2, (0.0, 2.0 * lag + pulse + 1.0)), (0.02, None)):
        if span is None:
            assert best is not None
            lo, hi = max(0.0, best[1] - 0.2), best[1] + 0.2
        else:
            lo, hi = span
        n = int(round((hi - lo) / step)) + 1
        for i in range(n):
            lead = lo + i * step
            err = _peak_error(loop, u_k, u_n, Transition(lead, pulse, c))
            if best is None or err < best[0]:
                best = (err, lead)
    assert best is not None
    return Transition(best[1], pulse, c)
