"""The coordination state one agent broadcasts to its neighbours each control period, and its wire format.

Wire format (little-endian, schema 2): 61 bytes + vehicle id (+ 8 per optional field):

    magic  "CS"          2 s
    schema u8            1
    flags  u8            bit 0: north/east present, bit 1: speed present, bit 2: vn/ve present,
                         bit 3: down present, bit 4: nav_std present
    seq    u32           sender's frame counter when the state was taken (one per control period from 0;
                         with event-triggered broadcasting some numbers are never sent)
    segment u32          path segment index the vehicle is on (gamma is per segment, eq. 71-72)
    gamma, gamma_rate    2 x f64: progress on that segment and its rate [1/s], both of THAT segment (on a
                         switch frame the rate is the new segment's, from the along-track speed)
    theta_s, theta_rate  2 x f64: whole-path progress on the fleet's schedule [s] and its rate [s/s]
                         (groundstation.coordination.schedule): continuous across switches
    z                    f64: the coordination law's integrator state (PI consensus, 0 without one)
    sim_time_s           f64: the sender's simulation time when the state was taken
    [north_m, east_m]    2 x f64 (flag bit 0)
    [speed_mps]          f64     (flag bit 1)
    [vn_mps, ve_mps]     2 x f64 (flag bit 2): NED velocity, for the safety layer
    [down_m]             f64     (flag bit 3): NED down, for the safety layer (3-D separation)
    [nav_std_m]          f64     (flag bit 4): the sender's horizontal position uncertainty [m, 1 sigma]
                         (its GNSS's reported accuracy while it navigates on its estimator), for the
                         safety layer's margin (groundstation.safety.filter, S4g); absent: exact
    id_len u8, vehicle_id utf-8

Schema 1 (no theta, no z) is refused: a schema-1 sender's gamma_rate on a switch frame belonged to the
previous segment, which neighbour prediction then extrapolated (issue 10).

Floats travel as f64 so a state decodes to exactly the numbers that were sent (lockstep runs in one process
and across processes then agree bit for bit). A reader rejects any other magic or schema with
``CoordStateError``.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

SCHEMA = 2
_MAGIC = b"CS"
_HEAD = struct.Struct("<2sBBIIdddddd")
_F64 = struct.Struct("<d")
_NE = struct.Struct("<dd")
_FLAG_NE = 0x01
_FLAG_SPEED = 0x02
_FLAG_VEL = 0x04
_FLAG_DOWN = 0x08
_FLAG_NAV_STD = 0x10
_U32_MAX = 2**32 - 1
_ID_FORBIDDEN = set("/*$?#@ ")


class CoordStateError(ValueError):
    """A coordination-state payload or field is invalid: the message names the field and what is accepted."""


def check_key_chunk(name: str, value: object) -> str:
    """A mission or vehicle id must be one non-empty Zenoh key chunk: no '/', wildcards or spaces."""
    if not isinstance(value, str) or not value or _ID_FORBIDDEN & set(value) or len(value.encode()) > 255:
        raise CoordStateError(
            f"{name} must be a non-empty string of at most 255 bytes without '/', '*', '$', '?', '#', '@' "
            f"or spaces (it is a Zenoh key chunk), got {value!r}"
        )
    return value


def _finite(name: str, value: object, optional: bool = False) -> None:
    if optional and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CoordStateError(f"CoordState.{name} must be a finite number, got {value!r}")


def _count(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= _U32_MAX:
        raise CoordStateError(f"CoordState.{name} must be an int in [0, 2**32 - 1], got {value!r}")


@dataclass(frozen=True)
class CoordState:
    """Coordination state of one vehicle at one control period.

    gamma: path parameter on the current segment (eq. 71-72), gamma_rate: its time derivative (1/s) on
    that segment, sim_time_s: the sender's simulation time when the state was taken, seq: its frame
    counter. theta_s / theta_rate: progress on the fleet's schedule [s] and its rate; z: the law's
    integrator state. Optional: north_m/east_m (NED position, both or neither), speed_mps, vn_mps/ve_mps,
    down_m (the last three for the safety layer, groundstation.safety).
    """

    vehicle_id: str
    segment: int
    gamma: float
    gamma_rate: float
    sim_time_s: float
    seq: int
    schema: int = SCHEMA
    north_m: float | None = None
    east_m: float | None = None
    speed_mps: float | None = None
    theta_s: float = 0.0
    theta_rate: float = 0.0
    z: float = 0.0
    vn_mps: float | None = None
    ve_mps: float | None = None
    down_m: float | None = None
    nav_std_m: float | None = None

    def __post_init__(self) -> None:
        if not _plainly_valid(self):  # the common case in a few type checks and one sum; else name the field
            self._validate()

    def _validate(self) -> None:
        check_key_chunk("CoordState.vehicle_id", self.vehicle_id)
        _count("segment", self.segment)
        _count("seq", self.seq)
        _finite("gamma", self.gamma)
        _finite("gamma_rate", self.gamma_rate)
        _finite("sim_time_s", self.sim_time_s)
        _finite("north_m", self.north_m, optional=True)
        _finite("east_m", self.east_m, optional=True)
        _finite("speed_mps", self.speed_mps, optional=True)
        for name in ("theta_s", "theta_rate", "z"):
            _finite(name, getattr(self, name))
        _finite("vn_mps", self.vn_mps, optional=True)
        _finite("ve_mps", self.ve_mps, optional=True)
        _finite("down_m", self.down_m, optional=True)
        _finite("nav_std_m", self.nav_std_m, optional=True)
        if self.nav_std_m is not None and self.nav_std_m < 0.0:
            raise CoordStateError(f"CoordState.nav_std_m must be >= 0 m, got {self.nav_std_m!r}")
        if (self.north_m is None) != (self.east_m is None):
            raise CoordStateError("CoordState.north_m and east_m go together: give both or neither")
        if (self.vn_mps is None) != (self.ve_mps is None):
            raise CoordStateError("CoordState.vn_mps and ve_mps go together: give both or neither")
        if self.schema != SCHEMA:
            raise CoordStateError(
                f"CoordState.schema {self.schema!r} is not supported; this build writes {SCHEMA}"
            )


_VALID_IDS: set[str] = set()  # vehicle ids check_key_chunk accepted (a few per mission; bounded below)
_OPTIONAL = ("north_m", "east_m", "speed_mps", "vn_mps", "ve_mps", "down_m", "nav_std_m")


def _plainly_valid(s: CoordState) -> bool:
    """True only for a state ``CoordState._validate`` accepts: an id accepted before, counts that are ints
    in range, every number a float (or an absent optional one) and their sum finite (a NaN or an infinity
    anywhere makes it non-finite; an overflowing sum of finite numbers only sends it to the full check),
    the pairs paired and this schema. False sends it to ``_validate``, which names what is wrong."""
    if s.vehicle_id not in _VALID_IDS:
        try:
            check_key_chunk("CoordState.vehicle_id", s.vehicle_id)
        except CoordStateError:
            return False
        if len(_VALID_IDS) < 4096:
            _VALID_IDS.add(s.vehicle_id)
    if type(s.segment) is not int or type(s.seq) is not int:
        return False
    if not (0 <= s.segment <= _U32_MAX and 0 <= s.seq <= _U32_MAX):
        return False
    if not (type(s.gamma) is type(s.gamma_rate) is type(s.sim_time_s) is float
            and type(s.theta_s) is type(s.theta_rate) is type(s.z) is float):
        return False
    total = s.gamma + s.gamma_rate + s.sim_time_s + s.theta_s + s.theta_rate + s.z
    for name in _OPTIONAL:
        v = getattr(s, name)
        if v is not None:
            if type(v) is not float:
                return False
            total += v
    return (
        math.isfinite(total)
        and (s.north_m is None) == (s.east_m is None)
        and (s.vn_mps is None) == (s.ve_mps is None)
        and (s.nav_std_m is None or s.nav_std_m >= 0.0)
        and s.schema == SCHEMA
    )


def encode(state: CoordState) -> bytes:
    flags = 0
    tail = b""
    if state.north_m is not None:
        flags |= _FLAG_NE
        tail += _NE.pack(state.north_m, state.east_m)
    if state.speed_mps is not None:
        flags |= _FLAG_SPEED
        tail += _F64.pack(state.speed_mps)
    if state.vn_mps is not None:
        flags |= _FLAG_VEL
        tail += _NE.pack(state.vn_mps, state.ve_mps)
    if state.down_m is not None:
        flags |= _FLAG_DOWN
        tail += _F64.pack(state.down_m)
    if state.nav_std_m is not None:
        flags |= _FLAG_NAV_STD
        tail += _F64.pack(state.nav_std_m)
    vid = state.vehicle_id.encode()
    head = _HEAD.pack(
        _MAGIC,
        SCHEMA,
        flags,
        state.seq,
        state.segment,
        state.gamma,
        state.gamma_rate,
        state.theta_s,
        state.theta_rate,
        state.z,
        state.sim_time_s,
    )
    return head + tail + bytes((len(vid),)) + vid


def decode(payload: bytes) -> CoordState:
    """Parse one payload; raises ``CoordStateError`` (never anything else) on garbage or a foreign schema."""
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise CoordStateError(f"payload must be bytes, got {type(payload).__name__}")
    data = bytes(payload)
    if len(data) < _HEAD.size + 1:
        raise CoordStateError(f"payload of {len(data)} bytes is too short for a coordination state")
    magic, schema, flags, seq, segment, gamma, gamma_rate, theta_s, theta_rate, z, sim_time_s = (
        _HEAD.unpack_from(data, 0)
    )
    if magic != _MAGIC:
        raise CoordStateError(
            f"payload does not start with {_MAGIC!r} (got {magic!r}): not a coordination state"
        )
    if schema != SCHEMA:
        raise CoordStateError(
            f"coordination-state schema {schema} is not supported; this build reads {SCHEMA}"
        )
    if flags & ~(_FLAG_NE | _FLAG_SPEED | _FLAG_VEL | _FLAG_DOWN | _FLAG_NAV_STD):
        raise CoordStateError(f"unknown flag bits 0x{flags:02x} in a schema-{SCHEMA} coordination state")
    pos = _HEAD.size
    north = east = speed = vn = ve = down = nav_std = None
    try:
        if flags & _FLAG_NE:
            north, east = _NE.unpack_from(data, pos)
            pos += _NE.size
        if flags & _FLAG_SPEED:
            (speed,) = _F64.unpack_from(data, pos)
            pos += _F64.size
        if flags & _FLAG_VEL:
            vn, ve = _NE.unpack_from(data, pos)
            pos += _NE.size
        if flags & _FLAG_DOWN:
            (down,) = _F64.unpack_from(data, pos)
            pos += _F64.size
        if flags & _FLAG_NAV_STD:
            (nav_std,) = _F64.unpack_from(data, pos)
            pos += _F64.size
        id_len = data[pos]
    except (struct.error, IndexError):
        raise CoordStateError("coordination-state payload is truncated in its optional fields") from None
    pos += 1
    if len(data) != pos + id_len:
        raise CoordStateError(
            f"coordination-state payload is {len(data)} bytes, its header says {pos + id_len}: "
            "truncated or padded"
        )
    try:
        vehicle_id = data[pos:].decode()
    except UnicodeDecodeError:
        raise CoordStateError("coordination-state vehicle_id is not valid UTF-8") from None
    return CoordState(
        vehicle_id=vehicle_id,
        segment=segment,
        gamma=gamma,
        gamma_rate=gamma_rate,
        sim_time_s=sim_time_s,
        seq=seq,
        north_m=north,
        east_m=east,
        speed_mps=speed,
        theta_s=theta_s,
        theta_rate=theta_rate,
        z=z,
        vn_mps=vn,
        ve_mps=ve,
        down_m=down,
        nav_std_m=nav_std,
    )
