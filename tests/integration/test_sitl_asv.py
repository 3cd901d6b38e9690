"""ASV SITL in lockstep (docs/reference/ardupilot.md §2.3, §5.3 scenarios 7 and 9): velocity and heading
setpoints as ArduPilot Rover reads them, the guided timeout to LOITER, global position targets,
RTL, and setpoints that must be ignored. All bounds are in sim time."""

from __future__ import annotations

import math

from tests.integration import sitl_helpers as h

mavlink = h.mavlink
FRAME_S = 0.1


def _guided_boat(processes, *args: str):
    sitl = h.start_sitl(processes, "asv", "--lockstep", *args)
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    assert h.arm(conn) == mavlink.MAV_RESULT_ACCEPTED
    return sitl, conn


def _stream(conn, frames: int, send):
    out = []
    for _ in range(frames):
        out.append(h.frame_messages(conn, send))
    return out


def _course_deg(lpn) -> float:
    return math.degrees(math.atan2(lpn.vy, lpn.vx)) % 360.0


def test_velocity_then_velocity_yaw_then_timeout_to_loiter(processes):
    _, conn = _guided_boat(processes)
    # Velocity only: speed = |(vx, vy)|, heading = atan2(vy, vx) (ArduPilot Rover).
    frames = _stream(conn, 300, lambda: h.setpoint_local(conn, h.MASK_VELOCITY, vel=(0.0, 0.8, 0.0)))
    lpn = frames[-1][-1]
    assert abs(math.hypot(lpn.vx, lpn.vy) - 0.8) < 0.03 and abs(_course_deg(lpn) - 90.0) < 3.0
    # Velocity + yaw: heading from yaw, speed from |v|.
    frames = _stream(
        conn,
        300,
        lambda: h.setpoint_local(conn, h.MASK_VELOCITY_YAW, vel=(0.5, 0.0, 0.0), yaw=math.radians(180.0)),
    )
    lpn = frames[-1][-1]
    att = [m for m in frames[-1] if m.get_type() == "ATTITUDE"][-1]
    assert abs(math.hypot(lpn.vx, lpn.vy) - 0.5) < 0.03
    assert abs(math.degrees(att.yaw) % 360.0 - 180.0) < 3.0
    # Stop streaming: still GUIDED 2.5 s later, LOITER (with a STATUSTEXT) by 3.5 s.
    quiet = _stream(conn, 25, None)
    hbs = [m for f in quiet for m in f if m.get_type() == "HEARTBEAT"]
    assert hbs and all(m.custom_mode == h.ROVER["GUIDED"] for m in hbs)
    later = _stream(conn, 10, None)
    texts = [m.text for f in later for m in f if m.get_type() == "STATUSTEXT"]
    assert any("target not received last 3 secs, loitering" in t for t in texts), texts
    hb = h.tick_until(conn, "HEARTBEAT", max_frames=15)
    assert hb.custom_mode == h.ROVER["LOITER"]
    # Loiter keeps station: after 40 s it is within LOIT_RADIUS (2 m) of where it gave up.
    give_up = later[-1][-1]
    for _ in range(400):
        lpn = h.tick(conn)
    assert math.hypot(lpn.x - give_up.x, lpn.y - give_up.y) < 2.0 + 1.0


def test_global_position_target_reached_then_rtl_home(processes):
    _, conn = _guided_boat(processes)
    gpi = h.tick_until(conn, "GLOBAL_POSITION_INT", max_frames=5)
    # 15 m north, 10 m east of home (flat earth: 1e-7 deg lat = 1.11 cm).
    lat = gpi.lat + int(round(15.0 / 111_000.0 * 1e7))
    lon = gpi.lon + int(round(10.0 / (111_320.0 * math.cos(math.radians(38.6936))) * 1e7))

    def send():
        conn.mav.set_position_target_global_int_send(
            0,
            conn.target_system,
            1,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            h.MASK_POSITION,
            lat,
            lon,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    frames = _stream(conn, 900, send)
    lpn = frames[-1][-1]
    assert math.hypot(lpn.x - 15.0, lpn.y - 10.0) < 1.0 + 0.2  # WP_RADIUS, then station keeping
    assert math.hypot(lpn.vx, lpn.vy) < 0.15
    assert h.command(conn, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(900):
        lpn = h.tick(conn)
    assert math.hypot(lpn.x, lpn.y) < 2.0  # LOIT_RADIUS around home
    hb = h.tick_until(conn, "HEARTBEAT", max_frames=15)
    assert hb.custom_mode == h.ROVER["RTL"] and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_bad_setpoints_are_ignored_with_rate_limited_statustext(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    # Outside GUIDED (boots in HOLD): 15 setpoints in 1.5 s of sim time -> one STATUSTEXT.
    frames = _stream(conn, 15, lambda: h.setpoint_local(conn, h.MASK_VELOCITY, vel=(1.0, 0.0, 0.0)))
    texts = [m.text for f in frames for m in f if m.get_type() == "STATUSTEXT"]
    assert len([t for t in texts if "not in GUIDED" in t]) == 1, texts
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    assert h.arm(conn) == mavlink.MAV_RESULT_ACCEPTED
    bad = [
        (h.MASK_VELOCITY, (0, 0, 0), (math.nan, 1.0, 0.0)),
        (h.MASK_POSITION, (math.inf, 0.0, 0.0), (0, 0, 0)),
        (h.MASK_VELOCITY, (0, 0, 0), (5000.0, 0.0, 0.0)),
        (h.MASK_POSITION, (1e9, 0.0, 0.0), (0, 0, 0)),
    ]
    texts = []
    for mask, pos, vel in bad:
        for msg in h.frame_messages(conn, lambda m=mask, p=pos, v=vel: h.setpoint_local(conn, m, p, v)):
            if msg.get_type() == "STATUSTEXT":
                texts.append(msg.text)
    assert any("non-finite" in t for t in texts) and any("absurd" in t for t in texts), texts
    # Nothing was taken: the boat keeps station where it is.
    for _ in range(50):
        lpn = h.tick(conn)
    assert math.hypot(lpn.x, lpn.y) < 0.5 and math.hypot(lpn.vx, lpn.vy) < 0.1
    hb = h.tick_until(conn, "HEARTBEAT", max_frames=15)
    assert hb.custom_mode == h.ROVER["GUIDED"]
