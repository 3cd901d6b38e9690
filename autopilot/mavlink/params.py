"""The parameter microservice: PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET, answered as
ArduPilot's GCS_Param.cpp answers them (docs/reference/ardupilot.md §10):

- a list is every PARAM_VALUE with its index, after the banner;
- a read by name (index -1) is answered with index -1 (65535 in PARAM_VALUE's uint16), a read by
  index with that index; an
  unknown name or index gets PARAM_ERROR (DOES_NOT_EXIST, ArduPilot since Oct 2025; older
  versions stay silent);
- a set is echoed to every link with index -1 (65535) and the value now in force; NaN and infinities are
  refused with PARAM_ERROR (VALUE_OUT_OF_RANGE) and the old value echoed; an unknown name gets
  PARAM_ERROR (DOES_NOT_EXIST); a value outside the range is stored at the nearest bound and a
  STATUSTEXT says so (ArduPilot would store it as given).

Values travel as float32 in the parameter's own unit (``ParameterTable.value_at``), integer types
cast to float as ArduPilot does (not byte-wise).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.parameters import ParameterTable

NO_INDEX = 0xFFFF  # ArduPilot's -1 in PARAM_VALUE.param_index (uint16)

if TYPE_CHECKING:
    from autopilot.mavlink.endpoint import MavlinkEndpoint
    from autopilot.mavlink.links import Link


def param_value(mav: Any, params: ParameterTable, index: int, reported_index: int | None = None) -> Any:
    """PARAM_VALUE for parameter number ``index`` (sent with ``reported_index``, default ``index``)."""
    spec = params.spec_at(index)
    return mav.param_value_encode(
        spec.name.encode("ascii"), params.value_at(index), spec.mav_type, len(params),
        index if reported_index is None else reported_index,
    )


def param_name(raw: Any) -> str:
    """A param_id field as text (NUL-padded bytes or str)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]


def _id(name: str) -> bytes:
    return name.encode("ascii", "replace")[:16]


def _error(ep: MavlinkEndpoint, link: Link, msg: Any, name: bytes, index: int, error: int) -> None:
    ep.reply(link, link.mav.param_error_encode(msg.get_srcSystem(), msg.get_srcComponent(), name, index,
                                               error))


def on_request_list(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    ep.send_banner(link)  # "requesting parameters is a convenient way to get extra information"
    params = ep.fw.params
    for i in range(len(params)):
        ep.reply(link, param_value(link.mav, params, i))


def on_request_read(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    params = ep.fw.params
    index = msg.param_index
    if index == -1:  # by name; any other index by number
        name = param_name(msg.param_id)
        if name not in params:
            _error(ep, link, msg, _id(name), -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return
        ep.reply(link, param_value(link.mav, params, params.index_of(name), NO_INDEX))
        return
    if not 0 <= index < len(params):
        _error(ep, link, msg, b"", index, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        return
    ep.reply(link, param_value(link.mav, params, index))


def on_set(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
    if not ep.for_us(msg):
        return
    name = param_name(msg.param_id)
    params = ep.fw.params
    if name not in params:
        _error(ep, link, msg, _id(name), -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        return
    ok, reason = params.set(name, float(msg.param_value))
    if not ok:
        ep.fw.say(f"Param refused: {reason}", mavlink.MAV_SEVERITY_WARNING)
        _error(ep, link, msg, name.encode("ascii"), -1, mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
    elif reason:
        ep.fw.say(reason, mavlink.MAV_SEVERITY_WARNING)
    index = params.index_of(name)
    ep.broadcast(lambda mav: param_value(mav, params, index, NO_INDEX))


PARAM_HANDLERS = {
    "PARAM_REQUEST_LIST": on_request_list,
    "PARAM_REQUEST_READ": on_request_read,
    "PARAM_SET": on_set,
}
