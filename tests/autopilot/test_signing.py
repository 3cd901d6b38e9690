"""The vehicle's signing state (autopilot/mavlink/signing.py) against the rules it takes from the
MAVLink C library's mavlink_signature_check and ArduPilot's GCS_Signing.cpp
(docs/reference/ardupilot.md §9): frames built with pymavlink's own signer, a fake wall clock."""

from __future__ import annotations

import json

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.signing import (
    MAX_STREAMS,
    NEW_STREAM_LIMIT_TICKS,
    RESTART_JUMP_TICKS,
    SAVE_EVERY_S,
    SECTION,
    TICKS_PER_S,
    VehicleSigning,
    signing_timestamp_at,
)
from autopilot.storage import StorageError, VehicleStore

KEY = bytes(range(32))
NOW = 1_765_000_000.0  # a wall-clock time in December 2025


class Clock:
    def __init__(self, t: float = NOW) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def frame(timestamp: int, *, key: bytes = KEY, sysid: int = 255, link_id: int = 0) -> bytes:
    """A HEARTBEAT signed by pymavlink with ``timestamp`` (10 us units since 2015)."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.link_id, mav.signing.timestamp = link_id, timestamp
    return bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))


def test_signature_then_stream_order_and_replays():
    clock = Clock()
    s = VehicleSigning(KEY, VehicleStore(None), clock)
    now = signing_timestamp_at(NOW)
    assert s.timestamp == now
    first = frame(now)
    assert s.check(first, 255, 190)
    assert not s.check(first, 255, 190)  # the same frame again: a replay
    assert s.replayed == 1
    # A forged frame (wrong key) with a far-future timestamp is refused and does not move the stream,
    # so the genuine next frame still passes (pymavlink's own check would have recorded it first).
    assert not s.check(frame(now + 10**9, key=b"x" * 32), 255, 190)
    assert s.bad_signature == 1
    assert s.check(frame(now + 1), 255, 190)
    # Another link id of the same sender is another stream.
    assert s.check(frame(now, link_id=3), 255, 190)


def test_new_streams_are_judged_against_now():
    clock = Clock()
    s = VehicleSigning(KEY, VehicleStore(None), clock)
    clock.t += 80.0  # up for 80 s: the timestamp follows the wall clock, not the boot time
    now = signing_timestamp_at(clock.t)
    limit_s = NEW_STREAM_LIMIT_TICKS / TICKS_PER_S  # 60 s
    assert not s.check(frame(now - int((limit_s + 10) * TICKS_PER_S), sysid=1), 1, 190)
    assert s.old_stream == 1
    assert s.check(frame(now - int((limit_s - 10) * TICKS_PER_S), sysid=2), 2, 190)


def test_streams_are_bounded_and_accepted_timestamps_move_ours():
    s = VehicleSigning(KEY, VehicleStore(None), Clock())
    now = s.timestamp
    for sysid in range(1, MAX_STREAMS + 1):
        assert s.check(frame(now, sysid=sysid), sysid, 190)
    assert not s.check(frame(now, sysid=200), 200, 190)  # the 17th stream
    assert s.too_many_streams == 1 and len(s.streams) == MAX_STREAMS
    ahead = now + 3600 * TICKS_PER_S
    assert s.check(frame(ahead, sysid=1), 1, 190)
    assert s.timestamp == ahead  # "our next timestamp must be at least this timestamp"


def test_restart_resumes_a_minute_past_the_saved_timestamp(tmp_path):
    path = tmp_path / "vehicle-1.json"
    clock = Clock()
    s = VehicleSigning(KEY, VehicleStore(path), clock, monotonic=clock)
    ahead = s.timestamp + 3600 * TICKS_PER_S  # a ground station an hour ahead of us
    recorded = frame(ahead)
    assert s.check(recorded, 255, 190)
    clock.t += SAVE_EVERY_S
    s.track()  # the periodic save
    assert json.loads(path.read_text())["sections"][SECTION]["timestamp"] >= ahead
    # After a restart nothing recorded before it passes: a new stream's frame is a minute too old.
    again = VehicleSigning(KEY, VehicleStore(path), clock)
    assert again.timestamp >= ahead + RESTART_JUMP_TICKS
    assert not again.check(recorded, 255, 190)
    # Without the saved state the same frame would have passed (what the restart rule prevents).
    assert VehicleSigning(KEY, VehicleStore(None), clock).check(recorded, 255, 190)


def test_setup_signing_key_is_kept_and_cleared(tmp_path):
    path = tmp_path / "vehicle-1.json"
    s = VehicleSigning(None, VehicleStore(path), Clock())
    assert not s.enabled
    s.install(KEY, 0)
    assert VehicleSigning(None, VehicleStore(path), Clock()).key == KEY  # as ArduPilot's key storage
    assert VehicleSigning(b"k" * 32, VehicleStore(path), Clock()).key == b"k" * 32  # the CLI key wins
    s.install(None, 0)
    assert VehicleSigning(None, VehicleStore(path), Clock()).key is None
    # A smaller initial timestamp never takes ours back.
    before = s.timestamp
    s.install(KEY, 5)
    assert s.timestamp == before


@pytest.mark.parametrize(
    "section",
    [[], {"timestamp": -1}, {"timestamp": 2**48}, {"timestamp": "1"}, {"timestamp": 1.5}, {"key": "zz"},
     {"key": "00" * 31}],
)
def test_a_bad_signing_section_names_the_file_and_the_fix(tmp_path, section):
    store = VehicleStore(tmp_path / "vehicle-1.json")
    store.put(SECTION, section)
    with pytest.raises(StorageError, match=r"vehicle-1\.json.*--wipe"):
        VehicleSigning(None, VehicleStore(tmp_path / "vehicle-1.json"), Clock())
