"""The boat's waypoint navigation: follow the line from the previous waypoint to the next one.

In the shape of ArduPilot Rover's AR_WPNav with the L1 track controller it used before 4.2
(libraries/AP_L1_Control): the boat aims at the point one L1 distance ahead of its projection on
the track, L1 = NAVL1_DAMPING x NAVL1_PERIOD x speed / pi, never shorter than WP_RADIUS; a waypoint is
reached within WP_RADIUS or once the boat has passed it (its projection beyond the end of the leg), as
AR_WPNav's "reached destination". The heading and speed loops are the boat's own (autopilot.control.asv).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class TrackStep:
    """Where to steer for one control step."""

    bearing_rad: float  # the heading to hold
    dist_to_dest_m: float
    cross_track_m: float  # > 0 right of the track
    passed: bool  # the projection is beyond the destination


def l1_distance_m(period_s: float, damping: float, speed_mps: float, min_m: float) -> float:
    return max(min_m, damping * period_s * speed_mps / math.pi)


def track_step(origin: Point, dest: Point, here: Point, lookahead_m: float) -> TrackStep:
    """Steer along origin -> dest from ``here``."""
    dn, de = dest[0] - here[0], dest[1] - here[1]
    dist = math.hypot(dn, de)
    ln, le = dest[0] - origin[0], dest[1] - origin[1]
    length = math.hypot(ln, le)
    if length < 1e-6:
        bearing = math.atan2(de, dn) if dist > 1e-6 else 0.0
        return TrackStep(bearing, dist, 0.0, False)
    tn, te = ln / length, le / length
    pn, pe = here[0] - origin[0], here[1] - origin[1]
    along = pn * tn + pe * te
    cross = -pn * te + pe * tn
    if dist <= lookahead_m:
        bearing = math.atan2(de, dn)  # the destination itself is within reach: aim at it
    else:
        s = min(along + math.sqrt(max(lookahead_m**2 - cross**2, 0.0)), length)
        s = max(s, along)  # never aim behind the boat's projection
        an, ae = origin[0] + tn * s, origin[1] + te * s
        bearing = math.atan2(ae - here[1], an - here[0])
    return TrackStep(bearing, dist, cross, along >= length)
