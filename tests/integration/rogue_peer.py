"""A stray publisher for tests/integration/test_bus_strangers.py: joins a mission's bus as a Zenoh peer
and, until SIGTERM, declares a liveliness token for a vehicle the mission does not have, publishes
well-formed states under that id, garbage on a real vehicle's state key and a truncated frame marker;
or (``--phantom``) only a liveliness token for a real vehicle whose agent never starts; or (``--forge``)
the victim's own states played back with gamma + 0.3 under the victim's key, as an impostor would.

``--credentials FILE`` (user:password) and ``--mode client`` let it try a secured router
(tests/integration/test_bus_routers.py): it prints ``refused`` and exits 0 when the router will not
have it, else ``joined``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import time

import zenoh

from groundstation.coordination.state import CoordState, CoordStateError, decode, encode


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
    ap.add_argument("--forge", action="store_true", help="replay the victim's states with gamma + 0.3")
    ap.add_argument("--mode", choices=("peer", "client"), default="peer")
    ap.add_argument("--credentials", help="a user:password file")
    args = ap.parse_args()
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    c = zenoh.Config()
    settings: list = [
        ("mode", args.mode),
        ("scouting/multicast/enabled", False),
        ("transport/shared_memory/enabled", False),
        ("connect/endpoints", [args.connect]),
    ]
    if args.credentials:
        user, password = open(args.credentials).read().strip().split(":", 1)
        settings += [("transport/auth/usrpwd/user", user), ("transport/auth/usrpwd/password", password)]
    for key, value in settings:
        c.insert_json5(key, json.dumps(value))
    try:
        session = zenoh.open(c)
    except zenoh.ZError:
        print("refused", flush=True)
        return 0
    m = args.mission
    if args.forge:
        return _forge(session, m, args.victim, stop)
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


def _forge(session: zenoh.Session, mission: str, victim: str, stop: list) -> int:
    """Each state of the victim, again on its key with gamma + 0.3 (the measured attack of issue 17)."""
    sub = session.declare_subscriber(f"coopsim/{mission}/{victim}/state", zenoh.handlers.FifoChannel(256))
    token = session.liveliness().declare_token(f"coopsim/{mission}/{victim}/alive")
    print("joined", flush=True)
    deadline = time.monotonic() + 300.0
    while not stop and time.monotonic() < deadline:
        sample = sub.handler.try_recv()
        if sample is None:
            time.sleep(0.005)
            continue
        try:
            s = decode(sample.payload.to_bytes())
        except CoordStateError:
            continue
        session.put(f"coopsim/{mission}/{victim}/state", encode(dataclasses.replace(s, gamma=s.gamma + 0.3)))
    token.undeclare()
    sub.undeclare()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
