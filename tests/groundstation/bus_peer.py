"""A one-agent bus process for tests/groundstation/test_bus.py (one agent per process, as on a vehicle).

Opens a bus, waits until the ``--partner`` agent is alive, publishes ``--count`` states (values from
``expected_state``), waits for the partner's state ``--partner-seq``, prints one JSON line with what it
heard, then either holds (until SIGTERM or killed) or exits, closing the bus unless ``--no-close``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

from groundstation.coordination.bus import BusConfig, CoordinationBus
from groundstation.coordination.state import CoordState

PERIOD_S = 0.1


def expected_state(vehicle_id: str, k: int) -> CoordState:
    return CoordState(
        vehicle_id=vehicle_id,
        segment=k // 10,
        gamma=0.001 * k + 1.0 / 3.0,
        gamma_rate=0.01,
        sim_time_s=k * PERIOD_S,
        seq=k,
        north_m=0.5 * k,
        east_m=-0.25 * k,
        speed_mps=0.5,
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission", required=True)
    ap.add_argument("--vehicle", required=True)
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--mode", default="peer")
    ap.add_argument("--lease-ms", type=int, default=2000)
    ap.add_argument("--partner", help="agent to wait for: alive before publishing, then its --partner-seq")
    ap.add_argument("--partner-seq", type=int, default=0)
    ap.add_argument("--count", type=int, default=0)
    ap.add_argument("--hold", action="store_true", help="stay up until SIGTERM (at most 60 s)")
    ap.add_argument("--no-close", action="store_true", help="exit without closing the bus")
    args = ap.parse_args()

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    bus = CoordinationBus(
        BusConfig(args.mission, connect=tuple(args.connect), mode=args.mode, lease_ms=args.lease_ms)
    )
    agent = bus.agent(args.vehicle)
    heard: dict[str, float] = {}
    if args.partner:
        if not bus.wait_alive([args.partner], timeout_s=10.0):
            print(json.dumps({"error": f"{args.partner} never came alive"}), flush=True)
            return 3
    for k in range(args.count):
        agent.publish(expected_state(args.vehicle, k))
    if args.partner:
        if not agent.wait_for([args.partner], seq=args.partner_seq, timeout_s=10.0):
            print(json.dumps({"error": f"no state {args.partner_seq} from {args.partner}"}), flush=True)
            return 4
        state, _visible = agent.neighbour_states(sim_time_s=1e9)[args.partner]
        heard = {"gamma": state.gamma, "seq": state.seq}
    print(json.dumps({"published": args.count, "heard": heard}), flush=True)
    if args.hold:
        deadline = time.monotonic() + 60.0
        while not stop and time.monotonic() < deadline:
            time.sleep(0.02)
    if not args.no_close:
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
