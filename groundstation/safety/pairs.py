"""Which pairs of vehicles can collide, how their separation is measured, and their limits.

- Two surface vehicles: the horizontal distance (they share the water plane).
- Two flying vehicles: the 3-D distance.
- A surface vehicle and a flying one: the 3-D distance, only while the flying one is less than
  ``surface_clearance_m`` above the surface (taking off, landing, or flying low); out of scope otherwise.

Limits of a pair, from the two classes' profiles (groundstation.profiles): the collision distance is the
sum of the two collision radii (a hull or rotor circle about the centre); the default minimum separation
adds the larger of the two profiles' separation margins. A mission's ``[safety.min_separation_m]``
overrides the minimum per class pair (never below the collision distance: the reader refuses it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from groundstation.profiles import VehicleProfile, vehicle_profile
from groundstation.safety.settings import SafetySettings


def pair_key(class_a: str, class_b: str) -> str:
    """The class pair's key, the two names sorted: "asv-quad", never "quad-asv"."""
    a, b = sorted((class_a, class_b))
    return f"{a}-{b}"


@dataclass(frozen=True)
class PairRule:
    """The separation rule of one class pair."""

    key: str
    three_d: bool  # False: horizontal distance only (two surface vehicles)
    collision_m: float  # closer than this, the hulls (rotors) touch
    min_separation_m: float  # the mission's minimum (default: collision + the larger margin)
    # A surface / flying pair counts only while the flying one is below this altitude [m] (None: always).
    ceiling_m: float | None = None


def collision_distance_m(a: VehicleProfile, b: VehicleProfile) -> float:
    return a.collision_radius_m + b.collision_radius_m


def default_min_separation_m(a: VehicleProfile, b: VehicleProfile) -> float:
    return collision_distance_m(a, b) + max(a.separation_margin_m, b.separation_margin_m)


def pair_rule(class_a: str, class_b: str, settings: SafetySettings | None = None) -> PairRule:
    settings = settings or SafetySettings()
    a, b = vehicle_profile(class_a), vehicle_profile(class_b)
    key = pair_key(class_a, class_b)
    d_min = settings.min_separation_m.get(key, default_min_separation_m(a, b))
    mixed = a.flies != b.flies
    return PairRule(
        key,
        three_d=a.flies or b.flies,
        collision_m=collision_distance_m(a, b),
        min_separation_m=d_min,
        ceiling_m=settings.surface_clearance_m if mixed else None,
    )


def separation_m(
    rule: PairRule, a_ned: tuple[float, float, float], b_ned: tuple[float, float, float]
) -> float | None:
    """The pair's separation [m] for positions (north, east, down) in the mission frame; None when the
    pair is out of scope (a flying vehicle above the surface clearance of a surface one)."""
    dn, de = a_ned[0] - b_ned[0], a_ned[1] - b_ned[1]
    if not rule.three_d:
        return math.hypot(dn, de)
    if rule.ceiling_m is not None and min(a_ned[2], b_ned[2]) < -rule.ceiling_m:
        return None  # the flying one (the more negative down) is above the clearance
    return math.sqrt(dn * dn + de * de + (a_ned[2] - b_ned[2]) ** 2)


def mission_pairs(
    classes: Mapping[str, str], settings: SafetySettings | None = None
) -> dict[tuple[str, str], PairRule]:
    """Every unordered pair of vehicles (ids in mission order) with its rule. Every pair can collide in
    principle; a mixed pair's scope is decided per frame by :func:`separation_m`."""
    ids = list(classes)
    out = {}
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            out[(a, b)] = pair_rule(classes[a], classes[b], settings)
    return out


def partners(classes: Mapping[str, str]) -> dict[str, tuple[str, ...]]:
    """Whom each vehicle's safety filter must hear on the bus: every other vehicle."""
    ids: Iterable[str] = list(classes)
    return {v: tuple(w for w in ids if w != v) for v in ids}
