"""MAVSDK 4.1.0 flies the SITL quadcopter with its manual-control plugin and reads parameters in
ArduPilot's units through its action and param plugins (docs/clients.md, "Manual control").

The client runs in its own process (this module run with ``python -m``, as test_mavsdk.py explains)
and writes one JSON line per milestone to its results file; pytest checks each against the
vehicle's own telemetry seen by a pymavlink watcher.

- Units: ``action.get_return_to_launch_altitude`` is RTL_ALT (INT32, cm) / 100 = 15 m; setting 20 m
  makes RTL_ALT 2000; the param plugin reads RTL_ALT as an int (1500 first) and WPNAV_SPEED as a
  float (200 cm/s). A wrong type is refused by MAVSDK itself (ArduPilot's RTL_ALT is INT32).
- Manual control: MAVSDK is system 245 (its GROUND_STATION default); ArduPilot takes
  MANUAL_CONTROL only from SYSID_MYGCS, so the client sets SYSID_MYGCS = 245 first (the ArduPilot
  way). Then, in the air: ``set_manual_control_input(0, 0, 0.5, 0)`` streamed at 10 Hz,
  ``start_altitude_control()`` (ALT_HOLD, 2), and z = 0.7 climbs.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import socket
import sys
from pathlib import Path

from tests.integration import sitl_helpers as h
from tests.integration.test_mavsdk import READY_S, _first, _run_client

mavlink = h.mavlink
_RESULTS: list[str] = []
TAKEOFF_ALT_M = 5.0
CLIMB_S = 4.0  # wall seconds of z = 0.7: 20 s of sim time at --speedup 5


def _result(step: str, **fields: object) -> None:
    with open(_RESULTS[0], "a", encoding="utf-8") as f:
        f.write(json.dumps({"step": step, **fields}) + "\n")


async def _client(url: str) -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(url)
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        tel, act = TelemetryAsync(system), ActionAsync(system)
        man, par = ManualControlAsync(system), ParamAsync(system)
        await _first(tel.subscribe_health(), lambda x: x.is_armable and x.is_home_position_ok, 20.0,
                     "armable")
        rtl_m = await act.get_return_to_launch_altitude()
        rtl_cm = await par.get_param_int("RTL_ALT")
        wpnav = await par.get_param_float("WPNAV_SPEED")
        await act.set_return_to_launch_altitude(20.0)
        _result("units", rtl_m=rtl_m, rtl_cm=rtl_cm, wpnav=wpnav,
                rtl_after_cm=await par.get_param_int("RTL_ALT"),
                rtl_after_m=await act.get_return_to_launch_altitude(), sysid=config.system_id)
        await par.set_param_int("SYSID_MYGCS", config.system_id)
        await act.arm()
        await act.set_takeoff_altitude(TAKEOFF_ALT_M)
        await act.takeoff()
        await _first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 0.9 * TAKEOFF_ALT_M, 30.0,
                     "takeoff altitude")
        for _ in range(10):  # "requires manual control input to be sent regularly already"
            await man.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.1)
        await man.start_altitude_control()
        mode = await _first(tel.subscribe_flight_mode(), lambda m: m.name != "OFFBOARD", 10.0,
                            "altitude control")
        for _ in range(10):
            await man.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.1)
        start = (await tel.position()).relative_altitude_m
        for _ in range(int(CLIMB_S / 0.1)):
            await man.set_manual_control_input(0.0, 0.0, 0.7, 0.0)
            await asyncio.sleep(0.1)
        end = (await tel.position()).relative_altitude_m
        _result("climbed", mode=mode.name, start=start, end=end)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="MAVSDK client used by test_mavsdk_manual.py")
    ap.add_argument("--url", required=True)
    ap.add_argument("--scenario", default="manual")
    ap.add_argument("--timeout-s", type=float, default=90.0)
    ap.add_argument("--results", required=True)
    args = ap.parse_args(argv)
    _RESULTS[:] = [args.results]
    try:
        asyncio.run(asyncio.wait_for(_client(args.url), args.timeout_s))
    except Exception as exc:  # noqa: BLE001 - reported to the test, which fails on it
        _result("error", error=f"{type(exc).__name__}: {exc}")
        return 1
    _result("done")
    return 0


def test_mavsdk_manual_control_climbs_in_alt_hold_and_reads_ardupilot_units(processes, tmp_path: Path):
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(processes, "quad", "--speedup", "5", udp_out=[udp_port], ready_timeout_s=READY_S)
    r, seen = _run_client(processes, sitl, udp_port, "manual", wall_s=90.0, results_path=tmp_path / "r.jsonl",
                          module="tests.integration.test_mavsdk_manual")
    u = r["units"]
    # RTL_ALT is INT32 in cm: MAVSDK divides by 100 (its ArduPilot path) and multiplies back.
    assert (u["rtl_m"], u["rtl_cm"], u["wpnav"]) == (15.0, 1500, 200.0), u
    assert (u["rtl_after_cm"], u["rtl_after_m"]) == (2000, 20.0), u
    climbed = r["climbed"]
    # MANUAL_CONTROL z = 700 -> RC3 = 1100 + 800 * 0.7 = 1660: 250 cm/s * (control 688 - 580.5) / 419.5,
    # 0.64 m/s for ~20 s of sim time: far above what the altitude hold alone would drift (< 0.5 m).
    assert climbed["end"] - climbed["start"] > 5.0, climbed
    beats = [m for m in seen if m.get_type() == "HEARTBEAT"]
    assert any(m.custom_mode == h.COPTER["ALT_HOLD"] for m in beats)  # start_altitude_control
    rc = [m for m in seen if m.get_type() == "RC_CHANNELS" and m.chan3_raw]
    assert any(m.chan3_raw == 1660 for m in rc), sorted({m.chan3_raw for m in rc})


if __name__ == "__main__":
    sys.exit(main())
