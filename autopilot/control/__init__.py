"""The inner loops the firmware drives, and the seam it drives them through.

One module per vehicle family (``asv``: heading and speed loops and the thruster mixer; ``quad``:
the multirotor cascade to rotor speeds). The firmware holds one controller and only uses what the
protocols below name: it resets the loops on arming and mode changes, rebuilds them when a gain
parameter changes (``with_gains``, which raises ValueError to refuse the value) and calls
``update`` once per physics step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from autopilot.control.asv import AsvGains
    from autopilot.control.quad import QuadGains, QuadSetpoint
    from autopilot.nav import NavState


class HeadingSpeedController(Protocol):
    """A surface vehicle's loops: a heading and a speed in, actuator commands out."""

    @property
    def gains(self) -> AsvGains: ...

    def reset(self) -> None: ...

    def with_gains(self, gains: AsvGains) -> HeadingSpeedController: ...

    def update(
        self, nav: NavState, heading_ref_rad: float, speed_ref_mps: float, dt_s: float
    ) -> tuple[float, ...]: ...


class RotorSpeedController(Protocol):
    """A multirotor's cascade: a ``QuadSetpoint`` in, rotor speed commands [rad/s] out."""

    @property
    def gains(self) -> QuadGains: ...

    def reset(self) -> None: ...

    def with_gains(self, gains: QuadGains) -> RotorSpeedController: ...

    def update(self, nav: NavState, sp: QuadSetpoint, dt_s: float) -> tuple[float, ...]: ...


def compiled_controller(controller: object) -> object:
    """The compiled twin of a firmware's controller where one exists (quad_kernels, asv_kernels: the
    same numbers), else the controller itself; numba is imported only here."""
    from autopilot.control.asv import AsvController
    from autopilot.control.quad import QuadController

    if type(controller) is QuadController:
        from autopilot.control.quad_kernels import CompiledQuadController

        return CompiledQuadController(controller.gains, controller.airframe)
    if type(controller) is AsvController:
        from autopilot.control.asv_kernels import CompiledAsvController

        return CompiledAsvController(controller.gains)
    return controller
