"""Peer bench: our quadcopter (physics + inner loops) beside RotorPy's on the same trajectory, one run.

    python3.11 -m venv /tmp/rotorpy-venv && /tmp/rotorpy-venv/bin/pip install rotorpy==3.0.0
    .venv/bin/python -m bench.rotorpy_peer [--rotorpy-python /tmp/rotorpy-venv/bin/python] [--seconds 60]

RotorPy (PyPI ``rotorpy``, not a dependency of coopsim: it lives in its own virtual environment)
runs its ``Multirotor`` with the ``SE3Control`` geometric controller on a ``ThreeDCircularTraj`` (a
flat circle); we run ``SimQuad`` with ``QuadController`` tracking a position setpoint moving on the
same circle (radius 2 m, one lap per 10 s, 2 m above the start). Both step at 100 Hz of sim time in
a bare loop (no sockets, no firmware, no telemetry), each in its own process one after the other, and
the bench prints steps per second, x real time and their ratio. Not a test; the figures depend on the
machine and its load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

RADIUS_M = 2.0
LAP_S = 10.0
HEIGHT_M = 2.0
DT_S = 0.01

ROTORPY_LOOP = """
import json, sys, time
import numpy as np
from rotorpy.vehicles.multirotor import Multirotor
from rotorpy.vehicles.crazyflie_params import quad_params
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
radius, lap, height, dt, seconds = (float(a) for a in sys.argv[1:6])
traj = ThreeDCircularTraj(center=np.array([0.0, 0.0, height]), radius=np.array([radius, radius, 0.0]),
                          freq=np.array([1.0 / lap, 1.0 / lap, 0.0]))
vehicle = Multirotor(quad_params)
controller = SE3Control(quad_params)
state = {k: np.array(v, dtype=float) for k, v in vehicle.initial_state.items()}
state["x"] = traj.update(0.0)["x"].astype(float)
steps = int(round(seconds / dt))
err = 0.0
t0 = time.perf_counter()
for k in range(steps):
    t = k * dt
    flat = traj.update(t)
    control = controller.update(t, state, flat)
    state = vehicle.step(state, control, dt)
    err = max(err, float(np.linalg.norm(state["x"] - flat["x"]))) if t > 10.0 else err
wall = time.perf_counter() - t0
print(json.dumps({"steps": steps, "wall_s": wall, "max_error_m": err}))
"""


def ours(seconds: float) -> dict:
    from autopilot.control.quad import QuadController, QuadSetpoint, load_config
    from sitl.vehicles import make_vehicle

    sim = make_vehicle("quad", "quad-cole2018", physics_dt_s=DT_S)
    cfg = load_config("quad-cole2018")
    ctl = QuadController(cfg.gains, cfg.airframe)
    steps = int(round(seconds / DT_S))
    w = 2.0 * math.pi / LAP_S
    err = 0.0
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * DT_S
        # the circle about (0, 0) starting at (radius, 0), as RotorPy's ThreeDCircularTraj; NED: up is -down
        n, e = RADIUS_M * math.cos(w * t), RADIUS_M * math.sin(w * t)
        sp = QuadSetpoint(
            horizontal="position", north_m=n - RADIUS_M, east_m=e, down_m=-HEIGHT_M, yaw_rad=0.0
        )
        nav = sim.nav()
        sim.step(ctl.update(nav, sp, DT_S))
        if t > 10.0:
            err = max(err, math.dist((nav.north_m, nav.east_m, nav.down_m), (n - RADIUS_M, e, -HEIGHT_M)))
    return {"steps": steps, "wall_s": time.perf_counter() - t0, "max_error_m": err}


def rotorpy(python: str, seconds: float) -> dict:
    args = [python, "-c", ROTORPY_LOOP, *(str(v) for v in (RADIUS_M, LAP_S, HEIGHT_M, DT_S, seconds))]
    out = subprocess.run(args, capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        raise SystemExit(f"RotorPy run failed ({python}):\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rotorpy-python", default="/tmp/rotorpy-venv/bin/python")
    ap.add_argument("--seconds", type=float, default=60.0, help="sim time per run")
    args = ap.parse_args()
    if not os.path.exists(args.rotorpy_python):
        raise SystemExit(
            f"--rotorpy-python {args.rotorpy_python}: not found; create it as the docstring says"
        )
    load = os.getloadavg()[0]
    a = ours(args.seconds)
    b = rotorpy(args.rotorpy_python, args.seconds)
    for name, r in (("coopsim SimQuad + QuadController", a), ("RotorPy Multirotor + SE3Control", b)):
        print(
            f"{name:<34} {r['steps'] / r['wall_s']:9.0f} steps/s  "
            f"x{args.seconds / r['wall_s']:7.1f} real time  {1e6 * r['wall_s'] / r['steps']:7.1f} us/step  "
            f"max tracking error after 10 s {r['max_error_m']:.3f} m"
        )
    print(
        f"ratio (coopsim / RotorPy, steps per second): {b['wall_s'] / a['wall_s']:.1f}  "
        f"load {load:.1f} -> {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    sys.exit(main())
