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

Draws: lane lengths 40-60 m (the conflict in the middle, time to rejoin after it), nominal speeds 0.4-0.5
m/s (ASV) and 0.6-1.0 m/s (quadcopter), quadcopters at one altitude 6-10 m (a 3-D conflict on one
level), a heading for the whole scene. The duration covers the schedule plus 40 s.
"""

from __future__ import annotations

import math
import random
from typing import Any

KINDS = ("crossing", "head_on", "overtaking", "on_lane")
SPEEDS_MPS = {"asv": (0.4, 0.5), "quad": (0.6, 1.0)}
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
) -> dict[str, Any]:
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
    rng = random.Random(f"{kind}-{vclass}-{seed}")
    heading = rng.uniform(-math.pi, math.pi)
    half = rng.uniform(20.0, 30.0)
    speed = round(rng.uniform(*SPEEDS_MPS[vclass]), 3)
    altitude = round(rng.uniform(6.0, 10.0), 1)
    lanes: list[tuple[list[float], list[float]]] = []
    starts: list[dict[str, float] | None] = [None, None]
    speeds = [speed, speed]
    if kind == "crossing":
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
    else:  # on_lane
        gap = rng.uniform(4.0, 6.0)
        ahead = rng.uniform(*AHEAD_M[vclass])
        lanes.append((_rot(heading, -half, 0.0), _rot(heading, half, 0.0)))
        lanes.append((_rot(heading, -half, gap), _rot(heading, half, gap)))
        p = _rot(heading, -half + ahead, 0.0)
        starts[1] = {"north_m": p[0], "east_m": p[1], "yaw_deg": round(math.degrees(heading), 2)}
    vehicles = []
    for j, ((a, b), start, u) in enumerate(zip(lanes, starts, speeds, strict=True)):
        v: dict[str, Any] = {
            "id": f"{vclass}{j + 1}",
            "class": vclass,
            "nominal_speed_mps": u,
            "path": {"segments": [{"type": "line", "start": a, "end": b}]},
        }
        if vclass == "quad":
            v["altitude_m"] = altitude
        if start is not None:
            v["start"] = start
        vehicles.append(v)
    schedule_s = 2 * half / speed
    mission: dict[str, Any] = {
        "schema": 1,
        "name": f"conflict_{kind}_{vclass}_{seed}",
        "description": f"tests/generators/conflicts.py {kind} {vclass} seed {seed}",
        "duration_s": round(schedule_s + 40.0, 1),
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "coordination": {"law": "pi_consensus"},
        "network": {"seed": rng.randrange(1_000_000), "loss": loss or {"kind": "none"}},
        "vehicles": vehicles,
    }
    if safety is not None:
        mission["safety"] = safety
    return mission
