"""A seeded generator of cooperative missions (issue 10): the family the coordination targets are asserted
on, in `make test` (tests/integration/test_generated_missions.py) and on more seeds in
bench/generated_missions.py.

Independent of the ground station (it writes mission-file tables, as a user would): ``generate(seed)``
returns the parsed-TOML dict of one mission, ``to_toml(mission)`` its text.

What a seed draws (uniform unless said):

- 2-6 vehicles, ASVs and quadcopters mixed (at least one of each), on parallel lanes 2-6 m apart of one
  base path: a line first, then arcs and lines alternating (3-5 segments): lines 5-60 m, arcs of
  45-180 deg whose every lane keeps at least its class's minimum turn diameter (report section 5.3:
  10 m ASV, 3 m quadcopter) plus 2 m. Lanes of one arc are concentric, so outer lanes are longer
  ("concentric lanes"), and a short line may sit between long arcs.
- nominal speeds 0.25-0.6 m/s (ASV) and 0.25-1.0 m/s (quadcopter), per vehicle;
- starts: each vehicle with probability 0.5 starts off its path: up to 5 m to either side, up to 60 deg
  of heading error, up to 8 m behind the start;
- ASVs in a current (probability 0.3, up to 0.1 m/s), quadcopters in wind (0.3, up to 3 m/s);
- loss: none (1/4), Bernoulli p 0-0.9 (1/2), Gilbert-Elliott (1/4) with a mean loss 0.05-0.5 in bursts
  of mean 2-20 messages (up to 2 s at 10 Hz); delay 0-150 ms plus jitter 0-50 ms;
- topology all, ring or line; law ``pi_consensus`` with its gains derived from the mission.

The duration covers the schedule (the slowest vehicle at its nominal speed on the longest lane of every
segment), the time to make up the largest start offset at half speed, and a margin.

    .venv/bin/python -m tests.generators.missions --seed 7 > /tmp/gen7.toml
"""

from __future__ import annotations

import argparse
import math
import random
from typing import Any

MIN_TURN_DIAMETER_M = {"asv": 10.0, "quad": 3.0}
SPEEDS_MPS = {"asv": (0.25, 0.6), "quad": (0.25, 1.0)}
TURN_MARGIN_M = 2.0


def _starboard(heading: float) -> tuple[float, float]:
    # Unit normal to starboard of a heading measured from North toward East (groundstation.mission.path).
    return (-math.sin(heading), math.cos(heading))


def base_path(rng: random.Random, n_segments: int, min_radius_m: float) -> list[dict[str, Any]]:
    """The base path as primitives: {"line": length} / {"arc": radius, "sweep": rad, "dir": +1 | -1}."""
    prims: list[dict[str, Any]] = []
    for k in range(n_segments):
        if k % 2 == 0:
            prims.append({"line": rng.uniform(5.0, 60.0)})
        else:
            prims.append(
                {
                    "arc": rng.uniform(min_radius_m, min_radius_m + 20.0),
                    "sweep": math.radians(rng.uniform(45.0, 180.0)),
                    "dir": rng.choice((1, -1)),
                }
            )
    return prims


def lane(
    prims: list[dict[str, Any]], start: tuple[float, float], heading: float, offset_m: float
) -> tuple[list[dict[str, Any]], list[float]]:
    """One lane ``offset_m`` to starboard of the base path: its segment tables and lengths [m]."""
    n, e = start
    sn, se = _starboard(heading)
    pn, pe = n + offset_m * sn, e + offset_m * se  # lane point
    segments, lengths = [], []
    for p in prims:
        if "line" in p:
            length = p["line"]
            qn, qe = pn + length * math.cos(heading), pe + length * math.sin(heading)
            segments.append({"type": "line", "start": [pn, pe], "end": [qn, qe]})
            lengths.append(length)
            pn, pe = qn, qe
            n, e = n + length * math.cos(heading), e + length * math.sin(heading)
            continue
        radius, sweep, d = p["arc"], p["sweep"], p["dir"]
        sn, se = _starboard(heading)
        # The centre sits to starboard for a clockwise (d = +1) turn, to port otherwise.
        cn, ce = n + d * radius * sn, e + d * radius * se
        r_lane = radius - d * offset_m
        a0 = math.atan2(pe - ce, pn - cn)
        a1 = a0 + d * sweep
        qn, qe = cn + r_lane * math.cos(a1), ce + r_lane * math.sin(a1)
        segments.append(
            {
                "type": "arc",
                "start": [pn, pe],
                "end": [qn, qe],
                "direction": "cw" if d > 0 else "ccw",
                "centre": [cn, ce],
            }
        )
        lengths.append(r_lane * sweep)
        heading += d * sweep
        ab0 = math.atan2(e - ce, n - cn)
        n, e = cn + radius * math.cos(ab0 + d * sweep), ce + radius * math.sin(ab0 + d * sweep)
        pn, pe = qn, qe
    return segments, lengths


