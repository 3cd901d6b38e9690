"""What every simulated vehicle offers the SITL runner: physics + actuators behind one interface.

The firmware (``autopilot``) never sees this; the runner reads ``nav()`` into the firmware and
applies the firmware's actuator commands with ``step()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from autopilot.nav import NavState


class SimVehicle(Protocol):
    kind: str  # "asv" or "quad"
    physics_dt_s: float

    def nav(self) -> NavState:
        """Current true state as the firmware's estimator would report it."""
        ...

    def step(self, actuators: Sequence[float]) -> None:
        """Advance ``physics_dt_s`` with the actuator commands held (zero-order hold).

        ASV: [port_pct, starboard_pct] in -100..100; quad: commanded rotor speeds [w1..w4] rad/s.
        """
        ...

    def actuator_outputs(self) -> tuple[float, ...]:
        """What the actuators actually deliver now (ASV: thruster % after the chain; quad: rotor
        rad/s), for SERVO_OUTPUT_RAW."""
        ...


def make_vehicle(kind: str, params: str | None = None, **kwargs: object) -> SimVehicle:
    """Build a simulated vehicle of ``kind`` ("asv" or "quad") with parameter set ``params``."""
    if kind == "asv":
        from sitl.vehicle_asv import SimAsv

        return SimAsv.from_params(params or "medusa", **kwargs)  # type: ignore[arg-type]
    if kind == "quad":
        from sitl.vehicle_quad import SimQuad

        return SimQuad.from_params(params or "quad-cole2018", **kwargs)  # type: ignore[arg-type]
    raise ValueError(f"vehicle kind {kind!r} unknown; use 'asv' or 'quad'")
