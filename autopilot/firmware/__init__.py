"""The autopilot firmware: a shared base, one package per vehicle family, modes as classes.

    base.py       Firmware: arming, pre-arm checks, the mode switch, setpoints, the update loop
    mode.py       Mode: the flight-mode base class (ArduPilot's shape)
    setpoints.py  GuidedTarget and SET_POSITION_TARGET_* decoding
    commands.py   COMMAND_LONG / COMMAND_INT: a table MAV_CMD -> handler
    profiles.py   FirmwareProfile: one per vehicle class, and the registry read here
    rover/        ArduPilot Rover for the boat ("asv"): RoverMode, RoverFirmware, its modes
    copter/       ArduCopter for the quadcopter ("quad"): CopterMode, CopterFirmware, its modes

Importing this package registers the built-in vehicle classes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware import copter, rover  # noqa: F401 - importing registers their profiles
from autopilot.firmware.profiles import firmware_profile
from autopilot.geodetic import DEFAULT_HOME, Home

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware


def make_firmware(vehicle_class: str, params: str | None = None, home: Home | None = None) -> Firmware:
    """The firmware for ``vehicle_class`` (a registered profile: "asv", "quad") with controller
    parameter set ``params`` (``autopilot/params/<name>.toml``; default: the profile's)."""
    profile = firmware_profile(vehicle_class)
    return profile.build(params or profile.default_params, home or DEFAULT_HOME)
