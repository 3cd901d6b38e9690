"""Issue 16 under navigation error (docs/safety.md S4g, S11): two vehicles on parallel lanes 2 m apart,
navigating on their EKF with standard GNSS (the `moderate` preset: a 2.1 m bias random walk per
receiver), in lockstep through real SITL processes, MAVLink and Zenoh. The separation asserted is the
TRUE one (the simulator's SIM_STATE, groundstation.vehicles.truth), not what the vehicles believe.

The vehicles start on their lanes, 2 m apart: inside the pair's minimum plus the navigation margin by
the mission's own plan (the run says so before anything moves: a `plan` event). No filter can promise the
minimum while the pair escapes from there (an ASV moves sideways only by turning, and the relative GNSS
error drifts meanwhile: measured up to 1.9 m in 8 s), so the assertions are: with the default safety
(navigation margin 2 sigmas of GPS_RAW_INT h_acc, lanes spread by S11) the true separation never comes
to the collision distance, and from the first frame the estimates are at least the required distance
(minimum + margin) apart, the true separation stays at or above the minimum; both vehicles complete.
The control: the same missions with `nav_error_sigmas = 0` (the estimates trusted as the truth), from
the first frame their estimates clear the minimum, come below it in truth in at least one of them, so
the assertion can fail. Generated: random heading and speed per seed, ASVs
and quadcopters. Wall time ~40 s on an idle 2-core machine (8 runs of ~55-80 s sim, two at a time).
"""

from __future__ import annotations

import csv
import math
import random

import pytest

from groundstation.outputs.sweep import run_many

GAP_M = 2.0  # the shipped lawnmowers' lane spacing
SEEDS = (1, 2)
SPEEDS_MPS = {"asv": (0.4, 0.5), "quad": (0.6, 1.0)}


def _lanes(vclass: str, seed: int, nav_error_sigmas: float | None) -> dict:
    rng = random.Random(f"nav-{vclass}-{seed}")
    heading = rng.uniform(-math.pi, math.pi)
    half = rng.uniform(10.0, 14.0)
    speed = round(rng.uniform(*SPEEDS_MPS[vclass]), 3)
    c, s = math.cos(heading), math.sin(heading)

    def at(along: float, across: float) -> list[float]:
        return [round(along * c - across * s, 4), round(along * s + across * c, 4)]

    vehicles = []
    for i in range(2):
        v = {
            "id": f"{vclass}{i + 1}",
            "class": vclass,
            "nominal_speed_mps": speed,
            "path": {
                "segments": [{"type": "line", "start": at(-half, i * GAP_M), "end": at(half, i * GAP_M)}]
            },
        }
        start = at(-half, i * GAP_M)  # on its lane's start, heading along it
        v["start"] = {"north_m": start[0], "east_m": start[1], "yaw_deg": round(math.degrees(heading), 2)}
        if vclass == "quad":
            v["altitude_m"] = 6.0
        vehicles.append(v)
    mission = {
        "schema": 1,
        "name": f"nav_lanes_{vclass}_{seed}",
        "duration_s": round(2 * half / speed + 40.0, 1),
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "environment": {"preset": "moderate"},
        "coordination": {"law": "pi_consensus"},
        "network": {"seed": rng.randrange(1_000_000)},
        "vehicles": vehicles,
    }
    if nav_error_sigmas is not None:
        mission["safety"] = {"nav_error_sigmas": nav_error_sigmas}
    return mission


CASES = [(c, s, k) for c in ("asv", "quad") for s in SEEDS for k in (None, 0.0)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("nav")
    work = [(f"{c}-{s}-{k}", _lanes(c, s, k), str(base / f"{c}-{s}-{k}"), False) for c, s, k in CASES]
    summaries = run_many(work, jobs=2, progress=False)
    return {case: (summary, base / w[0]) for case, summary, w in zip(CASES, summaries, work, strict=True)}


def _after_clearing(out, required_m: float) -> tuple[float, float]:
    """(smallest true separation over the run, the same from the first frame the two estimates were
    ``required_m`` apart): estimates from timeseries.csv, the truth from truth.csv (mission frame)."""
    est: dict[str, dict[str, tuple[float, float]]] = {}
    with open(out / "timeseries.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            est.setdefault(r["t_s"], {})[r["vehicle"]] = (float(r["north_m"]), float(r["east_m"]))
    true: dict[str, dict[str, tuple[float, float]]] = {}
    with open(out / "truth.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            true.setdefault(r["t_s"], {})[r["vehicle"]] = (float(r["north_m"]), float(r["east_m"]))
    cleared, overall, after = False, math.inf, math.inf
    for t in sorted(est, key=float):
        if len(est[t]) != 2 or len(true.get(t, {})) != 2:
            continue
        (ea, eb), (ta, tb) = est[t].values(), true[t].values()
        cleared = cleared or math.dist(ea, eb) >= required_m
        d = math.dist(ta, tb)  # both classes fly one altitude: the horizontal distance is the 3-D one
        overall = min(overall, d)
        if cleared:
            after = min(after, d)
    return overall, after


@pytest.mark.parametrize("vclass", ["asv", "quad"])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_true_separation_holds_under_gnss_error(runs, vclass, seed):
    summary, out = runs[(vclass, seed, None)]
    assert "error" not in summary, summary.get("error")
    (pair,) = summary["separation"]["pairs"].values()
    assert pair["collisions"] == 0 and pair["min_separation_m"] > pair["collision_m"], pair
    with open(out / "events.csv", newline="") as fh:
        plans = [r["text"] for r in csv.DictReader(fh) if r["kind"] == "plan"]
    assert len(plans) == 1 and "RTK" in plans[0], plans
    required = float(plans[0].split("keeps their estimates ")[1].split(" m + ")[0]) + float(
        plans[0].split(" m + ")[1].split(" m ")[0]
    )
    overall, after = _after_clearing(out, required)
    assert after >= pair["required_m"], (overall, after, pair)
    assert summary["all_segments_completed"], summary["vehicles"]


def test_without_the_navigation_margin_the_estimates_alone_do_not_keep_the_minimum(runs):
    worst = []
    for vclass in ("asv", "quad"):
        for seed in SEEDS:
            summary, out = runs[(vclass, seed, 0.0)]
            assert "error" not in summary, summary.get("error")
            (pair,) = summary["separation"]["pairs"].values()
            _, after = _after_clearing(out, pair["required_m"])
            worst.append(after - pair["required_m"])
    assert min(worst) < 0.0, worst
