"""Coordination-state latency over the bus between two processes (on demand, not a test).

    .venv/bin/python -m bench.bus_latency [--rounds 2000] [--paced-hz 50] [--paced-rounds 500]

A "ping" agent in this process and a "pong" agent in a child process (subprocess, never fork) play
lockstep: ping publishes state k, pong waits for it (``Agent.wait_for``) and publishes its own state k,
ping waits for that. The round trip covers everything a lockstep period pays for the bus: encode, Zenoh
over tcp/127.0.0.1, the drain thread, the link model and the wake-up of the waiting thread, twice.
One-way latency is reported as RTT / 2. The same is measured for two agents inside one process.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from groundstation.coordination.bus import BusConfig, CoordinationBus
from groundstation.coordination.state import CoordState
from groundstation.vehicles.fleet import free_port

MISSION = "bench-latency"
REPO = Path(__file__).resolve().parent.parent


def _state(vehicle_id: str, k: int) -> CoordState:
    return CoordState(vehicle_id, segment=0, gamma=1e-3 * k, gamma_rate=0.01, sim_time_s=0.02 * k, seq=k)


def _percentile(sorted_us: list[float], q: float) -> float:
    return sorted_us[min(len(sorted_us) - 1, int(q * len(sorted_us)))]


def _report(label: str, rtt_ns: list[int]) -> None:
    us = sorted(x / 1000.0 for x in rtt_ns)
    one_way = [x / 2.0 for x in us]
    print(
        f"{label:<34} n={len(us):5d}  one-way p50 {_percentile(one_way, 0.5):7.1f} us  "
        f"p99 {_percentile(one_way, 0.99):7.1f} us  max {one_way[-1]:8.1f} us   "
        f"(RTT p50 {_percentile(us, 0.5):7.1f} us, p99 {_percentile(us, 0.99):7.1f} us)"
    )


def _ping(ping, peer: str, first: int, rounds: int, period_s: float) -> list[int]:
    rtts = []
    next_t = time.perf_counter()
    for k in range(first, first + rounds):
        if period_s > 0.0:
            next_t += period_s
            pause = next_t - time.perf_counter()
            if pause > 0.0:
                time.sleep(pause)
        t0 = time.perf_counter_ns()
        ping.publish(_state(ping.vehicle_id, k))
        if not ping.wait_for([peer], seq=k, timeout_s=5.0):
            raise SystemExit(f"no answer from {peer} to state {k} within 5 s")
        rtts.append(time.perf_counter_ns() - t0)
    return rtts


def _echo(endpoint: str, total: int) -> int:
    with CoordinationBus(BusConfig(MISSION, connect=(endpoint,))) as bus:
        pong = bus.agent("pong")
        if not bus.wait_alive(["ping"], timeout_s=10.0):
            return 3
        for k in range(total):
            if not pong.wait_for(["ping"], seq=k, timeout_s=10.0):
                return 4
            pong.publish(_state("pong", k))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2000, help="back-to-back round trips")
    ap.add_argument("--paced-hz", type=float, default=50.0, help="rate of the paced run (a control period)")
    ap.add_argument("--paced-rounds", type=int, default=500)
    ap.add_argument("--echo", metavar="ENDPOINT", help=argparse.SUPPRESS)
    ap.add_argument("--total", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo:
        return _echo(args.echo, args.total)

    warmup = 100
    total = warmup + args.rounds + args.paced_rounds
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    print(f"coordination-state latency, 2 processes over {endpoint}, {os.cpu_count()} cores")
    with CoordinationBus(BusConfig(MISSION, listen=(endpoint,))) as bus:
        ping = bus.agent("ping")
        child = subprocess.Popen(
            [sys.executable, "-m", "bench.bus_latency", "--echo", endpoint, "--total", str(total)],
            cwd=str(REPO),
        )
        try:
            if not bus.wait_alive(["pong"], timeout_s=10.0):
                raise SystemExit("the echo process never came alive")
            _ping(ping, "pong", 0, warmup, 0.0)
            _report("back to back", _ping(ping, "pong", warmup, args.rounds, 0.0))
            paced = _ping(ping, "pong", warmup + args.rounds, args.paced_rounds, 1.0 / args.paced_hz)
            _report(f"paced at {args.paced_hz:g} Hz", paced)
            child.wait(timeout=10.0)
        finally:
            if child.poll() is None:
                os.kill(child.pid, signal.SIGTERM)
                child.wait(timeout=5.0)

    with CoordinationBus(BusConfig(MISSION + "-local")) as bus:
        a, b = bus.agent("a"), bus.agent("b")
        rtts = []
        for k in range(warmup + args.rounds):
            t0 = time.perf_counter_ns()
            a.publish(_state("a", k))
            if not b.wait_for(["a"], seq=k, timeout_s=5.0):
                raise SystemExit("local agent b missed a state")
            b.publish(_state("b", k))
            if not a.wait_for(["b"], seq=k, timeout_s=5.0):
                raise SystemExit("local agent a missed a state")
            rtts.append(time.perf_counter_ns() - t0)
        _report("two agents in one process", rtts[warmup:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
