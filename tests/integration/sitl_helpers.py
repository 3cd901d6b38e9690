"""Reusable helpers for tests that drive a SITL vehicle process over MAVLink (pymavlink).

Import it normally: ``from tests.integration import sitl_helpers as h``.

Every wait has two bounds: a sim-time bound (what the assertion is about, read from the
vehicle's time_boot_ms) and a wall-time bound (so a stuck process fails the test instead of
hanging it). Times are never asserted on.
"""

from __future__ import annotations

import math
import os
import re
import select
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from tests.support import REPO, free_port, free_port_block  # noqa: E402,F401 - re-exported to tests

mavlink = mavutil.mavlink
GCS_SYSID = 255

# ArduPilot's mode numbers as the ardupilotmega dialect defines them (not the firmware's own enums,
# so these tests check the firmware against ArduPilot's numbering).
ROVER = {
    name: getattr(mavlink, f"ROVER_MODE_{name}")
    for name in ("MANUAL", "HOLD", "LOITER", "AUTO", "RTL", "GUIDED")
}
COPTER = {
    name: getattr(mavlink, f"COPTER_MODE_{name}")
    for name in ("STABILIZE", "ALT_HOLD", "AUTO", "GUIDED", "LOITER", "RTL", "LAND", "BRAKE")
}
NO_SUCH_MODE = 42  # no ArduPilot Rover or Copter mode has this number

# POSITION_TARGET type masks (docs/reference/ardupilot.md §2.1).
MASK_VELOCITY = 0x0DC7
MASK_VELOCITY_YAW = 0x09C7
MASK_VELOCITY_YAW_RATE = 0x05C7
MASK_POSITION = 0x0DF8
MASK_POSITION_YAW = 0x09F8
MASK_TICK = 0x0DFF  # every field ignored: a pure lockstep clock tick


@dataclass
class Sitl:
    proc: subprocess.Popen
    ready: str
    tcp_port: int
    sysid: int

    @property
    def url(self) -> str:
        return f"tcp:127.0.0.1:{self.tcp_port}"


def read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    """One line of the process's stdout, waiting at most ``timeout_s`` (wall)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    buf = b""
    fd = proc.stdout.fileno()
    while time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
        if not r:
            break
        ch = os.read(fd, 1)
        if not ch:
            break
        if ch == b"\n":
            return buf.decode("utf-8", "replace")
        buf += ch
    raise AssertionError(f"no line from the process within {timeout_s} s (got {buf!r}, rc={proc.poll()})")


def start_sitl(
    processes: Any,
    vehicle: str,
    *args: str,
    tcp_port: int | None = None,
    sysid: int | None = None,
    udp_out: Sequence[int] = (),
    env: dict[str, str] | None = None,
    ready_timeout_s: float = 10.0,
) -> Sitl:
    """Start ``python -m sitl --vehicle VEHICLE ARGS`` on a free TCP port (UDP links only to the
    ports given) and wait for its "ready" line."""
    port = tcp_port if tcp_port is not None else free_port()
    cmd = [sys.executable, "-m", "sitl", "--vehicle", vehicle, "--tcp-port", str(port)]
    if sysid is not None:
        cmd += ["--sysid", str(sysid)]
    if udp_out:
        for p in udp_out:
            cmd += ["--out", f"udp:127.0.0.1:{p}"]
    else:
        cmd += ["--no-udp"]
    if "--state-dir" not in args:
        cmd += ["--state-dir", ""]  # memory only: no state leaks from one test's vehicle to the next
    cmd += list(args)
    proc = processes.start(cmd, env=env)
    line = read_line(proc, ready_timeout_s)
    while not line.startswith("ready"):
        line = read_line(proc, ready_timeout_s)
    m = re.search(r"tcp=[\d.]+:(\d+)", line)
    s = re.search(r"sysid=(\d+)", line)
    assert m and s, line
    return Sitl(proc, line, int(m.group(1)), int(s.group(1)))


def connect(
    url: str, *, signing_key: bytes | None = None, source_system: int = GCS_SYSID, timeout_s: float = 10.0
) -> Any:
    """A pymavlink connection that has seen the vehicle's heartbeat."""
    conn = mavutil.mavlink_connection(
        url, source_system=source_system, source_component=190, dialect="ardupilotmega", autoreconnect=False
    )
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True)
    hb = conn.wait_heartbeat(timeout=timeout_s)
    assert hb is not None, f"no HEARTBEAT from {url} within {timeout_s} s"
    return conn


def sim_time_s(msg: Any) -> float | None:
    ms = getattr(msg, "time_boot_ms", None)
    return None if ms is None else ms / 1000.0


class SimClock:
    """Tracks the vehicle's sim time from every message with ``time_boot_ms``."""

    def __init__(self) -> None:
        self.now_s = 0.0

    def see(self, msg: Any) -> None:
        t = sim_time_s(msg)
        if t is not None and t > self.now_s:
            self.now_s = t


