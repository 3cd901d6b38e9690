"""``python -m sitl.kernels``: compile every kernel now (into the on-disk cache) and say what it cost.

The Makefile runs it once after installing, so that `make demo` and `make test` on a fresh checkout
start their SITLs from a warm cache; without it the first SITL to start compiles (autopilot/kernels.py).
"""

from __future__ import annotations

import time


def main() -> None:
    c0, t0 = time.process_time(), time.perf_counter()
    from autopilot.control.asv import AsvController
    from autopilot.control.asv_kernels import CompiledAsvController
    from autopilot.control.quad import load_config
    from autopilot.control.quad_kernels import CompiledQuadController
    from sitl.vehicles import make_vehicle

    make_vehicle("quad", None, kernels="compiled")
    make_vehicle("asv", None, kernels="compiled")
    cfg = load_config()
    CompiledQuadController(cfg.gains, cfg.airframe)
    CompiledAsvController(AsvController.from_params().gains)
    print(f"kernels ready (compiled or loaded from the cache): {time.process_time() - c0:.2f} s CPU, "
          f"{time.perf_counter() - t0:.2f} s wall")


if __name__ == "__main__":
    main()
