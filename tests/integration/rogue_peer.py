"""A stray publisher for tests/integration/test_bus_strangers.py: joins a mission's bus as a Zenoh peer
and, until SIGTERM, declares a liveliness token for a vehicle the mission does not have, publishes
well-formed states under that id, garbage on a real vehicle's state key and a truncated frame marker;
or (``--phantom``) only a liveliness token for a real vehicle whose agent never starts.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

import zenoh

from groundstation.coordination.state import CoordState, encode


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission", required=True)
    ap.add_argument("--connect", required=True)
    ap.add_argument("--victim", required=True, help="a real vehicle id whose key gets garbage")
    ap.add_argument(
        "--phantom",
        action="store_true",
        help="only a liveliness token for --victim: an agent that never starts",
    )
    args = ap.parse_args()
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    c = zenoh.Config()
    for key, value in (
        ("mode", "peer"),
        ("scouting/multicast/enabled", False),
        ("transport/shared_memory/enabled", False),
        ("connect/endpoints", [args.connect]),
    ):
        c.insert_json5(key, json.dumps(value))
    session = zenoh.open(c)
    m = args.mission
    if args.phantom:
        token = session.liveliness().declare_token(f"coopsim/{m}/{args.victim}/alive")
        print("joined", flush=True)
        deadline = time.monotonic() + 300.0
        while not stop and time.monotonic() < deadline:
            time.sleep(0.05)
        token.undeclare()
        session.close()
        return 0
    token = session.liveliness().declare_token(f"coopsim/{m}/ghost/alive")
    print("joined", flush=True)
    k = 0
    deadline = time.monotonic() + 300.0  # bounded even if nobody stops it
    while not stop and time.monotonic() < deadline:
        ghost = CoordState("ghost", 0, 0.5, 0.01, 0.1 * k, k, north_m=0.0, east_m=0.0, speed_mps=0.5)
        session.put(f"coopsim/{m}/ghost/state", encode(ghost))
        session.put(f"coopsim/{m}/{args.victim}/state", b"\x00garbage\xff")
        session.put(f"coopsim/{m}/{args.victim}/frame", b"CF")
        k += 1
        time.sleep(0.05)
    token.undeclare()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
