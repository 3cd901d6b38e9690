"""MAVProxy 1.8.75 against the SITL as an ArduPilot user drives it (docs/clients.md): parameters in
one FTP transfer, ``param save`` / ``param load`` round trips, ``rc 3 1600`` driving the boat in
MANUAL and climbing the quad in ALT_HOLD, and no fence breach reported on connecting.

MAVProxy runs headless (commands on its stdin, state in a temporary directory) with the modules
mode, arm, cmdlong, rc, param, ftp and fence. What it prints is checked, and, independently, what
the vehicle reports to our own pymavlink client on a second TCP connection. Tolerances are stated
where a number is compared. Budget: about 20 s wall per vehicle.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.integration import sitl_helpers as h
from tests.integration.test_mavproxy import MAVPROXY, _mavproxy_until, _say

mavlink = h.mavlink
MODULES = "mode,arm,cmdlong,rc,param,ftp,fence"
FTP_LOADED = r"Received (\d+) parameters \(ftp\)"


def _mavproxy(processes, sitl, tmp_path):
    return processes.start(
        [sys.executable, str(MAVPROXY), f"--master=tcp:127.0.0.1:{sitl.tcp_port}",
         f"--state-basedir={tmp_path}",
         f"--default-modules={MODULES}"],
        stdin=subprocess.PIPE, env={"PYTHONUNBUFFERED": "1"})


def _param(conn, name: str, cond, what: str):
    return h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == name and cond(m.param_value),
                      timeout_s=20.0,
                      what=what)


def _connected(processes, sitl, tmp_path, boot: str, **more: str):
    """MAVProxy up, its parameters loaded by FTP (and ``more`` patterns seen); the lines it printed."""
    mp = _mavproxy(processes, sitl, tmp_path)
    found, lines = _mavproxy_until(mp, {"boot": rf"{boot}> Mode {boot}$", "ftp": FTP_LOADED, **more},
                                   timeout_s=30.0)
    return mp, found, lines


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this venv")
def test_mavproxy_loads_params_by_ftp_round_trips_a_param_file_and_drives_the_boat_with_rc(
        processes, tmp_path):
    sitl = h.start_sitl(processes, "asv", "--speedup", "2", ready_timeout_s=30.0)
    ours = h.connect(sitl.url, source_system=251)
    h.wait_ready_to_arm(ours)
    ours.mav.param_request_read_send(sitl.sysid, 1, b"", 0)
    count = h.wait_msg(ours, "PARAM_VALUE").param_count
    mp, found, lines = _connected(processes, sitl, tmp_path, "HOLD")
    # One FTP transfer of @PARAM/param.pck, every parameter, and no FTP time-out on the way.
    assert int(found["ftp"].group(1)) == count
    saved = tmp_path / "boat.parm"
    _say(mp, f"param save {saved}")
    _, more = _mavproxy_until(mp, {"saved": rf"Saved {count} parameters to {re.escape(str(saved))}$"},
                              timeout_s=20.0)
    text = saved.read_text()
    assert "WP_SPEED         0.500000" in text and "MODE_CH          8" in text  # Rover's names and units
    _say(mp, "param set WP_SPEED 0.3")
    _param(ours, "WP_SPEED", lambda v: abs(v - 0.3) < 1e-6, "set to 0.3")
    _say(mp, f"param load {saved}")
    _, more2 = _mavproxy_until(mp, {"loaded": r"Loaded \d+ parameters from .* \(changed 1\)"}, timeout_s=20.0)
    _param(ours, "WP_SPEED", lambda v: v == 0.5, "loaded back to 0.5")

    _say(mp, "mode MANUAL")
    _mavproxy_until(mp, {"mode": r"MANUAL> Mode MANUAL$"}, timeout_s=20.0)
    _say(mp, "arm throttle")
    _mavproxy_until(mp, {"armed": r"\bARMED$"}, timeout_s=20.0)
    _say(mp, "rc 3 1600")
    clock = h.SimClock()
    rc = h.wait_msg(ours, "RC_CHANNELS", lambda m: m.chan3_raw == 1600, timeout_s=20.0, clock=clock)
    assert rc.chan1_raw == 0  # "rc 3" releases the others: no value ever came for them
    # Rover MANUAL: throttle (1600 - 1530) / (1900 - 1530) = 18.9 % on both thrusters (1500 + 5 us / %),
    # as delivered by the simulated thrusters (whole percent, lagged): within 2 % of it.
    # Waited for until settled there (the lagged thrusters pass 1580 on the way up: seen at 1581).
    out = h.wait_msg(ours, "SERVO_OUTPUT_RAW", lambda m: abs(m.servo1_raw - (1500 + 5 * 18.9)) <= 10,
                     timeout_s=20.0, clock=clock, sim_timeout_s=10.0, what="thrusters settled ahead")
    assert abs(out.servo1_raw - (1500 + 5 * 18.9)) <= 10 and abs(out.servo2_raw - out.servo1_raw) <= 5
    moving = h.wait_msg(ours, "LOCAL_POSITION_NED", lambda m: m.vx > 0.1, timeout_s=30.0, clock=clock,
                        sim_timeout_s=30.0, what="the boat under way, ahead (north)")
    assert abs(moving.vy) < 0.05
    assert not [t for t in lines + more + more2 if "timed out" in t or "fence breach" in t]
    assert mp.poll() is None
    mp.stdin.close()


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this venv")
def test_mavproxy_rc_3_1600_climbs_the_quad_in_alt_hold_and_sees_no_fence_breach(processes, tmp_path):
    sitl = h.start_sitl(processes, "quad", "--speedup", "4", ready_timeout_s=30.0)
    ours = h.connect(sitl.url, source_system=251)
    h.wait_ready_to_arm(ours)
    # GEOFENCE present (FENCE_TYPE 7: circle and altitude are present once configured, AC_Fence::present)
    mp, _, lines = _connected(processes, sitl, tmp_path, "STABILIZE", fence=r"fence present")
    more: list[str] = []
    saved = tmp_path / "quad.parm"
    _say(mp, f"param save {saved}")
    # (MAVProxy also saves mav.parm in its state directory once it has fetched: not that line)
    _mavproxy_until(mp, {"saved": rf"Saved \d+ parameters to {re.escape(str(saved))}$"}, timeout_s=20.0)
    assert "RTL_ALT          1500" in saved.read_text()  # ArduCopter's cm, an integer
    _say(mp, "param set RTL_ALT 2500")
    _param(ours, "RTL_ALT", lambda v: v == 2500, "2500 cm")
    _say(mp, f"param load {saved}")
    _param(ours, "RTL_ALT", lambda v: v == 1500, "loaded back to 1500 cm")

    # No auto-disarm while MAVProxy, on a busy machine, gets from "arm" to "takeoff" (DISARM_DELAY 0
    # disables it, as in ArduCopter).
    _say(mp, "param set DISARM_DELAY 0")
    _param(ours, "DISARM_DELAY", lambda v: v == 0, "auto-disarm off")
    _say(mp, "mode GUIDED")
    _mavproxy_until(mp, {"mode": r"GUIDED> Mode GUIDED$"}, timeout_s=20.0)
    _say(mp, "arm throttle")
    _mavproxy_until(mp, {"armed": r"\bARMED$"}, timeout_s=20.0)
    _say(mp, "takeoff 5")
    _mavproxy_until(mp, {"takeoff": r"NAV_TAKEOFF: ACCEPTED"}, timeout_s=20.0)
    clock = h.SimClock()
    h.wait_msg(ours, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 4900, timeout_s=40.0, clock=clock,
               sim_timeout_s=30.0, what="at 5 m")
    _say(mp, "rc 3 1500")  # the stick in the middle first: ALT_HOLD holds
    _say(mp, "mode ALT_HOLD")
    h.wait_msg(ours, "HEARTBEAT", lambda m: m.custom_mode == h.COPTER["ALT_HOLD"], timeout_s=20.0,
               clock=clock)
    h.wait_msg(ours, "RC_CHANNELS", lambda m: m.chan3_raw == 1500, timeout_s=20.0, clock=clock)
    _say(mp, "rc 3 1600")
    h.wait_msg(ours, "RC_CHANNELS", lambda m: m.chan3_raw == 1600, timeout_s=20.0, clock=clock)
    t0 = h.wait_msg(ours, "GLOBAL_POSITION_INT", timeout_s=5.0, clock=clock)
    t1 = h.wait_msg(ours, "GLOBAL_POSITION_INT", lambda m: m.time_boot_ms >= t0.time_boot_ms + 10_000,
                    timeout_s=40.0, clock=clock)
    climb = (t1.relative_alt - t0.relative_alt) / 1000.0 / ((t1.time_boot_ms - t0.time_boot_ms) / 1000.0)
    # get_pilot_desired_climb_rate: 250 cm/s * (610.4 - 580.5) / 419.5 = 0.178 m/s; within 0.05 m/s
    # (the altitude loop's lag while the target ramps, and the 10 Hz override's pace).
    assert abs(climb - 0.178) < 0.05, climb
    assert not [t for t in lines + more if "timed out" in t or "fence breach" in t]
    mp.stdin.close()
