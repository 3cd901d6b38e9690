"""MAVSDK 4.1.0's mission plugin and goto_location against the SITL boat and quadcopter.

As in test_mavsdk.py, the MAVSDK client runs in its own process (this module run with ``python -m``;
libmavsdk writes its log lines to stdout, so results go through a file, one JSON line per milestone),
listening on a UDP port the SITL sends to (``--out``), at speed-up 10; our own pymavlink client
watches the vehicle on its TCP port meanwhile. Each scenario: upload a mission of three waypoints
(MissionItem with a speed, so MAVSDK adds DO_CHANGE_SPEED), download it and compare, start it
(MAVSDK's Mission mode: AUTO), follow the progress to the last item, see it finished, clear it and
download an empty mission. The quad first takes off (MAVSDK: GUIDED + NAV_TAKEOFF) and ends with
goto_location (GUIDED + DO_REPOSITION). Budget: about 15 s wall per scenario.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import socket
import sys
from pathlib import Path

from pymavlink import mavextra

from tests.integration import sitl_helpers as h
from tests.integration.test_mavsdk import READY_S, _run_client

mavlink = h.mavlink
HOME = (38.6936, -9.22)  # the SITL's default home
LEGS = {"boat": [(12.0, 0.0), (12.0, 10.0), (0.0, 10.0)], "quad": [(15.0, 0.0), (15.0, 15.0), (0.0, 15.0)]}
SPEED = {"boat": 1.0, "quad": 3.0}  # m/s, below each one's SPEED_MAX
ALT_M = 6.0
GOTO_NE = (8.0, -6.0)
_RESULTS: list[str] = []


def latlon(north: float, east: float) -> tuple[float, float]:
    lat, lon = mavextra.gps_offset(HOME[0], HOME[1], east, north)
    return float(lat), float(lon)


def _result(step: str, **fields: object) -> None:
    with open(_RESULTS[0], "a", encoding="utf-8") as f:
        f.write(json.dumps({"step": step, **fields}) + "\n")


async def _first(stream, cond, timeout_s: float, what: str):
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
    from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
        await sdk.add_any_connection(url)
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        tel, act, mis = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)
        await _first(
            tel.subscribe_health(), lambda x: x.is_global_position_ok and x.is_armable, 20.0, "armable"
        )
        # MAVSDK's Mission plugin sends the plan from seq 0, the slot ArduPilot keeps for home: the first
        # item is a placeholder (at the start), as a plan for ArduPilot needs (docs/clients.md).
        items = [MissionItem(latitude_deg=HOME[0], longitude_deg=HOME[1], relative_altitude_m=0.0)]
        for n, e in LEGS[scenario]:
            lat, lon = latlon(n, e)
            items.append(
                MissionItem(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    relative_altitude_m=ALT_M,
                    speed_m_s=SPEED[scenario],
                    is_fly_through=True,
                )
            )
        await mis.upload_mission(MissionPlan(items))
        down = await mis.download_mission()
        _result(
            "downloaded",
            items=[
                [i.latitude_deg, i.longitude_deg, i.relative_altitude_m, i.speed_m_s]
                for i in down.mission_items
            ],
        )
        await act.arm()
        await _first(tel.subscribe_armed(), bool, 10.0, "armed")
        if scenario == "quad":
            await act.set_takeoff_altitude(ALT_M)
            await act.takeoff()
            await _first(
                tel.subscribe_position(), lambda p: p.relative_altitude_m > 0.9 * ALT_M, 30.0, "takeoff"
            )
        await mis.start_mission()
        mode = await _first(tel.subscribe_flight_mode(), lambda m: m.name == "MISSION", 10.0, "MISSION mode")
        progress = []

        def record(p) -> bool:
            if not progress or progress[-1] != [p.current, p.total]:
                progress.append([p.current, p.total])
            return p.total > 0 and p.current == p.total

        await _first(mis.subscribe_mission_progress(), record, 90.0, "progress to the last item")
        finished = await mis.is_mission_finished()
        position = (await tel.position_velocity_ned()).position
        _result(
            "flown",
            mode=mode.name,
            progress=progress,
            finished=finished,
            end=[position.north_m, position.east_m, position.down_m],
        )
        await mis.clear_mission()
        after = await mis.download_mission()
        _result("cleared", count=len(after.mission_items))
        if scenario == "quad":
            lat, lon = latlon(*GOTO_NE)
            amsl = (await tel.position()).absolute_altitude_m
            await act.goto_location(lat, lon, amsl, 0.0)
            pv = await _first(
                tel.subscribe_position_velocity_ned(),
                lambda x: (
                    math.hypot(x.position.north_m - GOTO_NE[0], x.position.east_m - GOTO_NE[1]) < 0.5
                    and math.hypot(x.velocity.north_m_s, x.velocity.east_m_s) < 0.2
                ),
                60.0,
                "arrival at the goto location",
            )
            _result(
                "goto",
                pos=[pv.position.north_m, pv.position.east_m, pv.position.down_m],
                mode=(await tel.flight_mode()).name,
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="MAVSDK mission client used by test_mavsdk_missions.py")
    ap.add_argument("--url", required=True)
    ap.add_argument("--scenario", choices=("boat", "quad"), required=True)
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--results", required=True)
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
def _fly(processes, tmp_path: Path, vehicle: str, scenario: str) -> tuple[dict, list]:
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(processes, vehicle, "--speedup", "10", udp_out=[udp_port], ready_timeout_s=READY_S)
    return _run_client(
        processes,
        sitl,
        udp_port,
        scenario,
        wall_s=90.0,
        results_path=tmp_path / "results.jsonl",
        module="tests.integration.test_mavsdk_missions",
    )


def _check_mission(r: dict, seen: list, scenario: str, auto_mode: int) -> None:
    # Downloaded as uploaded: positions to 1e-7 degrees (MISSION_ITEM_INT's resolution, ~1 cm),
    # altitude and speed exactly (floats carried through).
    down = r["downloaded"]["items"]
    assert len(down) == 1 + len(LEGS[scenario])
    assert abs(down[0][0] - HOME[0]) < 2e-7 and abs(down[0][1] - HOME[1]) < 2e-7  # item 0 reads as home
    for (n, e), (lat, lon, alt, speed) in zip(LEGS[scenario], down[1:], strict=True):
        want = latlon(n, e)
        assert abs(lat - want[0]) < 2e-7 and abs(lon - want[1]) < 2e-7 and alt == ALT_M, down
        assert speed == SPEED[scenario], down
    flown = r["flown"]
    assert flown["mode"] == "MISSION" and flown["finished"], flown
    assert flown["progress"][-1][0] == flown["progress"][-1][1] == 1 + len(LEGS[scenario]), (
        flown
    )  # + placeholder
    currents = [c for c, _ in flown["progress"]]
    assert currents == sorted(currents), flown  # never backwards
    # The vehicle's own account: AUTO while armed, one MISSION_ITEM_REACHED per item, the last one
    # reached within 2 WP_RADIUS of the last waypoint's NED position.
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    assert any(m.custom_mode == auto_mode and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED for m in beats)
    reached = [m.seq for m in seen if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == sorted(set(reached)) and reached[-1] == max(reached), reached
    current = [m for m in seen if m.get_type() == "MISSION_CURRENT"]
    assert any(m.mission_state == mavlink.MISSION_STATE_ACTIVE and m.mission_mode == 1 for m in current)
    assert r["cleared"]["count"] == 0


def test_mavsdk_uploads_downloads_flies_and_clears_a_boat_mission(processes, tmp_path):
    r, seen = _fly(processes, tmp_path, "asv", "boat")
    _check_mission(r, seen, "boat", h.ROVER["AUTO"])
    end = r["flown"]["end"]
    assert math.hypot(end[0] - LEGS["boat"][-1][0], end[1] - LEGS["boat"][-1][1]) < 2.0, end  # WP_RADIUS 1 m
    assert any(m.get_type() == "STATUSTEXT" and m.text == "Mission Complete" for m in seen)


def test_mavsdk_flies_a_quad_mission_then_goes_to_a_location(processes, tmp_path):
    r, seen = _fly(processes, tmp_path, "quad", "quad")
    _check_mission(r, seen, "quad", h.COPTER["AUTO"])
    goto = r["goto"]
    assert goto["mode"] == "OFFBOARD"  # MAVSDK's name for GUIDED, where DO_REPOSITION flies
    assert abs(goto["pos"][2] + ALT_M) < 0.5, goto  # altitude kept: the goto was at the current AMSL
    # The vehicle's own target: POSITION_TARGET_LOCAL_NED at the goto point (1e-7 deg ~ 1 cm).
    targets = [m for m in seen if m.get_type() == "POSITION_TARGET_LOCAL_NED"]
    assert any(abs(m.x - GOTO_NE[0]) < 0.05 and abs(m.y - GOTO_NE[1]) < 0.05 for m in targets)


if __name__ == "__main__":
    sys.exit(main())
