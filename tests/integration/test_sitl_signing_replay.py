"""Signing as ArduPilot does it, on a real SITL process (docs/sitl.md#signing): one timestamp and one
replay table for all the vehicle's links, a timestamp that follows the wall clock (so a new stream is
judged against now) and survives a restart with the same --state-dir.

Frames are signed by pymavlink and sent as raw UDP datagrams, so the very same bytes can be replayed
on another link or after a restart. The UDP links are the ones that require signing (the TCP port
takes unsigned packets, as ArduPilot's first port). A refusal is "no COMMAND_ACK within 1.5 s" (the
vehicle answers an accepted command within milliseconds; the same bound as
test_sitl_signing_tlog.py), always next to a control that is answered.
"""

from __future__ import annotations

import hashlib
import select
import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.signing import NEW_STREAM_LIMIT_TICKS, TICKS_PER_S, signing_timestamp_now
from tests.integration import sitl_helpers as h

KEY = hashlib.sha256(b"coopsim replay test").digest()
REFUSAL_WAIT_S = 1.5
# A frame that must be taken: waiting longer costs nothing when the ACK comes (the wait ends with it), and
# on a loaded machine a 5x speed-up vehicle's ACK can take more than the refusal wait.
ACCEPT_WAIT_S = 5.0
CMD = mavlink.MAV_CMD_REQUEST_MESSAGE  # answered with an ACK, changes nothing
VERSION = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION


