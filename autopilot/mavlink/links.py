"""One MAVLink channel per client: its parser and encoder (own sequence numbers and link id; the
vehicle's one signing state, signing.py), its stream schedule and its transport.

A TCP server gives every accepted client its own link (like one ArduPilot serial port per
client, slot 0, secure: it may install a signing key); UDP "out" links send to a fixed address
and take whatever is sent back to their socket (what a GCS listening with ``udpin`` does), slots
1, 2, 3. The tlog is a write-only sink of both directions.
"""

from __future__ import annotations

import socket
import struct
import time
from collections.abc import Callable
from typing import Any, BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.signing import LinkSigning
from autopilot.mavlink.streams import LinkStreams

TCP_OUT_LIMIT_B = 4 << 20  # a TCP client that stops reading is dropped past this backlog
# Forwarded packets (routing.py) go out only while a TCP client's backlog is below this, as
# ArduPilot forwards only when the channel has payload space: a slow reader loses forwarded
# traffic, never its own link.
FORWARD_LIMIT_B = 64 << 10


class VehicleMAVLink(mavlink.MAVLink):
    """pymavlink's parser and encoder, with the signature check of the vehicle's shared signing
    state (``LinkSigning.vehicle``, autopilot/mavlink/signing.py) in place of pymavlink's own."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        if isinstance(signing, LinkSigning):
            return signing.vehicle.check(msgbuf, srcSystem, srcComponent)
        return False  # no vehicle signing state installed: nothing signed is trusted


class _Writer:
    """The ``file`` of a pymavlink MAVLink object: hands packed bytes to the link."""

    def __init__(self, link: Link) -> None:
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link.write(buf)


class Link:
    """One MAVLink channel: parser, encoder (own seq and signing), stream schedule, transport."""

    def __init__(self, name: str, slot: int, secure: bool, sysid: int, compid: int) -> None:
        self.name = name
        self.slot = slot
        self.secure = secure  # accepts unsigned packets under signing (the TCP port)
        self.mav: Any = VehicleMAVLink(_Writer(self), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.streams = LinkStreams()
        self.closed = False
        self.rx_packets = 0
        self.rx_errors = 0

    def has_room(self, n: int) -> bool:
        """Whether ``n`` more bytes of forwarded traffic may be queued (a datagram link always)."""
        return True

    def write(self, buf: bytes) -> None:
        raise NotImplementedError

    def receive(self, feed: Callable[[bytes], None]) -> bool:
        """Read what has arrived and ``feed`` it on; False when the peer has gone."""
        raise NotImplementedError

    def fileno(self) -> int:
        raise NotImplementedError

    def close(self) -> None:
        self.closed = True

    def use_signing(self, signing: LinkSigning) -> None:
        """Sign and check with the vehicle's signing state (one for all links)."""
        self.mav.signing = signing


class UdpLink(Link):
    def __init__(
        self, sock: socket.socket, addr: tuple[str, int], slot: int, sysid: int, compid: int
    ) -> None:
        super().__init__(f"udp:{addr[0]}:{addr[1]}", slot, False, sysid, compid)
        self.sock = sock
        self.addr = addr

    def fileno(self) -> int:
        return self.sock.fileno()

    def write(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.addr)
        except OSError:
            pass  # nobody listening yet (ICMP port unreachable) or buffer full: UDP may drop

    def receive(self, feed: Callable[[bytes], None]) -> bool:
        for _ in range(64):  # bounded so one flooding peer cannot starve the clock
            try:
                data, _addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return True
            except OSError:
                return True  # ICMP errors from earlier sends surface here; nothing to read
            feed(data)
        return True

    def close(self) -> None:
        super().close()
        self.sock.close()


class TcpLink(Link):
    def __init__(self, sock: socket.socket, peer: str, sysid: int, compid: int) -> None:
        super().__init__(f"tcp:{peer}", 0, True, sysid, compid)
        self.sock = sock
        self.out = bytearray()

    def fileno(self) -> int:
        return self.sock.fileno()

    def write(self, buf: bytes) -> None:
        if self.closed:
            return
        self.out += buf
        if len(self.out) > TCP_OUT_LIMIT_B:
            self.close()

    def has_room(self, n: int) -> bool:
        return len(self.out) + n <= FORWARD_LIMIT_B

    def receive(self, feed: Callable[[bytes], None]) -> bool:
        try:
            data = self.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return True
        except OSError:
            data = b""
        if not data:
            return False
        feed(data)
        return True

    def flush(self) -> None:
        while self.out and not self.closed:
            try:
                n = self.sock.send(self.out)
            except BlockingIOError:
                return
            except OSError:
                self.close()
                return
            del self.out[:n]

    def close(self) -> None:
        if not self.closed:
            super().close()
            try:
                self.sock.close()
            except OSError:
                pass


class Tlog:
    """The telemetry log: every packet in and out, each after its wall time (8 bytes, big-endian
    microseconds since 1970), the .tlog format MAVProxy and MAVExplorer read. Its own encoder
    numbers (and, under signing, signs) what the vehicle sends, once for all links."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.mav: Any = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._file: BinaryIO | None = None
        self._flushed = time.monotonic()

    def open(self, path: str, signing: LinkSigning) -> None:
        """Log to ``path``; what the vehicle sends is logged signed when signing is on."""
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self.mav.signing = signing

    def packet(self, buf: bytes) -> None:
        if self._file is not None:
            self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + buf)

    def message(self, msg: Any) -> None:
        if self._file is not None:
            self.packet(bytes(msg.pack(self.mav)))
            self.mav.seq = (self.mav.seq + 1) % 256

    def flush_now_and_then(self) -> None:
        """Flush at most once a second (wall), so a killed process loses little."""
        if self._file is not None and time.monotonic() - self._flushed > 1.0:
            self._file.flush()
            self._flushed = time.monotonic()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