def generate(seed: int, *, loss: dict[str, Any] | None = None) -> dict[str, Any]:
    """One cooperative mission (parsed-TOML dict) from ``seed``; ``loss`` replaces the drawn loss model."""
    rng = random.Random(seed)
    n = rng.randint(2, 6)
    classes = [rng.choice(("asv", "quad")) for _ in range(n)]
    if len(set(classes)) == 1:
        classes[rng.randrange(n)] = "quad" if classes[0] == "asv" else "asv"
    spacing = rng.uniform(2.0, 6.0)
    offsets = [(j - (n - 1) / 2.0) * spacing for j in range(n)]
    # Every lane keeps its class's minimum turn radius + margin whichever way the arcs turn.
    min_radius = max(
        MIN_TURN_DIAMETER_M[c] / 2.0 + TURN_MARGIN_M + abs(o) for c, o in zip(classes, offsets, strict=True)
    )
    prims = base_path(rng, rng.randint(3, 5), min_radius)
    heading = rng.uniform(-math.pi, math.pi)
    vehicles, lane_lengths, speeds, behind = [], [], [], []
    for j, (vclass, offset) in enumerate(zip(classes, offsets, strict=True)):
        segments, lengths = lane(prims, (0.0, 0.0), heading, offset)
        speed = round(rng.uniform(*SPEEDS_MPS[vclass]), 3)
        v: dict[str, Any] = {
            "id": f"{vclass}{j + 1}",
            "class": vclass,
            "nominal_speed_mps": speed,
            "path": {"segments": segments},
        }
        if vclass == "quad":
            v["altitude_m"] = round(rng.uniform(5.0, 15.0), 1)
        back = 0.0
        if rng.random() < 0.5:
            back = rng.uniform(0.0, 8.0)
            side = rng.uniform(-5.0, 5.0)
            yaw_error = rng.uniform(-60.0, 60.0)
            sn, se = _starboard(heading)
            s0 = segments[0]["start"]
            v["start"] = {
                "north_m": round(s0[0] - back * math.cos(heading) + side * sn, 3),
                "east_m": round(s0[1] - back * math.sin(heading) + side * se, 3),
                "yaw_deg": round(math.degrees(heading) + yaw_error, 2),
            }
        if rng.random() < 0.3:
            if vclass == "asv":
                mag, ang = rng.uniform(0.0, 0.1), rng.uniform(-math.pi, math.pi)
                v["environment"] = {
                    "current_ne_mps": [round(mag * math.cos(ang), 4), round(mag * math.sin(ang), 4)]
                }
            else:
                mag, ang = rng.uniform(0.0, 3.0), rng.uniform(-math.pi, math.pi)
                v["environment"] = {
                    "wind_ned_mps": [round(mag * math.cos(ang), 3), round(mag * math.sin(ang), 3), 0.0]
                }
        vehicles.append(v)
        lane_lengths.append(lengths)
        speeds.append(speed)
        behind.append(back)
    schedule_s = sum(max(lane_lengths[i][k] / speeds[i] for i in range(n)) for k in range(len(prims)))
    catch_up_s = max(b / (0.5 * s) for b, s in zip(behind, speeds, strict=True))
    duration = round(1.1 * schedule_s + catch_up_s + 40.0, 1)
    # Every draw is made whatever loss is asked for, so a forced loss model changes nothing else.
    pick = rng.random()
    p_bernoulli = round(rng.uniform(0.0, 0.9), 3)
    ge_rate, ge_burst = round(rng.uniform(0.05, 0.5), 3), round(rng.uniform(2.0, 20.0), 1)
    if loss is None:
        if pick < 0.25:
            loss = {"kind": "none"}
        elif pick < 0.75:
            loss = {"kind": "bernoulli", "p": p_bernoulli}
        else:
            loss = {"kind": "gilbert_elliott", "mean_loss_rate": ge_rate, "mean_burst_length": ge_burst}
    return {
        "schema": 1,
        "name": f"generated_{seed}",
        "description": f"tests/generators/missions.py seed {seed}",
        "duration_s": duration,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "coordination": {"law": "pi_consensus", "topology": rng.choice(("all", "ring", "line"))},
        "network": {
            "delay_ms": round(rng.uniform(0.0, 150.0), 1),
            "jitter_ms": round(rng.uniform(0.0, 50.0), 1),
            "seed": rng.randrange(1_000_000),
            "loss": loss,
        },
        "vehicles": vehicles,
    }


def loss_level(mission: dict[str, Any]) -> str:
    """The target class of a mission's loss: "low" (none, Bernoulli <= 50 %, Gilbert-Elliott) or "high"
    (Bernoulli above 50 %), the two spreads the issue's targets give (0.5 s and 1 s)."""
    loss = mission["network"]["loss"]
    return "high" if loss["kind"] == "bernoulli" and loss["p"] > 0.5 else "low"


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v).__name__)


def to_toml(mission: dict[str, Any]) -> str:
    """The mission as a TOML file (scalars first, then tables, then [[vehicles]])."""
    lines: list[str] = []

    def table(name: str, data: dict[str, Any]) -> None:
        scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in data.items() if isinstance(v, dict)}
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_value(v)}" for k, v in scalars.items())
        for k, v in subs.items():
            table(f"{name}.{k}", v)

    for k, v in mission.items():
        if not isinstance(v, dict | list):
            lines.append(f"{k} = {_value(v)}")
    for k, v in mission.items():
        if isinstance(v, dict):
            table(k, v)
    for v in mission.get("vehicles", []):
        lines.append("[[vehicles]]")
        for k, x in v.items():
            if not isinstance(x, dict):
                lines.append(f"{k} = {_value(x)}")
        for k, x in v.items():
            if isinstance(x, dict):
                lines.append(f"[vehicles.{k}]")
                lines.extend(f"{kk} = {_value(xx)}" for kk, xx in x.items())
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="print one generated cooperative mission as TOML")
    ap.add_argument("--seed", type=int, required=True)
    args = ap.parse_args(argv)
    print(to_toml(generate(args.seed)), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
