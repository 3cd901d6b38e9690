"""MAVLink 2 signing (ArduPilot's rule: the TCP port accepts unsigned packets, the other links
only signed ones), the .tlog read back by pymavlink's mavlogdump, lockstep determinism, and a
vehicle that survives garbage."""

from __future__ import annotations

import hashlib
import math
import os
import random
import signal
import socket
import subprocess
import sys
from pathlib import Path

from tests.integration import sitl_helpers as h

mavlink = h.mavlink

from autopilot.mavlink.signing import signing_key_from_text  # noqa: E402

PASSPHRASE = "coopsim test passphrase"


def test_signing_key_text_forms():
    assert signing_key_from_text(PASSPHRASE + "\n") == hashlib.sha256(PASSPHRASE.encode()).digest()
    raw = bytes(range(32))
    assert signing_key_from_text(raw.hex()) == raw


def test_unsigned_refused_signed_accepted_on_udp_tcp_exempt(processes, tmp_path):
    key_file = tmp_path / "key.txt"
    key_file.write_text(PASSPHRASE + "\n")
    key = hashlib.sha256(PASSPHRASE.encode()).digest()
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(
        processes, "asv", "--speedup", "10", "--signing-key-file", str(key_file), udp_out=[udp_port]
    )
    assert "signing=on" in sitl.ready
    tcp = h.connect(sitl.url)  # unsigned, on the exempt TCP port
    h.wait_ready_to_arm(tcp)
    assert h.set_mode(tcp, h.ROVER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    udp = h.connect(f"udpin:127.0.0.1:{udp_port}")
    hb = h.wait_msg(udp, "HEARTBEAT")
    buf = hb.get_msgbuf()
    assert buf[0] == 0xFD and buf[2] & mavlink.MAVLINK_IFLAG_SIGNED  # the vehicle signs what it sends
    # Unsigned arm over UDP: dropped (no ACK), still disarmed.
    udp.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    try:
        h.wait_msg(udp, "COMMAND_ACK", timeout_s=1.5)
        raise AssertionError("an unsigned command on a UDP link was answered")
    except AssertionError as exc:
        assert "no ['COMMAND_ACK']" in str(exc)
    hb = h.wait_msg(tcp, "HEARTBEAT")
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    # Wrong key: dropped as well.
    udp.setup_signing(hashlib.sha256(b"wrong").digest(), sign_outgoing=True)
    udp.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    try:
        h.wait_msg(udp, "COMMAND_ACK", timeout_s=1.5)
        raise AssertionError("a wrongly signed command was answered")
    except AssertionError as exc:
        assert "no ['COMMAND_ACK']" in str(exc)
    # The right key: accepted.
    udp.setup_signing(key, sign_outgoing=True)
    assert h.arm(udp) == mavlink.MAV_RESULT_ACCEPTED
    h.wait_msg(tcp, "HEARTBEAT", lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    # TCP stays exempt: an unsigned disarm there works.
    assert h.disarm(tcp) == mavlink.MAV_RESULT_ACCEPTED


def test_tlog_read_back_by_mavlogdump(processes, tmp_path):
    tlog = tmp_path / "flight.tlog"
    sitl = h.start_sitl(processes, "quad", "--lockstep", "--tlog", str(tlog))
    conn = h.connect(sitl.url)
    assert h.arm(conn) == mavlink.MAV_RESULT_FAILED  # EKF not ready yet
    for _ in range(30):
        h.tick(conn)
    os.kill(sitl.proc.pid, signal.SIGTERM)
    assert sitl.proc.wait(timeout=10) == 0
    dump = Path(sys.executable).with_name("mavlogdump.py")
    out = subprocess.run(
        [sys.executable, str(dump), "--types", "COMMAND_LONG,COMMAND_ACK,LOCAL_POSITION_NED", str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    lines = out.splitlines()
    assert sum("COMMAND_LONG" in ln for ln in lines) == 1  # what the client sent
    assert sum("COMMAND_ACK" in ln and "result : 4" in ln for ln in lines) == 1  # the refusal (FAILED)
    assert sum("LOCAL_POSITION_NED" in ln for ln in lines) == 30  # one per frame, logged once
    # Both directions, in order, with 8-byte timestamps pymavlink can read.
    log = h.mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    sources, stamps = set(), []
    while (msg := log.recv_match()) is not None:
        sources.add(msg.get_srcSystem())
        stamps.append(msg._timestamp)
    assert {1, 255} <= sources and stamps == sorted(stamps)


def _scripted_run(processes, vehicle: str) -> list[tuple]:
    sitl = h.start_sitl(processes, vehicle, "--lockstep")
    conn = h.connect(sitl.url)
    out = []
    for _ in range(25):
        lpn = h.tick(conn)
        out.append(tuple(lpn.to_dict().values()))
    guided = h.COPTER["GUIDED"] if vehicle == "quad" else h.ROVER["GUIDED"]
    assert h.set_mode(conn, guided) == 0 and h.arm(conn) == 0
    if vehicle == "quad":
        assert h.command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3) == 0
        for _ in range(60):
            out.append(tuple(h.tick(conn).to_dict().values()))
    rng = random.Random(7)
    for i in range(120):
        if i % 40 < 20:
            vel = (rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0)

            def send(v=vel):
                h.setpoint_local(conn, h.MASK_VELOCITY_YAW, vel=v, yaw=math.atan2(v[1], v[0]))
        else:
            pos = (rng.uniform(-5, 5), rng.uniform(-5, 5), -3.0)

            def send(p=pos):
                h.setpoint_local(conn, h.MASK_POSITION, pos=p)

        out.append(tuple(h.frame_messages(conn, send)[-1].to_dict().values()))
    return out


def test_lockstep_is_deterministic(processes):
    for vehicle in ("asv", "quad"):
        first = _scripted_run(processes, vehicle)
        second = _scripted_run(processes, vehicle)
        assert len(first) == len(second) and first == second
        assert len({row[1] for row in first}) == len(first)  # time_boot_ms advances every frame
        moved = max(math.hypot(row[2], row[3]) for row in first)
        assert moved > 0.5  # the vehicle did something


def test_garbage_and_hostile_fields_do_not_crash(processes):
    sitl = h.start_sitl(processes, "quad", "--speedup", "10")
    conn = h.connect(sitl.url)
    rng = random.Random(11)
    raw = socket.create_connection(("127.0.0.1", sitl.tcp_port))
    for _ in range(200):
        raw.sendall(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    raw.close()
    weird = [math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0, 21196.0]
    for cmd in (400, 176, 22, 21, 20, 178, 511, 512, 510, 520, 410, 31000):
        conn.mav.command_long_send(1, 1, cmd, 0, *(rng.choice(weird) for _ in range(7)))
        conn.mav.command_int_send(
            1,
            1,
            rng.randrange(20),
            cmd,
            0,
            0,
            *(rng.choice(weird) for _ in range(4)),
            rng.randrange(-(2**31), 2**31),
            rng.randrange(-(2**31), 2**31),
            rng.choice(weird),
        )
    for _ in range(50):
        conn.mav.set_position_target_local_ned_send(
            0, 1, 1, rng.randrange(30), rng.randrange(65536), *(rng.choice(weird) for _ in range(11))
        )
        conn.mav.set_position_target_global_int_send(
            0,
            1,
            1,
            rng.randrange(30),
            rng.randrange(65536),
            rng.randrange(-(2**31), 2**31),
            rng.randrange(-(2**31), 2**31),
            *(rng.choice(weird) for _ in range(9)),
        )
    conn.mav.param_set_send(1, 1, b"GUID_TIMEOUT", math.nan, 9)
    conn.mav.param_set_send(1, 1, b"\xff\xfe", 1.0, 9)
    conn.mav.param_request_read_send(1, 1, b"", 10**4)
    conn.mav.set_mode_send(1, 255, 2**32 - 1)
    conn.mav.request_data_stream_send(1, 1, 255, 65535, 1)
    conn.mav.setup_signing_send(1, 1, [0] * 32, 0)
    # Still alive and answering, exactly one ACK per command.
    assert h.command(conn, mavlink.MAV_CMD_DO_SET_SERVO) == mavlink.MAV_RESULT_UNSUPPORTED
    h.wait_msg(conn, "HEARTBEAT")
    assert sitl.proc.poll() is None
