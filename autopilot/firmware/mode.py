"""The flight mode base class, in the shape of ArduPilot's ``Mode`` (Rover/mode.h, ArduCopter/mode.h).

Each mode is one object per firmware, made when the firmware is built, numbered by its family's
``IntEnum`` (the MAVLink custom_mode). The firmware switches modes in ``Firmware.set_mode``:

    refusal()  why the mode cannot be entered now ("" = it can): a mode that ``requires_position``
               needs the EKF (ArduPilot's checks in ``Mode::enter``), and a mode may add its own
               (AUTO without a mission);
    enter()    set the mode up, after the switch (ArduPilot's ``_enter``); exit() on leaving;
    update()   one control step while armed: the actuator commands (ArduPilot's ``update``/``run``).

ArduPilot's ``enter()`` both checks and sets up; the check is its own method here because
re-selecting the current mode runs the checks again without entering the mode again.

The attributes say what the rest of the firmware asks of a mode: whether it may be armed in,
whether it flies by itself (``is_autopilot``: HEARTBEAT's GUIDED_ENABLED flag), whether a pilot's
sticks act (``has_manual_input``: MANUAL_INPUT_ENABLED), and whether it takes guided setpoints
(``in_guided_mode``: the hooks ``target_refusal``, ``set_target`` and ``guided_timeout``), and
whether, armed on the ground, it disarms at once (``disarms_when_landed``).
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware
    from autopilot.firmware.setpoints import GuidedTarget


class Mode:
    """One flight mode of one firmware. Subclasses set the attributes and override the hooks."""

    requires_position = True  # needs a position estimate to be entered (ArduPilot's default)
    allows_arming = True
    # The autopilot, not a pilot, navigates: HEARTBEAT's GUIDED_ENABLED bit (ArduPilot Rover reports
    # it for is_autopilot_mode(); Copter for the modes its base_mode() lists, and LAND here).
    is_autopilot = False
    has_manual_input = False  # a pilot's sticks act: HEARTBEAT's MANUAL_INPUT_ENABLED bit
    in_guided_mode = False  # takes guided setpoints (SET_POSITION_TARGET_*)
    disarms_when_landed = False  # armed on the ground in this mode, the firmware disarms (LAND, RTL)
    runs_on_ground = False  # a copter armed on the ground still runs ``update`` (AUTO's takeoff)
    is_landing = False  # descending to land (Copter's Mode::is_landing: failsafes let it carry on)

    def __init__(self, fw: Firmware, number: IntEnum) -> None:
        self.fw = fw
        self.number = number
        self.name = number.name

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name} ({int(self.number)})>"

    # ---------------------------------------------------------------- switching
    def refusal(self) -> str:
        """Why this mode cannot be entered now; "" when it can."""
        if self.requires_position and not self.fw.ekf_ready:
            return "requires position"
        return ""

    def enter(self) -> None:
        """Set the mode up; the firmware has just switched to it."""

    def exit(self) -> None:
        """Clean up; the firmware is about to switch to another mode."""

    # ---------------------------------------------------------------- running
    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """One control step while armed; returns the actuator commands."""
        raise NotImplementedError

    def on_arm(self) -> None:
        """The vehicle has just armed in this mode."""

    def mission_changed(self) -> None:
        """The stored mission was replaced or cleared (AUTO restarts its command)."""

    def position_target(self) -> GuidedTarget | None:
        """What POSITION_TARGET_LOCAL_NED reports in this mode (None = nothing commanded)."""
        return self.fw.target if self.in_guided_mode else None

    # ---------------------------------------------------------------- guided setpoints
    def target_refusal(self, target: GuidedTarget) -> str:
        """Why a decoded guided target is not taken now; "" when it is."""
        return ""

    def set_target(self, target: GuidedTarget) -> None:
        """A guided target was taken (``fw.target`` is already ``target``)."""

    def guided_timeout(self) -> None:
        """No velocity, heading or rate target for GUID_TIMEOUT (only asked when ``in_guided_mode``)."""
