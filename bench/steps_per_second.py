"""Physics + inner-loop steps per second, per vehicle class, for 1 and for 16 vehicles at once.

Run on demand (`make bench`); prints figures so later changes can be compared. Not a test.
"""

from __future__ import annotations

import math
import time

from autopilot.control.asv import AsvController
from autopilot.control.quad import QuadController, QuadSetpoint, load_config
from sitl.vehicles import make_vehicle


def _asv_pair(i: int):
    sim = make_vehicle("asv", "medusa")
    ctl = AsvController.from_params("medusa")
    heading = 0.3 * i

    def step() -> None:
        sim.step(ctl.update(sim.nav(), heading, 0.5, sim.physics_dt_s))

    return sim, step


def _quad_pair(i: int):
    sim = make_vehicle("quad", "quad-cole2018")
    cfg = load_config("quad-cole2018")
    ctl = QuadController(cfg.gains, cfg.airframe)
    sp = QuadSetpoint(horizontal="velocity", vn_mps=0.5 * math.cos(i), ve_mps=0.5 * math.sin(i), down_m=0.0,
                      yaw_rad=math.pi / 4)

    def step() -> None:
        sim.step(ctl.update(sim.nav(), sp, sim.physics_dt_s))

    return sim, step


def measure(factory, n_vehicles: int, sim_seconds: float = 20.0) -> tuple[float, float]:
    pairs = [factory(i) for i in range(n_vehicles)]
    dt = pairs[0][0].physics_dt_s
    steps = int(sim_seconds / dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        for _sim, step in pairs:
            step()
    wall = time.perf_counter() - t0
    vehicle_steps = steps * n_vehicles
    return vehicle_steps / wall, sim_seconds * n_vehicles / wall


def main() -> None:
    print(f"{'class':<6} {'vehicles':>8} {'steps/s':>12} {'x real time (per vehicle-s)':>28}")
    for name, factory in (("asv", _asv_pair), ("quad", _quad_pair)):
        for n in (1, 16):
            sps, rtf = measure(factory, n, sim_seconds=20.0 if n == 1 else 5.0)
            print(f"{name:<6} {n:>8} {sps:>12.0f} {rtf:>28.1f}")


if __name__ == "__main__":
    main()
