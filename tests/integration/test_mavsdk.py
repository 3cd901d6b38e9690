"""MAVSDK 4.1.0 (the native binding on PyPI, ``mavsdk.asyncio``) flies the SITL quadcopter.

MAVSDK 4.x is not the gRPC MAVSDK-Python: there is no ``mavsdk_server`` and no gRPC port, the
C++ library (``mavsdk/lib/libcmavsdk.so``) runs inside the client process (docs/reference/ardupilot.md §4.1).
So the client runs in its own process, this very module run with ``python -m``, and is stopped by PID like
the vehicle. It listens with ``udpin://127.0.0.1:P`` while the SITL is started with
``--out udp:127.0.0.1:P`` and speed-up 5, and appends one JSON line per milestone to a results file
of its own (``--results FILE``). Its stdout is not a channel: libmavsdk writes its own log lines
there, and they can land in the middle of ours.

MAVSDK reads the heartbeat's autopilot (ARDUPILOTMEGA) and type (QUADROTOR) and so maps its
Offboard mode to ArduCopter GUIDED (4), arms, takes off with NAV_TAKEOFF after switching to GUIDED,
streams SET_POSITION_TARGET_LOCAL_NED velocities at 20 Hz, and lands with NAV_LAND. Everything the
client reports is checked against the vehicle's own telemetry, read by our pymavlink client on a
TCP connection at the same time. Budget: about 15 s wall per test.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import select
import socket
import sys
import time
from pathlib import Path

from tests.integration import sitl_helpers as h

mavlink = h.mavlink

HOME = (38.6936, -9.22, 0.0)  # the SITL's default home (autopilot.geodetic.DEFAULT_HOME)
TAKEOFF_ALT_M = 5.0
V_NORTH_MPS = 2.0
V_EAST_MPS = 1.5
LEG_M = 8.0
LEG_YAW_DEG = 90.0
BOAT_MPS = 1.0
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
READY_S = 30.0  # wall bound on the SITL's ready line (slow imports on a busy machine)


# ---------------------------------------------------------------- the MAVSDK client (own process)
def _angle_deg(a: float, b: float) -> float:
    """|a - b| wrapped to [0, 180] degrees."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


_RESULTS: list[str] = []  # the results file, set by main()


def _result(step: str, **fields: object) -> None:
    with open(_RESULTS[0], "a", encoding="utf-8") as f:
        f.write(json.dumps({"step": step, **fields}) + "\n")


async def _first(stream, cond, timeout_s: float, what: str):
    """The first item of an async generator meeting ``cond``, within ``timeout_s`` wall seconds."""
    async def scan():
        async for item in stream:
            if cond(item):
                return item
    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"MAVSDK: no {what} within {timeout_s} s") from None


