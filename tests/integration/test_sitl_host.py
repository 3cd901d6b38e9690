"""Many vehicles in one SITL process (``python -m sitl --fleet FILE``, sitl/host.py), in lockstep.

One process hosts an ASV and a quadcopter; a second process runs the same quadcopter alone. Each
hosted vehicle must keep its own endpoint (TCP port, system id, MAV_TYPE, tlog), advance only on its
own setpoints, and give exactly the numbers of the same vehicle in a process of its own (lockstep is
deterministic, so "the same" means bit for bit: tolerance 0). Budget: about 8 s.
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import time

from pymavlink import mavutil

from tests.integration import sitl_helpers as h

mavlink = h.mavlink
FLIGHT_FRAMES = 30  # 3 s of sim time after the take-off command


def _start_host(processes, tmp_path, *extra: str) -> tuple[object, list[h.Sitl]]:
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(
        f"""
[[vehicle]]
vehicle = "asv"
instance = 0
tcp_port = 0
tlog = "{tmp_path / "asv.tlog"}"
[[vehicle]]
vehicle = "quad"
instance = 1
tcp_port = 0
tlog = "{tmp_path / "quad.tlog"}"
"""
    )
    cmd = [sys.executable, "-m", "sitl", "--fleet", str(fleet), "--lockstep", "--no-udp", "--state-dir", ""]
    proc = processes.start([*cmd, *extra])
    sitls = []
    for _ in range(2):
        line = h.read_line(proc, 20.0)
        m = re.search(r"tcp=[\d.]+:(\d+)", line)
        s = re.search(r"sysid=(\d+)", line)
        assert line.startswith("ready ") and f" pid={proc.pid} " in line and m and s, line
        sitls.append(h.Sitl(proc, line, int(m.group(1)), int(s.group(1))))
    return proc, sitls


def _fly(conn) -> list[tuple]:
    """Boot, GUIDED, arm, take off, then a velocity setpoint per frame (each also a frame of the
    climb); every frame's closing LOCAL_POSITION_NED."""
    h.wait_ready_to_arm(conn, lockstep=True)
    assert h.set_mode(conn, h.COPTER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    assert h.arm(conn) == mavlink.MAV_RESULT_ACCEPTED
    takeoff = h.command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
    assert takeoff == mavlink.MAV_RESULT_ACCEPTED
    out = []
    for _ in range(FLIGHT_FRAMES):
        h.setpoint_local(conn, h.MASK_VELOCITY_YAW, vel=(0.5, 0.2, -1.0), yaw=0.3)
        m = h.wait_msg(conn, "LOCAL_POSITION_NED", timeout_s=5.0, what="closing the frame")
        out.append((m.time_boot_ms, m.x, m.y, m.z, m.vx, m.vy, m.vz))
    return out


def test_hosted_vehicles_keep_their_endpoints_and_match_a_process_of_their_own(processes, tmp_path):
    stats = tmp_path / "stats.json"
    proc, (asv, quad) = _start_host(processes, tmp_path, "--stats", str(stats))
    assert asv.tcp_port != quad.tcp_port and (asv.sysid, quad.sysid) == (1, 2)
    alone = h.start_sitl(processes, "quad", "--lockstep", "--instance", "1", ready_timeout_s=20.0)
    c_asv, c_quad, c_alone = (h.connect(s.url) for s in (asv, quad, alone))
    for conn, sysid, mav_type in (
        (c_asv, 1, mavlink.MAV_TYPE_SURFACE_BOAT),
        (c_quad, 2, mavlink.MAV_TYPE_QUADROTOR),
        (c_alone, 2, mavlink.MAV_TYPE_QUADROTOR),
    ):
        hb = h.wait_msg(conn, "HEARTBEAT")
        assert (hb.get_srcSystem(), hb.type) == (sysid, mav_type)

    hosted = _fly(c_quad)
    assert hosted[-1][3] < -0.5, hosted[-1]  # it flew: climbed more than half a metre
    assert hosted == _fly(c_alone)  # bit for bit (tolerance 0: same inputs, same floats)
    # The ASV was never ticked: its clock still stands at 0 while its neighbour flew (each vehicle
    # advances on its own setpoints only); one tick moves it one frame.
    assert h.tick(c_asv).time_boot_ms == 100

    for conn in (c_asv, c_quad, c_alone):
        conn.close()
    os.kill(proc.pid, signal.SIGTERM)
    out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out
    body = json.loads(stats.read_text())
    assert body["hosted"] == 2
    (a, q) = body["vehicles"]
    assert (a["vehicle"], a["sysid"], a["frames"]) == ("asv", 1, 1)
    # ~20 boot frames before the pre-arm checks pass, then the flight
    assert (q["vehicle"], q["sysid"]) == ("quad", 2) and q["frames"] >= FLIGHT_FRAMES + 20
    # Each vehicle's own tlog, with its own system id only.
    for name, sysid in (("asv", 1), ("quad", 2)):
        log = mavutil.mavlink_connection(str(tmp_path / f"{name}.tlog"), dialect="ardupilotmega")
        ids = set()
        while (m := log.recv_match()) is not None:
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                ids.add(m.get_srcSystem())
        log.close()
        assert ids == {sysid}, (name, ids)


def test_a_host_stops_when_its_lifeline_closes(processes, tmp_path):
    r, w = os.pipe()
    try:
        cmd = [
            sys.executable,
            "-m",
            "sitl",
            "--vehicle",
            "asv",
            "--count",
            "3",
            "--lockstep",
            "--tcp-port",
            "0",
        ]
        proc = processes.start([*cmd, "--no-udp", "--state-dir", "", "--lifeline-fd", str(r)], pass_fds=(r,))
        lines = [h.read_line(proc, 20.0) for _ in range(3)]
        assert [re.search(r"sysid=(\d+)", line).group(1) for line in lines] == ["1", "2", "3"], lines
    finally:
        os.close(r)
    os.close(w)
    t0 = time.monotonic()
    proc.wait(timeout=5)
    # The bound every launcher relies on (docs/sitl.md): within a second of the launcher going.
    assert time.monotonic() - t0 <= 1.0 and proc.returncode == 0
    assert b"stopping: lifeline closed" in proc.stdout.read()
