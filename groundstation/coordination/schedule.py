"""The fleet's common schedule: one timetable for every vehicle, the progress variable theta [s] on it,
and the speed profile (feed-forward) that keeps every vehicle on it.

Cooperative path following as Aguiar/Pascoal and ISR's MEDUSA stack do it (docs/reference/literature.md
§1.3, §3): each vehicle's nominal speed on each segment is set so that all vehicles' progress rates agree,
and the coordination law only corrects errors. From the mission, vehicle i has segment lengths L_ik and
a top nominal speed u_ik,max per segment (its ``nominal_speed_mps``, or its ``segment_speeds_mps``).

- Aligned paths (every path has the same number of segments): the fleet shares one duration per segment,
  T_k = max_i L_ik / u_ik,max, so nobody is asked for more than its nominal speed, and the feed-forward
  speed is u_ik = L_ik / T_k (proportional to the vehicle's segment length).
- Otherwise the schedule is on the whole path: vehicle i's own timetable at its top speeds takes
  T_i = sum_k L_ik / u_ik,max; the fleet's is T = max_i T_i, and every segment duration of vehicle i is
  stretched by T / T_i (u_ik = u_ik,max T_i / T).

Progress theta_i = S_ik + gamma_ik tau_ik (S_ik: start of segment k on vehicle i's timetable, tau_ik its
duration): "where on the common timetable the vehicle is", in seconds. It is continuous across segment
switches, has the same unit for every vehicle and segment (so a short line or an outer lane does not
change the loop gain), and advances at 1 s/s on schedule. Before the first segment's start it uses the
unclamped along-track projection (a vehicle 8 m behind the start is behind, not at gamma = 0); it is
clamped only at the end of the last segment.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from groundstation.coordination.settings import CoordinationError


@dataclass(frozen=True)
class Timetable:
    """One vehicle's part of the schedule: per segment its start S_k [s], duration tau_k [s], length [m]
    and feed-forward speed u_k = L_k / tau_k [m/s]."""

    starts_s: tuple[float, ...]
    durations_s: tuple[float, ...]
    lengths_m: tuple[float, ...]

    @property
    def speeds_mps(self) -> tuple[float, ...]:
        return tuple(length / tau for length, tau in zip(self.lengths_m, self.durations_s, strict=True))

    @property
    def total_s(self) -> float:
        return self.starts_s[-1] + self.durations_s[-1]

    def theta(self, segment: int, gamma_raw: float, finished: bool) -> float:
        """theta [s] of a vehicle on ``segment`` at unclamped progress ``gamma_raw`` (eq. 71-72 before the
        clamp); unclamped before the start of the first segment, clamped at the end of the last."""
        if finished:
            return self.total_s
        k = min(max(segment, 0), len(self.durations_s) - 1)
        g = min(gamma_raw, 1.0) if k == 0 else min(max(gamma_raw, 0.0), 1.0)
        return self.starts_s[k] + g * self.durations_s[k]

    def theta_rate(self, segment: int, gamma_rate: float) -> float:
        """d(theta)/dt [s/s] from the gamma rate on ``segment`` (1 on schedule)."""
        k = min(max(segment, 0), len(self.durations_s) - 1)
        return gamma_rate * self.durations_s[k]

    def segment_at(self, theta_s: float) -> int:
        """The segment the timetable is on at ``theta_s`` (the first before the start, the last after)."""
        k = bisect.bisect_right(self.starts_s, theta_s) - 1
        return min(max(k, 0), len(self.starts_s) - 1)

    def speed_at(self, theta_s: float) -> float:
        """Feed-forward speed [m/s] at schedule time ``theta_s``."""
        k = self.segment_at(theta_s)
        return self.lengths_m[k] / self.durations_s[k]


class Schedule:
    """The fleet's timetables, from each vehicle's segment lengths [m] and top nominal speeds per segment
    [m/s] (see the module docstring)."""

    def __init__(
        self, lengths_m: Mapping[str, Sequence[float]], max_speeds_mps: Mapping[str, Sequence[float]]
    ) -> None:
        if not lengths_m:
            raise CoordinationError("a schedule needs at least one vehicle")
        for vid, lengths in lengths_m.items():
            speeds = max_speeds_mps.get(vid)
            if speeds is None or len(speeds) != len(lengths) or not lengths:
                raise CoordinationError(
                    f"schedule: vehicle {vid!r} needs one speed per segment ({len(lengths)}), got {speeds!r}"
                )
            if not all(length > 0.0 and math.isfinite(length) for length in lengths):
                raise CoordinationError(f"schedule: vehicle {vid!r} has a segment of length <= 0: {lengths}")
            if not all(u > 0.0 and math.isfinite(u) for u in speeds):
                raise CoordinationError(f"schedule: vehicle {vid!r} has a speed <= 0: {speeds}")
        counts = {len(v) for v in lengths_m.values()}
        self.aligned = len(counts) == 1
        durations: dict[str, list[float]] = {}
        if self.aligned:
            (n,) = counts
            common = [max(lengths_m[v][k] / max_speeds_mps[v][k] for v in lengths_m) for k in range(n)]
            durations = {v: list(common) for v in lengths_m}
        else:
            own = {
                v: [lengths_m[v][k] / max_speeds_mps[v][k] for k in range(len(lengths_m[v]))]
                for v in lengths_m
            }
            total = max(math.fsum(t) for t in own.values())
            durations = {v: [t * total / math.fsum(ts) for t in ts] for v, ts in own.items()}
        self.timetables: dict[str, Timetable] = {}
        for v, taus in durations.items():
            starts = [0.0]
            for tau in taus[:-1]:
                starts.append(starts[-1] + tau)
            self.timetables[v] = Timetable(tuple(starts), tuple(taus), tuple(float(x) for x in lengths_m[v]))

    def __getitem__(self, vehicle_id: str) -> Timetable:
        return self.timetables[vehicle_id]

    @property
    def total_s(self) -> float:
        """Duration of the whole schedule [s] (the same for every vehicle)."""
        return max(t.total_s for t in self.timetables.values())
