"""Soak: does a SITL's memory stay flat over hours of sim time? On demand, not a test.

    .venv/bin/python -m bench.soak [--hours 4] [--vehicle asv quad] [--mode lockstep paced]

One SITL per class and clock mode runs --hours of sim time as fast as the CPU allows (lockstep: a
client keeps 20 frames in flight; paced: --speedup 1000, which no CPU here keeps, so it runs flat
out and rebases its clock), flying: GUIDED, armed, the quad taken off to 5 m, then a velocity + yaw
setpoint per frame (lockstep) or per LOCAL_POSITION_NED (paced) turning once per 10 sim minutes. The
client stays connected with the default streams on and reads every byte (a minimal frame walker,
not a full parser, so the client is not the bottleneck). The SITL's resident set size (VmRSS) is read
every sim hour; printed per hour, and as growth per sim hour after the first (warm-up: allocator
arenas, import-time caches, the first hour of DeadlineStats.late_per_sim_s). Target: <= 1 MB per
sim hour (issue 11).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from groundstation.vehicles.fleet import free_port  # noqa: E402
from tests.integration import sitl_helpers as h  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
LPN = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
IN_FLIGHT = 20  # lockstep frames sent ahead of the telemetry read back
PACED_SPEEDUP = 1000
TURN_S = 600.0  # the setpoint's heading turns once per this much sim time
SPEED_MPS = 0.5


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


class FrameWalker:
    """Splits the vehicle's byte stream into MAVLink 2 frames; yields (msg id, payload) only for
    LOCAL_POSITION_NED (the frame clock), skipping everything else by its length."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def feed(self, data: bytes) -> list[int]:
        """time_boot_ms of every LOCAL_POSITION_NED completed by ``data``."""
        buf = self.buf
        buf += data
        out = []
        i, n = 0, len(buf)
        while i + 10 <= n:
            if buf[i] != 0xFD:
                i += 1
                continue
            length = buf[i + 1]
            total = 12 + length + (13 if buf[i + 2] & 1 else 0)
            if i + total > n:
                break
            if buf[i + 7] | buf[i + 8] << 8 | buf[i + 9] << 16 == LPN:
                payload = bytes(buf[i + 10 : i + 10 + length]).ljust(4, b"\0")
                out.append(struct.unpack_from("<I", payload)[0])
            i += total
        del buf[:i]
        return out


def _setpoint(mav, sim_s: float) -> bytes:
    heading = 2 * math.pi * (sim_s % TURN_S) / TURN_S
    vel = (SPEED_MPS * math.cos(heading), SPEED_MPS * math.sin(heading), 0.0)
    msg = mav.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, h.MASK_VELOCITY_YAW,
                                                   0, 0, 0, *vel, 0, 0, 0, heading, 0)
    return bytes(msg.pack(mav))


def _bring_up(url: str, vehicle: str, lockstep: bool) -> None:
    conn = h.connect(url, timeout_s=20)
    guided = h.COPTER["GUIDED"] if vehicle == "quad" else h.ROVER["GUIDED"]
    h.wait_ready_to_arm(conn, lockstep=lockstep)
    assert h.set_mode(conn, guided) == 0 and h.arm(conn) == 0, "GUIDED and arm"
    if vehicle == "quad":
        assert h.command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) == 0, "takeoff"
        if lockstep:
            h.tick_until(conn, "LOCAL_POSITION_NED", lambda m: m.z < -4.5, max_frames=300, what="at 5 m")
        else:
            h.wait_msg(conn, "LOCAL_POSITION_NED", lambda m: m.z < -4.5, timeout_s=60, what="at 5 m")
    conn.close()


def soak(vehicle: str, mode: str, hours: float) -> list[tuple[float, float]]:
    """[(sim hours, RSS MB)] at start and after every sim hour (and at the end)."""
    port = free_port()
    clock = ["--lockstep"] if mode == "lockstep" else ["--speedup", str(PACED_SPEEDUP)]
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "sitl", "--vehicle", vehicle, *clock, "--tcp-port", str(port),
               "--no-udp", "--state-dir", "", "--stats", str(Path(tmp) / "stats.json")]
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            line = proc.stdout.readline().decode()
            assert line.startswith("ready"), line
            _bring_up(f"tcp:127.0.0.1:{port}", vehicle, mode == "lockstep")
            return _drive(proc, port, mode, hours)
        finally:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)


