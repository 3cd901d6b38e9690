"""Failsafes of a real SITL process, timed on its sim time in lockstep (docs/sitl.md, "Failsafes").

Each test lets the trouble start at a known frame (the last GCS heartbeat, the last RC override,
arming with a low battery, crossing the fence) and runs frames until the vehicle acts, read from
its HEARTBEAT and STATUSTEXT. The expected delay is ArduPilot's (docs/reference/ardupilot.md §11);
the tolerance is the period of the scheduler task that checks (3 Hz GCS check on Copter, 10 Hz on
Rover, the 10 Hz battery monitor) plus one 100 ms frame, because a frame's messages are stamped
with the frame's end. Then DO_FLIGHTTERMINATION and PREFLIGHT_REBOOT_SHUTDOWN. Budget: ~15 s wall.
"""

from __future__ import annotations

import math

from tests.integration import sitl_helpers as h

mavlink = h.mavlink
FRAME_S = 0.1


def _set(conn, name: str, value: float) -> float:
    conn.mav.param_set_send(conn.target_system, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
    return h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == name, what=name).param_value


def _heartbeat(conn) -> None:
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def _frames_until(conn, cond, *, send=None, max_frames: int = 200) -> tuple[float, list]:
    """Run frames until a message meets ``cond``; (that frame's end time, the messages so far)."""
    seen: list = []
    for _ in range(max_frames):
        msgs = h.frame_messages(conn, send)
        seen += msgs
        if any(cond(m) for m in msgs):
            return msgs[-1].time_boot_ms / 1000.0, seen
    raise AssertionError(f"nothing met the condition within {max_frames} frames")


def _text(m, text: str, prefix: bool = False) -> bool:
    return m.get_type() == "STATUSTEXT" and (m.text.startswith(text) if prefix else m.text == text)


def _after(seen: list, cond) -> list:
    """The messages after the first that meets ``cond`` (those sent once the vehicle acted)."""
    i = next(i for i, m in enumerate(seen) if cond(m))
    return seen[i + 1:]


def _mode(m, mode: int) -> bool:
    return m.get_type() == "HEARTBEAT" and m.custom_mode == mode


def _mode_follows(conn, seen: list, mode: int) -> None:
    """The mode the failsafe set shows in the next HEARTBEAT (sent at 1 Hz): one already seen in the
    frame that acted, or the first within 1 s and a frame after it."""
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    if not (beats and _mode(beats[-1], mode)):
        _, more = _frames_until(conn, lambda m: m.get_type() == "HEARTBEAT", max_frames=11)
        beats = [m for m in more if m.get_type() == "HEARTBEAT"]
    assert beats[-1].custom_mode == mode, (beats[-1].custom_mode, mode)


