"""`make demo` (until the ground station mission demo lands): step responses of both vehicles.

Runs the ASV and quadcopter inner-loop step tests on the default parameter sets and prints the
measured figures beside the report's (docs/asv-step-response.md, docs/quad-step-response.md).
"""

from __future__ import annotations

import time

from sitl import figures_asv, figures_quad


def _table(title: str, figures: dict[str, float]) -> None:
    print(f"\n{title}")
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        print(f"  {key:<{width}}  {value:10.4f}")


def main() -> None:
    t0 = time.perf_counter()
    _table("ASV (medusa): heading and speed step responses", figures_asv.step_response_figures())
    _table("Quadcopter (quad-cole2018): position, climb and attitude step responses",
           figures_quad.step_response_figures())
    print(f"\n(simulated in {time.perf_counter() - t0:.1f} s wall time)")


if __name__ == "__main__":
    main()
