"""Actuator faults the simulator injects: ArduPilot SITL's SIM_ENGINE_FAIL / SIM_ENGINE_MUL.

SIM_ENGINE_FAIL is a mask of the motors (bit 0 = motor/servo 1: the ASV's port thruster, the quad's
rotor 1) whose THRUST is multiplied by SIM_ENGINE_MUL (0..1). ArduPilot scales the servo command of
those motors; we scale the delivered thrust (the quad's rotor torque with it), so a factor means the
same for a thruster chain and a rotor (docs/environment.md, "Faults"). Defaults: mask 0, no fault.
"""

from __future__ import annotations

from autopilot.parameters import ParamSpec

FAULT_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("SIM_ENGINE_MUL", 0.0, 0.0, 1.0, description="thrust factor of the motors in SIM_ENGINE_FAIL"),
    ParamSpec("SIM_ENGINE_FAIL", 0, 0, 255, integer=True,
              description="mask of the motors SIM_ENGINE_MUL applies to (bit 0 = motor 1)"),
)


def thrust_factors(mask: int, factor: float, count: int) -> tuple[float, ...] | None:
    """Each actuator's thrust factor, or None when no actuator is degraded."""
    if not any(mask >> i & 1 for i in range(count)):
        return None
    return tuple(factor if mask >> i & 1 else 1.0 for i in range(count))
