"""A fleet: two ASVs and two quadcopters at once, as instances 0-3 (system ids 1-4).

Each vehicle gets a free TCP port and its own home (10 m apart along the meridian) and sends its
``--out`` stream to one shared UDP port, where a single pymavlink listener must see four distinct
system ids, each with its vehicle's MAV_TYPE and a GLOBAL_POSITION_INT at its own home (so the
streams are not mixed up). One pymavlink client per vehicle, on its TCP port, confirms type and
system id, and a mode change on one vehicle shows up for that system id only. Real-time clock.
Budget: about 10 s.
"""

from __future__ import annotations

import socket
import time

from tests.integration import sitl_helpers as h

mavlink = h.mavlink

FLEET = ("asv", "asv", "quad", "quad")  # instance i -> system id i + 1
MAV_TYPE = {"asv": mavlink.MAV_TYPE_SURFACE_BOAT, "quad": mavlink.MAV_TYPE_QUADROTOR}
BOOT_MODE = {"asv": h.ROVER["HOLD"], "quad": h.COPTER["STABILIZE"]}
HOME_LAT0, HOME_LON = 38.6936, -9.22
HOME_STEP_DEG = 10.0 / 111_000.0  # about 10 m of latitude between neighbours


def _home_lat(i: int) -> float:
    return HOME_LAT0 + i * HOME_STEP_DEG


def test_two_asvs_and_two_quads_on_distinct_ports_and_system_ids(processes):
    shared_port = h.free_port(socket.SOCK_DGRAM)
    gcs = h.mavutil.mavlink_connection(f"udpin:127.0.0.1:{shared_port}", source_system=255,
                                       dialect="ardupilotmega")
    fleet = []
    for i, kind in enumerate(FLEET):
        # Real time (the default clock): four physics loops share two busy cores.
        home = f"{_home_lat(i)},{HOME_LON},0,0"
        fleet.append(h.start_sitl(processes, kind, "--instance", str(i), "--home", home,
                                  udp_out=[shared_port], ready_timeout_s=30.0))
    assert len({s.tcp_port for s in fleet}) == 4
    assert [s.sysid for s in fleet] == [1, 2, 3, 4]  # --instance i -> system id i + 1

    # One client per vehicle, on its own TCP port.
    clients = []
    for s, kind in zip(fleet, FLEET, strict=True):
        conn = h.connect(s.url)
        hb = h.wait_msg(conn, "HEARTBEAT")
        assert (hb.get_srcSystem(), hb.type, hb.autopilot, hb.custom_mode) == (
            s.sysid, MAV_TYPE[kind], mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, BOOT_MODE[kind])
        clients.append(conn)

    # One UDP listener hears all four: distinct system ids, the right types, each at its own home.
    types: dict[int, int] = {}
    lat: dict[int, float] = {}
    deadline = time.monotonic() + 15.0
    while (len(types) < 4 or len(lat) < 4) and time.monotonic() < deadline:
        msg = gcs.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"], blocking=True, timeout=0.5)
        if msg is None or msg.get_srcComponent() != 1:
            continue
        if msg.get_type() == "HEARTBEAT":
            types[msg.get_srcSystem()] = msg.type
        else:
            lat[msg.get_srcSystem()] = msg.lat * 1e-7
    assert types == {i + 1: MAV_TYPE[kind] for i, kind in enumerate(FLEET)}, types
    assert sorted(lat) == [1, 2, 3, 4], lat
    for i in range(4):
        # Disarmed at its home: within 0.1 m (1e-6 deg of latitude is 0.11 m).
        assert abs(lat[i + 1] - _home_lat(i)) < 1e-6, (i + 1, lat[i + 1], _home_lat(i))

    # A command to vehicle 2 only changes vehicle 2, as heard on the shared stream.
    assert h.set_mode(clients[1], h.ROVER["MANUAL"]) == mavlink.MAV_RESULT_ACCEPTED
    modes: dict[int, int] = {}
    deadline = time.monotonic() + 10.0
    while (len(modes) < 4 or modes.get(2) != h.ROVER["MANUAL"]) and time.monotonic() < deadline:
        msg = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if msg is not None and msg.get_srcComponent() == 1:
            modes[msg.get_srcSystem()] = msg.custom_mode
    assert modes == {1: h.ROVER["HOLD"], 2: h.ROVER["MANUAL"], 3: h.COPTER["STABILIZE"],
                     4: h.COPTER["STABILIZE"]}, modes
    for conn in clients:
        conn.close()
    gcs.close()
    assert all(s.proc.poll() is None for s in fleet)
