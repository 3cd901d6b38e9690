"""What a ground station or a pilot sends to steer the vehicle: COMMAND_LONG / COMMAND_INT (exactly
one COMMAND_ACK each), SET_MODE, the guided setpoints, RC_CHANNELS_OVERRIDE, MANUAL_CONTROL, and the
HEARTBEATs the GCS failsafe watches. The firmware decides; these handlers decode, route and answer.

Link-level commands (message intervals and requests) are answered here, the rest by the firmware's
command table (autopilot/firmware/commands.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.setpoints import FORCE_SET, IGNORE_ALL
from autopilot.mavlink.guards import INT32_MAX, message_name

if TYPE_CHECKING:
    from autopilot.mavlink.endpoint import MavlinkEndpoint
    from autopilot.mavlink.links import Link


def on_command_long(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    _command(ep, link, msg, msg.command, p, None)


def on_command_int(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
    _command(ep, link, msg, msg.command, p, msg.frame)


def _command(
    ep: MavlinkEndpoint, link: Link, msg: Any, cmd: int, p: tuple[float, ...], frame: int | None
) -> None:
    after: Callable[[], None] | None = None
    if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
        result = _set_message_interval(ep, link, p[0], p[1])
    elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
        result, after = _get_message_interval(ep, link, p[0])
    elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
        result, after = _request_message(ep, link, p[0])
    elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        result, after = _request_message(ep, link, float(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
        result, after = _request_message(ep, link, float(mavlink.MAVLINK_MSG_ID_HOME_POSITION))
    else:
        result = ep.fw.command(cmd, p, frame)
    ack = link.mav.command_ack_encode(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
    ep.reply(link, ack)
    if after is not None:
        after()


def _set_message_interval(ep: MavlinkEndpoint, link: Link, msg_id: float, interval_us: float) -> int:
    name = message_name(msg_id)
    if name is None or name == "AUTOPILOT_VERSION":
        return mavlink.MAV_RESULT_DENIED
    # An interval GET_MESSAGE_INTERVAL could not report, or a rate above 1 kHz: DENIED (streams.py).
    if not link.streams.set_interval(name, interval_us, ep.now_s):
        return mavlink.MAV_RESULT_DENIED
    return mavlink.MAV_RESULT_ACCEPTED


def _get_message_interval(
    ep: MavlinkEndpoint, link: Link, msg_id: float
) -> tuple[int, Callable[[], None] | None]:
    name = message_name(msg_id)
    if name is None:
        return mavlink.MAV_RESULT_DENIED, None
    interval = link.streams.interval_s(name)
    us = min(int(round(interval * 1e6)), INT32_MAX) if interval > 0 else -1
    mid = int(msg_id)
    return mavlink.MAV_RESULT_ACCEPTED, lambda: ep.reply(link, link.mav.message_interval_encode(mid, us))


def _request_message(ep: MavlinkEndpoint, link: Link, msg_id: float) -> tuple[int, Callable[[], None] | None]:
    name = message_name(msg_id)
    if name is None:
        return mavlink.MAV_RESULT_DENIED, None
    return mavlink.MAV_RESULT_ACCEPTED, lambda: ep.send_fresh(link, name)


def on_set_mode(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if msg.target_system not in (0, ep.sysid):
        return
    if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        result = ep.fw.set_mode(int(msg.custom_mode))
    else:
        result = mavlink.MAV_RESULT_DENIED
    # ArduPilot answers SET_MODE with a COMMAND_ACK whose command is the message id (11).
    ep.reply(link, link.mav.command_ack_encode(mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                               msg.get_srcSystem(), msg.get_srcComponent()))


def on_setpoint_local(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    if (msg.type_mask & IGNORE_ALL) != IGNORE_ALL:
        ep.fw.setpoint_local(msg.coordinate_frame, msg.type_mask & ~FORCE_SET, (msg.x, msg.y, msg.z),
                             (msg.vx, msg.vy, msg.vz), msg.yaw, msg.yaw_rate)
        ep.drain_firmware()
    if ep.on_setpoint is not None:
        ep.on_setpoint()


def on_setpoint_global(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    if (msg.type_mask & IGNORE_ALL) != IGNORE_ALL:
        ep.fw.setpoint_global(msg.coordinate_frame, msg.type_mask & ~FORCE_SET, msg.lat_int, msg.lon_int,
                              msg.alt, (msg.vx, msg.vy, msg.vz), msg.yaw, msg.yaw_rate)
        ep.drain_firmware()
    if ep.on_setpoint is not None:
        ep.on_setpoint()


def on_heartbeat(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    ep.fw.heartbeat_from(msg.get_srcSystem())


def on_rc_channels_override(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    values = [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]
    ep.fw.rc_override(msg.get_srcSystem(), values)


def on_manual_control(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    ep.fw.manual_control(msg.get_srcSystem(), msg.target, ep.sysid, (msg.x, msg.y, msg.z, msg.r))


CONTROL_HANDLERS = {
    "COMMAND_LONG": on_command_long,
    "COMMAND_INT": on_command_int,
    "SET_MODE": on_set_mode,
    "SET_POSITION_TARGET_LOCAL_NED": on_setpoint_local,
    "SET_POSITION_TARGET_GLOBAL_INT": on_setpoint_global,
    "HEARTBEAT": on_heartbeat,
    "RC_CHANNELS_OVERRIDE": on_rc_channels_override,
    "MANUAL_CONTROL": on_manual_control,
}