async def _client(url: str, scenario: str) -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
        await sdk.add_any_connection(url)
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        _result("connected", sysid=await system.get_system_id(),
                autopilot=(await system.autopilot_type()).name, vehicle=(await system.vehicle_type()).name,
                version=await sdk.version())
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        health = await _first(tel.subscribe_health(), lambda x: x.is_global_position_ok
                              and x.is_home_position_ok and x.is_armable, 20.0, "healthy, armable state")
        home = await tel.home()
        _result("health", **{k: bool(getattr(health, k)) for k in (
            "is_global_position_ok", "is_home_position_ok", "is_local_position_ok", "is_armable")},
            home=[home.latitude_deg, home.longitude_deg, home.absolute_altitude_m],
            mode=(await tel.flight_mode()).name)
        await act.arm()
        await _first(tel.subscribe_armed(), bool, 10.0, "armed")
        _result("armed")

        if scenario == "offboard-stop":
            # On the ground: GUIDED via offboard.start(), then offboard.stop() (MAVSDK's "Hold").
            await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            await off.start()
            mode = await _first(tel.subscribe_flight_mode(), lambda m: m.name == "OFFBOARD", 10.0, "OFFBOARD")
            _result("offboard", mode=mode.name)
            await off.stop()
            mode = await _first(tel.subscribe_flight_mode(), lambda m: m.name != "OFFBOARD", 10.0,
                                "not OFFBOARD")
            _result("offboard-stopped", mode=mode.name, active=await off.is_active())
            return

        if scenario == "boat":
            # Offboard = Rover GUIDED (15); velocity + yaw = speed and heading; stop = HOLD (4).
            await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            await off.start()
            mode = await _first(tel.subscribe_flight_mode(), lambda m: m.name == "OFFBOARD", 10.0, "OFFBOARD")
            _result("offboard", mode=mode.name)
            await off.set_velocity_ned(VelocityNedYaw(BOAT_MPS, 0.0, 0.0, 0.0))
            pv = await _first(tel.subscribe_position_velocity_ned(), lambda x: x.position.north_m > LEG_M,
                              60.0, f"{LEG_M} m north")
            _result("leg", vel=[pv.velocity.north_m_s, pv.velocity.east_m_s],
                    pos=[pv.position.north_m, pv.position.east_m])
            await off.stop()
            mode = await _first(tel.subscribe_flight_mode(), lambda m: m.name != "OFFBOARD", 10.0,
                                "not OFFBOARD")
            await act.disarm()
            await _first(tel.subscribe_armed(), lambda x: not x, 10.0, "disarmed")
            _result("stopped", mode=mode.name, active=await off.is_active())
            return

        await act.set_takeoff_altitude(TAKEOFF_ALT_M)
        await act.takeoff()
        pos = await _first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 0.9 * TAKEOFF_ALT_M,
                           30.0, "takeoff altitude")
        _result("took-off", rel_alt_m=pos.relative_altitude_m, in_air=await tel.in_air())

        # Offboard = GUIDED on ArduPilot; a setpoint must be set before start().
        await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await off.start()
        _result("offboard", mode=(await tel.flight_mode()).name, active=await off.is_active())
        # Face east while hovering first, then fly east nose first and north sideways: yawing and
        # accelerating at once makes the speed overshoot for seconds (see docs/clients.md).
        await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, LEG_YAW_DEG))
        await _first(tel.subscribe_heading(), lambda x: _angle_deg(x.heading_deg, LEG_YAW_DEG) < 2.0, 30.0,
                     f"heading {LEG_YAW_DEG} deg")
        # Reaching the heading is not the end of the turn: the yaw rate (and, with the report's large
        # rotor inertia, its gyroscopic coupling into roll and pitch) takes a few more seconds of sim
        # time to die out; a leg started earlier overshoots in speed.
        await asyncio.sleep(1.0)  # wall seconds: 5 s of sim time at --speedup 5
        start = (await tel.position_velocity_ned()).position
        legs = []
        for vn, ve in ((0.0, V_EAST_MPS), (V_NORTH_MPS, 0.0)):
            await off.set_velocity_ned(VelocityNedYaw(vn, ve, 0.0, LEG_YAW_DEG))
            origin = (await tel.position_velocity_ned()).position

            def far(pv, o=origin):
                return math.hypot(pv.position.north_m - o.north_m, pv.position.east_m - o.east_m) > LEG_M
            pv = await _first(tel.subscribe_position_velocity_ned(), far, 30.0, f"a {LEG_M} m leg")
            heading = await tel.heading()
            legs.append({"cmd": [vn, ve, LEG_YAW_DEG], "vel": [pv.velocity.north_m_s, pv.velocity.east_m_s,
                                                           pv.velocity.down_m_s],
                         "pos": [pv.position.north_m, pv.position.east_m, pv.position.down_m],
                         "heading_deg": heading.heading_deg})
        _result("legs", start=[start.north_m, start.east_m, start.down_m], legs=legs)

        await act.land()
        await _first(tel.subscribe_in_air(), lambda a: not a, 60.0, "landed")
        await _first(tel.subscribe_armed(), lambda a: not a, 30.0, "disarmed after landing")
        final = (await tel.position_velocity_ned()).position
        _result("landed", pos=[final.north_m, final.east_m, final.down_m],
                mode=(await tel.flight_mode()).name)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="MAVSDK client used by test_mavsdk.py")
    ap.add_argument("--url", required=True)
    ap.add_argument("--scenario", choices=("fly", "offboard-stop", "boat"), default="fly")
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--results", required=True, help="file to append one JSON line per milestone to")
    args = ap.parse_args(argv)
    _RESULTS[:] = [args.results]
    try:
        asyncio.run(asyncio.wait_for(_client(args.url, args.scenario), args.timeout_s))
    except Exception as exc:  # noqa: BLE001 - reported to the test, which fails on it
        _result("error", error=f"{type(exc).__name__}: {exc}")
        return 1
    _result("done")
    return 0