def test_quad_gcs_failsafe_rtl_5_s_after_the_last_heartbeat_then_flight_termination(processes):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    assert _set(conn, "FS_GCS_ENABLE", 1) == 1
    assert h.set_mode(conn, h.COPTER["GUIDED"]) == 0 and h.arm(conn) == 0
    assert h.command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 5.0) == 0

    def hb_tick() -> None:
        _heartbeat(conn)
        h.setpoint_local(conn, h.MASK_TICK)

    h.tick_until(conn, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 4500, send=hb_tick, max_frames=100)
    last = h.frame_messages(conn, hb_tick)[-1].time_boot_ms / 1000.0 - FRAME_S  # handled at the frame's start
    t, seen = _frames_until(conn, lambda m: _text(m, "GCS Failsafe"), max_frames=80)
    # FS_GCS_TIMEOUT 5 s, checked at 3 Hz (Copter's three_hz_loop): after 5 s, within 1/3 s and a frame.
    assert 5.0 < t - last <= 5.0 + 1.0 / 3.0 + FRAME_S + 1e-6, t - last
    _mode_follows(conn, _after(seen, lambda m: _text(m, "GCS Failsafe")), h.COPTER["RTL"])

    _, seen = _frames_until(conn, lambda m: _text(m, "GCS Failsafe Cleared"), send=hb_tick, max_frames=10)
    before = [m for m in seen if m.get_type() == "GLOBAL_POSITION_INT"][-1].relative_alt
    assert h.command(conn, mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1) == mavlink.MAV_RESULT_ACCEPTED
    _, seen = _frames_until(conn, lambda m: m.get_type() == "GLOBAL_POSITION_INT"
                            and m.relative_alt < before - 2000, send=hb_tick, max_frames=20)
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    assert beats and not beats[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # motors off: it falls


def test_boat_rc_failsafe_holds_2_s_after_the_last_override(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == 0 and h.arm(conn) == 0

    def rc_tick() -> None:
        conn.mav.rc_channels_override_send(sitl.sysid, 1, 0xFFFF, 0xFFFF, 1500, *([0xFFFF] * 5), *([0] * 10))
        h.setpoint_local(conn, h.MASK_TICK)

    for _ in range(10):
        msgs = h.frame_messages(conn, rc_tick)
    last = msgs[-1].time_boot_ms / 1000.0 - FRAME_S
    t, seen = _frames_until(conn, lambda m: _mode(m, h.ROVER["HOLD"]), max_frames=40)
    # radio_failsafe_check: no RC for 0.5 s fails; failsafe_trigger acts after FS_TIMEOUT 1.5 s (each a
    # strict ">", a 10 ms step each), seen at a frame's end.
    assert 2.0 < t - last <= 2.0 + 0.02 + FRAME_S + 1e-6, t - last
    assert any(_text(m, "Radio Failsafe") for m in seen)


def test_boat_battery_failsafe_after_batt_low_timer_and_the_fence_rtl(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    assert _set(conn, "BATT_LOW_VOLT", 20.0) == 20.0  # above a 4S pack's 16.8 V: low from the start
    assert _set(conn, "BATT_LOW_TIMER", 2) == 2
    assert _set(conn, "BATT_FS_LOW_ACT", 2) == 2  # Hold
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == 0
    armed_at = h.tick(conn).time_boot_ms / 1000.0
    assert h.arm(conn) == 0
    t, seen = _frames_until(conn, lambda m: _text(m, "Battery 1 is low", prefix=True),
                            max_frames=60)
    # Checked at 10 Hz while armed: the first read starts the timer, it must exceed BATT_LOW_TIMER.
    assert 2.0 < t - armed_at <= 2.0 + 2 * 0.1 + FRAME_S + 1e-6, t - armed_at
    _mode_follows(conn, _after(seen, lambda m: _text(m, "Battery 1 is low", prefix=True)), h.ROVER["HOLD"])
    sys_status = h.tick_until(conn, "SYS_STATUS", max_frames=11)  # 1 Hz in EXTENDED_STATUS
    assert not sys_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_BATTERY

    # The fence: a circle of FENCE_RADIUS 30 m around home; RTL (FENCE_ACTION 1) on crossing it.
    assert _set(conn, "BATT_FS_LOW_ACT", 0) == 0
    assert _set(conn, "FENCE_RADIUS", 30) == 30 and _set(conn, "FENCE_ENABLE", 1) == 1
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == 0

    def north() -> None:
        h.setpoint_local(conn, h.MASK_VELOCITY, vel=(1.0, 0.0, 0.0))

    breached = lambda m: _text(m, "Circle fence breached")  # noqa: E731
    t, seen = _frames_until(conn, breached, send=north, max_frames=600)
    at = [m for m in seen if m.get_type() == "LOCAL_POSITION_NED"][-1]
    # Checked at 10 Hz (Rover's fence_check): past 30 m by less than 0.2 s of travel at 1 m/s.
    assert 30.0 <= math.hypot(at.x, at.y) <= 30.0 + 0.2 * 1.05, (at.x, at.y)
    assert any(m.get_type() == "FENCE_STATUS" and m.breach_status == 1 for m in seen)
    _mode_follows(conn, _after(seen, breached), h.ROVER["RTL"])
    # The next SYS_STATUS (1 Hz) reports the fence unhealthy while the boat is still outside.
    _, seen = _frames_until(conn, lambda m: m.get_type() == "SYS_STATUS", max_frames=11)
    at = [m for m in seen if m.get_type() == "LOCAL_POSITION_NED"][-1]
    health = [m for m in seen if m.get_type() == "SYS_STATUS"][-1].onboard_control_sensors_health
    assert math.hypot(at.x, at.y) > 30.0, (at.x, at.y)  # still outside (turning back at 1 m/s)
    assert not health & mavlink.MAV_SYS_STATUS_GEOFENCE


def test_reboot_restarts_the_firmware_in_place_keeping_parameters_and_a_new_sysid(processes, tmp_path):
    sitl = h.start_sitl(processes, "quad", "--lockstep", "--state-dir", str(tmp_path))
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    assert _set(conn, "RTL_ALT", 2500) == 2500
    assert _set(conn, "SYSID_THISMAV", 7) == 7  # takes effect at the reboot, as in ArduPilot
    assert h.command(conn, mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == mavlink.MAV_RESULT_ACCEPTED
    conn.target_system = 7  # the new firmware answers (and takes its clock ticks) as system 7
    rebooted = h.tick(conn).time_boot_ms / 1000.0
    hb = h.tick_until(conn, "HEARTBEAT", max_frames=11)  # 1 Hz
    assert hb.get_srcSystem() == 7 and hb.custom_mode == h.COPTER["STABILIZE"]  # boot mode, same TCP link
    conn.mav.param_request_read_send(7, 1, b"RTL_ALT", -1)
    assert h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "RTL_ALT", sysid=7).param_value == 2500
    # A new boot: the EKF is up 2 s later, not at once.
    ready = h.tick_until(conn, "SYS_STATUS", lambda m: m.onboard_control_sensors_health
                         & mavlink.MAV_SYS_STATUS_PREARM_CHECK, max_frames=40)
    assert ready.get_srcSystem() == 7
    t = h.tick(conn).time_boot_ms / 1000.0
    assert t - rebooted >= 2.0 - FRAME_S
