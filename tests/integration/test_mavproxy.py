"""MAVProxy 1.8.75, a real third-party ground station, drives a SITL vehicle over TCP.

MAVProxy runs headless, its commands written to its stdin, with its state in a temporary directory
and only the mode/arm/cmdlong modules (no console, no map). It must
name the vehicle's boot mode from its own mode tables (keyed by HEARTBEAT type + autopilot, so the
boat uses Rover's names and the quad Copter's), switch it to GUIDED and arm it. The result is checked
in MAVProxy's output and, independently, in the vehicle's HEARTBEAT as seen by our own pymavlink
client on a second TCP connection, and in the telemetry MAVProxy forwards to its ``--out`` UDP port.
Budget: about 5 s wall per vehicle.
"""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.integration import sitl_helpers as h

mavlink = h.mavlink

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def _say(proc, line: str) -> None:
    assert proc.stdin is not None
    proc.stdin.write(line.encode() + b"\n")
    proc.stdin.flush()


def _mavproxy_until(proc, patterns: dict[str, str], timeout_s: float) -> tuple[dict, list[str]]:
    """Read MAVProxy's output until every regex in ``patterns`` has matched a line (wall bound)."""
    found: dict[str, re.Match] = {}
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while len(found) < len(patterns):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        try:
            line = h.read_line(proc, left)
        except AssertionError:
            break
        lines.append(line)
        for key, pattern in patterns.items():
            if key not in found and (m := re.search(pattern, line)):
                found[key] = m
    missing = sorted(set(patterns) - set(found))
    assert not missing, f"MAVProxy never printed {missing}; its output:\n" + "\n".join(lines)
    return found, lines


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this venv")
@pytest.mark.parametrize(("vehicle", "boot_mode", "mav_type", "guided"), [
    ("asv", "HOLD", mavlink.MAV_TYPE_SURFACE_BOAT, h.ROVER["GUIDED"]),
    ("quad", "STABILIZE", mavlink.MAV_TYPE_QUADROTOR, h.COPTER["GUIDED"]),
])
def test_mavproxy_names_mode_sets_guided_and_arms(processes, tmp_path, vehicle, boot_mode, mav_type, guided):
    sitl = h.start_sitl(processes, vehicle, "--speedup", "2", ready_timeout_s=30.0)
    ours = h.connect(sitl.url, source_system=251)
    hb = h.wait_msg(ours, "HEARTBEAT")
    assert hb.type == mav_type and not hb.base_mode & ARMED
    h.wait_ready_to_arm(ours)  # so that MAVProxy's arm is not refused by the EKF pre-arm check

    forward = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    forward.bind(("127.0.0.1", 0))
    fwd_port = forward.getsockname()[1]
    forward.close()
    fwd = h.mavutil.mavlink_connection(f"udpin:127.0.0.1:{fwd_port}", source_system=252,
                                       dialect="ardupilotmega")
    # MAVProxy's --cmd runs before the first HEARTBEAT arrives, when it still uses its default
    # (Plane) mode table; so the commands go to its stdin once it has named the vehicle's mode.
    mp = processes.start(
        [sys.executable, str(MAVPROXY), f"--master=tcp:127.0.0.1:{sitl.tcp_port}",
         f"--out=udp:127.0.0.1:{fwd_port}", f"--state-basedir={tmp_path}",
         "--default-modules=mode,arm,cmdlong"],
        stdin=subprocess.PIPE, env={"PYTHONUNBUFFERED": "1"})
    found, _ = _mavproxy_until(mp, {"boot": rf"(\w+)> Mode {boot_mode}$"}, timeout_s=20.0)
    assert found["boot"].group(1) == boot_mode  # MAVProxy's prompt is the mode name it decoded
    _say(mp, "mode GUIDED")
    _mavproxy_until(mp, {"ack": r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", "mode": r"GUIDED> Mode GUIDED$"},
                    timeout_s=20.0)
    _say(mp, "arm throttle")
    _mavproxy_until(mp, {"ack": r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", "armed": r"\bARMED$"},
                    timeout_s=20.0)
    assert mp.poll() is None

    # Independently: the vehicle itself says GUIDED and armed, to our second TCP client...
    hb = h.wait_msg(ours, "HEARTBEAT", lambda m: m.custom_mode == guided and m.base_mode & ARMED,
                    timeout_s=10.0, what="GUIDED and armed")
    assert hb.get_srcSystem() == 1 and hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    # ...and in the stream MAVProxy forwards to its --out port.
    fhb = h.wait_msg(fwd, "HEARTBEAT", lambda m: m.get_srcSystem() == 1 and m.custom_mode == guided
                     and m.base_mode & ARMED, timeout_s=10.0, what="forwarded by MAVProxy")
    assert fhb.type == mav_type
    fwd.close()
    ours.close()
    mp.stdin.close()
    assert (tmp_path / "mav.tlog").stat().st_size > 0  # its state went to the temporary directory
