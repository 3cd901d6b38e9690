"""Issue 4 acceptance: whole missions through real SITL processes, real MAVLink and a real Zenoh bus.

Every run is lockstep (deterministic and as fast as the CPU allows); each launches its own SITLs
on free ports and stops them by PID when it ends.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from groundstation.mission import parse_mission
from groundstation.run.mission_run import MissionRun, RunOptions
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
    """The demo mission (report Fig. 33/34 set-up) without loss, twice, and with 30 % Bernoulli loss."""
    base = tmp_path_factory.mktemp("demo")
    lossy = copy.deepcopy(_demo_data())
    lossy["network"]["loss"] = {"kind": "bernoulli", "p": 0.3}
    return {
        "clean": _run(_demo_data(), base / "clean"),
        "clean_again": _run(_demo_data(), base / "clean_again"),
        "lossy": _run(lossy, base / "lossy"),
        "dir": {"clean": base / "clean"},
    }


def test_demo_completes_every_segment(demo_runs):
    for run in ("clean", "lossy"):
        for vid, m in demo_runs[run]["vehicles"].items():
            assert m["completed_segments"] == 5, (
                f"{run}: {vid} completed {m['completed_segments']} of 5 segments"
            )


def test_arc_completion_spread_without_loss(demo_runs):
    # Report Fig. 33: "maximum delay ... completing arc sections at 0.05 s"; our bound 0.5 s
    # (completion times are resolved to the 0.1 s guidance period).
    assert demo_runs["clean"]["max_arc_completion_spread_s"] <= 0.5


def test_arc_completion_spread_with_30_percent_loss(demo_runs):
    s = demo_runs["lossy"]
    assert s["max_arc_completion_spread_s"] <= 2.0
    dropped = sum(c["dropped"] for c in s["links"].values())
    sent = sum(c["sent"] for c in s["links"].values())
    assert 0.25 < dropped / sent < 0.35, f"Bernoulli(0.3) dropped {dropped}/{sent}"


def test_identical_lockstep_runs_give_identical_summaries(demo_runs):
    assert json.dumps(demo_runs["clean"], sort_keys=True) == json.dumps(
        demo_runs["clean_again"], sort_keys=True
    )


def test_results_files_written(demo_runs):
    out = demo_runs["dir"]["clean"]
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,vehicle,vclass,north_m,east_m,down_m")
    rows = (out / "timeseries.csv").read_text().count("\n") - 1
    assert rows == 4 * 6601  # four vehicles, 660 s at 10 Hz plus t = 0
    assert json.loads((out / "summary.json").read_text())["mission"] == "asv2_quad2_lawnmower_modified"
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
    """Two `groundstation agent` processes, one vehicle each, coordinate through Zenoh as one mission."""
    mission_file = REPO / "missions" / "asv_quad_lawnmower.toml"
    data = tomllib.loads(mission_file.read_text())
    data["duration_s"] = 120.0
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
    # Each agent heard the other: coordination states crossed the process boundary both ways.
    for vid in ids:
        links = summaries[vid]["links"]
        other = next(o for o in ids if o != vid)
        assert links[f"{other}->{vid}"]["delivered"] > 1000
    # and the single-process run of the same mission agrees on the coordination outcome.
    single = _run(data, tmp_path / "single")
    for vid in ids:
        split_m = summaries[vid]["vehicles"][vid]
        one_m = single["vehicles"][vid]
        assert split_m["completed_segments"] == one_m["completed_segments"]
        assert split_m["max_abs_v_corr_mps"] == pytest.approx(one_m["max_abs_v_corr_mps"], abs=0.02)
        for a, b in zip(split_m["segment_completion_s"], one_m["segment_completion_s"], strict=False):
            assert a == pytest.approx(b, abs=0.5)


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
