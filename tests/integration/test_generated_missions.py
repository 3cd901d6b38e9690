"""Issue 10's targets on generated cooperative missions (tests/generators/missions.py), every one in
lockstep through real SITL processes, real MAVLink and real Zenoh sessions on free loopback ports, two
at a time in spawned worker processes; asserted on the TRUE quantities the ground station measures from
every vehicle's own telemetry (summary "truth"), never on what the agents believed.

The targets (issue 10): every vehicle completes every segment; true progress spread after convergence
<= 0.5 s with no loss, Bernoulli up to 50 % and Gilbert-Elliott bursts, <= 1 s above 50 % Bernoulli;
max |v_corr| after convergence <= 5 % of the vehicle's U_nominal. Convergence: once every vehicle is within
1 m of its path, the start of the first 10 s in which the true spread stays <= 0.25 s
(groundstation.outputs.metrics).

Seeds: six drawn as they come (their own loss, delay, topology, starts: line, ring and all-to-all, 2-6
vehicles, none to 77 % Bernoulli), one forced to 90 % Bernoulli (a line of six, the slowest graph) and
one to Gilbert-Elliott 30 % in 2 s bursts (20 messages at 10 Hz; a line of six), the issue's extremes.
The count keeps `make test` within its budget: the twelve seeds this test ran first took 14 min of the
suite at a machine load of 10 (three suites at once), the longest (205, 208: 1081 s and 985 s missions)
4 min of it; those and 212 (90 %), 213 (bursts) moved to the bench with the rest:
`python -m bench.generated_missions --seeds 205,208`, `--seeds 211,212 --loss bernoulli:0.9`,
`--seeds 213,214 --loss ge:0.3/20`. The nine runs left took 8.6 min alone at load 10 (another bench
beside them), against 14 min for the twelve.
Plus the largest gain the stability bound accepts, on an uncoordinated start with the longest delay:
no limit cycle.
"""

from __future__ import annotations

import copy
import csv

import pytest

from bench.generated_missions import SPREAD_TARGET_S, V_CORR_TARGET_PCT, verdict
from groundstation.coordination.laws import Linearisation
from groundstation.coordination.stability import MIN_GAIN_MARGIN, gain_margin
from groundstation.mission import parse_mission
from groundstation.mission.loop import loop_model
from groundstation.outputs.sweep import run_many
from tests.generators.missions import generate, loss_level

NATURAL = (201, 202, 203, 204, 206, 207)
FORCED = {
    211: {"kind": "bernoulli", "p": 0.9},
    214: {"kind": "gilbert_elliott", "mean_loss_rate": 0.3, "mean_burst_length": 20.0},
}
SEEDS = NATURAL + tuple(FORCED)


def _at_the_bound() -> dict:
    """Two vehicles on one 60 m line, the quadcopter 8 m behind with 60 deg of heading error, 150 + 50 ms of
    delay, PI consensus at the largest gain the bound accepts (gain margin 2.05)."""
    m = {
        "schema": 1,
        "name": "at_the_bound",
        "duration_s": 190.0,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "coordination": {"law": "pi_consensus"},
        "network": {"delay_ms": 150.0, "jitter_ms": 50.0, "seed": 3},
        "vehicles": [
            {
                "id": "asv1",
                "class": "asv",
                "nominal_speed_mps": 0.5,
                "path": {"segments": [{"type": "line", "start": [0.0, 0.0], "end": [60.0, 0.0]}]},
            },
            {
                "id": "quad1",
                "class": "quad",
                "nominal_speed_mps": 0.5,
                "altitude_m": 8.0,
                "path": {"segments": [{"type": "line", "start": [0.0, 4.0], "end": [60.0, 4.0]}]},
                "start": {"north_m": -8.0, "east_m": 4.0, "yaw_deg": 60.0},
            },
        ],
    }
    mission = parse_mission(copy.deepcopy(m), source="at_the_bound")
    model = loop_model(
        mission.coordination,
        mission.vehicles,
        mission.paths(),
        mission.schedule,
        mission.network,
        mission.guidance_rate_hz,
        [mission.neighbours()],
    )
    g = mission.coordination.gains
    slope = gain_margin(Linearisation(1.0), model) / (MIN_GAIN_MARGIN * 1.025)
    m["coordination"].update(k_eps_mps=g.k_eps_mps, eps_scale_s=float(g.k_eps_mps / slope))
    return m


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("generated")
    missions = {seed: generate(seed, loss=FORCED.get(seed)) for seed in SEEDS}
    missions["bound"] = _at_the_bound()
    work = [(str(k), m, str(base / str(k)), False) for k, m in missions.items()]
    summaries = run_many(work, jobs=2, progress=False)
    out = {k: (missions[k], s) for k, s in zip(missions, summaries, strict=True)}
    out["dir"] = {k: base / str(k) for k in missions}
    return out


@pytest.mark.timeout(1500)
@pytest.mark.parametrize("seed", SEEDS)
def test_generated_mission_meets_the_targets(runs, seed):
    mission, summary = runs[seed]
    row = verdict(mission, summary)
    truth = summary["truth"]
    where = f"seed {seed} ({row['vehicles']} vehicles, {row['loss']}, {row['topology']})"
    assert summary["lost"] == {}, where
    assert summary["all_segments_completed"], f"{where}: not finished by {row['not_finished']}"
    assert truth["time_to_converge_s"] is not None, f"{where}: never converged"
    target = SPREAD_TARGET_S[loss_level(mission)]
    assert truth["spread_after_convergence_max_s"] <= target, (where, truth)
    assert truth["max_abs_v_corr_after_convergence_pct"] <= V_CORR_TARGET_PCT, (where, truth)
    # Traffic: periodic broadcasting, one state per vehicle per guidance period.
    assert summary["messages"]["sent_per_s"] == pytest.approx(10.0 * len(mission["vehicles"]), rel=0.01)


@pytest.mark.timeout(1500)
def test_no_limit_cycle_at_the_largest_accepted_gain(runs):
    mission, summary = runs["bound"]
    parsed = parse_mission(copy.deepcopy(mission), source="at_the_bound")
    assert MIN_GAIN_MARGIN <= parsed.coordination.gain_margin <= 1.05 * MIN_GAIN_MARGIN
    truth = summary["truth"]
    assert summary["all_segments_completed"] and truth["time_to_converge_s"] is not None, truth
    # 16 s behind at the start, converged well within the 120 s line, and stayed there.
    assert truth["time_to_converge_s"] < 60.0, truth
    assert truth["spread_after_convergence_max_s"] <= SPREAD_TARGET_S["low"], truth
    # A limit cycle (the anti-phase 0.1-0.9 m/s) would keep v_corr and the spread up to the end
    # of the line; here they die out: over its second half (60-110 s) |v_corr| <= 0.5 % of U (measured
    # < 1e-4 m/s) and the spread <= 0.05 s (measured 0.002 s).
    with open(runs["dir"]["bound"] / "timeseries.csv") as f:
        rows = [r for r in csv.DictReader(f) if 60.0 <= float(r["t_s"]) < 110.0]
    assert rows and max(abs(float(r["v_corr_mps"])) for r in rows) <= 0.005 * 0.5
    assert max(float(r["spread_true_s"]) for r in rows) <= 0.05
