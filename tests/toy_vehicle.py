"""A vehicle class declared outside the packages, for the tests that register it in-process.

The toy is a 2-D point mass whose velocity follows the commanded velocity with a first-order lag
(TAU_S), drifting with the current; its firmware has two modes, HOLD (actuators at rest) and
GUIDED (velocity targets straight to the actuators, position targets by a proportional law). Nothing
in ``autopilot`` or ``sitl`` is edited for it: ``registered()`` makes one ``register`` call per layer.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from enum import IntEnum

from autopilot.firmware.base import Firmware
from autopilot.firmware.mode import Mode
from autopilot.firmware.profiles import FIRMWARE_PROFILES, FirmwareProfile, SpeedFractionScaling
from autopilot.firmware.profiles import register as register_firmware
from autopilot.geodetic import Home
from autopilot.nav import NavState
from autopilot.parameters import ParamSpec
from sitl.environment import Current
from sitl.vehicles import SIM_PROFILES, SimProfile
from sitl.vehicles import register as register_sim
from tests.autopilot import firmware_helpers as fh

TAU_S = 0.2  # velocity lag of the toy's actuator
SPEED_MAX_MPS = 2.0
POSITION_GAIN_PER_S = 0.5  # GUIDED position targets: commanded speed per metre to go


# ---------------------------------------------------------------------- the toy's simulation
class ToyPointMass:
    """Implements ``sitl.vehicles.SimVehicle``: actuators are the commanded [vn, ve] in m/s."""

    kind = "toy"

    def __init__(self, *, physics_dt_s: float = 0.01, yaw_rad: float = 0.0, current: Current | None = None):
        self.physics_dt_s = physics_dt_s
        self.yaw_rad = yaw_rad
        self.current = current if current is not None else Current()
        self.steps = 0
        self.north_m = self.east_m = 0.0
        self.vn_mps = self.ve_mps = 0.0  # relative to the water
        self._lag = 1.0 - math.exp(-physics_dt_s / TAU_S)  # exact for a command held over a step

    @classmethod
    def from_params(cls, name: str, **kwargs: object) -> ToyPointMass:
        assert name == "toy-default", name  # the profile's default parameter set, passed on
        return cls(**kwargs)  # type: ignore[arg-type]

    def step(self, actuators: Sequence[float]) -> None:
        vn_cmd, ve_cmd = actuators
        self.vn_mps += self._lag * (vn_cmd - self.vn_mps)
        self.ve_mps += self._lag * (ve_cmd - self.ve_mps)
        self.north_m += (self.vn_mps + self.current.north_mps) * self.physics_dt_s
        self.east_m += (self.ve_mps + self.current.east_mps) * self.physics_dt_s
        self.steps += 1

    def nav(self) -> NavState:
        return fh.nav(
            self.steps * self.physics_dt_s,
            north_m=self.north_m,
            east_m=self.east_m,
            vn_mps=self.vn_mps + self.current.north_mps,
            ve_mps=self.ve_mps + self.current.east_mps,
            yaw_rad=self.yaw_rad,
        )

    def actuator_outputs(self) -> tuple[float, ...]:
        return (self.vn_mps, self.ve_mps)


# ---------------------------------------------------------------------- the toy's firmware
class ToyMode(IntEnum):
    HOLD = 0
    GUIDED = 1


class ToyHold(Mode):
    requires_position = False

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return (0.0, 0.0)


class ToyGuided(Mode):
    is_autopilot = True
    in_guided_mode = True

    def guided_timeout(self) -> None:
        self.fw.target = None
        self.fw.say("Toy: target timed out")

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        t = self.fw.target
        if t is None:
            return (0.0, 0.0)
        if t.has_position:
            vn = POSITION_GAIN_PER_S * (t.north_m - nav.north_m)  # type: ignore[operator]
            ve = POSITION_GAIN_PER_S * (t.east_m - nav.east_m)  # type: ignore[operator]
        else:
            vn, ve = t.vn_mps or 0.0, t.ve_mps or 0.0
        speed = math.hypot(vn, ve)
        if speed > SPEED_MAX_MPS:
            vn, ve = vn * SPEED_MAX_MPS / speed, ve * SPEED_MAX_MPS / speed
        return (vn, ve)


class ToyFirmware(Firmware):
    mode_classes = {ToyMode.HOLD: ToyHold, ToyMode.GUIDED: ToyGuided}
    boot_mode = ToyMode.HOLD
    guided_mode = ToyMode.GUIDED
    rtl_mode = ToyMode.HOLD  # no RTL: "return" means stop
    arm_text = "Toy armed"
    disarm_text = "Toy disarmed"
    output_scaling = SpeedFractionScaling(SPEED_MAX_MPS)

    def __init__(self, home: Home) -> None:
        specs = [ParamSpec("CS_SPEED_MAX", SPEED_MAX_MPS, 0.1, 5.0), ParamSpec("WP_SPEED", 1.0, 0.1, 2.0)]
        super().__init__(home, specs)

    def idle_outputs(self) -> tuple[float, ...]:
        return (0.0, 0.0)


SIM_TOY = SimProfile(
    vehicle_class="toy",
    default_params="toy-default",
    factory=ToyPointMass.from_params,
    actuator_count=2,
    idle_command=0.0,
    environment=lambda env: {"current": env.current},
)
FIRMWARE_TOY = FirmwareProfile(
    vehicle_class="toy",
    firmware=ToyFirmware,
    modes=ToyMode,
    default_params="toy-default",
    build=lambda params, home: ToyFirmware(home),
)




@contextmanager
def registered() -> Iterator[None]:
    """The toy in the simulation's and the firmware's registries for the duration of the block."""
    register_sim(SIM_TOY)
    register_firmware(FIRMWARE_TOY)
    try:
        yield
    finally:  # other tests see only the built-in classes
        del SIM_PROFILES["toy"], FIRMWARE_PROFILES["toy"]
