"""Issue 4 acceptance: whole missions through real SITL processes, real MAVLink and a real Zenoh bus.

Every run is lockstep (deterministic and as fast as the CPU allows); each launches its own SITLs
on free ports and stops them by PID when it ends.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from groundstation.mission import parse_mission
from groundstation.run.mission_run import MissionRun, RunOptions
from tests.generators.missions import to_toml
from tests.support import REPO, free_port

DEMO = REPO / "missions" / "asv2_quad2_lawnmower_modified.toml"


def _demo_data() -> dict:
    return tomllib.loads(DEMO.read_text())


def _run(data: dict, out: Path, **options) -> dict:
    mission = parse_mission(data, source="test")
    opts = RunOptions(clock="lockstep", port_base=None, out_dir=out, quiet=True, **options)
    return MissionRun(mission, opts).run()


@pytest.fixture(scope="module")
def demo_runs(tmp_path_factory) -> dict[str, dict]:
    """The demo mission (the report's Fig. 31-34 fleet, default coordination) without loss, twice, and with
    30 % Bernoulli loss. The second clean run launches its SITLs grouped, three vehicles to a process
    (asv1, asv2 and quad1 in one, quad2 alone): the same numbers are expected whichever layout."""
    base = tmp_path_factory.mktemp("demo")
    lossy = copy.deepcopy(_demo_data())
    lossy["network"]["loss"] = {"kind": "bernoulli", "p": 0.3}
    return {
        "clean": _run(_demo_data(), base / "clean"),
        "clean_again": _run(_demo_data(), base / "clean_again", vehicles_per_sitl=3),
        "lossy": _run(lossy, base / "lossy"),
        "dir": {"clean": base / "clean", "clean_again": base / "clean_again"},
    }


def test_demo_completes_every_segment(demo_runs):
    for run in ("clean", "lossy"):
        for vid, m in demo_runs[run]["vehicles"].items():
            assert m["completed_segments"] == 5, (
                f"{run}: {vid} completed {m['completed_segments']} of 5 segments"
            )


def test_arc_completion_spread_without_loss(demo_runs):
    # Report Fig. 33: "maximum delay ... completing arc sections at 0.05 s"; our bound 0.5 s, the issue's
    # spread target (completion times are resolved to the 0.1 s guidance period).
    assert demo_runs["clean"]["max_arc_completion_spread_s"] <= 0.5


def test_demo_meets_the_targets_on_the_truth(demo_runs):
    """Issue 10 on the demo as `make demo` flies it: true spread after convergence <= 0.5 s, max |v_corr|
    after convergence <= 5 % of U (the report's eq. 75 run: 10 %), with and without 30 % loss."""
    for run in ("clean", "lossy"):
        truth = demo_runs[run]["truth"]
        assert truth["time_to_converge_s"] is not None, run
        assert truth["spread_after_convergence_max_s"] <= 0.5, (run, truth)
        assert truth["max_abs_v_corr_after_convergence_pct"] <= 5.0, (run, truth)
        assert demo_runs[run]["all_segments_completed"], run


def test_arc_completion_spread_with_30_percent_loss(demo_runs):
    s = demo_runs["lossy"]
    assert s["max_arc_completion_spread_s"] <= 0.5
    dropped = sum(c["dropped"] for c in s["links"].values())
    sent = sum(c["sent"] for c in s["links"].values())
    assert 0.25 < dropped / sent < 0.35, f"Bernoulli(0.3) dropped {dropped}/{sent}"


def test_identical_lockstep_runs_give_identical_summaries(demo_runs):
    # One SITL process per vehicle against three vehicles in one (issue 12): byte for byte (lockstep
    # is deterministic and a hosted vehicle advances on its own setpoints only, sitl/host.py).
    assert json.dumps(demo_runs["clean"], sort_keys=True) == json.dumps(
        demo_runs["clean_again"], sort_keys=True
    )
    d = demo_runs["dir"]
    assert (d["clean"] / "timeseries.csv").read_bytes() == (d["clean_again"] / "timeseries.csv").read_bytes()
    launches = (d["clean_again"] / "events.csv").read_text()
    assert launches.count("shared with 2 other vehicles") == 3, launches[:2000]


def test_results_files_written(demo_runs):
    out = demo_runs["dir"]["clean"]
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,vehicle,vclass,north_m,east_m,down_m")
    rows = (out / "timeseries.csv").read_text().count("\n") - 1
    assert rows == 4 * 7401  # four vehicles, 740 s at 10 Hz plus t = 0
    text = (out / "summary.json").read_text()
    assert json.loads(text)["mission"] == "asv2_quad2_lawnmower_modified"
    assert "NaN" not in text and "Infinity" not in text  # strict JSON
    assert "theta_s,eps_belief_s,eps_true_s,spread_true_s,feed_forward_mps,integral_z_s2" in header
    assert (out / "run.rrd").stat().st_size > 10_000


def test_vehicle_killed_mid_mission(tmp_path):
    s = _run(_demo_data(), tmp_path, kills={"quad2": 120.0})
    assert s["lost"] == {"quad2": pytest.approx(120.0, abs=0.2)}
    assert s["vehicles"]["quad2"]["lost_at_s"] == pytest.approx(120.0, abs=0.2)
    for vid in ("asv1", "asv2", "quad1"):
        assert s["vehicles"][vid]["lost_at_s"] is None
        assert s["vehicles"][vid]["completed_segments"] == 5, f"{vid} did not finish after quad2 was lost"
    # the three survivors stay coordinated among themselves
    assert s["max_arc_completion_spread_s"] <= 0.5
    events = (tmp_path / "events.csv").read_text()
    assert "quad2" in events and "lost" in events


def test_mission_split_over_two_processes(tmp_path, processes):
    """Two `groundstation agent` processes, one vehicle each, coordinate through Zenoh as one mission, with
    event-triggered broadcasting: the frame markers carry the lockstep barrier across the processes."""
    data = tomllib.loads((REPO / "missions" / "asv_quad_lawnmower.toml").read_text())
    data["duration_s"] = 120.0
    data["coordination"] = {"law": "pi_consensus", "broadcast": "event"}
    mission_file = tmp_path / "split.toml"
    mission_file.write_text(to_toml(data))
    ids = [v["id"] for v in data["vehicles"]]
    ports = [free_port(), free_port()]
    procs = []
    for k, vid in enumerate(ids):
        args = [
            "-m",
            "groundstation.cli",
            "agent",
            str(mission_file),
            "--vehicle",
            vid,
            "--lockstep",
            "--quiet",
            "--duration",
            "120",
            "--out",
            str(tmp_path / vid),
            "--bus-listen",
            f"tcp/127.0.0.1:{ports[k]}",
            "--bus-connect",
            f"tcp/127.0.0.1:{ports[1 - k]}",
        ]
        procs.append(processes.python(*args))
    for p in procs:
        out, _ = p.communicate(timeout=240)
        assert p.returncode == 0, out.decode(errors="replace")[-2000:]
    summaries = {vid: json.loads((tmp_path / vid / "summary.json").read_text()) for vid in ids}
    # Each agent heard the other: coordination states crossed the process boundary both ways, at a
    # fraction of the periodic rate (1201 states in 120 s): at least one a second (the maximum silence).
    for vid in ids:
        links = summaries[vid]["links"]
        other = next(o for o in ids if o != vid)
        assert 100 < links[f"{other}->{vid}"]["delivered"] < 600
    # and the single-process run of the same mission agrees on the coordination outcome.
    single = _run(data, tmp_path / "single")
    for vid in ids:
        split_m = summaries[vid]["vehicles"][vid]
        one_m = single["vehicles"][vid]
        assert split_m["completed_segments"] == one_m["completed_segments"]
        assert split_m["max_abs_v_corr_mps"] == pytest.approx(one_m["max_abs_v_corr_mps"], abs=0.02)
        for a, b in zip(split_m["segment_completion_s"], one_m["segment_completion_s"], strict=False):
            assert a == pytest.approx(b, abs=0.5)


def test_environment_links_outages_topology_changes_and_event_triggered_sending(tmp_path):
    """The issue-10 mission keys through the full stack: a current handed to one ASV's SITL (it crabs into
    it; the other ASV, in still water, does not), a slow link, a 20 s outage of one vehicle, a topology
    change, event-triggered sending with its rate in the summary; the targets still hold."""
    line = [{"type": "line", "start": [0.0, 0.0], "end": [40.0, 0.0]}]

    def lane(east):
        return {
            "segments": [
                {**seg, "start": [seg["start"][0], east], "end": [seg["end"][0], east]} for seg in line
            ]
        }

    data = {
        "schema": 1,
        "name": "features",
        "duration_s": 110.0,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "coordination": {
            "law": "pi_consensus",
            "topology": "all",
            "broadcast": "event",
            "topology_changes": [{"start_s": 40.0, "end_s": 60.0, "topology": "line"}],
        },
        "network": {
            "delay_ms": 20.0,
            "seed": 4,
            "links": [{"from": "asv1", "to": "quad1", "both_ways": True, "delay_ms": 200.0}],
            "outages": [{"start_s": 20.0, "end_s": 40.0, "vehicles": ["asv2"]}],
        },
        # Lanes 4 m apart are within the safety filter's horizon, where event-triggered vehicles send
        # every period (docs/safety.md, S4n); 0 keeps event-triggered sending (with its position
        # trigger, S4e) down to the pairs' minimums, which this mission is about.
        "safety": {"event_near_m": 0.0},
        "vehicles": [
            {
                "id": "asv1",
                "class": "asv",
                "nominal_speed_mps": 0.5,
                "path": lane(0.0),
                "environment": {"current_ne_mps": [0.0, 0.15]},
            },
            {"id": "asv2", "class": "asv", "nominal_speed_mps": 0.5, "path": lane(4.0)},
            {
                "id": "quad1",
                "class": "quad",
                "nominal_speed_mps": 0.5,
                "altitude_m": 6.0,
                "path": lane(8.0),
                "environment": {"wind_ned_mps": [0.0, 3.0, 0.0]},
            },
        ],
    }
    s = _run(data, tmp_path, record=False)
    assert s["all_segments_completed"] and s["lost"] == {}
    truth = s["truth"]
    assert (
        truth["spread_after_convergence_max_s"] <= 0.5 and truth["max_abs_v_corr_after_convergence_pct"] <= 5
    )
    # Event-triggered: far below the periodic 30 states/s (measured ~3 /s), and at least one per vehicle
    # per second (the maximum silence).
    assert 3.0 <= s["messages"]["sent_per_s"] < 10.0 and s["messages"]["broadcast"] == "event"
    # The outage: every state asv2 sent in those 200 frames was lost on both its links, and none else.
    for link in ("asv2->asv1", "asv2->quad1", "asv1->asv2", "quad1->asv2"):
        assert s["links"][link]["dropped"] >= 1, link
    assert s["links"]["asv1->quad1"]["dropped"] == 0
    # The current reached asv1's SITL: to hold a north line in a 0.15 m/s east current at 0.5 m/s it crabs
    # atan(0.15 / 0.5) = 17 deg into it; asv2, in still water, holds its heading within 2 deg.
    with open(tmp_path / "timeseries.csv") as f:
        rows = [r for r in csv.DictReader(f) if 30.0 <= float(r["t_s"]) <= 70.0]
    crab = {
        v: sum(abs(math.degrees(float(r["yaw_rad"]))) for r in rows if r["vehicle"] == v)
        / sum(1 for r in rows if r["vehicle"] == v)
        for v in ("asv1", "asv2")
    }
    assert crab["asv1"] == pytest.approx(17.0, abs=4.0) and crab["asv2"] < 2.0, crab


def test_cli_reports_bad_mission_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('schema = 1\nname = "x"\nduration_s = "long"\n')
    p = subprocess.run(
        [sys.executable, "-m", "groundstation.cli", "run", str(bad), "--port-base", "auto"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert "duration_s" in p.stderr
