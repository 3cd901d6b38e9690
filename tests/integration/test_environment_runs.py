"""[environment] through the whole stack (ground station -> SITL): a preset written as each vehicle's
.parm and booted with --defaults, and a thruster fault sent at its mission time: the degraded ASV slows
to what its remaining thrust can give, the healthy one keeps the nominal speed."""

from __future__ import annotations

import csv

from groundstation.mission.reader import parse_mission
from groundstation.run.mission_run import MissionRun
from groundstation.run.options import RunOptions
from sitl.models.asv import terminal_surge_speed_mps
from sitl.vehicles import make_vehicle

FAULT_AT_S = 20.0
FACTOR = 0.03  # the hull's terminal speed at 3 % of full thrust is 0.28 m/s, below the nominal 0.5


def test_preset_and_thruster_fault_at_mission_time(tmp_path):
    lane = lambda east: {"segments": [{"type": "line", "start": [0.0, east], "end": [60.0, east]}]}  # noqa: E731
    data = {
        "schema": 1,
        "name": "faults",
        "duration_s": 45.0,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "vehicles": [
            {"id": "asv1", "class": "asv", "nominal_speed_mps": 0.5, "path": lane(0.0)},
            {"id": "asv2", "class": "asv", "nominal_speed_mps": 0.5, "path": lane(6.0)},
        ],
        "environment": {
            "preset": "calm",
            "faults": [
                {"at_s": FAULT_AT_S, "vehicle": "asv1", "kind": "thruster_degraded", "factor": FACTOR}
            ],
        },
    }
    mission = parse_mission(data, source="test")
    opts = RunOptions(clock="lockstep", port_base=None, out_dir=tmp_path, quiet=True, record=False)
    MissionRun(mission, opts).run()
    parm = (tmp_path / "sitl-asv1.parm").read_text()
    assert "SIM_WAVE_SS 1" in parm and "SIM_TIDE_SPEED 0.05" in parm
    with open(tmp_path / "events.csv") as f:
        faults = [r for r in csv.DictReader(f) if r["kind"] == "fault"]
    assert [(float(r["t_s"]), r["vehicle"]) for r in faults] == [(FAULT_AT_S, "asv1")] * 2
    with open(tmp_path / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))

    def mean_speed(vid, lo, hi):
        v = [float(r["speed_mps"]) for r in rows if r["vehicle"] == vid and lo <= float(r["t_s"]) < hi]
        return sum(v) / len(v)

    # Both sail at the nominal speed before (calm: a 0.05 m/s current and sea state 1 move it by < 0.1).
    for vid in ("asv1", "asv2"):
        assert abs(mean_speed(vid, 10.0, FAULT_AT_S) - 0.5) < 0.1, vid
    # After: asv1's thrusters give at most FACTOR of their full thrust, so it cannot exceed the hull's
    # terminal speed at FACTOR x full thrust, plus the 0.05 m/s current and 0.02 m/s for sea state 1's
    # oscillation; it still makes way (more than half that speed); asv2 carries on at the nominal speed.
    hull = make_vehicle("asv")
    limit = terminal_surge_speed_mps(hull.params, FACTOR * 2.0 * hull.params.thruster.max_thrust_n)
    after = mean_speed("asv1", FAULT_AT_S + 10.0, 45.0)
    assert 0.5 * limit < after < limit + 0.07, (after, limit)
    assert abs(mean_speed("asv2", FAULT_AT_S + 10.0, 45.0) - 0.5) < 0.1