# ---------------------------------------------------------------- the tests (pytest process)
def _run_client(processes, sitl, udp_port: int, scenario: str, wall_s: float,
                results_path: Path, module: str = "tests.integration.test_mavsdk") -> tuple[dict, list]:
    """Run the client (``module`` run with ``python -m``) while our own pymavlink client watches the
    vehicle; returns the client's results by step and every vehicle message seen."""
    watcher = h.connect(sitl.url, source_system=251)
    client = processes.python("-m", module, "--url", f"udpin://127.0.0.1:{udp_port}",
                              "--scenario", scenario, "--timeout-s", str(wall_s),
                              "--results", str(results_path))
    seen: list = []
    log: list[str] = []
    deadline = time.monotonic() + wall_s + 10.0
    fd = client.stdout
    buf = b""
    while time.monotonic() < deadline:
        msg = watcher.recv_match(blocking=False)
        while msg is not None:
            if msg.get_srcSystem() == sitl.sysid and msg.get_srcComponent() == 1:
                seen.append(msg)
            msg = watcher.recv_match(blocking=False)
        r, _, _ = select.select([fd.fileno(), watcher.port.fileno()], [], [], 0.1)
        if fd.fileno() in r:
            chunk = os.read(fd.fileno(), 65536)
            if not chunk:
                break
            buf += chunk
            *lines, buf = buf.split(b"\n")
            log.extend(raw.decode("utf-8", "replace") for raw in lines)
    rc = processes.stop(client)
    watcher.close()
    results: dict[str, dict] = {}
    if results_path.exists():
        for line in results_path.read_text(encoding="utf-8").splitlines():
            item = json.loads(line)
            results[item["step"]] = item
    assert "error" not in results, results["error"]["error"] + "\n" + "\n".join(log[-40:])
    assert "done" in results and rc == 0, f"client rc={rc}:\n" + "\n".join(log[-40:])
    return results, seen


def test_mavsdk_arms_takes_off_flies_offboard_velocities_and_lands(processes, tmp_path):
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(processes, "quad", "--speedup", "5", udp_out=[udp_port], ready_timeout_s=READY_S)
    r, seen = _run_client(processes, sitl, udp_port, "fly", wall_s=90.0,
                          results_path=tmp_path / "mavsdk-results.jsonl")

    c = r["connected"]
    assert (c["sysid"], c["autopilot"], c["vehicle"]) == (sitl.sysid, "ARDUPILOT", "MULTICOPTER")
    assert c["version"].startswith("v4."), c
    hl = r["health"]
    assert hl["is_global_position_ok"] and hl["is_home_position_ok"] and hl["is_armable"]
    assert abs(hl["home"][0] - HOME[0]) < 1e-6 and abs(hl["home"][1] - HOME[1]) < 1e-6
    assert abs(hl["home"][2] - HOME[2]) < 0.5
    assert hl["mode"] == "STABILIZED"  # ArduCopter STABILIZE as MAVSDK names it
    assert r["took-off"]["in_air"] and r["took-off"]["rel_alt_m"] > 0.9 * TAKEOFF_ALT_M
    assert r["offboard"]["mode"] == "OFFBOARD" and r["offboard"]["active"]
    legs = r["legs"]["legs"]
    # Each leg: the commanded velocity (within 0.3 m/s), altitude held (within 1 m), heading as asked.
    for leg in legs:
        vn, ve, yaw_deg = leg["cmd"]
        assert math.hypot(leg["vel"][0] - vn, leg["vel"][1] - ve) < 0.3, leg
        assert abs(leg["pos"][2] + TAKEOFF_ALT_M) < 1.0, leg
        assert _angle_deg(leg["heading_deg"], yaw_deg) < 5.0, leg
    east_leg, north_leg = legs
    assert east_leg["pos"][1] - r["legs"]["start"][1] > LEG_M - 0.5
    assert north_leg["pos"][0] - east_leg["pos"][0] > LEG_M - 0.5
    assert r["landed"]["pos"][2] > -0.3  # on the ground (NED down ~ 0)

    # The vehicle's own account, from our second client: GUIDED while armed, the climb, the speed, LAND.
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    assert any(m.custom_mode == h.COPTER["GUIDED"] and m.base_mode & ARMED for m in beats)
    assert any(m.custom_mode == h.COPTER["LAND"] for m in beats)
    assert not beats[-1].base_mode & ARMED
    rel_alt = [m.relative_alt / 1000.0 for m in seen if m.get_type() == "GLOBAL_POSITION_INT"]
    assert max(rel_alt) > 0.9 * TAKEOFF_ALT_M and rel_alt[-1] < 0.3
    speeds = [math.hypot(m.vx, m.vy) for m in seen if m.get_type() == "LOCAL_POSITION_NED"]
    assert any(abs(s - V_NORTH_MPS) < 0.2 for s in speeds) and any(abs(s - V_EAST_MPS) < 0.2 for s in speeds)
    targets = [m for m in seen if m.get_type() == "POSITION_TARGET_LOCAL_NED"]
    assert any(abs(m.vx - V_NORTH_MPS) < 1e-3 and abs(m.vy) < 1e-3 for m in targets)


