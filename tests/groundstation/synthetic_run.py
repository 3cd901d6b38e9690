"""A small synthetic run directory in the run-output contract (pure: same arguments, same files).

Two vehicles follow a 50 m line due north (segment 0, 0-30 s) and then a half circle turning east (segment 1,
30-60 s), sampled at 10 Hz: ``asv1`` on the water (arc radius 25 m) and ``quad1`` 5 m to the east at 10 m
altitude (arc radius 20 m). The actual track is the planned one plus a decaying lateral error.
Imported by the tests as ``from tests.groundstation import synthetic_run``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from groundstation.outputs.contract import TIMESERIES_FIELDS
from groundstation.profiles import vehicle_profile

FIELDS = list(TIMESERIES_FIELDS)
VEHICLES = {"asv1": "asv", "quad1": "quad"}
RATE_HZ = 10.0
DURATION_S = 60.0
LINE_LENGTH_M = 50.0
SEGMENT_S = 30.0
MISSION = "synthetic-line-arc"
_OFFSET_E_M = {"asv1": 0.0, "quad1": 5.0}
_DOWN_M = {"asv1": 0.0, "quad1": -10.0}
_ARC_CENTRE_E_M = 25.0  # arcs turn east about (north 50, east 25): radii 25 m (asv1) and 20 m (quad1)


def planned_point(vehicle: str, segment: int, gamma: float) -> tuple[float, float, float, float]:
    """(north_m, east_m, down_m, heading_rad) on the planned path at progress gamma in [0, 1]."""
    e0 = _OFFSET_E_M[vehicle]
    down = _DOWN_M[vehicle]
    if segment == 0:
        return LINE_LENGTH_M * gamma, e0, down, 0.0
    radius = _ARC_CENTRE_E_M - e0
    angle = (
        math.pi * gamma
    )  # from the west side of the centre, clockwise seen from above (north -> east -> south)
    north = LINE_LENGTH_M + radius * math.sin(angle)
    east = _ARC_CENTRE_E_M - radius * math.cos(angle)
    return north, east, down, angle


def segment_length_m(vehicle: str, segment: int) -> float:
    return LINE_LENGTH_M if segment == 0 else math.pi * (_ARC_CENTRE_E_M - _OFFSET_E_M[vehicle])


def rows() -> list[dict[str, object]]:
    out: list[dict[str, object]] = []
    n = int(round(DURATION_S * RATE_HZ))
    for k in range(n):
        t = k / RATE_HZ
        for vid, vclass in VEHICLES.items():
            flies = vehicle_profile(vclass).flies
            segment = 0 if t < SEGMENT_S else 1
            gamma = (t - segment * SEGMENT_S) / SEGMENT_S
            north, east, down, heading = planned_point(vid, segment, gamma)
            xte = 1.5 * math.exp(-t / 12.0) * math.sin(0.7 * t) + (0.05 if flies else 0.3)
            # lateral offset to the right of the path direction
            north_a = north - xte * math.sin(heading)
            east_a = east + xte * math.cos(heading)
            speed_ref = segment_length_m(vid, segment) / SEGMENT_S
            v_corr = 0.2 * math.sin(0.3 * t) * math.exp(-t / 40.0)
            out.append(
                {
                    "t_s": round(t, 3),
                    "vehicle": vid,
                    "vclass": vclass,
                    "north_m": north_a,
                    "east_m": east_a,
                    "down_m": down + (0.2 * math.sin(0.5 * t) if flies else 0.0),
                    "yaw_rad": heading + 0.05 * math.sin(0.7 * t),
                    "roll_rad": 0.02 * math.sin(0.3 * t),
                    "pitch_rad": -0.04 if flies else 0.0,
                    "segment": segment,
                    "gamma": gamma,
                    "cross_track_m": xte,
                    "eps": 0.01 * math.cos(0.3 * t) if vid == "asv1" else -0.01 * math.cos(0.3 * t),
                    "v_corr_mps": v_corr if vid == "asv1" else -v_corr,
                    "speed_ref_mps": speed_ref + (v_corr if vid == "asv1" else -v_corr),
                    "speed_mps": speed_ref * (1.0 - 0.3 * math.exp(-t / 5.0)),
                    "heading_ref_rad": heading,
                    "theta_s": t + (0.1 if vid == "asv1" else -0.1) * math.cos(0.3 * t),
                    "eps_belief_s": (0.22 if vid == "asv1" else -0.22) * math.cos(0.3 * t - 0.1),
                    "eps_true_s": (0.2 if vid == "asv1" else -0.2) * math.cos(0.3 * t),
                    "spread_true_s": 0.2 * abs(math.cos(0.3 * t)),
                    "feed_forward_mps": speed_ref,
                    "integral_z_s2": 0.0,
                }
            )
    return out


def paths() -> dict[str, list[list[float]]]:
    out = {}
    for vid in VEHICLES:
        pts = [list(planned_point(vid, 0, g)[:3]) for g in (0.0, 1.0)]
        pts += [list(planned_point(vid, 1, k / 36.0)[:3]) for k in range(1, 37)]
        out[vid] = pts
    return out


def events() -> list[tuple[float, str, str, str]]:
    return [
        (0.0, "", "mission", "start synthetic-line-arc"),
        (0.0, "asv1", "mode", "AUTO"),
        (0.0, "quad1", "mode", "GUIDED, takeoff to 10 m"),
        (30.0, "asv1", "segment", "segment 1 (arc) started"),
        (30.0, "quad1", "segment", "segment 1 (arc) started"),
        (45.0, "quad1", "lost", "no heartbeat for 1.5 s, then back"),
    ]


def summary(data: list[dict[str, object]]) -> dict[str, object]:
    vehicles: dict[str, dict[str, object]] = {}
    for vid in VEHICLES:
        line = [float(r["cross_track_m"]) for r in data if r["vehicle"] == vid and r["segment"] == 0]
        arc = [float(r["cross_track_m"]) for r in data if r["vehicle"] == vid and r["segment"] == 1]
        vc = [abs(float(r["v_corr_mps"])) for r in data if r["vehicle"] == vid]
        vehicles[vid] = {
            "cross_track_m": {
                "lines": {"rms": math.sqrt(sum(x * x for x in line) / len(line)), "max": max(map(abs, line))},
                "arcs": {"rms": math.sqrt(sum(x * x for x in arc) / len(arc)), "max": max(map(abs, arc))},
            },
            "segment_done_s": [30.0, 60.0],
            "max_abs_v_corr_mps": max(vc),
            "messages_sent": 600,
            "messages_dropped": 12 if vid == "asv1" else 0,
            "lost": vid == "quad1",
        }
    return {"mission": MISSION, "vehicles": vehicles, "spread_s": 0.0, "seed": 7}


def write_run(run_dir: Path) -> Path:
    """Write timeseries.csv, summary.json, events.csv and paths.json into run_dir; returns run_dir."""
    run_dir.mkdir(parents=True, exist_ok=True)
    data = rows()
    with (run_dir / "timeseries.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(data)
    with (run_dir / "events.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "vehicle", "kind", "text"])
        w.writerows(events())
    (run_dir / "paths.json").write_text(json.dumps(paths()))
    (run_dir / "summary.json").write_text(json.dumps(summary(data), indent=1))
    return run_dir
