"""Driving a firmware in-process with NavState objects: no processes, no sockets, no physics.

Import it normally: ``from tests.autopilot import firmware_helpers as fh``. The vehicle is wherever
``Driver.state`` says (the tests move it by hand), so every mode transition can be reached
directly and the firmware's reaction read from its attributes and its STATUSTEXT outbox.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from autopilot.firmware.base import EKF_READY_AFTER_S, Firmware
from autopilot.nav import NavState

DT_S = 0.01  # the SITL's physics step, the firmware's update period
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
FAILED = mavlink.MAV_RESULT_FAILED
DENIED = mavlink.MAV_RESULT_DENIED
# SET_POSITION_TARGET_LOCAL_NED type masks: what the ground station sends.
MASK_VELOCITY = 0x0DC7  # vx, vy and vz
MASK_VELOCITY_YAW_RATE = 0x05C7
MASK_POSITION = 0x0DF8  # x, y and z

_AT_REST = dict(
    north_m=0.0,
    east_m=0.0,
    down_m=0.0,
    vn_mps=0.0,
    ve_mps=0.0,
    vd_mps=0.0,
    roll_rad=0.0,
    pitch_rad=0.0,
    yaw_rad=0.0,
    p_radps=0.0,
    q_radps=0.0,
    r_radps=0.0,
)


def nav(t: float, **fields: float) -> NavState:
    """A NavState at time ``t``: at rest at home unless ``fields`` say otherwise."""
    return NavState(time_s=t, **{**_AT_REST, **fields})


class Driver:
    """One firmware and the state it is shown; time advances in whole DT_S steps."""

    def __init__(self, vehicle_class: str, firmware: Firmware | None = None) -> None:
        self.fw = firmware if firmware is not None else make_firmware(vehicle_class)
        self.steps = 0
        self.state: dict[str, float] = dict(_AT_REST)

    @property
    def t(self) -> float:
        return self.steps * DT_S

    def nav(self) -> NavState:
        return NavState(time_s=self.t, **self.state)

    def move(self, **fields: float) -> None:
        """Put the vehicle elsewhere (or give it a speed) from the next step on."""
        self.state.update(fields)
        self.fw.observe(self.nav())

    def step(self, n: int = 1) -> tuple[float, ...]:
        out: tuple[float, ...] = ()
        for _ in range(n):
            self.steps += 1
            out = self.fw.update(self.nav(), DT_S)
        return out

    def until_ekf_ready(self) -> None:
        self.step(int(math.ceil(EKF_READY_AFTER_S / DT_S)))
        assert self.fw.ekf_ready

    def texts(self) -> list[str]:
        """The STATUSTEXTs queued since the last call."""
        out = [text for _, text in self.fw.outbox]
        self.fw.outbox.clear()
        return out

    def setpoint(
        self,
        mask: int,
        pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
        vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
        yaw_rate: float = 0.0,
    ) -> bool:
        return self.fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, mask, pos, vel, yaw, yaw_rate)

    def command(self, cmd: int, *params: float, frame: int | None = None) -> int:
        p = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        return self.fw.command(cmd, p, frame)
