"""The mission's plan against the safety rules, before anything moves (docs/safety.md, "Planned
separation"): every pair that can collide, where the fleet's schedule puts the two vehicles closest, and
what the safety filter will keep between their estimates there (the pair's minimum, plus the navigation
margin S4g when they navigate on GNSS). A plan that puts a pair inside that is not refused (crossing
paths are a normal mission: the filter resolves them), but the user is told before the run, with the fix:
lanes the filter must hold apart cost path following for the whole run, not one conflict.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass

from groundstation.safety.filter import nav_factor
from groundstation.safety.pairs import mission_pairs, separation_m
from groundstation.vehicles.truth import wants_truth

STEP_S = 0.5  # schedule resolution [s]: a vehicle at 1 m/s moves 0.5 m between samples


@dataclass(frozen=True, slots=True)
class PlannedPair:
    a: str
    b: str
    planned_m: float  # the closest the schedule puts them (on their paths, both on time)
    at_s: float  # where on the schedule [s]
    minimum_m: float  # the pair's minimum separation
    nav_margin_m: float  # the filter's navigation margin for the pair (S4g; 0 on exact navigation)

    @property
    def required_m(self) -> float:
        return self.minimum_m + self.nav_margin_m

    def text(self) -> str:
        where = (
            f"{self.a} and {self.b} are planned {self.planned_m:.2f} m apart at t = {self.at_s:.1f} s "
            "of the schedule"
        )
        if self.planned_m < self.minimum_m:
            return (
                f"{where}, inside their {self.minimum_m:.2f} m minimum: the safety filter will hold them "
                "apart there (it costs time); to avoid it, move their paths or their timing apart"
            )
        return (
            f"{where}; navigating on GNSS the safety filter keeps their estimates {self.minimum_m:.2f} m "
            f"+ {self.nav_margin_m:.2f} m (navigation margin, [safety] nav_error_sigmas) apart, so it "
            f"will hold them off their paths; space them at least {self.required_m:.2f} m apart, or use "
            "RTK-grade GNSS (environment preset calm), or accept the margin"
        )


def gnss_accuracy_m(sitl_defaults: dict[str, float]) -> float | None:
    """The GNSS accuracy a vehicle with these SITL defaults reports (SIM_GPS1_ACC), None when it
    navigates on the simulator's truth or the defaults do not say."""
    if not wants_truth(sitl_defaults):
        return None
    acc = sitl_defaults.get("SIM_GPS1_ACC")
    return None if acc is None else float(acc)


def gnss_common_share(mission) -> float:
    """(S4g) The share of the GNSS error variance common to the mission's receivers: the [safety] key,
    or, unset, the SITLs' SIM_GPS1_BCOM when the ground station launches every vehicle (the smallest
    over them), else 0: nothing is known to cancel between vehicles it did not start."""
    given = mission.safety.nav_common_share
    if given is not None:
        return given
    if any(v.connection != "launch" for v in mission.vehicles):
        return 0.0
    return min(float(mission.sitl_defaults(v.id).get("SIM_GPS1_BCOM", 0.0)) for v in mission.vehicles)


def resolved_settings(mission):
    """The mission's [safety] settings with the common share resolved (what every agent's filter uses)."""
    return dataclasses.replace(mission.safety, nav_common_share=gnss_common_share(mission))


def _position(mission, vid: str, theta_s: float) -> tuple[float, float, float]:
    table = mission.schedule[vid]
    path = mission.paths()[vid]
    k = max(0, min(bisect.bisect_right(table.starts_s, theta_s) - 1, len(path) - 1))
    gamma = min(max((theta_s - table.starts_s[k]) / table.durations_s[k], 0.0), 1.0)
    north, east = path[k].point_at(gamma)
    spec = mission.vehicle(vid)
    down = 0.0 if spec.altitude_m is None else -spec.altitude_m
    return north, east, down


def planned_pairs(mission) -> list[PlannedPair]:
    """Every pair in scope that the schedule brings closer than what the filter will keep between
    their estimates, closest first (nothing with the safety filter off, or with one vehicle)."""
    settings = resolved_settings(mission)
    if not settings.enabled:
        return []
    classes = {v.id: v.vehicle_class for v in mission.vehicles}
    pairs = mission_pairs(classes, settings)
    total = mission.schedule.total_s
    thetas = [i * STEP_S for i in range(int(total / STEP_S) + 1)] + [total]
    track = {vid: [_position(mission, vid, th) for th in thetas] for vid in classes}
    acc = {vid: gnss_accuracy_m(mission.sitl_defaults(vid)) for vid in classes}
    out = []
    for (a, b), rule in pairs.items():
        margin = 0.0
        if acc[a] is not None or acc[b] is not None:
            margin = nav_factor(settings) * math.hypot(acc[a] or 0.0, acc[b] or 0.0)
        best, at = math.inf, 0.0
        for th, pa, pb in zip(thetas, track[a], track[b], strict=True):
            d = separation_m(rule, pa, pb)
            if d is not None and d < best:
                best, at = d, th
        if best < rule.min_separation_m + margin:
            out.append(PlannedPair(a, b, best, at, rule.min_separation_m, margin))
    return sorted(out, key=lambda p: p.planned_m)
