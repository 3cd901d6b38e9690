"""Speed-profile transitions at segment boundaries: when and how a vehicle changes its feed-forward speed so
that its progress theta stays on the schedule through the switch (pure; used by the agent).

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
from dataclasses import dataclass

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


def _peak_error(loop: SpeedLoop, u_k: float, u_n: float, t: Transition) -> float:
    """Largest |theta - schedule| [s] through the boundary (at t = 0) on the model."""
    dt = _DT_S
    tau = max(loop.time_constant_s, 1e-6)
    delay = [u_k] * max(0, int(round(loop.dead_time_s / dt)))
    ramp = loop.ramp_mps2 * dt if math.isfinite(loop.ramp_mps2) else math.inf
    time = -t.lead_s - 1.0
    x = u_k * time  # on schedule before the transition: at the boundary (x = 0) at time 0
    v = ref = u_k
    worst = 0.0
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
        worst = max(worst, abs(theta - time))
    return worst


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
