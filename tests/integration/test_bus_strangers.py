"""A run survives whatever the bus delivers (issue 11, Deliver 6): a stray peer with a liveliness token
for a vehicle the mission does not have, well-formed states under that id, garbage on a real vehicle's
key and truncated frame markers. The run completes as it would alone; every refusal is an event and a
row of the summary per sender and reason; nothing of the stranger is believed."""

from __future__ import annotations

import json
import tomllib

from groundstation.mission import parse_mission
from groundstation.run.mission_run import MissionRun
from groundstation.run.options import RunOptions
from groundstation.vehicles.fleet import free_port
from tests.integration.sitl_helpers import read_line
from tests.support import REPO

MISSION = REPO / "missions" / "quad2_parallel_lines.toml"


def _run(data, out, **options):
    mission = parse_mission(data, source="test")
    opts = RunOptions(clock="lockstep", port_base=None, out_dir=out, quiet=True, record=False, **options)
    return MissionRun(mission, opts).run()


def test_strangers_on_the_bus_are_refused_and_reported(processes, tmp_path):
    data = tomllib.loads(MISSION.read_text())
    data["duration_s"] = 30.0
    name = data["name"]
    victim = data["vehicles"][0]["id"]
    alone = _run(data, tmp_path / "alone")
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    # The rogue keeps retrying its connect until the run's session listens (Zenoh's connect/retry).
    rogue = processes.python(
        "-m", "tests.integration.rogue_peer", "--mission", name, "--connect", endpoint, "--victim", victim
    )
    assert read_line(rogue, 30.0) == "joined"
    s = _run(data, tmp_path / "with-rogue", bus_listen=(endpoint,))
    processes.stop(rogue)
    # nothing believed: the run's figures are those of the run alone (lockstep, same seed)
    for vid, m in alone["vehicles"].items():
        assert s["vehicles"][vid]["segment_completion_s"] == m["segment_completion_s"]
        assert s["vehicles"][vid]["max_abs_v_corr_mps"] == m["max_abs_v_corr_mps"]
    assert s["unknown_vehicles"] == ["ghost"]
    rows = {(r["sender"], r["reason"].split(":")[0]): r["count"] for r in s["rejected_states"]}
    assert any(sender == "ghost" for sender, _ in rows), rows
    assert any(sender == victim for sender, _ in rows), rows
    assert all(count >= 1 for count in rows.values())
    events = (tmp_path / "with-rogue" / "events.csv").read_text()
    assert "unknown" in events and "ghost" in events and "rejected" in events
    assert "NaN" not in (tmp_path / "with-rogue" / "summary.json").read_text()
    json.loads((tmp_path / "with-rogue" / "summary.json").read_text())


def test_a_phantom_agent_is_an_event_and_the_run_goes_on(processes, tmp_path, monkeypatch):
    """A liveliness token for the mission's other vehicle whose agent never starts (issue 11: the agent
    used to die after 60 s with a traceback from the recorder and no summary): the agent notes it as lost
    at frame 0, flies its own vehicle to the end and writes every file, the recording included."""
    import groundstation.run.mission_run as mission_run

    monkeypatch.setattr(mission_run, "BRING_UP_WAIT_S", 3.0)  # the frame-0 wait, 60 s in a real run
    data = tomllib.loads(MISSION.read_text())
    data["duration_s"] = 20.0
    ids = [v["id"] for v in data["vehicles"]]
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    phantom = processes.python(
        "-m", "tests.integration.rogue_peer", "--mission", data["name"], "--connect", endpoint,
        "--victim", ids[1], "--phantom",
    )  # fmt: skip
    assert read_line(phantom, 30.0) == "joined"
    mission = parse_mission(data, source="test")
    out = tmp_path / "agent"
    opts = RunOptions(
        clock="lockstep", port_base=None, out_dir=out, quiet=True, record=True, only=(ids[0],),
        bus_listen=(endpoint,),
    )  # fmt: skip
    s = MissionRun(mission, opts).run()
    processes.stop(phantom)
    assert list(s["vehicles"]) == [ids[0]]
    assert s["vehicles"][ids[0]]["lost_at_s"] is None
    events = (out / "events.csv").read_text()
    assert f"{ids[1]},lost" in events and "phantom" in events, events
    assert (out / "run.rrd").stat().st_size > 1000
