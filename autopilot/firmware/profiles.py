"""Firmware profiles: one declaration per vehicle class, and the registry ``make_firmware`` reads.

A profile names the class (what ``--vehicle`` and missions say), its firmware class, its mode
numbers and its default controller parameter set, and builds the firmware for a parameter set
and a home. The build reads the limits from the parameter set (the copter's maximum rotor speed)
and gives the firmware its ``output_scaling``: how actuator commands are reported in
SERVO_OUTPUT_RAW and as VFR_HUD throttle. Nothing outside a profile asks which class a vehicle is.

A family registers its profile when its package is imported (``autopilot.firmware`` imports the
built-in ones); another class needs only a ``register`` call, no edit here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware
    from autopilot.geodetic import Home


class OutputScaling(Protocol):
    """How a vehicle's actuator commands are reported to a ground station."""

    def pwm_us(self, command: float) -> float:
        """SERVO_OUTPUT_RAW pulse width [us] for one actuator command (clamped by the sender)."""
        ...

    def throttle_pct(self, commands: Sequence[float]) -> float:
        """VFR_HUD throttle [%] for a non-empty set of commands (clamped to 0..100 by the sender)."""
        ...


@dataclass(frozen=True, slots=True)
class SignedPercentScaling:
    """Commands in -100..100 % (thrusters): 1500 +- 500 us; throttle = the mean |command|."""

    def pwm_us(self, command: float) -> float:
        return 1500 + 5 * command

    def throttle_pct(self, commands: Sequence[float]) -> float:
        return sum(abs(v) for v in commands) / len(commands)


@dataclass(frozen=True, slots=True)
class SpeedFractionScaling:
    """Commands are speeds in 0..max_speed (rotors, rad/s): 1000..2000 us; throttle = the mean
    speed in percent of the maximum."""

    max_speed: float

    def pwm_us(self, command: float) -> float:
        return 1000 + 1000 * command / self.max_speed

    def throttle_pct(self, commands: Sequence[float]) -> float:
        return 100 * sum(commands) / (len(commands) * self.max_speed)


@dataclass(frozen=True)
class FirmwareProfile:
    vehicle_class: str  # "asv", "quad": the name --vehicle and missions use
    firmware: type[Firmware]
    modes: type[IntEnum]  # the mode numbers (HEARTBEAT custom_mode) with ArduPilot's names
    default_params: str  # autopilot/params/<name>.toml when no parameter set is given
    build: Callable[[str, Home], Firmware]  # (parameter set, home) -> a firmware ready to run


FIRMWARE_PROFILES: dict[str, FirmwareProfile] = {}


def register(profile: FirmwareProfile) -> None:
    """Add a vehicle class; its name must be new."""
    known = FIRMWARE_PROFILES.get(profile.vehicle_class)
    if known is not None and known is not profile:
        raise ValueError(f"vehicle class {profile.vehicle_class!r} is registered already")
    FIRMWARE_PROFILES[profile.vehicle_class] = profile


def firmware_profile(vehicle_class: str) -> FirmwareProfile:
    profile = FIRMWARE_PROFILES.get(vehicle_class)
    if profile is None:
        names = " or ".join(repr(name) for name in FIRMWARE_PROFILES)
        raise ValueError(f"vehicle kind {vehicle_class!r} unknown; use {names}")
    return profile
