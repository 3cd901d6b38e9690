"""A seeded generator of conflict missions (issue 16): two vehicles of one class whose paths bring them
together, in the four geometries of the issue, coordinated (PI consensus) as every cooperative mission.

Independent of the ground station (it writes mission-file tables, as a user would): ``conflict(kind,
vclass, seed, loss=..., safety=...)`` returns the parsed-TOML dict of one mission.

- ``crossing``: two straight lanes crossing at 60-120 deg at their midpoints; both vehicles reach the
  crossing at the same moment of the schedule (same lane length, same nominal speed), so coordination
  itself brings them there together.
- ``head_on``: one lane each way, the second 0-0.3 m to the side of the first: they meet in the middle.
- ``overtaking``: one shared lane; the second vehicle's path starts 8-12 m behind the first's and is
  as much longer, so on the common schedule it runs faster and passes the first halfway.
- ``on_lane``: two parallel lanes 4-6 m apart; the second vehicle starts on the first's lane, 3-4 m
  (ASV) or 1.6-2.2 m (quadcopter, which climbs away faster) ahead of the first, and must cross it to
  reach its own.
- ``takeoff_beside``: the two start abeam, 1.8-2.4 m apart (ASV) or 1.4-2.0 m (quadcopter: taking off
  side by side), each on the other's side of the two parallel lanes 4-6 m apart: right after bring-up
  they swap sides.
- ``hold_on_lane``: coordination off (each at its own speed): the first vehicle's short lane (8-12 m)
  ends on the second's lane, 15-20 m ahead of the second's start, so the first holds at its end (a
  position hold, hovering for a quadcopter) on the lane the second comes along: the second has to pass
  a stopped vehicle.

Class ``asv_quad``: an ASV and a quadcopter (kind ``crossing`` only), the quadcopter at ``altitude_m``
(default 6-10 m: above the surface clearance, out of scope; 1 m: below the pair's minimum of 1.43 m,
a conflict), its lane as much longer than the ASV's as it is faster, so both reach the crossing together.
``short``: lanes 12-16 m (the conflict, time to rejoin; short test runs) and the schedule + 25 s.

Draws: lane lengths 40-60 m (the conflict in the middle, time to rejoin after it), nominal speeds 0.4-0.5
m/s (ASV) and 0.6-1.0 m/s (quadcopter), quadcopters at one altitude 6-10 m (a 3-D conflict on one
level), a heading for the whole scene. The duration covers the schedule plus 40 s.
"""

from __future__ import annotations

import math
import random
from typing import Any

KINDS = ("crossing", "head_on", "overtaking", "on_lane", "takeoff_beside", "hold_on_lane")
SPEEDS_MPS = {"asv": (0.4, 0.5), "quad": (0.6, 1.0)}
QUAD_ABOVE_ASV_MPS = 0.6  # the quadcopter's speed in an asv_quad crossing (the lane ratio stays small)
BESIDE_M = {"asv": (1.8, 2.4), "quad": (1.4, 2.0)}  # takeoff_beside: abeam, outside the pair's minimum
# on_lane: how far ahead on the first's lane the second starts (outside the pair's minimum separation,
# near enough that without safety the pair comes closer than it: 1.65 m ASVs, 1.21 m quadcopters).
AHEAD_M = {"asv": (3.0, 4.0), "quad": (1.6, 2.2)}


def _rot(heading: float, along: float, across: float) -> list[float]:
    """The point ``along`` the scene's heading and ``across`` it to starboard (north, east)."""
    c, s = math.cos(heading), math.sin(heading)
    return [round(along * c - across * s, 4), round(along * s + across * c, 4)]


