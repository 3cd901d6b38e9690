"""CPU per physics step of the SITL's step with AHRS_EKF_TYPE 10 (truth) and 3 (sensors + EKF), and
of the sensors and the EKF alone; not a test.

    .venv/bin/python -m bench.ekf_step [--seconds 30] [--repeats 3]

An in-process SitlRunner (no sockets) per vehicle class hovers (quad, GUIDED at 10 m) or holds
station (boat, GUIDED) and runs ``--seconds`` of sim time; the figure is process CPU time per
physics step, the minimum over repeats (other processes on a shared machine inflate the others).
Printed side by side in one run, so the ratio holds whatever the machine's load.
"""

from __future__ import annotations

import argparse
import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.estimation.ekf import ErrorStateEkf
from autopilot.estimation.params import EkfNoise
from autopilot.mavlink.sensor_messages import EARTH_FIELD_MGAUSS
from sitl.runner import SitlConfig, SitlRunner
from sitl.sensors import SensorSuite


def _runner(kind: str, ekf_type: int) -> SitlRunner:
    r = SitlRunner(SitlConfig(vehicle=kind, lockstep=True, tcp_port=-1, udp_out=(), state_dir=""))
    fw = r.firmware
    fw.params.set("AHRS_EKF_TYPE", ekf_type)
    for _ in range(300):
        r.step()
    fw.set_mode(fw.guided_mode)
    if fw.arm() != mavlink.MAV_RESULT_ACCEPTED:
        raise SystemExit(f"{kind}: arming refused")
    if kind == "quad":
        fw.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, 10.0))
    for _ in range(1000):
        r.step()
    return r


def step_cost_us(kind: str, ekf_type: int, seconds: float) -> float:
    r = _runner(kind, ekf_type)
    n = int(seconds / r.dt_s)
    c0 = time.process_time()
    for _ in range(n):
        r.step()
        r.firmware.outbox.clear()
    return (time.process_time() - c0) / n * 1e6


def parts_cost_us(kind: str, seconds: float) -> tuple[float, float]:
    """(sensors, EKF) per step, on the truth of a run recorded first."""
    r = _runner(kind, 3)
    truths = []
    for _ in range(int(seconds / r.dt_s)):
        r.step()
        truths.append(r.firmware.sim_truth)
    fw, dt = r.firmware, r.dt_s
    # fresh ones, so the recorded truth is new to them (GNSS epochs, IMU history, EKF start)
    sensors = SensorSuite(instance=0, has_baro=r.sensors.has_baro, home_lat_deg=fw.home.lat_deg)
    sensors.attach(fw.params)
    ekf = ErrorStateEkf(EkfNoise.from_table(fw.params), EARTH_FIELD_MGAUSS)
    c0 = time.process_time()
    frames = [sensors.sample(t, dt) for t in truths]
    c1 = time.process_time()
    for f in frames:
        ekf.step(f, dt)
    c2 = time.process_time()
    return (c1 - c0) / len(truths) * 1e6, (c2 - c1) / len(truths) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    head = (f"{'vehicle':8} {'truth (10) us':>14} {'EKF (3) us':>11} {'ratio':>6} {'sensors us':>11} "
            f"{'EKF us':>7}")
    print(head)
    for kind in ("asv", "quad"):
        truth = min(step_cost_us(kind, 10, a.seconds) for _ in range(a.repeats))
        ekf = min(step_cost_us(kind, 3, a.seconds) for _ in range(a.repeats))
        parts = [parts_cost_us(kind, a.seconds) for _ in range(a.repeats)]
        sens = min(p[0] for p in parts)
        filt = min(p[1] for p in parts)
        print(f"{kind:8} {truth:14.1f} {ekf:11.1f} {ekf / truth:6.2f} {sens:11.1f} {filt:7.1f}")


if __name__ == "__main__":
    main()
