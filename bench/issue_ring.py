"""Issue 10's own hard case, built by hand: six vehicles (ASV and quadcopter alternating, 0.5 m/s) on
concentric lanes 3 m apart with a ring topology; line 30 m, arc 180 deg cw, line 5 m, arc 180 deg ccw,
line 5 m, arc 120 deg cw, line 30 m (base radius 20 m: lanes of 12.5-27.5 m, so short lines sit between
long arcs of different lengths); quad2 starts 5 m off its path with 60 deg of heading error, asv5 8 m
behind the start; 50 ms delay + 100 ms jitter. Each law at the largest gain the stability bound accepts
(`--law`), at any loss (`--loss`), through the full stack in lockstep; prints the issue-10 target row.

    .venv/bin/python -m bench.issue_ring --law tanh --loss bernoulli:0.9
    .venv/bin/python -m bench.issue_ring --law tanh --loss ge:0.3/20 --broadcast event
"""

from __future__ import annotations

import argparse
import copy
import math
from pathlib import Path
from typing import Any

from bench.generated_missions import parse_loss, parse_seeds, verdict
from groundstation.coordination.laws import Linearisation
from groundstation.coordination.stability import gain_margin
from groundstation.mission import parse_mission
from groundstation.mission.loop import loop_model
from groundstation.outputs.sweep import run_many
from tests.generators.missions import lane

REPO = Path(__file__).resolve().parent.parent
SPACING_M = 3.0
BASE_RADIUS_M = 20.0
PRIMITIVES = [
    {"line": 30.0},
    {"arc": BASE_RADIUS_M, "sweep": math.pi, "dir": 1},
    {"line": 5.0},
    {"arc": BASE_RADIUS_M, "sweep": math.pi, "dir": -1},
    {"line": 5.0},
    {"arc": BASE_RADIUS_M, "sweep": math.radians(120.0), "dir": 1},
    {"line": 30.0},
]
# Gains at a gain margin of 2.05 (the bound is 2), the k_eps = U for tanh (docs/coordination.md
# "At the largest accepted gain"): the scale is found from the parsed mission's loop, not written here.
LAWS: dict[str, dict[str, Any]] = {
    "tanh": {"law": "tanh", "k_eps_mps": 0.5},
    "pi_consensus": {"law": "pi_consensus", "k_eps_mps": 0.25},
}
TARGET_MARGIN = 2.05


def mission(law: str, loss: dict | None, broadcast: str = "periodic", seed: int = 11) -> dict[str, Any]:
    vehicles = []
    n = 6
    for j in range(n):
        vclass = "asv" if j % 2 == 0 else "quad"
        offset = (j - (n - 1) / 2.0) * SPACING_M
        segments, _ = lane(PRIMITIVES, (0.0, 0.0), 0.0, offset)
        v: dict[str, Any] = {
            "id": f"{vclass}{j + 1}",
            "class": vclass,
            "nominal_speed_mps": 0.5,
            "path": {"segments": segments},
        }
        if vclass == "quad":
            v["altitude_m"] = 8.0
        s0 = segments[0]["start"]
        if j == 1:  # quad2: 5 m to port of its path, 60 deg of heading error
            v["start"] = {"north_m": s0[0], "east_m": s0[1] - 5.0, "yaw_deg": 60.0}
        if j == 4:  # asv5: 8 m behind the start
            v["start"] = {"north_m": s0[0] - 8.0, "east_m": s0[1], "yaw_deg": 0.0}
        vehicles.append(v)
    coordination: dict[str, Any] = {"topology": "ring", **LAWS[law]}
    if broadcast != "periodic":
        coordination["broadcast"] = broadcast
    m = {
        "schema": 1,
        "name": f"issue_ring_{law}_{broadcast}_{seed}",
        "duration_s": 700.0,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "coordination": coordination,
        "network": {"delay_ms": 50.0, "jitter_ms": 100.0, "seed": seed, "loss": loss or {"kind": "none"}},
        "vehicles": vehicles,
    }
    return at_margin(m, TARGET_MARGIN)


def at_margin(m: dict, target: float) -> dict:
    """The mission with its law's eps scale set so the loop's gain margin is ``target``: the law's slope
    at eps = 0 is k_eps / scale, and a unit slope's margin over ``target`` is the largest such slope."""
    probe = copy.deepcopy(m)
    probe["coordination"]["check_stability"] = False
    parsed = parse_mission(probe, source=m["name"])
    model = loop_model(
        parsed.coordination,
        parsed.vehicles,
        parsed.paths(),
        parsed.schedule,
        parsed.network,
        parsed.guidance_rate_hz,
        [parsed.neighbours()],
    )
    slope = gain_margin(Linearisation(1.0), model) / target
    c = m["coordination"]
    c["tanh_eps_scale" if c["law"] == "tanh" else "eps_scale_s"] = round(float(c["k_eps_mps"] / slope), 4)
    return m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", choices=tuple(LAWS), default="tanh")
    ap.add_argument("--loss", default=None, help="none | bernoulli:P | ge:RATE/BURST")
    ap.add_argument("--broadcast", choices=("periodic", "event"), default="periodic")
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "issue_ring")
    ap.add_argument("--seeds", default="11", help="network seeds, e.g. 1-4,9")
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)
    missions = [mission(args.law, parse_loss(args.loss), args.broadcast, s) for s in parse_seeds(args.seeds)]
    tag = (args.loss or "none").replace(":", "_").replace("/", "_")
    work = [(m["name"], m, str(args.runs / f"{m['name']}_{tag}"), False) for m in missions]
    print(f"law {args.law}: {missions[0]['coordination']}")
    ok = True
    for m, summary in zip(missions, run_many(work, args.jobs), strict=True):
        if "error" in summary:
            print(m["name"], summary["error"])
            ok = False
            continue
        row = verdict(m, summary)
        ok &= row["ok"]
        print(
            f"{m['name']} {args.loss or 'none'}: converge {row['converge_s']} s, spread max "
            f"{row['spread_max_s']:.3f} s RMS {row['spread_rms_s']:.3f} s, "
            f"max v_corr {row['v_corr_pct']:.2f} % U, "
            f"all segments {row['all_done']}, {row['msgs_per_s']:.1f} msgs/s, ok {row['ok']}"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
