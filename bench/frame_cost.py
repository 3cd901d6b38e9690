"""CPU per lockstep frame of one vehicle, SITL and ground-station link in ONE thread; not a test.

    .venv/bin/python -m bench.frame_cost [--frames 400] [--repeats 4]

A lockstep SITL runner (``sitl.runner.SitlRunner``, TCP server on a free port) and a
``groundstation.vehicles.link.VehicleLink`` to it live in this process and take turns: the link sends a
velocity + yaw setpoint, the runner's endpoint reads it and runs the frame (10 physics steps and the
frame's telemetry), the link reads and parses that telemetry. The figure is process CPU time per frame
(``time.process_time``), so other processes on a shared machine inflate it far less than wall time;
the minimum over repeats is the one to compare. Each vehicle class is measured with the default
streams and with only the ground station's (``ground_station_streams``).
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from groundstation.profiles import vehicle_profile  # noqa: E402
from groundstation.vehicles.link import VehicleLink, ground_station_streams  # noqa: E402
from sitl.runner import SitlConfig, SitlRunner  # noqa: E402

FRAME_MS = 100


def _setup(kind: str, minimal: bool, kernels: str = "python"):
    runner = SitlRunner(  # the class's default parameter sets
        SitlConfig(kind, lockstep=True, tcp_port=0, udp_out=(), kernels=kernels)
    )
    runner.open()
    link = VehicleLink(f"tcp:127.0.0.1:{runner.endpoint.tcp_port}")

    def poke() -> None:
        runner.endpoint.poll(0.0)

    for _ in range(400):
        runner.endpoint.poll(0.005)
        runner.endpoint.send_heartbeat()
        link.pump()
        if link.target_system:
            break
    link.wait_heartbeat(5.0)
    if minimal:
        link.use_streams(ground_station_streams(FRAME_MS / 1000.0), poke=poke)

    def frame(send) -> None:
        t = max(link.telemetry.time_boot_ms, 0)
        send()
        for _ in range(100_000):  # bounded: a frame is a few hundred polls at most
            if link.telemetry.time_boot_ms >= t + FRAME_MS:
                return
            runner.endpoint.poll(0.0)
            link.pump()
        raise SystemExit("the frame never closed")

    for _ in range(25):  # 2.5 s: the EKF is up
        frame(link.send_tick)
    fw = runner.firmware
    fw.set_mode(fw.guided_mode)
    if fw.arm() != mavlink.MAV_RESULT_ACCEPTED:
        raise SystemExit(f"{kind}: arming refused")
    if vehicle_profile(kind).flies:
        fw.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, 10.0))
        for _ in range(150):
            frame(link.send_tick)
    return runner, link, frame


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--kernels", default="python,compiled",
                    help="comma-separated physics kernels to measure side by side (sitl --kernels)")
    ap.add_argument("--streams", default="default,ground station",
                    help="comma-separated: 'default' and/or 'ground station'")
    args = ap.parse_args()
    streams = [name == "ground station" for name in args.streams.split(",")]
    cases = [(kind, minimal, kernels) for kind in ("quad", "asv") for minimal in streams
             for kernels in args.kernels.split(",")]
    for kind, minimal, kernels in cases:
        runner, link, frame = _setup(kind, minimal, kernels)
        results = []
        for _ in range(args.repeats):
            c0 = time.process_time()
            for k in range(args.frames):
                yaw = 0.3 + 0.001 * k
                vn, ve = 0.25 * math.cos(yaw), 0.25 * math.sin(yaw)
                frame(lambda s=link.send_velocity_yaw, a=vn, b=ve, y=yaw: s(a, b, 0.0, y))
            results.append((time.process_time() - c0) / args.frames * 1e3)
        label = "ground station" if minimal else "default"
        print(
            f"{kind:4} kernels={kernels:8} streams={label:14}: CPU per frame (SITL frame + telemetry + "
            f"link parse) min {min(results):.3f} ms  max {max(results):.3f} ms",
            flush=True,
        )
        link.close()
        runner.endpoint.close()

if __name__ == "__main__":
    main()