def wait_msg(
    conn: Any,
    mtype: str | Sequence[str],
    cond: Callable[[Any], bool] | None = None,
    *,
    timeout_s: float = 10.0,
    clock: SimClock | None = None,
    sim_timeout_s: float | None = None,
    what: str = "",
    sysid: int | None = None,
) -> Any:
    """The first message of type ``mtype`` from an autopilot (component 1; of system ``sysid``
    if given) meeting ``cond``; fails after ``timeout_s`` wall seconds or, if given,
    ``sim_timeout_s`` of the vehicle's sim time."""
    types = [mtype] if isinstance(mtype, str) else list(mtype)
    wall_end = time.monotonic() + timeout_s
    clock = clock or SimClock()
    sim_end = None if sim_timeout_s is None else clock.now_s + sim_timeout_s
    last = None
    while time.monotonic() < wall_end:
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is None:
            continue
        clock.see(msg)
        if (
            msg.get_type() in types
            and msg.get_srcComponent() == 1
            and (sysid is None or msg.get_srcSystem() == sysid)
        ):
            last = msg
            if cond is None or cond(msg):
                return msg
        if sim_end is not None and clock.now_s > sim_end:
            break
    raise AssertionError(f"no {types} {what} within {timeout_s} s wall / {sim_timeout_s} s sim; last: {last}")


def command(conn: Any, cmd: int, *params: float, timeout_s: float = 5.0) -> int:
    """Send COMMAND_LONG and return the COMMAND_ACK result."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, 1, cmd, 0, *p)
    ack = wait_msg(conn, "COMMAND_ACK", lambda m: m.command == cmd, timeout_s=timeout_s, what=f"for {cmd}")
    return int(ack.result)


def set_mode(conn: Any, mode: int, timeout_s: float = 5.0) -> int:
    return command(
        conn,
        mavlink.MAV_CMD_DO_SET_MODE,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        mode,
        timeout_s=timeout_s,
    )


def arm(conn: Any, force: bool = False) -> int:
    return command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0)


def disarm(conn: Any, force: bool = False) -> int:
    return command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196 if force else 0)


def wait_ready_to_arm(conn: Any, timeout_s: float = 20.0, *, lockstep: bool = False) -> Any:
    """SYS_STATUS with the GPS and PREARM_CHECK health bits set (ArduPilot's wait_ready_to_arm);
    in lockstep it runs frames (at most 100 = 10 s sim) while it waits."""
    bits = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK

    def ok(m: Any) -> bool:
        return m.onboard_control_sensors_health & bits == bits

    if lockstep:
        return tick_until(conn, "SYS_STATUS", ok, max_frames=100, what="ready to arm")
    return wait_msg(conn, "SYS_STATUS", ok, timeout_s=timeout_s, what="ready to arm")


def setpoint_local(
    conn: Any,
    mask: int,
    pos: Sequence[float] = (0, 0, 0),
    vel: Sequence[float] = (0, 0, 0),
    yaw: float = 0.0,
    yaw_rate: float = 0.0,
    frame: int = mavlink.MAV_FRAME_LOCAL_NED,
    sim_time_ms: int = 0,
) -> None:
    conn.mav.set_position_target_local_ned_send(
        sim_time_ms, conn.target_system, 1, frame, mask, *pos, *vel, 0, 0, 0, yaw, yaw_rate
    )


def tick(conn: Any, timeout_s: float = 5.0) -> Any:
    """Lockstep: one pure clock tick; returns the frame's closing LOCAL_POSITION_NED."""
    setpoint_local(conn, MASK_TICK)
    return wait_msg(conn, "LOCAL_POSITION_NED", timeout_s=timeout_s, what="closing the frame")


def frame_messages(conn: Any, send: Callable[[], None] | None = None, timeout_s: float = 5.0) -> list[Any]:
    """Lockstep: run one frame (a pure tick unless ``send`` sends a setpoint) and return every
    message of the vehicle up to and including the frame's closing LOCAL_POSITION_NED."""
    (send or (lambda: setpoint_local(conn, MASK_TICK)))()
    out = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is None or msg.get_srcComponent() != 1:
            continue
        out.append(msg)
        if msg.get_type() == "LOCAL_POSITION_NED":
            return out
    raise AssertionError(f"frame did not close within {timeout_s} s; got {[m.get_type() for m in out]}")


def tick_until(
    conn: Any,
    mtype: str,
    cond: Callable[[Any], bool] | None = None,
    *,
    max_frames: int = 100,
    send: Callable[[], None] | None = None,
    what: str = "",
) -> Any:
    """Lockstep: run frames until a ``mtype`` message meets ``cond``; fail after ``max_frames``."""
    for _ in range(max_frames):
        for msg in frame_messages(conn, send):
            if msg.get_type() == mtype and (cond is None or cond(msg)):
                return msg
    raise AssertionError(f"no {mtype} {what} within {max_frames} frames")


def distance_m(a: Sequence[float], b: Sequence[float]) -> float:
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b, strict=True)))
