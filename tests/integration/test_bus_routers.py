"""The bus across hosts (issue 17): agents in separate processes on different loopback addresses standing in
for hosts, connected as clients to two linked Zenoh routers (``groundstation router``), one agent on each
side. A router killed and restarted mid-run is an outage both agents report and recover from; secured
routers (user/password, mutual TLS between them, the mission's access control) carry lockstep and the
loss model exactly (the numbers are the single-process run's) while refusing a peer without credentials
and an impostor with another vehicle's identity."""

from __future__ import annotations

import json
import os
import signal
import time
import tomllib
from pathlib import Path

import pytest

from groundstation.coordination.bus import BusConfig, CoordinationBus
from groundstation.mission import parse_mission
from groundstation.run.mission_run import MissionRun
from groundstation.run.options import RunOptions
from tests.generators.missions import to_toml
from tests.integration.certs import make_certs
from tests.integration.sitl_helpers import read_line
from tests.support import REPO, free_port

MISSION = REPO / "missions" / "quad2_parallel_lines.toml"
DURATION_S = 28.0
RATE_HZ = 10.0  # the mission's guidance rate: one state per vehicle per 0.1 s


def _mission(loss: dict | None = None) -> dict:
    """Two quads on parallel 10 m lines (20 s at 0.5 m/s): short enough for a test, long enough to
    coordinate; quad1 starts 0.2 m off its line so the coordination has something to do."""
    data = tomllib.loads(MISSION.read_text())
    data["duration_s"] = DURATION_S
    for v, north in zip(data["vehicles"], (0.0, 2.0), strict=True):
        v["path"]["segments"] = [{"type": "line", "start": [north, 0.0], "end": [north + 7.0, 7.0]}]
    if loss is not None:
        data["network"] = {"loss": loss, "seed": 7}
    return data


LOSS = {"kind": "bernoulli", "p": 0.2}


@pytest.fixture(scope="module")
def single_run(tmp_path_factory) -> dict:
    """The lossy mission in one process: the numbers every split run must reproduce."""
    return _single(_mission(loss=LOSS), tmp_path_factory.mktemp("single"))


def _single(data: dict, out: Path) -> dict:
    opts = RunOptions(clock="lockstep", port_base=None, out_dir=out, quiet=True, record=False)
    return MissionRun(parse_mission(data, source="test"), opts).run()


def _router(processes, listen: str, *args: str):
    p = processes.python("-m", "groundstation.cli", "router", "--listen", listen, *args)
    line = read_line(p, 30.0)
    assert line.startswith("router ") and listen in line, line
    return p


def _agents(
    processes,
    mission_file: Path,
    out: Path,
    routers: list[str],
    creds: list[Path] | None = None,
    clock: tuple[str, ...] = ("--lockstep",),
):
    procs = {}
    ids = ["quad1", "quad2"]
    for k, vid in enumerate(ids):
        args = [
            "-m", "groundstation.cli", "agent", str(mission_file), "--vehicle", vid, *clock, "--quiet",
            "--no-record", "--out", str(out / vid), "--bus-mode", "client", "--bus-connect", routers[k],
        ]  # fmt: skip
        if creds is not None:
            args += ["--bus-credentials", str(creds[k])]
        procs[vid] = processes.python(*args)
    return procs


def _finish(procs, out: Path, timeout_s: float = 180.0) -> dict[str, dict]:
    for vid, p in procs.items():
        text, _ = p.communicate(timeout=timeout_s)
        assert p.returncode == 0, f"{vid}: " + text.decode(errors="replace")[-2000:]
    return {vid: json.loads((out / vid / "summary.json").read_text()) for vid in procs}


def _same_numbers(split: dict[str, dict], single: dict) -> None:
    """Lockstep with periodic sending: each agent process computes what the single process did, exactly
    (the states cross the routers bit for bit and the loss draws are the same functions of seed and seq)."""
    for vid, s in split.items():
        mine, ref = s["vehicles"][vid], single["vehicles"][vid]
        for key in (
            "segment_completion_s",
            "max_abs_v_corr_mps",
            "rms_cross_track_line_m",
            "messages_dropped",
        ):
            assert mine[key] == ref[key], (vid, key, mine[key], ref[key])


