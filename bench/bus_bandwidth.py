"""Bytes on the wire per coordination state (docs/scaling.md): two bus sessions over TCP on loopback, one
agent publishes N states with every field a run sends; the sending socket's byte count (``ss -ti``) over N
gives payload + Zenoh framing + TCP/IP headers' share, beside the payload alone.

    .venv/bin/python -m bench.bus_bandwidth
"""

from __future__ import annotations

import re
import subprocess
import sys
import time

from groundstation.coordination.bus import BusConfig, CoordinationBus
from groundstation.coordination.state import CoordState, encode
from groundstation.vehicles.fleet import free_port

N = 5000


def _full_state(k: int) -> CoordState:
    # The fields MissionRun._publish fills in.
    return CoordState(
        "quad12", 3, 0.4 + 1e-4 * k, 0.02, 0.1 * k, k, north_m=12.5, east_m=-3.25, speed_mps=0.5,
        theta_s=41.2, theta_rate=1.0, z=0.01, vn_mps=0.3, ve_mps=0.4,
    )  # fmt: skip


def _bytes_sent(port: int) -> int:
    """bytes_acked of the TCP socket connected to ``port`` (the publisher's side)."""
    out = subprocess.run(["ss", "-tinH", f"dport = :{port}"], capture_output=True, text=True).stdout
    got = [int(m) for m in re.findall(r"bytes_acked:(\d+)", out)]
    return sum(got)


def main() -> int:
    port = free_port()
    listen = f"tcp/127.0.0.1:{port}"
    rx = CoordinationBus(BusConfig(mission="bw", listen=(listen,)), agents=["rx"])
    tx = CoordinationBus(BusConfig(mission="bw", connect=(listen,)))
    agent = tx.agent("quad12")
    rx.wait_alive(["quad12"], 10.0)
    time.sleep(0.5)
    before = _bytes_sent(port)
    for k in range(N):
        agent.publish(_full_state(k))
    rx.agent("rx").wait_for(["quad12"], seq=N - 1, timeout_s=30.0)
    time.sleep(0.3)
    after = _bytes_sent(port)
    tx.close()
    rx.close()
    payload = len(encode(_full_state(1)))
    bare = len(encode(CoordState("quad12", 3, 0.4, 0.02, 0.1, 1)))
    wire = (after - before) / N
    print(f"state payload: {payload} bytes (every field a run sends), {bare} bytes bare")
    print(f"on the TCP stream per state (payload + Zenoh framing), {N} states back to back: {wire:.1f} bytes")
    print("(+ 52 bytes of TCP/IPv4 headers per segment when each state goes alone, as at 10 Hz)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
