"""How a vehicle predicts a neighbour's progress theta [s] between the states it hears (pure).

A neighbour is taken to follow the schedule, which its law steers it back to: 1 s/s plus what its own
speed profile is known to do to its theta through each segment switch. A vehicle's speed loop lags its
profile's step at a boundary, so its theta leaves the schedule by a planned, model-known amount
e_b(c - S_b) around boundary b (c: the schedule clock, S_b: the boundary's time;
groundstation.coordination.transitions plans the transition and its curve). With E(c) = sum_b e_b(c - S_b),
from a state at c0 (theta_j = c0 + E(c0)), age a, h = min(a, horizon):

    away from every transition:  theta_j + theta_rate_j h + (a - h) + E(c0 + a) - E(c0)
    in a transition:             theta_j + a + E(c0 + a) - E(c0)

Away from transitions the measured rate carries what the model cannot know (the law's correction, a
current, a gust) and holds for the horizon (a rate measured seconds ago says little about now); E is
constant there, so where no switch lies ahead this is the form without a model, bit for bit. A rate
measured in a transition is mostly the transition's own, which the model holds, and the real loop's
timing differs from the model's by a tenth of a second: extrapolating it put a neighbour 0.35 s off.

c0 comes from theta_j by bisection (theta is increasing in c). Never past the end of the schedule.
Without the model (theta_j + theta_rate_j h + (a - h), the form before), a state taken as a vehicle
brakes into a slower segment carries a rate of ~0.7 s/s that lasts a fraction of a second, and one taken
just after the boundary ~1.6 s/s; extrapolated for the horizon under heavy loss they put the neighbour
0.2-0.4 s off, and its receivers brake or sprint for nothing (eps believed 0.18 s where the truth was
-0.02 s, 90 % loss: docs/coordination.md).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

_CLOCK_BISECTIONS = 40  # c from theta to 1e-12 of the bracket (a few seconds wide at most)
ACTIVE_TOLERANCE_S = 1e-6  # a transition is under way while its curve is off 0 / its residual by more


@dataclass(frozen=True, slots=True)
class SwitchCurve:
    """theta - schedule clock [s] through one boundary, on the vehicle's speed-loop model: sampled every
    ``step_s`` from ``start_s`` (relative to the boundary); 0 before the first sample, the last one after
    (a residual the transition leaves)."""

    boundary_s: float
    start_s: float
    step_s: float
    errors_s: tuple[float, ...]

    def at(self, clock_s: float) -> float:
        x = (clock_s - self.boundary_s - self.start_s) / self.step_s
        if x <= 0.0:
            return 0.0 if x < 0.0 else self.errors_s[0]
        i = int(x)
        last = len(self.errors_s) - 1
        if i >= last:
            return self.errors_s[last]
        f = x - i
        return self.errors_s[i] + f * (self.errors_s[i + 1] - self.errors_s[i])


class ProgressModel:
    """A vehicle's expected deviation from the schedule through its switches, E(c) (module docstring).
    Cheap at any number of segments: the switches passed count by their residuals (a prefix sum), and
    only those whose curve spans ``clock_s`` are evaluated."""

    def __init__(self, switches: tuple[SwitchCurve, ...] = ()) -> None:
        self.switches = tuple(sorted(switches, key=_end))
        self._ends = [_end(s) for s in self.switches]
        self._span_s = max((_end(s) - s.boundary_s - s.start_s for s in self.switches), default=0.0)
        # |E| never exceeds the sum of every curve's largest |error|: c is within that of theta.
        self._bound_s = math.fsum(max(abs(e) for e in s.errors_s) for s in self.switches) + 1e-9
        self._passed = [0.0]
        for s in self.switches:
            self._passed.append(self._passed[-1] + s.errors_s[-1])
        spans = sorted(_active_span(s) for s in self.switches)
        self._active_from = [lo for lo, _ in spans]
        self._latest_end = list(itertools.accumulate((hi for _, hi in spans), max))

    def deviation(self, clock_s: float) -> float:
        k = bisect.bisect_right(self._ends, clock_s)
        total = self._passed[k]
        for j in range(k, len(self.switches)):
            if self._ends[j] - self._span_s > clock_s:
                break
            total += self.switches[j].at(clock_s)
        return total

    def under_way(self, clock_s: float) -> bool:
        """Whether a transition is under way at ``clock_s``: between a curve's first sample off 0 and its
        last one off its residual (by more than ``ACTIVE_TOLERANCE_S``)."""
        k = bisect.bisect_right(self._active_from, clock_s)  # the spans that start at or before clock_s
        return k > 0 and self._latest_end[k - 1] >= clock_s

    def clock_of(self, theta_s: float) -> float:
        """The schedule clock c at which the model's theta c + E(c) is ``theta_s``. theta is increasing in
        c (its rate is the vehicle's speed over the profile's, > 0), so bisection finds it; a fixed point
        c = theta - E(c) would not converge where a steep speed step makes |E'| > 1."""
        if not self.switches:
            return theta_s
        e_theta = self.deviation(theta_s)
        c = theta_s - e_theta
        if self.deviation(c) == e_theta:
            return c  # theta and c in one stretch where E is constant (away from every switch): exact
        lo, hi = theta_s - self._bound_s, theta_s + self._bound_s
        for _ in range(_CLOCK_BISECTIONS):
            mid = 0.5 * (lo + hi)
            if mid + self.deviation(mid) < theta_s:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)


def _active_span(s: SwitchCurve) -> tuple[float, float]:
    e, last = s.errors_s, s.errors_s[-1]
    first = next((i for i, x in enumerate(e) if abs(x) > ACTIVE_TOLERANCE_S), len(e) - 1)
    end = next((i for i in range(len(e) - 1, -1, -1) if abs(e[i] - last) > ACTIVE_TOLERANCE_S), first)
    t0 = s.boundary_s + s.start_s
    return t0 + s.step_s * max(first - 1, 0), t0 + s.step_s * min(end + 1, len(e) - 1)


def _end(s: SwitchCurve) -> float:
    return s.boundary_s + s.start_s + s.step_s * (len(s.errors_s) - 1)


NO_MODEL = ProgressModel()


def predict_theta(
    theta_s: float,
    theta_rate: float,
    age_s: float,
    horizon_s: float,
    theta_max_s: float = math.inf,
    model: ProgressModel = NO_MODEL,
) -> float:
    """A neighbour's theta ``age_s`` after its state (module docstring): its ``model``'s theta through
    its switches, plus its own rate's departure from the model's for up to ``horizon_s``; never past
    ``theta_max_s``. Without a model: its own rate for up to ``horizon_s``, then 1 s/s."""
    if age_s <= 0.0:
        return theta_s
    on_rate = min(age_s, horizon_s)
    if not model.switches:
        return min(theta_s + theta_rate * on_rate + (age_s - on_rate), theta_max_s)
    c0 = model.clock_of(theta_s)
    switch_s = model.deviation(c0 + age_s) - model.deviation(c0)
    if model.under_way(c0):
        # A rate measured in a transition is the transition's, which the model already holds (and whose
        # timing the real loop misses by a tenth of a second): the model alone.
        return min(theta_s + age_s + switch_s, theta_max_s)
    # Away from every transition: the form without a model plus the switches ahead (bit for bit that
    # form where none is ahead).
    return min(theta_s + theta_rate * on_rate + (age_s - on_rate) + switch_s, theta_max_s)
