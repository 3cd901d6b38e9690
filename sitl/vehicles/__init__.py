"""Simulated vehicles: what every one offers the SITL runner, and one profile per vehicle class.

The firmware (``autopilot``) never sees this; the runner reads ``nav()`` into the firmware and
applies the firmware's actuator commands with ``step()``. A ``SimProfile`` declares a class once:
its model factory and default physics parameter set, its actuators (how many, and the command
that rests them when a step fails) and its environment hook (which part of the ``Environment``
acts on it: the current on the ASV, the wind on the quad). Each module of this package registers
its own profile; another class needs only a ``register`` call, no edit here.

Two optional methods, looked up by the runner (a class without them keeps the constant environment and
healthy actuators): ``feel(env: Environment)``, the time-varying environment over the next step once a
SIM_* disturbance is on (sitl.environment.model), and ``set_thrust_factors(factors | None)``, the
SIM_ENGINE_FAIL/MUL fault (sitl.faults).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from autopilot.nav import NavState
from sitl.environment import Environment


class SimVehicle(Protocol):
    kind: str  # the vehicle class, as its profile names it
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


@dataclass(frozen=True)
class SimProfile:
    vehicle_class: str  # "asv", "quad": the name --vehicle and missions use
    default_params: str  # sitl/params/<name>.toml when no parameter set is given
    # (parameter set, physics_dt_s=..., yaw_rad=..., model options...) -> the simulated vehicle
    factory: Callable[..., SimVehicle]
    actuator_count: int
    idle_command: float  # the command that rests one actuator
    # What of the environment acts on this class, as factory keyword arguments.
    environment: Callable[[Environment], dict[str, object]]
    has_baro: bool = False  # carries a barometer (sitl.sensors; the EKF's height source when it does)

    def idle_actuators(self) -> list[float]:
        return [self.idle_command] * self.actuator_count


SIM_PROFILES: dict[str, SimProfile] = {}


def register(profile: SimProfile) -> None:
    """Add a vehicle class; its name must be new."""
    known = SIM_PROFILES.get(profile.vehicle_class)
    if known is not None and known is not profile:
        raise ValueError(f"vehicle class {profile.vehicle_class!r} is registered already")
    SIM_PROFILES[profile.vehicle_class] = profile


def sim_profile(vehicle_class: str) -> SimProfile:
    profile = SIM_PROFILES.get(vehicle_class)
    if profile is None:
        names = " or ".join(repr(name) for name in SIM_PROFILES)
        raise ValueError(f"vehicle kind {vehicle_class!r} unknown; use {names}")
    return profile


def make_vehicle(vehicle_class: str, params: str | None = None, **kwargs: object) -> SimVehicle:
    """Build a simulated vehicle of ``vehicle_class`` with physics parameter set ``params``
    (default: the profile's); ``kwargs`` go to the class's factory."""
    profile = sim_profile(vehicle_class)
    return profile.factory(params or profile.default_params, **kwargs)


# The built-in classes register themselves; imported last, as they need the names above.
from sitl.vehicles import asv, quad  # noqa: E402, F401
