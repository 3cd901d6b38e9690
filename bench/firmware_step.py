"""CPU per physics step of the hot loop alone: ``firmware.update`` + ``vehicle.step``; not a test.

    .venv/bin/python -m bench.firmware_step [--seconds 60] [--repeats 5]

No sockets and no telemetry: the firmware flies a GUIDED velocity target (refreshed every 100 ms of
sim time, as the ground station sends them) against the simulated vehicle, as the SITL runner's
``step`` does. The figure is process CPU time per step (``time.process_time``); the minimum over
repeats is the one to compare (other processes on a shared machine inflate the others).
"""

from __future__ import annotations

import argparse
import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from sitl.vehicles import make_vehicle

MASK_VELOCITY_YAW = 0x09C7


def _setup(kind: str, kernels: str = "python"):
    fw = make_firmware(kind)
    sim = make_vehicle(kind, None, kernels=kernels)
    if kernels == "compiled":
        from autopilot.control import compiled_controller

        fw.controller = compiled_controller(fw.controller)  # as sitl.runner does
    dt = sim.physics_dt_s
    nav = sim.nav()
    for _ in range(int(2.5 / dt)):  # the EKF comes up
        sim.step(fw.update(nav, dt))
        nav = sim.nav()
    fw.set_mode(fw.guided_mode)
    if fw.arm() != mavlink.MAV_RESULT_ACCEPTED:
        raise SystemExit(f"{kind}: arming refused")
    if kind == "quad":
        fw.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, 10.0))
        for _ in range(int(15 / dt)):
            sim.step(fw.update(nav, dt))
            nav = sim.nav()
    return fw, sim


def measure(kind: str, seconds: float, kernels: str = "python") -> float:
    fw, sim = _setup(kind, kernels)
    dt = sim.physics_dt_s
    steps = int(seconds / dt)
    nav = sim.nav()
    c0 = time.process_time()
    for k in range(steps):
        if k % 10 == 0:
            yaw = 0.3 + 0.001 * k
            fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_YAW, (0, 0, 0),
                              (0.25 * math.cos(yaw), 0.25 * math.sin(yaw), 0.0), yaw, 0.0)
            fw.outbox.clear()
        sim.step(fw.update(nav, dt))
        nav = sim.nav()
        fw.observe(nav)
    return (time.process_time() - c0) / steps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="sim seconds per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--kernels", default="python,compiled",
                    help="comma-separated kernels measured side by side, rounds interleaved (sitl --kernels)")
    args = ap.parse_args()
    kernels = args.kernels.split(",")
    for kind in ("quad", "asv"):
        us: dict[str, list[float]] = {k: [] for k in kernels}
        for _ in range(args.repeats):
            for k in kernels:
                us[k].append(measure(kind, args.seconds, k))
        for k in kernels:
            ratio = f"  (x {min(us[k]) / min(us[kernels[0]]):.2f} of {kernels[0]})" if k != kernels[0] else ""
            print(f"{kind:4} kernels={k:8}: CPU per physics step (firmware.update + vehicle.step) min "
                  f"{min(us[k]):.1f} us  max {max(us[k]):.1f} us{ratio}", flush=True)


if __name__ == "__main__":
    main()