class UdpPeer:
    """A ground station on one of the vehicle's UDP links, speaking raw bytes."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # Room for a few seconds of every stream while this process waits its turn on a busy machine.
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.vehicle: tuple[str, int] | None = None
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True

    def wait_vehicle(self, timeout_s: float = 20.0) -> None:
        """The vehicle's address: from the next datagram, after dropping what a vehicle stopped before this
        one left queued (its address is a dead port: a frame sent there is never answered)."""
        self.drain()
        r, _, _ = select.select([self.sock], [], [], timeout_s)
        assert r, "no telemetry from the vehicle on this UDP link"
        _, self.vehicle = self.sock.recvfrom(65536)

    def messages(self, timeout_s: float) -> list:
        out, end = [], time.monotonic() + timeout_s
        while time.monotonic() < end:
            r, _, _ = select.select([self.sock], [], [], max(0.0, end - time.monotonic()))
            if not r:
                break
            data, _ = self.sock.recvfrom(65536)
            out += [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        return out

    def drain(self) -> None:
        """Drop what is queued: a full receive buffer would drop the answer we wait for."""
        self.sock.setblocking(False)
        try:
            while True:
                self.sock.recv(65536)
        except BlockingIOError:
            pass
        finally:
            self.sock.setblocking(True)

    def answered(self, frame: bytes, timeout_s: float = REFUSAL_WAIT_S) -> bool:
        """Send ``frame`` (a signed REQUEST_MESSAGE); True if the vehicle ACKs it."""
        self.drain()
        self.sock.sendto(frame, self.vehicle)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for m in self.messages(0.05):
                if m.get_type() == "COMMAND_ACK" and m.command == CMD:
                    return True
        return False

    def close(self) -> None:
        self.sock.close()


def signed(timestamp: int, *, link_id: int = 0, sysid: int = 255) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    mav.signing.secret_key, mav.signing.sign_outgoing = KEY, True
    mav.signing.link_id, mav.signing.timestamp = link_id, timestamp
    return bytes(mav.command_long_encode(1, 1, CMD, 0, VERSION, 0, 0, 0, 0, 0, 0).pack(mav))


def _vehicle_timestamp(peer: UdpPeer) -> int:
    """The signature timestamp of the next frame the vehicle sends on this link."""
    peer.drain()
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        for m in peer.messages(0.05):
            buf = m.get_msgbuf()
            if buf[0] == 0xFD and buf[2] & mavlink.MAVLINK_IFLAG_SIGNED:
                return int.from_bytes(bytes(buf[-12:-6]), "little")
    raise AssertionError("no signed frame from the vehicle within 3 s")


def _start(processes, peers, key_file, *args):
    return h.start_sitl(
        processes,
        "asv",
        "--speedup",
        "5",
        "--signing-key-file",
        str(key_file),
        *args,
        udp_out=[p.port for p in peers],
    )


def test_replays_across_links_and_stale_streams_are_refused(processes, tmp_path):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex())
    gcs, api = UdpPeer(), UdpPeer()
    sitl = _start(processes, [gcs, api], key_file)
    started = time.monotonic()
    gcs.wait_vehicle()
    api.wait_vehicle()
    # A frame accepted on the GCS link is a replay on the API link: one replay table per vehicle.
    frame = signed(signing_timestamp_now())
    assert gcs.answered(frame, timeout_s=ACCEPT_WAIT_S)
    assert not api.answered(frame), "a signed frame accepted on one link was accepted again on another"
    assert not gcs.answered(frame)  # and on its own link, of course
    assert api.answered(
        signed(signing_timestamp_now() + 1), timeout_s=ACCEPT_WAIT_S
    )  # control: the API link takes fresh frames

    # The vehicle's timestamp follows the wall clock (it used to stay near boot time).
    wait_s = 12.0  # the old rule accepted a stream 70 s old once the vehicle was up 10 s
    time.sleep(max(0.0, started + wait_s - time.monotonic()))
    now = signing_timestamp_now()
    assert _vehicle_timestamp(gcs) >= now - TICKS_PER_S  # within 1 s of now (ours is read first)
    limit_s = NEW_STREAM_LIMIT_TICKS // TICKS_PER_S  # 60 s, MAVLINK_SIGNING_TIMESTAMP_LIMIT
    # New streams (another link id each) judged against now: 70 s in the past is refused, 50 s is not.
    assert not gcs.answered(signed(now - (limit_s + 10) * TICKS_PER_S, link_id=7))
    assert gcs.answered(signed(now - (limit_s - 10) * TICKS_PER_S, link_id=8), timeout_s=ACCEPT_WAIT_S)
    assert processes.stop(sitl.proc) == 0
    gcs.close()
    api.close()


def test_the_timestamp_survives_a_restart_with_the_same_state_dir(processes, tmp_path):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex())
    state = tmp_path / "state"
    peer = UdpPeer()
    sitl = _start(processes, [peer], key_file, "--state-dir", str(state))
    peer.wait_vehicle()
    recorded = signed(signing_timestamp_now())  # what an eavesdropper records
    assert peer.answered(recorded, timeout_s=ACCEPT_WAIT_S)
    assert processes.stop(sitl.proc) == 0  # SIGTERM: the timestamp is saved on the way out

    # Restarted with the same state: it resumes a minute past what it saved, so the recording is old.
    sitl = _start(processes, [peer], key_file, "--state-dir", str(state))
    peer.wait_vehicle()
    recorded_ts = int.from_bytes(recorded[-12:-6], "little")
    assert _vehicle_timestamp(peer) > recorded_ts + NEW_STREAM_LIMIT_TICKS
    assert not peer.answered(recorded), "a frame recorded before the restart was accepted after it"
    assert peer.answered(
        signed(signing_timestamp_now() + 2 * NEW_STREAM_LIMIT_TICKS, link_id=1), timeout_s=ACCEPT_WAIT_S
    )  # control
    assert processes.stop(sitl.proc) == 0

    # Control: the same restart without the saved state (--wipe) takes the recording (60 s rule only).
    sitl = _start(processes, [peer], key_file, "--state-dir", str(state), "--wipe")
    peer.wait_vehicle()
    assert peer.answered(recorded, timeout_s=ACCEPT_WAIT_S)
    assert processes.stop(sitl.proc) == 0
    peer.close()
