"""MAVLink 2 signing as ArduPilot does it: one key, one timestamp and one table of incoming
streams per vehicle, shared by every link.

ArduPilot (libraries/GCS_MAVLink/GCS_Signing.cpp) points every channel's signing state at one
``mavlink_signing_t`` and one static ``mavlink_signing_streams_t``, so a frame accepted on one port
is a replay on every other. The MAVLink C library (``mavlink_signature_check``) checks the signature
first, then the stream: a known stream must move forward, a new one is taken only if its timestamp
is at most 60 s behind the vehicle's and while fewer than 16 streams are known. The vehicle's
timestamp never goes back: it follows the wall clock (ArduPilot moves it up on GPS time), every
accepted frame's timestamp, and one tick per frame sent; it is saved every 30 s and, after a
restart, resumes one minute past what was saved, so nothing signed before the restart can be
replayed after it. docs/reference/ardupilot.md §9 has the sources; docs/sitl.md what differs.

pymavlink's own ``check_signature`` records a stream's timestamp before it checks the signature and
keeps any number of streams, so a forged frame could block a stream and a flood of them grow
memory; ``VehicleMAVLink`` (links.py) routes the check here instead.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.storage import StorageError, VehicleStore

# Unsigned messages accepted on insecure links under signing (ArduPilot GCS_Signing.cpp).
UNSIGNED_OK = {mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO}
SIGNING_EPOCH_S = 1420070400  # 2015-01-01, the signing timestamp's origin
TICKS_PER_S = 100_000  # the timestamp counts 10 us units
NEW_STREAM_LIMIT_TICKS = 60 * TICKS_PER_S  # MAVLINK_SIGNING_TIMESTAMP_LIMIT (60 s), mavlink_helpers.h
MAX_STREAMS = 16  # MAVLINK_MAX_SIGNING_STREAMS, mavlink_types.h
SAVE_EVERY_S = 30.0  # GCS_MAVLINK::save_signing_timestamp
RESTART_JUMP_TICKS = 60 * TICKS_PER_S  # GCS_MAVLINK::load_signing_key: saved + 1 minute
MAX_TIMESTAMP = (1 << 48) - 1  # six bytes on the wire
SECTION = "signing"  # the vehicle store's section: {"timestamp": int, "key": hex (SETUP_SIGNING only)}


def signing_key_from_text(text: str) -> bytes:
    """The 32-byte signing key: 64 hex digits are the raw key; anything else is a passphrase,
    hashed with SHA-256 as MAVProxy's ``signing setup <passphrase>`` does."""
    text = text.strip()
    if not text:
        raise ValueError("signing key is empty; give a passphrase or 64 hex digits")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def signing_timestamp_at(unix_s: float) -> int:
    """The signing timestamp (10 us units since 2015-01-01) of a wall-clock time."""
    return int((max(unix_s, SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * TICKS_PER_S)


def signing_timestamp_now() -> int:
    return signing_timestamp_at(time.time())


def accept_all(mav: Any, msg_id: int) -> bool:
    return True


def accept_radio(mav: Any, msg_id: int) -> bool:
    return msg_id in UNSIGNED_OK


class VehicleSigning:
    """The vehicle's signing state: key (None = signing off), timestamp, incoming streams.

    ``store`` keeps the timestamp (and a key installed by SETUP_SIGNING) across restarts;
    ``clock`` gives wall time in seconds since 1970 and ``monotonic`` paces the saves (a test may
    pass its own)."""

    def __init__(
        self,
        key: bytes | None,
        store: VehicleStore,
        clock: Callable[[], float] = time.time,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.store = store
        self.clock = clock
        self.monotonic = monotonic
        self.streams: dict[tuple[int, int, int], int] = {}  # (sysid, compid, link id) -> last timestamp
        self.accepted = 0
        self.bad_signature = 0
        self.replayed = 0
        self.old_stream = 0
        self.too_many_streams = 0
        saved, stored_key = self._load()
        # A key given on the command line wins over one a client installed earlier.
        self.key = key if key is not None else stored_key
        self._key_from_client = key is None and stored_key is not None
        now = signing_timestamp_at(clock())
        # One tick past ArduPilot's jump: a frame accepted just before the save (whose timestamp we
        # took as ours) cannot pass as a new stream even before we have sent anything.
        self.timestamp = max(now, saved + RESTART_JUMP_TICKS + 1) if saved else now
        self._saved = saved
        self._saved_at = self.monotonic()
        if self.key is not None:
            self.save()  # as ArduPilot on boot: and a state dir we cannot write fails now, not later

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def _load(self) -> tuple[int, bytes | None]:
        section = self.store.get(SECTION)
        if section is None:
            return 0, None
        where = f"{self.store.path or 'the vehicle state'}: section {SECTION!r}"
        fix = "start with --wipe to replace it"
        if not isinstance(section, dict):
            raise StorageError(f"{where} is not a table; {fix}")
        ts = section.get("timestamp", 0)
        if isinstance(ts, bool) or not isinstance(ts, int) or not 0 <= ts <= MAX_TIMESTAMP:
            raise StorageError(f"{where}: timestamp {ts!r} is not an integer in 0..2^48-1; {fix}")
        text = section.get("key")
        key = None
        if text is not None:
            try:
                key = bytes.fromhex(text) if isinstance(text, str) else None
            except ValueError:
                key = None
            if key is None or len(key) != 32:
                raise StorageError(f"{where}: key is not 64 hex digits; {fix}")
        return ts, key

    def save(self) -> None:
        """Write the timestamp (and a client-installed key) to the vehicle's store."""
        section: dict[str, Any] = {"timestamp": min(self.timestamp, MAX_TIMESTAMP)}
        if self._key_from_client and self.key is not None:
            section["key"] = self.key.hex()
        self.store.put(SECTION, section)
        self._saved = self.timestamp
        self._saved_at = self.monotonic()

    def track(self) -> None:
        """Follow the wall clock (never back), and save every SAVE_EVERY_S of wall time while
        signing is on. The endpoint calls it every poll: a few microseconds."""
        now = signing_timestamp_at(self.clock())
        if now > self.timestamp:
            self.timestamp = now
        if (
            self.key is not None
            and self.timestamp != self._saved
            and self.monotonic() - self._saved_at >= SAVE_EVERY_S
        ):
            self.save()

    def install(self, key: bytes | None, initial_timestamp: int) -> None:
        """SETUP_SIGNING: a new key (None = signing off), kept in the store as ArduPilot keeps it.
        Unlike ArduPilot, the timestamp only moves forward (a smaller initial_timestamp would
        reopen the window for replays)."""
        self.key = key
        self._key_from_client = key is not None
        if 0 <= initial_timestamp <= MAX_TIMESTAMP and initial_timestamp > self.timestamp:
            self.timestamp = initial_timestamp
        self.streams.clear()
        if key is None:
            self.store.put(SECTION, {"timestamp": min(self.timestamp, MAX_TIMESTAMP)})
            self._saved = self.timestamp
        else:
            self.save()

    def check(self, msgbuf: bytes | bytearray, sysid: int, compid: int) -> bool:
        """The MAVLink C library's mavlink_signature_check on a whole signed frame."""
        key = self.key
        if key is None or len(msgbuf) < 13:
            return False
        if hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6] != bytes(msgbuf[-6:]):
            self.bad_signature += 1
            return False
        link_id = msgbuf[-13]
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        stream = (sysid, compid, link_id)
        last = self.streams.get(stream)
        if last is None:
            if len(self.streams) >= MAX_STREAMS:
                self.too_many_streams += 1
                return False
            self.track()  # a new stream is judged against now
            if timestamp + NEW_STREAM_LIMIT_TICKS < self.timestamp:
                self.old_stream += 1
                return False
        elif timestamp <= last:
            self.replayed += 1
            return False
        self.streams[stream] = timestamp
        if timestamp > self.timestamp:
            self.timestamp = timestamp
        self.accepted += 1
        return True

    def for_link(self, link_id: int, secure: bool) -> LinkSigning:
        return LinkSigning(self, link_id, secure)

    def stats(self) -> dict[str, int]:
        return {
            "accepted": self.accepted,
            "bad_signature": self.bad_signature,
            "replayed": self.replayed,
            "old_stream": self.old_stream,
            "too_many_streams": self.too_many_streams,
            "streams": len(self.streams),
        }


class LinkSigning:
    """What a pymavlink ``MAVLink`` object reads as ``.signing``, for one link: its own link id and
    its own rule for unsigned packets (a secure link takes them all, others only radio status); the
    vehicle's key, timestamp and streams."""

    def __init__(self, vehicle: VehicleSigning, link_id: int, secure: bool) -> None:
        self.vehicle = vehicle
        self.link_id = link_id & 0xFF
        self.allow_unsigned_callback = accept_all if secure else accept_radio
        # Counters pymavlink keeps on its signing object.
        self.sig_count = self.badsig_count = self.goodsig_count = 0
        self.unsigned_count = self.reject_count = 0

    @property
    def secret_key(self) -> bytes | None:
        return self.vehicle.key

    @property
    def sign_outgoing(self) -> bool:
        return self.vehicle.key is not None

    @property
    def timestamp(self) -> int:
        return self.vehicle.timestamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self.vehicle.timestamp = value

    @property
    def stream_timestamps(self) -> dict[tuple[int, int, int], int]:
        return self.vehicle.streams
