"""Quadcopter SITL flights in lockstep (docs/reference/ardupilot.md §5.3 scenarios 5, 6, 7, 9): takeoff and
hold, a guided position box, the guided timeout, RTL and LAND. All bounds are in sim time."""

from __future__ import annotations

import math

from tests.integration import sitl_helpers as h

mavlink = h.mavlink
FRAME_S = 0.1


def _airborne(processes, alt_m: float = 10.0):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    assert h.set_mode(conn, h.COPTER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    assert h.arm(conn) == mavlink.MAV_RESULT_ACCEPTED
    assert (
        h.command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m) == mavlink.MAV_RESULT_ACCEPTED
    )
    # 10 m at WPNAV_SPEED_UP 1.5 m/s: well within 20 s of sim time.
    h.tick_until(
        conn,
        "LOCAL_POSITION_NED",
        lambda m: abs(m.z + alt_m) < 0.1 and abs(m.vz) < 0.05,
        max_frames=200,
        what=f"at {alt_m} m",
    )
    return sitl, conn


def _goto(conn, target, frames: int):
    """Stream a position target for ``frames`` frames; the closing LOCAL_POSITION_NEDs."""
    out = []
    for _ in range(frames):
        msgs = h.frame_messages(conn, lambda: h.setpoint_local(conn, h.MASK_POSITION, target))
        out.append(msgs[-1])
    return out


def test_takeoff_to_10m_then_hold_within_025m_for_60s(processes):
    _, conn = _airborne(processes, 10.0)
    ext = h.tick_until(conn, "EXTENDED_SYS_STATE", max_frames=10)
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    worst = 0.0
    for _ in range(int(60 / FRAME_S)):
        lpn = h.tick(conn)
        worst = max(worst, math.dist((lpn.x, lpn.y, lpn.z), (0.0, 0.0, -10.0)))
    assert worst <= 0.25, worst
    # Hovering, each rotor turns near sqrt(m g / (4 K_T)) = 507 rad/s: 1000 + 1000 * 507/925 us.
    servo = h.tick_until(conn, "SERVO_OUTPUT_RAW", max_frames=10)
    pwm = (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw)
    assert all(abs(p - 1548) < 25 for p in pwm), pwm
    hud = h.tick_until(conn, "VFR_HUD", max_frames=10)
    assert abs(hud.alt - 10.0) < 0.25 and abs(hud.climb) < 0.05


def test_guided_position_box_then_land_near_home(processes):
    _, conn = _airborne(processes, 2.0)
    for corner in ((0.0, 5.0, -2.0), (5.0, 5.0, -4.0), (5.0, 0.0, -4.0), (0.0, 0.0, -2.0)):
        track = _goto(conn, corner, int(10 / FRAME_S))  # each corner inside 10 s of sim time
        end = track[-1]
        assert math.dist((end.x, end.y, end.z), corner) <= 0.3, (corner, end)
    assert h.command(conn, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
    hb = h.tick_until(
        conn,
        "HEARTBEAT",
        lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        max_frames=300,
        what="disarmed after LAND",
    )
    assert hb.custom_mode == h.COPTER["LAND"]
    lpn = h.tick(conn)
    assert math.hypot(lpn.x, lpn.y) < 2.0 and abs(lpn.z) < 0.05
    ext = h.tick_until(conn, "EXTENDED_SYS_STATE", max_frames=10)
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_velocity_yaw_setpoints_then_timeout_stops_and_hovers(processes):
    _, conn = _airborne(processes, 5.0)
    yaw = math.radians(90)
    track = []
    for _ in range(80):  # 8 s of 2 m/s north, nose east
        msgs = h.frame_messages(
            conn, lambda: h.setpoint_local(conn, h.MASK_VELOCITY_YAW, vel=(2.0, 0.0, 0.0), yaw=yaw)
        )
        track.append(msgs)
    lpn = track[-1][-1]
    assert abs(lpn.vx - 2.0) < 0.1 and abs(lpn.vy) < 0.1 and abs(lpn.z + 5.0) < 0.4
    att = [m for msgs in track[-10:] for m in msgs if m.get_type() == "ATTITUDE"][-1]
    assert abs(att.yaw - yaw) < math.radians(3)
    # Stop streaming: after GUID_TIMEOUT (3 s) the copter stops and says so.
    texts = []
    for _ in range(60):
        msgs = h.frame_messages(conn)
        texts += [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
        lpn = msgs[-1]
    assert any("target not received" in t and "stopping" in t for t in texts), texts
    assert math.hypot(lpn.vx, lpn.vy) < 0.1 and abs(lpn.z + 5.0) < 0.3
    hb = h.tick_until(conn, "HEARTBEAT", max_frames=15)
    assert hb.custom_mode == h.COPTER["GUIDED"] and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_rtl_returns_lands_and_disarms(processes):
    _, conn = _airborne(processes, 5.0)
    _goto(conn, (12.0, -8.0, -5.0), 150)
    assert h.command(conn, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    highest = 0.0
    for _ in range(900):
        msgs = h.frame_messages(conn)
        lpn = msgs[-1]
        highest = max(highest, -lpn.z)
        hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
        if hbs and not hbs[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            break
    else:
        raise AssertionError("not disarmed within 90 s of RTL")
    assert highest >= 15.0 - 0.3  # climbed to RTL_ALT (15 m) before returning
    assert math.hypot(lpn.x, lpn.y) < 2.0 and abs(lpn.z) < 0.05
