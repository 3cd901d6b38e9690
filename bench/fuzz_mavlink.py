"""10^6 hostile MAVLink packets to one SITL process; on demand, not a test (the test sends 10^5).

    .venv/bin/python -m bench.fuzz_mavlink [--packets 1000000] [--vehicle asv|quad] [--seed N]

The corpus and the driver are tests/integration/mavlink_fuzz.py: valid-CRC frames of every message id
of the ardupilotmega dialect with typed random fields (NaN, inf, extremes, random lengths), every
kind of broken frame, and orders carrying NaN/inf/huge numbers, alternating 100-packet chunks over a
UDP link and a TCP connection with a ping after each chunk. The vehicle runs at speed-up 5, GUIDED and
disarmed. Prints packets per second as it goes, then whether the vehicle is the same process, still
answering, with finite parameters, and its own counts (--stats at SIGTERM): handler errors, failed
steps, messages parsed, ids seen. Exit status 1 if any of that is wrong.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from groundstation.vehicles.fleet import free_port  # noqa: E402
from tests.integration import mavlink_fuzz as fz  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
GUIDED = {"asv": 15, "quad": 4}  # ArduPilot Rover / Copter GUIDED


def _start(vehicle: str, udp_port: int, stats: Path) -> tuple[subprocess.Popen, int]:
    tcp = free_port()
    cmd = [sys.executable, "-m", "sitl", "--vehicle", vehicle, "--speedup", "5", "--tcp-port", str(tcp),
           "--sysid", str(fz.SYSID), "--out", f"udp:127.0.0.1:{udp_port}", "--state-dir", "",
           "--stats", str(stats)]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    line = proc.stdout.readline().decode()
    if not line.startswith("ready"):
        raise SystemExit(f"SITL did not start: {line!r}")
    return proc, tcp


def _client(tcp: int):
    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp}", source_system=255, source_component=190,
                                      dialect="ardupilotmega", autoreconnect=False)
    if conn.wait_heartbeat(timeout=10) is None:
        raise SystemExit("no heartbeat from the SITL")
    return conn


def _guided(conn, vehicle: str) -> None:
    end = time.monotonic() + 30
    while time.monotonic() < end:
        conn.mav.command_long_send(fz.SYSID, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED[vehicle],
                                   0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1)
        if ack is not None and ack.result == 0:
            return
        time.sleep(0.5)
    raise SystemExit("the SITL did not take GUIDED")


def _params(conn) -> dict[str, float]:
    conn.mav.param_request_list_send(fz.SYSID, 1)
    seen: dict[str, float] = {}
    count, end = None, time.monotonic() + 30
    while time.monotonic() < end and (count is None or len(seen) < count):
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if m is not None:
            count = m.param_count
            seen[m.param_id] = m.param_value
    return seen


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packets", type=int, default=1_000_000)
    ap.add_argument("--vehicle", choices=("asv", "quad"), default="asv")
    ap.add_argument("--seed", type=int, default=20261214)
    ap.add_argument("--wall-limit-s", type=float, default=3600.0)
    args = ap.parse_args(argv)

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    with tempfile.TemporaryDirectory() as tmp:
        stats_file = Path(tmp) / "stats.json"
        proc, tcp = _start(args.vehicle, listener.getsockname()[1], stats_file)
        problems: list[str] = []
        try:
            r, _, _ = select.select([listener], [], [], 10.0)
            if not r:
                raise SystemExit("no UDP telemetry from the SITL")
            _, vehicle_udp = listener.recvfrom(65536)
            conn = _client(tcp)
            time.sleep(1.0)  # 5 s of sim time: the EKF is up
            _guided(conn, args.vehicle)
            before = _params(conn)
            conn.close()

            def progress(run: fz.FuzzRun) -> None:
                print(f"  {run.total:>9} packets  {run.total / run.wall_s:8.0f} packets/s", flush=True)

            print(f"fuzzing a {args.vehicle} (pid {proc.pid}) with {args.packets} packets, seed {args.seed}")
            run = fz.fuzz(proc, listener, vehicle_udp, tcp, args.packets, args.seed, args.wall_limit_s,
                          progress)
            run.peers[1].sock.close()
            conn = _client(tcp)
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
            after = _params(conn)
            conn.close()
            if proc.poll() is not None:
                problems.append(f"the SITL exited with {proc.returncode}")
            if hb is None or hb.custom_mode != GUIDED[args.vehicle] or hb.base_mode & 128:
                problems.append(f"state changed: {hb}")
            if len(after) != len(before) or not all(math.isfinite(v) for v in after.values()):
                problems.append("parameters missing or not finite after the fuzz")
        finally:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGTERM)
            rc = proc.wait(timeout=30)
            log = proc.stdout.read().decode("utf-8", "replace")
        stats = json.loads(stats_file.read_text()) if stats_file.exists() else {}
    listener.close()
    ids = {int(k) for k in stats.get("rx_by_id", {})}
    missing = sorted(fz.DIALECT_IDS - ids)
    if rc != 0:
        problems.append(f"exit status {rc}")
    if stats.get("handler_errors", -1) != 0 or stats.get("step_errors", -1) != 0:
        errors = (stats.get("handler_errors"), stats.get("step_errors"))
        problems.append(f"handler errors {errors[0]}, step errors {errors[1]}")
    if missing:
        problems.append(f"ids never parsed: {missing[:20]}")
    problems += [ln for ln in log.splitlines() if "error" in ln.lower() or "Traceback" in ln][:20]
    print(f"packets sent      {run.total} ({run.sent['udp']} UDP, {run.sent['tcp']} TCP) in "
          f"{run.wall_s:.1f} s: {run.total / run.wall_s:.0f} packets/s")
    print(f"kinds             {dict(sorted(run.corpus.counts.items()))}")
    print(f"ids sent / parsed {len(run.corpus.ids_sent)} / {len(ids)} of {len(fz.DIALECT_IDS)}")
    print(f"vehicle parsed    {stats.get('rx_messages')} messages, "
          f"dropped {stats.get('rx_dropped')} bad frames")
    print(f"handler errors    {stats.get('handler_errors')}, step errors {stats.get('step_errors')}, "
          f"same pid {proc.pid}, exit {rc}")
    print("result            " + ("OK" if not problems else "PROBLEMS:\n  " + "\n  ".join(problems)))
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
