"""Overtaking on a shared lane (docs/safety.md, S9): when a vehicle closes on a neighbour ahead of it on
its own lane, going the same way (or stopped), the barrier alone only holds it behind: guidance pulls it
back onto the lane straight behind the one ahead, and coordination slows that one (it is ahead). So the
safety layer asks guidance to follow a lane offset to one side, by the clearance the pair needs while
side by side, held until the vehicle passed is behind by its distance, then released (the offset then
decays back to the path: groundstation.guidance.offset).

Geometry in the own path's frame at the vehicle (t along the path heading, n to starboard): the
neighbour is s ahead and at l_j across the path (the own cross-track error plus the relative offset),
going v_j.t along it. The barrier each agent keeps (S3) counts its own velocity u (the neighbour's
share is the neighbour's to keep, and the one passed stands on), so a vehicle going u along a lane o to
the side of the neighbour meets (S2, S3) at every gap s iff

    2 u s <= share alpha (s^2 + o^2 - D^2)  for all s   <=>   o^2 >= D^2 + (u / (share alpha))^2

with D the pair's distance while closing at c = u - v_j.t (S5: D0(c) = d_min + T c + c^2 / (4 a_r)),
plus the neighbour's uncertainty (S4). So the lane passed on is

    o_c = sqrt(D^2 + (u / (share alpha))^2) + margin                          (S9a)

to the side of the neighbour: on it the filter never acts, so the pass neither slows nor deflects the
vehicle. Straight behind (o = 0) the filter starts acting at the gap d_f = u / (share alpha) +
sqrt(D^2 + (u / (share alpha))^2); the offset moves at w = U sin(pass_angle) (U the vehicle's nominal
speed: a heading at most pass_angle off the path's, a turn the class makes within its turn rate), so it
needs o_c / w to be in place, while the gap closes by c o_c / w: a pass starts when

    D < s < d_f + c o_c / w   and   |l_j - o| < D                             (S9b)

(ahead by more than the pair's distance and in the way on the lane the vehicle holds now; a neighbour
abeam or nearer than D is the filter's alone)
and ends when the one passed is behind by d_min + margin (s < -(d_min + margin)), or is no longer in
the way of the path (|l_j| >= D), or it no longer goes along it and, at its cross speed, will be out of
the way by the time the vehicle reaches it (|l_j + v_j.n s / c| >= D: it leaves the lane, as a vehicle
started on another's lane does for its own; passing it on its way would follow it there; a holder's
jitter does not count); the offset then decays to 0 at w. The side (S9d) is away from the neighbour's
own lane when that lies more than ``SIDE_M`` to one side of where the neighbour is (every agent knows
every vehicle's path from the mission: a vehicle started on another's lane is passed on the side it
is not leaving for), else starboard (as S6) unless the neighbour is already more than ``SIDE_M`` to
starboard of the path; the filter's give-way (S6) turns to the same side for that neighbour, so the
two never pull apart.

Not a pass: a neighbour coming the other way (head-on: S6 alone), one crossing (its velocity more than
``PARALLEL_DEG`` off the path's), one the vehicle does not close on.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from groundstation.mission.path import Path
from groundstation.safety.filter import Limits, Neighbour, uncertainty_m

PARALLEL_DEG = 30.0  # a neighbour moving within this of the path's heading is on the lane, going along it
STILL_MPS = 0.1  # slower than this: stopped (holding, hovering), passed like one going along
CLOSING_MPS = 0.05  # the vehicle closes on the neighbour at least this fast
SIDE_M = 0.5  # a neighbour this far to starboard of the path is passed on its port side
REACH_HORIZON_S = 30.0  # how far ahead a pass predicts where the one passed will be across the path


@dataclass(frozen=True, slots=True)
class Pass:
    vehicle_id: str
    side: int  # +1 starboard, -1 port
    clearance_m: float  # o_c (S9a), the largest seen during the pass


def distance_m(min_separation_m: float, closing_mps: float, rho_m: float, limits: Limits) -> float:
    """D: the pair's distance while closing at ``closing_mps`` (S5) with the neighbour's uncertainty (S4)."""
    c = max(0.0, closing_mps)
    return min_separation_m + limits.lag_s * c + c * c / (4.0 * limits.ramp_mps2) + rho_m


def clearance_m(distance: float, speed_mps: float, share_alpha_1ps: float, margin_m: float) -> float:
    """(S9a): how far to the side of the one passed the lane passed on must be."""
    k = max(speed_mps, 0.0) / share_alpha_1ps
    return math.sqrt(distance * distance + k * k) + margin_m


def filter_reach_m(distance: float, speed_mps: float, share_alpha_1ps: float) -> float:
    """d_f (S9b): the gap at which the filter starts acting on a vehicle going ``speed_mps`` straight at
    a still neighbour."""
    k = max(speed_mps, 0.0) / share_alpha_1ps
    return k + math.sqrt(distance * distance + k * k)


class Passing:
    """One vehicle's passes: which neighbours it is passing, and the offset it asks guidance for."""

    def __init__(
        self,
        limits: Limits,
        margin_m: float,
        angle_deg: float,
        share_alpha_1ps: float,
        lanes: Mapping[str, Path] | None = None,
    ) -> None:
        """``lanes``: every vehicle's path (the mission's), for the side of a pass (S9d); None: unknown."""
        self.lanes = dict(lanes or {})
        self.limits = limits
        self.share_alpha = share_alpha_1ps
        self.margin_m = margin_m
        self.sin_angle = math.sin(math.radians(angle_deg))
        self.passes: dict[str, Pass] = {}

    @property
    def sides(self) -> dict[str, int]:
        return {vid: p.side for vid, p in self.passes.items()}

    def request(
        self,
        own_ned: tuple[float, float, float],
        cross_track_m: float,
        path_heading_rad: float,
        speed_ref_mps: float,
        nominal_speed_mps: float,
        offset_m: float,
        neighbours: Iterable[Neighbour],
    ) -> tuple[float, float]:
        """The offset to hold [m, > 0 starboard] and its lateral rate [m/s]; (0, rate) when passing
        nothing."""
        if self.sin_angle <= 0.0:
            return 0.0, 0.0
        rate = max(nominal_speed_mps, STILL_MPS) * self.sin_angle
        tn, te = math.cos(path_heading_rad), math.sin(path_heading_rad)
        seen = set()
        target = 0.0
        for nb in neighbours:
            rule = nb.rule
            if rule.ceiling_m is not None and min(own_ned[2], nb.down_m) < -rule.ceiling_m:
                continue  # out of scope (a flying vehicle above the surface clearance)
            age = max(nb.age_s, 0.0)
            rn, re = nb.north_m + nb.vn_mps * age - own_ned[0], nb.east_m + nb.ve_mps * age - own_ned[1]
            s = rn * tn + re * te
            l_j = cross_track_m + (-rn * te + re * tn)
            v_along = nb.vn_mps * tn + nb.ve_mps * te
            v_across = -nb.vn_mps * te + nb.ve_mps * tn
            closing = speed_ref_mps - v_along
            rho = uncertainty_m(
                nb.age_s, nb.max_accel_mps2, nb.max_speed_mps, math.hypot(nb.vn_mps, nb.ve_mps)
            )
            if nb.rho_m is not None:
                rho = nb.rho_m
            # (S4g) The lane passed on clears the navigation margin too, but whether a neighbour is in
            # the way is judged without it: a partner on an adjacent lane nearer than the margin is held
            # off by the barrier while they go on side by side, never "passed" (a coordinated partner is
            # never left behind, so such a pass would never end).
            d_min = rule.min_separation_m + nb.nav_margin_m
            dist = distance_m(d_min, closing, rho, self.limits)
            in_way = distance_m(rule.min_separation_m, closing, rho, self.limits)
            o_c = clearance_m(dist, speed_ref_mps, self.share_alpha, self.margin_m)
            along = math.hypot(v_along, v_across) < STILL_MPS or (
                v_along > 0.0 and abs(v_across) <= v_along * math.tan(math.radians(PARALLEL_DEG))
            )
            p = self.passes.get(nb.vehicle_id)
            if p is not None:
                # Where it will be across the path when the vehicle reaches it, at its cross speed.
                t_reach = min(max(s, 0.0) / max(closing, CLOSING_MPS), REACH_HORIZON_S)
                leaving = abs(l_j + v_across * t_reach) >= in_way
                if s < -(d_min + self.margin_m) or abs(l_j) >= in_way or (leaving and not along):
                    # Passed (behind by its distance), or no longer in the way of the path or no longer
                    # going along it (it leaves the lane: a vehicle started on another's lane going to
                    # its own; passing it on its way would follow it there).
                    del self.passes[nb.vehicle_id]
                    continue
                p = Pass(p.vehicle_id, p.side, max(p.clearance_m, o_c))
            else:
                reach = filter_reach_m(dist, speed_ref_mps, self.share_alpha) + max(closing, 0.0) * o_c / rate
                ahead = dist < s < reach and abs(l_j - offset_m) < in_way  # in the way, not beside
                if not (along and closing > CLOSING_MPS and ahead):
                    continue
                p = Pass(nb.vehicle_id, self._side(nb, own_ned, cross_track_m, tn, te, l_j), o_c)
            self.passes[nb.vehicle_id] = p
            seen.add(nb.vehicle_id)
            want = l_j + p.side * p.clearance_m
            if abs(want) > abs(target):
                target = want
        for vid in list(self.passes):  # a neighbour no longer heard is no longer passed
            if vid not in seen:
                del self.passes[vid]
        return target, rate

    def _side(self, nb: Neighbour, own_ned, cross_track_m: float, tn: float, te: float, l_j: float) -> int:
        """(S9d) +1 starboard, -1 port: away from the side the neighbour's own lane lies on, if it lies
        to one side of it; else starboard unless it is already to starboard of the path."""
        lane = self.lanes.get(nb.vehicle_id)
        if lane is not None:
            age = max(nb.age_s, 0.0)
            pn, pe = nb.north_m + nb.vn_mps * age, nb.east_m + nb.ve_mps * age
            best = min((seg.project(pn, pe) for seg in lane), key=lambda p: p.distance_m)
            rn, re = best.nearest_north_m - own_ned[0], best.nearest_east_m - own_ned[1]
            l_lane = cross_track_m + (-rn * te + re * tn)
            if abs(l_lane - l_j) > SIDE_M:
                return -1 if l_lane > l_j else 1
        return -1 if l_j > SIDE_M else 1
