"""Eight SITL instances side by side on their default ports (sim_vehicle.py's: TCP 5760+10i, UDP out
14550+10i and 14551+10i; docs/clients.md), each watched by its own MAVSDK process connected exactly
as docs/clients.md says (``udpin://127.0.0.1:14551+10i``), which must see one system, that
instance's (system id i+1); and by a pymavlink ground station on ``udpin:127.0.0.1:14550+10i``,
which must hear that one system only.

Default ports cannot be chosen free, so this test uses instances 20-27 (TCP 5960-6030, UDP
14750-14821), high enough to be out of the way of a user's instance 0-9. Before starting anything it
binds every one of those ports itself for a moment and listens: a port taken, or a packet arriving
(someone else's vehicle already sending there), skips the test with a message instead of attaching
to someone else's vehicle. Each SITL and each MAVSDK process is stopped by PID. Budget ~20 s wall.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import select
import socket
import sys
import time
from pathlib import Path

import pytest

from tests.integration import sitl_helpers as h

INSTANCES = range(20, 28)
LISTEN_S = 5.0  # wall seconds each MAVSDK listens before it counts the systems it has seen
_RESULTS: list[str] = []


def ports(i: int) -> tuple[int, int, int]:
    """(TCP, first UDP out, second UDP out) of instance ``i``: sitl/runner.py's defaults."""
    return 5760 + 10 * i, 14550 + 10 * i, 14551 + 10 * i


def mavsdk_url(i: int) -> str:
    """MAVSDK for instance i (docs/clients.md): listen on the second UDP port."""
    return f"udpin://127.0.0.1:{ports(i)[2]}"


def gcs_url(i: int) -> str:
    """pymavlink (and MAVProxy's --master) for instance i as a ground station (docs/clients.md)."""
    return f"udpin:127.0.0.1:{ports(i)[1]}"


async def _client(url: str) -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
        await sdk.add_any_connection(url)
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        await asyncio.sleep(LISTEN_S)  # time for a second vehicle on this port to show up
        ids = [await s.get_system_id() for s in await sdk.get_systems()]
        with open(_RESULTS[0], "a", encoding="utf-8") as f:
            f.write(json.dumps({"systems": ids}) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="MAVSDK client of test_ports.py")
    ap.add_argument("--url", required=True)
    ap.add_argument("--results", required=True)
    args = ap.parse_args(argv)
    _RESULTS[:] = [args.results]
    try:
        asyncio.run(asyncio.wait_for(_client(args.url), 40.0))
    except Exception as exc:  # noqa: BLE001 - reported to the test
        with open(args.results, "a", encoding="utf-8") as f:
            f.write(json.dumps({"error": f"{type(exc).__name__}: {exc}"}) + "\n")
        return 1
    return 0


def _ports_free_and_quiet() -> str | None:
    """None if every port of the instances can be bound and no packet arrives on the UDP ones within
    0.3 s; else why not."""
    socks = []
    try:
        for i in INSTANCES:
            tcp, udp1, udp2 = ports(i)
            kinds = ((tcp, socket.SOCK_STREAM), (udp1, socket.SOCK_DGRAM), (udp2, socket.SOCK_DGRAM))
            for port, kind in kinds:
                s = socket.socket(socket.AF_INET, kind)
                socks.append(s)
                try:
                    s.bind(("127.0.0.1", port))
                except OSError as exc:
                    return f"port {port} (instance {i}) is taken ({exc.strerror})"
        udp = [s for s in socks if s.type == socket.SOCK_DGRAM]
        readable, _, _ = select.select(udp, [], [], 0.3)
        if readable:
            return f"something already sends to UDP port {readable[0].getsockname()[1]}"
        return None
    finally:
        for s in socks:
            s.close()


def test_eight_instances_on_default_ports_each_mavsdk_sees_exactly_one_system(processes, tmp_path: Path):
    why = _ports_free_and_quiet()
    if why is not None:
        pytest.skip(f"default ports of instances {INSTANCES.start}-{INSTANCES.stop - 1} not usable: {why}")
    sitls = {}
    for i in INSTANCES:
        cmd = [sys.executable, "-m", "sitl", "--vehicle", "asv" if i % 2 else "quad", "--instance", str(i),
               "--state-dir", ""]
        proc = processes.start(cmd)
        line = h.read_line(proc, 30.0)
        if not line.startswith("ready"):
            pytest.skip(f"instance {i} did not start on its default ports: {line}")
        tcp, udp1, udp2 = ports(i)
        assert f"tcp=127.0.0.1:{tcp}" in line and f"out=127.0.0.1:{udp1},127.0.0.1:{udp2}" in line, line
        assert f"sysid={i + 1}" in line
        sitls[i] = proc
    clients = {}
    for i in INSTANCES:
        results = tmp_path / f"mavsdk-{i}.jsonl"
        clients[i] = (processes.python("-m", "tests.integration.test_ports", "--url", mavsdk_url(i),
                                       "--results", str(results)), results)
    # Meanwhile a pymavlink ground station on each instance's GCS port: the systems it hears in 3 s.
    gcs = {i: h.mavutil.mavlink_connection(gcs_url(i), source_system=255, dialect="ardupilotmega")
           for i in INSTANCES}
    heard: dict[int, set[int]] = {i: set() for i in INSTANCES}
    listen_end = time.monotonic() + 3.0
    while time.monotonic() < listen_end:
        for i, conn in gcs.items():
            while (msg := conn.recv_match(blocking=False)) is not None:
                if msg.get_type() != "BAD_DATA":
                    heard[i].add(msg.get_srcSystem())
        time.sleep(0.05)
    for conn in gcs.values():
        conn.close()
    assert heard == {i: {i + 1} for i in INSTANCES}, heard  # one system on each GCS port, its own
    deadline = time.monotonic() + 60.0
    for proc, _ in clients.values():
        while proc.poll() is None and time.monotonic() < deadline:
            if proc.stdout is not None:  # libmavsdk's own log lines: read so the pipe never fills
                r, _, _ = select.select([proc.stdout.fileno()], [], [], 0.2)
                if r:
                    os.read(proc.stdout.fileno(), 65536)
        processes.stop(proc)
    for i, (_, results) in clients.items():
        assert results.exists(), f"instance {i}: the MAVSDK client wrote nothing"
        lines = [json.loads(x) for x in results.read_text().splitlines()]
        assert lines and "error" not in lines[-1], (i, lines)
        assert lines[-1]["systems"] == [i + 1], (i, lines)  # exactly one system, this instance's
    for proc in sitls.values():
        assert processes.stop(proc) == 0


if __name__ == "__main__":
    sys.exit(main())
