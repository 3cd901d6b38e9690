"""Issue 16, the cases test_safety_conflicts.py leaves out: overtaking on a shared lane, two vehicles
taking off side by side whose lanes swap them, a vehicle holding at its path's end on another's lane,
and an ASV crossed by a quadcopter flying low (a conflict) or high (none). In lockstep through real SITL
processes, MAVLink and Zenoh on free loopback ports, two at a time in spawned workers; asserted on the
TRUE separations the ground station measures from every vehicle's own telemetry.

Missions: tests/generators/conflicts.py (seed 1; ``short`` lanes where the conflict is at the start or
the middle of a 12-16 m lane), coordinated with PI consensus but ``hold_on_lane`` (coordination off:
each at its own speed, so one finishes first and holds on the other's lane). Loss: Bernoulli 50 %
periodic, Gilbert-Elliott 30 % in 2 s bursts with event-triggered broadcasting, as in
test_safety_conflicts.py.

With safety on: no lost vehicle, the pair's minimum true separation >= the mission's minimum (no
separation event), every vehicle completes its path, and 20 s after the last frame the filter changed a
command by >= 0.05 m/s or a vehicle was more than 0.5 m off its path (passing) the true progress spread
is within issue 10's 0.5 s until the first vehicle
finishes (coordinated missions only). Overtaking: the overtaker passes (it finishes within 2 s of the
vehicle ahead, as the schedule has them finish together: 2 s is a few periods of the 0.1 s frame beyond
the start from rest's spread) and the pass is made on the offset lane, so the filter hardly acts (no
frame deviates by more than 0.5 m/s: without the offset the barrier held the overtaker behind, weaving,
and the mission did not complete). The ASV-quad pair: below the surface clearance the filter acts and
keeps the pair apart; above it the pair is out of scope (no separation measured) and the filter never
acts. Without safety the same overtaking and take-off missions come closer than the collision distance,
so these tests can fail.

Wall time ~60 s on an idle 2-core machine (11 runs of 45-170 s sim).
"""

from __future__ import annotations

import csv
import math

import pytest

from groundstation.outputs.sweep import run_many
from tests.generators.conflicts import conflict

BERNOULLI = {"kind": "bernoulli", "p": 0.5}
BURSTS = {"kind": "gilbert_elliott", "mean_loss_rate": 0.3, "mean_burst_length": 20.0}
SEED = 1
SETTLE_S = 20.0  # after the conflict, before the coordination target is asserted again
ACTIVE_MPS = 0.05  # a filter change at least this large counts as the conflict
SPREAD_TARGET_S = 0.5  # issue 10's target
TAKEOFF_DRIFT_M = 0.2  # a climbing quadcopter's horizontal drift (its position loop holds the start)
OFF_PATH_M = 0.5  # farther than this from its path a vehicle is passing, not following
LOW_M, HIGH_M = 1.0, 6.0  # quadcopter altitudes: below the asv-quad minimum (1.43 m), above the 3 m clearance


def _m(kind: str, vclass: str, loss: str = "none", **kw) -> dict:
    m = conflict(
        kind, vclass, SEED, loss={"none": None, "bernoulli": BERNOULLI, "bursts": BURSTS}[loss], **kw
    )
    if loss == "bursts":
        m["coordination"]["broadcast"] = "event"
    return m