def _drive(proc: subprocess.Popen, port: int, mode: str, hours: float) -> list[tuple[float, float]]:
    sock = socket.create_connection(("127.0.0.1", port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    walker = FrameWalker()
    end_ms = int(hours * 3600_000)
    samples = [(0.0, rss_mb(proc.pid))]
    next_sample_ms = 3600_000
    sim_ms = 0
    sent = 0
    t0 = time.monotonic()
    if mode == "lockstep":
        # Frames are stamped from the first one this link sees: count them from the first reply.
        base_ms = None
        while sim_ms < end_ms:
            while sent - _frames(base_ms, sim_ms) < IN_FLIGHT:
                sock.sendall(_setpoint(mav, sent * 0.1))
                sent += 1
            for stamp in walker.feed(sock.recv(1 << 16)):
                if base_ms is None:
                    base_ms = stamp - 100
                sim_ms = stamp
            next_sample_ms = _sample(proc, sim_ms, next_sample_ms, samples, t0)
    else:
        while sim_ms < end_ms:
            stamps = walker.feed(sock.recv(1 << 16))
            if stamps:
                sim_ms = stamps[-1]
                sock.sendall(_setpoint(mav, sim_ms / 1000.0))
            next_sample_ms = _sample(proc, sim_ms, next_sample_ms, samples, t0)
            assert proc.poll() is None, "the SITL died"
    samples.append((sim_ms / 3600_000, rss_mb(proc.pid)))
    sock.close()
    return samples


def _frames(base_ms: int | None, sim_ms: int) -> int:
    return 0 if base_ms is None else (sim_ms - base_ms) // 100


def _sample(proc, sim_ms: int, next_ms: int, samples: list, t0: float) -> int:
    if sim_ms >= next_ms:
        samples.append((sim_ms / 3600_000, rss_mb(proc.pid)))
        print(f"    {sim_ms / 3600_000:5.2f} sim h  RSS {samples[-1][1]:7.1f} MB  "
              f"({time.monotonic() - t0:5.0f} s wall)", flush=True)
        return next_ms + 3600_000
    return next_ms


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=4.0)
    ap.add_argument("--vehicle", nargs="+", choices=("asv", "quad"), default=["asv", "quad"])
    ap.add_argument("--mode", nargs="+", choices=("lockstep", "paced"), default=["lockstep", "paced"])
    args = ap.parse_args(argv)
    rows = []
    for mode in args.mode:
        for vehicle in args.vehicle:
            print(f"{vehicle} {mode}: {args.hours:g} sim hours", flush=True)
            t = time.monotonic()
            s = soak(vehicle, mode, args.hours)
            warm = next((x for x in s if x[0] >= 1.0), s[0])
            last = s[-1]
            per_h = (last[1] - warm[1]) / (last[0] - warm[0]) if last[0] > warm[0] else float("nan")
            rows.append((vehicle, mode, s[0][1], warm[1], last[1], last[0], per_h, time.monotonic() - t))
    print(f"\n{'class':<5} {'clock':<9} {'RSS 0 h':>8} {'RSS 1 h':>8} {'RSS end':>8} {'sim h':>6} "
          f"{'MB/sim h after 1 h':>19} {'wall s':>7}")
    ok = True
    for vehicle, mode, r0, r1, r_end, hrs, per_h, wall in rows:
        ok &= math.isfinite(per_h) and per_h <= 1.0
        print(f"{vehicle:<5} {mode:<9} {r0:8.1f} {r1:8.1f} {r_end:8.1f} {hrs:6.2f} {per_h:19.3f} {wall:7.0f}")
    print("target <= 1 MB per sim hour: " + ("met" if ok else "NOT met"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