def test_mavsdk_drives_the_asv_in_offboard_and_stops_it_in_hold(processes, tmp_path):
    """MAVSDK's Rover mapping: Offboard = GUIDED (15), velocity + yaw = speed and heading, stop = HOLD."""
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(processes, "asv", "--speedup", "5", udp_out=[udp_port], ready_timeout_s=READY_S)
    r, seen = _run_client(processes, sitl, udp_port, "boat", wall_s=60.0,
                          results_path=tmp_path / "mavsdk-results.jsonl")
    # MAVSDK 4.1.0 files MAV_TYPE_SURFACE_BOAT under GENERIC (its Vehicle enum has no boat); its mode
    # tables still key on the heartbeat type, so the modes below are Rover's.
    assert r["connected"]["autopilot"] == "ARDUPILOT" and r["connected"]["vehicle"] in ("GENERIC", "ROVER")
    assert r["health"]["is_armable"] and r["health"]["mode"] == "HOLD"
    assert r["offboard"]["mode"] == "OFFBOARD"
    vn, ve = r["leg"]["vel"]
    assert abs(vn - BOAT_MPS) < 0.15 and abs(ve) < 0.1, r["leg"]  # speed held, heading north
    assert abs(r["leg"]["pos"][1]) < 0.5, r["leg"]
    assert r["stopped"]["mode"] == "HOLD" and not r["stopped"]["active"]
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    assert any(m.custom_mode == h.ROVER["GUIDED"] and m.base_mode & ARMED for m in beats)
    assert beats[-1].custom_mode == h.ROVER["HOLD"] and not beats[-1].base_mode & ARMED


def test_mavsdk_offboard_stop_switches_the_quad_to_brake(processes, tmp_path):
    """offboard.stop() is MAVSDK's "Hold", which MAVSDK 4.1.0 sends to ArduCopter as BRAKE (17)."""
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(processes, "quad", "--speedup", "5", udp_out=[udp_port], ready_timeout_s=READY_S)
    r, seen = _run_client(processes, sitl, udp_port, "offboard-stop", wall_s=40.0,
                          results_path=tmp_path / "mavsdk-results.jsonl")
    assert r["offboard"]["mode"] == "OFFBOARD"  # offboard.start(): GUIDED
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    assert any(m.custom_mode == h.COPTER["GUIDED"] for m in beats)
    stopped = r["offboard-stopped"]
    assert stopped["mode"] == "HOLD" and not stopped["active"], stopped
    assert beats[-1].custom_mode == h.COPTER["BRAKE"]  # MAVSDK's Hold on a copter


if __name__ == "__main__":
    sys.exit(main())