MISSIONS = {
    ("overtaking", "asv", "none"): _m("overtaking", "asv"),
    ("overtaking", "quad", "none"): _m("overtaking", "quad"),
    ("overtaking", "asv", "bernoulli"): _m("overtaking", "asv", "bernoulli"),
    ("overtaking", "quad", "bursts"): _m("overtaking", "quad", "bursts"),
    ("takeoff_beside", "quad", "none"): _m("takeoff_beside", "quad", short=True),
    ("takeoff_beside", "quad", "bursts"): _m("takeoff_beside", "quad", "bursts", short=True),
    ("hold_on_lane", "quad", "bernoulli"): _m("hold_on_lane", "quad", "bernoulli"),
    ("crossing", "asv_quad_low", "none"): _m("crossing", "asv_quad", altitude_m=LOW_M, short=True),
    ("crossing", "asv_quad_high", "none"): _m("crossing", "asv_quad", altitude_m=HIGH_M, short=True),
    ("overtaking", "quad", "off"): _m("overtaking", "quad", safety={"enabled": False}),
    ("takeoff_beside", "quad", "off"): _m("takeoff_beside", "quad", safety={"enabled": False}, short=True),
}
ON = [k for k in MISSIONS if k[2] != "off" and k[1] != "asv_quad_high"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("passes")
    keys = list(MISSIONS)
    work = [("-".join(k), MISSIONS[k], str(base / "-".join(k)), False) for k in keys]
    summaries = run_many(work, jobs=2, progress=False)
    return {k: (MISSIONS[k], s, base / "-".join(k)) for k, s in zip(keys, summaries, strict=True)}


def _rows(out) -> list[dict]:
    with open(out / "timeseries.csv") as f:
        return list(csv.DictReader(f))


def _finish(summary: dict) -> list[float]:
    return [v["segment_completion_s"][-1] for v in summary["vehicles"].values()]


@pytest.mark.timeout(600)
@pytest.mark.parametrize("key", ON, ids=["-".join(k) for k in ON])
def test_safety_keeps_the_pair_apart_and_every_vehicle_completes(runs, key):
    mission, summary, out = runs[key]
    sep = summary["separation"]
    (pair,) = sep["pairs"].values()
    assert summary["lost"] == {}, key
    assert pair["min_separation_m"] is not None and pair["min_separation_m"] >= pair["required_m"], (
        key,
        pair,
    )
    assert sep["collisions"] == 0 and sep["violations"] == 0, (key, sep)
    assert summary["all_segments_completed"], (key, summary["completion"])
    rows = _rows(out)
    acting = [float(r["t_s"]) for r in rows if float(r["safety_dev_mps"]) >= ACTIVE_MPS]
    if mission["coordination"]["law"] != "none":
        finish = min(_finish(summary))
        # The conflict is over once the filter no longer acts and every vehicle is back on its path (a
        # pass is made off it, on the offset lane).
        off_path = [float(r["t_s"]) for r in rows if abs(float(r["cross_track_m"])) > OFF_PATH_M]
        last = max(acting + [t for t in off_path if t < finish], default=0.0)
        after = [float(r["spread_true_s"]) for r in rows if last + SETTLE_S <= float(r["t_s"]) < finish]
        if after:
            assert max(after) <= SPREAD_TARGET_S, (key, max(after))
    if key[0] == "takeoff_beside":
        # Bring-up (the firmware's take-off) moves nobody horizontally (docs/safety.md): at the first
        # frame of path following the pair is as far apart as it started, within TAKEOFF_DRIFT_M each.
        starts = [(v["start"]["north_m"], v["start"]["east_m"]) for v in mission["vehicles"]]
        first = [(float(r["north_m"]), float(r["east_m"])) for r in rows[:2]]
        for (sn, se), (n, e) in zip(starts, first, strict=True):
            assert math.hypot(n - sn, e - se) <= TAKEOFF_DRIFT_M, (key, (sn, se), (n, e))
        assert math.dist(*first) >= pair["required_m"], (key, first)
    if key[0] == "overtaking":
        first, second = _finish(summary)
        assert abs(second - first) <= 2.0, (key, first, second)  # passed: on schedule, not held behind
        assert max(float(r["safety_dev_mps"]) for r in rows) <= 0.5, key  # on the offset lane
    else:
        assert acting, f"{key}: the filter never acted: no conflict to test"


@pytest.mark.timeout(600)
def test_a_quadcopter_above_the_surface_clearance_is_out_of_scope(runs):
    _mission, summary, out = runs[("crossing", "asv_quad_high", "none")]
    (pair,) = summary["separation"]["pairs"].values()
    assert pair["min_separation_m"] is None and summary["separation"]["violations"] == 0
    assert summary["all_segments_completed"]
    assert all(float(r["safety_dev_mps"]) == 0.0 for r in _rows(out))  # the filter must not act
    # The same crossing flown low is a conflict the filter acted on (the test above).
    low = _rows(runs[("crossing", "asv_quad_low", "none")][2])
    assert any(float(r["safety_dev_mps"]) >= ACTIVE_MPS for r in low)


@pytest.mark.timeout(600)
@pytest.mark.parametrize("kind", ["overtaking", "takeoff_beside"])
def test_without_safety_the_same_missions_collide(runs, kind):
    _mission, summary, _out = runs[(kind, "quad", "off")]
    (pair,) = summary["separation"]["pairs"].values()
    assert not summary["separation"]["enabled"]
    assert pair["min_separation_m"] < pair["collision_m"] and summary["separation"]["collisions"] >= 1, pair