def test_a_router_killed_and_restarted_is_an_outage_both_agents_report(tmp_path, processes):
    """At 4x real time, as vehicles on hosts run (in lockstep an agent whose neighbour left runs on at
    CPU speed, so a wall-clock outage has no length in sim time)."""
    data = _mission()
    data["duration_s"] = 60.0  # 15 s of wall time: room for a slow router restart on a loaded host
    mission_file = tmp_path / "m.toml"
    mission_file.write_text(to_toml(data))
    a, b = f"tcp/127.0.0.2:{free_port()}", f"tcp/127.0.0.3:{free_port()}"
    router_a = _router(processes, a)
    _router(processes, b, "--connect", a)
    procs = _agents(processes, mission_file, tmp_path, [a, b], clock=("--speedup", "4"))
    # Watch the run from router b's side, as a recorder would, to kill router a mid-run.
    with CoordinationBus(BusConfig(mission=data["name"], mode="client", connect=(b,))) as watch:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            seq = watch.latest_states().get("quad2")
            if seq is not None and seq.seq >= 40:  # 4 s into the path following
                break
            time.sleep(0.02)
        else:
            pytest.fail("the agents never reached frame 40")
        os.kill(router_a.pid, signal.SIGKILL)
        router_a.wait(timeout=5)
        time.sleep(0.5)
        _router(processes, a)
    out = _finish(procs, tmp_path)
    for vid, s in out.items():
        other = "quad2" if vid == "quad1" else "quad1"
        rows = s["bus_outages"]
        assert [r["vehicle"] for r in rows] == [other], rows
        assert rows[0]["left_s"] >= 3.0 and rows[0]["back_s"] > rows[0]["left_s"], rows
        assert s["truth"]["neighbour_off_bus_s"] == pytest.approx(rows[0]["back_s"] - rows[0]["left_s"])
        events = (tmp_path / vid / "events.csv").read_text()
        assert f"{other},bus,left the bus" in events and f"{other},bus,back on the bus" in events, events
        # It heard the other again after the outage: states of at least 2 s more than before the kill.
        assert s["links"][f"{other}->{vid}"]["delivered"] > RATE_HZ * (rows[0]["left_s"] + 2.0), s["links"]
        assert s["vehicles"][vid]["completed_segments"] == 1
        assert s["lost"] == {}


def test_secured_linked_routers_carry_lockstep_and_refuse_strangers_and_impostors(
    tmp_path, processes, single_run
):
    """Two routers linked over mutual TLS, the agents on either side with user/password: lockstep and the
    loss model hold through them (the numbers are the single process's, exactly), while a stranger and an
    impostor try their worst. Without the access control the impostor is believed (measured on this
    mission without loss, through one open router: quad1 and quad2 finished at 14.3 and 13.0 s instead of
    20.6 s, max |v_corr| 0.31 and 0.48 instead of 0.18 m/s)."""
    data = _mission(loss=LOSS)
    name = data["name"]
    # The credentials from the mission file ({vehicle}: each agent's own); the endpoints from the flags.
    data["network"]["bus"] = {"mode": "client", "credentials_file": "secrets/{vehicle}.cred"}
    data["network"]["bus"]["connect"] = ["tcp/127.0.0.9:1"]  # overridden by each agent's --bus-connect
    mission_file = tmp_path / "m.toml"
    mission_file.write_text(to_toml(data))
    secrets = tmp_path / "secrets"
    secrets.mkdir(mode=0o700)
    passwords = {"quad1": "pw-q1-8d2f", "quad2": "pw-q2-51ac", "router": "pw-r-77e0"}
    (secrets / "users.txt").write_text("".join(f"{u}:{p}\n" for u, p in passwords.items()))
    creds = {}
    for user, pw in passwords.items():
        creds[user] = secrets / f"{user}.cred"
        creds[user].write_text(f"{user}:{pw}\n")
    # The routers link over mutual TLS (a certificate names both ends; user/password only the one that
    # connects); the agents log in with user/password over TCP.
    certs = make_certs(secrets / "tls", ["router"])
    link = f"tls/127.0.0.2:{free_port()}"
    a, b = f"tcp/127.0.0.2:{free_port()}", f"tcp/127.0.0.3:{free_port()}"
    guard = ("--mission", str(mission_file), "--users", str(secrets / "users.txt"), "--acl-by", "user+cert")
    guard += ("--bus-credentials", str(creds["router"]), "--bus-tls-ca", str(certs["ca"][0]))
    guard += ("--bus-tls-cert", str(certs["router"][0]), "--bus-tls-key", str(certs["router"][1]))
    _router(processes, a, "--listen", link, *guard)
    _router(processes, b, "--connect", link, *guard)
    rogue_args = ("-m", "tests.integration.rogue_peer", "--mission", name, "--victim", "quad1")
    # no credentials: the router will not open a session with it
    stranger = processes.python(*rogue_args, "--connect", b, "--mode", "client")
    assert read_line(stranger, 30.0) == "refused"
    # quad2's identity, forging quad1's states on quad1's key: let in, but its puts are denied
    impostor = processes.python(
        *rogue_args, "--connect", b, "--mode", "client", "--credentials", str(creds["quad2"]), "--forge"
    )
    assert read_line(impostor, 30.0) == "joined"
    # and a peer without credentials that keeps trying
    peer = processes.python(*rogue_args, "--connect", a, "--mode", "peer")
    assert read_line(peer, 30.0) == "joined"
    split = _finish(_agents(processes, mission_file, tmp_path, [a, b]), tmp_path)
    _same_numbers(split, single_run)
    # the loss model ran at each receiver: about 20 % of the other's states dropped (binomial over ~280
    # states: 3 sigma is 7 points)
    for vid, s in split.items():
        other = "quad2" if vid == "quad1" else "quad1"
        link = s["links"][f"{other}->{vid}"]
        assert 0.13 < link["dropped"] / link["sent"] < 0.27, link
        assert s["rejected_states"] == [] and s["unknown_vehicles"] == [], s["rejected_states"]
    for p in (impostor, peer):
        assert p.poll() is None, "the rogue died: it tested nothing"
