"""The ``[safety]`` table of a mission file (docs/missions.md): the safety filter's switch and gains,
and the minimum separation per class pair. Part of :mod:`groundstation.mission.reader`.

    [safety]
    enabled = true              # default; false only for deliberate collision tests
    alpha_1ps = 0.5             # barrier gain (docs/safety.md, S2)
    share = 0.5                 # the share of each pair's barrier this vehicle takes (S3)
    starboard_bias_deg = 50.0   # give way to starboard in a head-on conflict (S6)
    surface_clearance_m = 3.0   # a flying vehicle above this cannot hit a surface one
    horizon_m = 15.0            # neighbours farther than their distance + this are left out
    event_position_m = 0.1      # event-triggered broadcasting: also send when the position is off (S4e)
    event_velocity_mps = 0.1    # ... or the velocity
    event_near_m = 15.0         # ... and every period within the minimum + this of a partner (S4n)
    pass_margin_m = 1.0         # overtaking on a shared lane: clearance beyond the pair's distance (S9)
    pass_angle_deg = 20.0       # ... and the lane offset's rate, U sin(angle); 0: no passes
    nav_error_sigmas = 2.0      # navigation error: keep estimates this many sigmas more apart (S4g)
    nav_common_share = 0.9      # ... of which this share of the variance is common to all receivers

    [safety.min_separation_m]   # per class pair, either order; default from the classes' profiles
    "asv-asv" = 2.5
"""

from __future__ import annotations

import types

from groundstation.mission.table import Table
from groundstation.profiles import VEHICLE_CLASSES, vehicle_profile
from groundstation.safety.pairs import collision_distance_m, default_min_separation_m, pair_key
from groundstation.safety.settings import SafetySettings


def read_safety(t: Table | None) -> SafetySettings:
    """Every registered class pair is accepted, flown by the mission or not (one table can serve
    several missions)."""
    if t is None:
        return SafetySettings()
    base = SafetySettings()
    enabled = t.boolean("enabled", True)
    alpha = t.number("alpha_1ps", base.alpha_1ps, example="0.5", above=0.0, max_value=5.0)
    share = t.number("share", base.share, example="0.5", above=0.0, max_value=1.0)
    bias = t.number(
        "starboard_bias_deg", base.starboard_bias_deg, example="50.0", min_value=0.0, max_value=80.0
    )
    clearance = t.number("surface_clearance_m", base.surface_clearance_m, example="3.0", min_value=0.0)
    horizon = t.number("horizon_m", base.horizon_m, example="15.0", min_value=0.0)
    position = t.number("event_position_m", base.event_position_m, example="0.1", above=0.0, max_value=100.0)
    near = t.number("event_near_m", base.event_near_m, example="15.0", min_value=0.0, max_value=1000.0)
    velocity = t.number(
        "event_velocity_mps", base.event_velocity_mps, example="0.1", above=0.0, max_value=100.0
    )
    pass_margin = t.number("pass_margin_m", base.pass_margin_m, example="1.0", min_value=0.0, max_value=100.0)
    pass_angle = t.number(
        "pass_angle_deg", base.pass_angle_deg, example="20.0", min_value=0.0, max_value=60.0
    )
    nav_sigmas = t.number(
        "nav_error_sigmas", base.nav_error_sigmas, example="2.0", min_value=0.0, max_value=10.0
    )
    share_given = "nav_common_share" in t.data
    common = (
        t.number("nav_common_share", 0.0, example="0.9", min_value=0.0, max_value=0.99)
        if share_given
        else None
    )
    minimums: dict[str, float] = {}
    mt = t.table("min_separation_m")
    if mt is not None:
        known = sorted(VEHICLE_CLASSES)
        for raw_key in list(mt.data):
            parts = raw_key.split("-") if isinstance(raw_key, str) else []
            if len(parts) != 2 or any(p not in VEHICLE_CLASSES for p in parts):
                pairs = ", ".join(f'"{pair_key(a, b)}"' for i, a in enumerate(known) for b in known[i:])
                raise mt.error(
                    raw_key,
                    f"{raw_key!r} is not a class pair; write two vehicle classes joined by '-': {pairs}",
                )
            key = pair_key(*parts)
            if key in minimums:
                raise mt.error(raw_key, f"the pair {key} is already given; give each class pair once")
            a, b = vehicle_profile(parts[0]), vehicle_profile(parts[1])
            touch = collision_distance_m(a, b)
            value = mt.number(
                raw_key, example=f"{default_min_separation_m(a, b):.2f}", above=0.0, max_value=1000.0
            )
            if value < touch:
                raise mt.error(
                    raw_key,
                    f"{value:g} m is below the {key} collision distance {touch:.2f} m (the two hulls' "
                    f"radii); use at least {touch:.2f} m (the default is "
                    f"{default_min_separation_m(a, b):.2f} m)",
                )
            minimums[key] = value
        mt.finish()
    t.finish()
    return SafetySettings(
        enabled=enabled,
        alpha_1ps=alpha,
        share=share,
        starboard_bias_deg=bias,
        surface_clearance_m=clearance,
        horizon_m=horizon,
        event_position_m=position,
        event_velocity_mps=velocity,
        event_near_m=near,
        pass_margin_m=pass_margin,
        pass_angle_deg=pass_angle,
        nav_error_sigmas=nav_sigmas,
        nav_common_share=common,
        min_separation_m=types.MappingProxyType(minimums),
    )
