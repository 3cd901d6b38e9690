"""Issue 16: vehicles kept apart in cooperative missions, in lockstep through real SITL processes, real
MAVLink and real Zenoh sessions on free loopback ports, two at a time in spawned workers; asserted on
the TRUE separations the ground station measures from every vehicle's own telemetry (summary
"separation", separation.csv), never on what the agents heard.

Missions: tests/generators/conflicts.py, two vehicles of one class (ASVs, quadcopters) coordinated with
PI consensus, in three of the issue's geometries: crossing paths timed to meet at the crossing, head-on
lanes, a vehicle started on another's lane. Each with safety on, without loss and with loss (Bernoulli
50 % for the ASVs, Gilbert-Elliott 30 % in 2 s bursts for the quadcopters, or the other way round by
geometry), with event-triggered broadcasting under the other loss model, and once with
``[safety] enabled = false``.

With safety on: no lost vehicle, the minimum true separation of the pair >= the mission's minimum (no
separation event), every vehicle completes its path, and once the conflict is over (20 s after the last
frame the filter changed a command by >= 0.05 m/s or a vehicle was more than 0.5 m off its path) the
true progress spread stays within issue 10's
0.5 s target until the first vehicle finishes. With safety off: the same missions come closer than
with it; closer than the minimum (a separation event) but for the quadcopter started on the other's
lane (it climbs away: measured 1.47 m against 1.21 m); in the crossing and head-on ones closer than
the collision distance (a collision event), so these tests can fail. Overtaking on a shared lane is in
test_safety_passes.py.

Wall time ~3 min on 2 cores (24 runs of 50-150 s sim).
"""

from __future__ import annotations

import csv

import pytest

from groundstation.outputs.sweep import run_many
from tests.generators.conflicts import conflict

KINDS = ("crossing", "head_on", "on_lane")
CLASSES = ("asv", "quad")
BERNOULLI = {"kind": "bernoulli", "p": 0.5}
BURSTS = {"kind": "gilbert_elliott", "mean_loss_rate": 0.3, "mean_burst_length": 20.0}
SEED = 1
SETTLE_S = 20.0  # after the conflict, before the coordination target is asserted again
ACTIVE_MPS = 0.05  # a filter change at least this large counts as the conflict
OFF_PATH_M = 0.5  # and a vehicle farther than this from its path (giving way, passing)
SPREAD_TARGET_S = 0.5  # issue 10's target (no loss, Bernoulli <= 50 %, Gilbert-Elliott)


def _loss(kind: str, vclass: str) -> dict:
    # Each geometry sees both loss models across the two classes.
    flip = (KINDS.index(kind) + CLASSES.index(vclass)) % 2
    return BERNOULLI if flip == 0 else BURSTS


CASES = [(k, c, loss) for k in KINDS for c in CLASSES for loss in ("none", "loss", "event")]
OFF = [(k, c) for k in KINDS for c in CLASSES]


def _mission(kind: str, vclass: str, loss: str) -> dict:
    if loss == "none":
        return conflict(kind, vclass, SEED)
    if loss == "loss":
        return conflict(kind, vclass, SEED, loss=_loss(kind, vclass))
    # Event-triggered broadcasting under the other loss model (each geometry and class sees both with
    # it too): a silent neighbour is the normal case there, the filter's margin the sender's bound (S4e).
    other = BURSTS if _loss(kind, vclass) is BERNOULLI else BERNOULLI
    m = conflict(kind, vclass, SEED, loss=other)
    m["coordination"]["broadcast"] = "event"
    return m


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("conflicts")
    missions = {}
    for kind, vclass, loss in CASES:
        missions[(kind, vclass, loss)] = _mission(kind, vclass, loss)
    for kind, vclass in OFF:
        missions[(kind, vclass, "off")] = conflict(kind, vclass, SEED, safety={"enabled": False})
    keys = list(missions)
    work = [("-".join(k), missions[k], str(base / "-".join(k)), False) for k in keys]
    summaries = run_many(work, jobs=2, progress=False)
    return {k: (missions[k], s, base / "-".join(k)) for k, s in zip(keys, summaries, strict=True)}


def _rows(out) -> list[dict]:
    with open(out / "timeseries.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.timeout(900)
@pytest.mark.parametrize(("kind", "vclass", "loss"), CASES)
def test_safety_keeps_the_pair_apart_and_the_fleet_coordinated(runs, kind, vclass, loss):
    mission, summary, out = runs[(kind, vclass, loss)]
    where = f"{kind} {vclass} {mission['network']['loss']}"
    sep = summary["separation"]
    (pair,) = sep["pairs"].values()
    assert summary["lost"] == {}, where
    assert sep["enabled"] and pair["min_separation_m"] is not None, where
    assert pair["min_separation_m"] >= pair["required_m"], (where, pair)
    assert sep["collisions"] == 0 and sep["violations"] == 0, (where, sep)
    assert summary["min_separation_m"] == pair["min_separation_m"]
    assert summary["all_segments_completed"], (where, summary["completion"])
    # The conflict happened (the filter acted), and coordination holds once it is over.
    rows = _rows(out)
    acting = [float(r["t_s"]) for r in rows if float(r["safety_dev_mps"]) >= ACTIVE_MPS]
    assert acting, f"{where}: the filter never acted: no conflict to test"
    finish = min(v["segment_completion_s"][-1] for v in summary["vehicles"].values())
    # A vehicle off its path is still in the conflict (giving way, or passing on an offset lane, S9).
    off_path = [float(r["t_s"]) for r in rows if abs(float(r["cross_track_m"])) > OFF_PATH_M]
    over = max(acting + [t for t in off_path if t < finish])
    after = [float(r["spread_true_s"]) for r in rows if over + SETTLE_S <= float(r["t_s"]) < finish]
    if after:  # a filter still acting near the end (bursts on parallel lanes) leaves nothing to check
        assert max(after) <= SPREAD_TARGET_S, (where, max(after))
    # The separation file holds the same truth, frame by frame.
    with open(out / "separation.csv") as f:
        seps = [float(r["separation_m"]) for r in csv.DictReader(f)]
    assert min(seps) == pytest.approx(pair["min_separation_m"], abs=1e-6)


@pytest.mark.timeout(900)
@pytest.mark.parametrize(("kind", "vclass"), OFF)
def test_without_safety_the_same_missions_collide(runs, kind, vclass):
    _mission, summary, out = runs[(kind, vclass, "off")]
    sep = summary["separation"]
    (pair,) = sep["pairs"].values()
    assert not sep["enabled"]
    with open(out / "events.csv") as f:
        kinds = [r["kind"] for r in csv.DictReader(f)]
    (on,) = runs[(kind, vclass, "none")][1]["separation"]["pairs"].values()
    # Without the filter the pair always comes closer than with it.
    assert pair["min_separation_m"] < on["min_separation_m"], (pair, on)
    if kind != "on_lane" or vclass == "asv":
        assert pair["min_separation_m"] < pair["required_m"] and sep["violations"] >= 1, pair
        assert "separation" in kinds
    if kind != "on_lane":  # timed to meet: they pass through each other
        assert pair["min_separation_m"] < pair["collision_m"] and sep["collisions"] >= 1, pair
        assert "collision" in kinds