def conflict(
    kind: str,
    vclass: str,
    seed: int,
    *,
    loss: dict[str, Any] | None = None,
    safety: dict[str, Any] | None = None,
    altitude_m: float | None = None,
    short: bool = False,
) -> dict[str, Any]:
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
    mixed = vclass == "asv_quad"
    if mixed and kind != "crossing":
        raise ValueError(f"class asv_quad has kind crossing only, not {kind!r}")
    classes = ["asv", "quad"] if mixed else [vclass, vclass]
    rng = random.Random(f"{kind}-{vclass}-{seed}" + ("-short" if short else ""))
    heading = rng.uniform(-math.pi, math.pi)
    half = rng.uniform(6.0, 8.0) if short else rng.uniform(20.0, 30.0)
    speed = round(rng.uniform(*SPEEDS_MPS[classes[0]]), 3)
    altitude = round(rng.uniform(6.0, 10.0), 1) if altitude_m is None else altitude_m
    lanes: list[tuple[list[float], list[float]]] = []
    starts: list[dict[str, float] | None] = [None, None]
    speeds = [speed, speed]
    law = "pi_consensus"
    if mixed:
        angle = math.radians(rng.uniform(60.0, 120.0))
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        speeds[1] = QUAD_ABOVE_ASV_MPS
        h2 = heading + angle
        q = half * QUAD_ABOVE_ASV_MPS / speed  # the same time to the crossing
        lanes.append((_rot(h2, -q, 0.0), _rot(h2, q, 0.0)))
    elif kind == "crossing":
        angle = math.radians(rng.uniform(60.0, 120.0))
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        h2 = heading + angle
        lanes.append((_rot(h2, -half, 0.0), _rot(h2, half, 0.0)))
    elif kind == "head_on":
        side = rng.uniform(0.0, 0.3)
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        lanes.append((_rot(heading, half, side), _rot(heading, -half, side)))
    elif kind == "overtaking":
        behind = rng.uniform(8.0, 12.0)
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        lanes.append((_rot(heading, -half - behind, 0.0), _rot(heading, half + behind, 0.0)))
        # Same schedule: the longer lane at the proportionally higher speed.
        speeds[1] = round(speed * (2 * half + 2 * behind) / (2 * half), 3)
    elif kind == "on_lane":
        gap = rng.uniform(4.0, 6.0)
        ahead = rng.uniform(*AHEAD_M[vclass])
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        lanes.append((_rot(heading, -half, gap), _rot(heading, half, gap)))
        p = _rot(heading, -half + ahead, 0.0)
        starts[1] = {"north_m": p[0], "east_m": p[1], "yaw_deg": round(math.degrees(heading), 2)}
    elif kind == "takeoff_beside":
        gap = rng.uniform(4.0, 6.0)
        beside = rng.uniform(*BESIDE_M[vclass])
        # Each starts on the other's side: the first at the port edge's start, lane to starboard.
        lanes.append((_rot(heading, -half, gap), _rot(heading, half, gap)))
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        mid = gap / 2.0
        for j, across in enumerate((mid - beside / 2.0, mid + beside / 2.0)):
            p = _rot(heading, -half, across)
            starts[j] = {"north_m": p[0], "east_m": p[1], "yaw_deg": round(math.degrees(heading), 2)}
    else:  # hold_on_lane
        law = "none"
        ahead = rng.uniform(15.0, 20.0)
        approach = rng.uniform(8.0, 12.0)
        end = _rot(heading, -half + ahead, 0.0)
        lanes.append((_rot(heading, -half + ahead, -approach), end))
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
    vehicles = []
    for j, ((a, b), start, u) in enumerate(zip(lanes, starts, speeds, strict=True)):
        cls = classes[j]
        v: dict[str, Any] = {
            "id": f"{cls}{j + 1}",
            "class": cls,
            "nominal_speed_mps": u,
            "path": {"segments": [{"type": "line", "start": a, "end": b}]},
        }
        if cls == "quad":
            v["altitude_m"] = altitude
        if start is not None:
            v["start"] = start
        vehicles.append(v)
    schedule_s = 2 * half / speed
    mission: dict[str, Any] = {
        "schema": 1,
        "name": f"conflict_{kind}_{vclass}_{seed}" + ("_short" if short else ""),
        "description": f"tests/generators/conflicts.py {kind} {vclass} seed {seed}"
        + (" short" if short else ""),
        "duration_s": round(schedule_s + (25.0 if short else 40.0), 1),
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "coordination": {"law": law},
        "network": {"seed": rng.randrange(1_000_000), "loss": loss or {"kind": "none"}},
        "vehicles": vehicles,
    }
    if safety is not None:
        mission["safety"] = safety
    return mission
