"""Simulation clocks: paced (real time or K times faster) and lockstep.

Sim time is always counted in whole physics steps (steps x dt), so it is exact over long runs.
A paced clock maps wall time to the sim time the physics should have reached; lockstep has no
wall-time relation at all: the runner advances one frame per setpoint it receives
(docs/lockstep.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass


class PacedClock:
    """sim time = speedup x (wall time since start). speedup 1 = real time."""

    def __init__(self, speedup: float = 1.0, start_wall_s: float | None = None) -> None:
        if not (math.isfinite(speedup) and speedup > 0.0):
            raise ValueError(f"speed-up must be a finite number > 0, got {speedup!r}")
        self.speedup = float(speedup)
        self._wall0 = time.monotonic() if start_wall_s is None else start_wall_s
        self._sim0 = 0.0

    def sim_due_s(self, wall_s: float) -> float:
        """The sim time the physics should have reached at monotonic wall time ``wall_s``."""
        return self._sim0 + (wall_s - self._wall0) * self.speedup

    def wall_at(self, sim_s: float) -> float:
        """The monotonic wall time at which sim time ``sim_s`` falls due."""
        return self._wall0 + (sim_s - self._sim0) / self.speedup

    def rebase(self, sim_s: float, wall_s: float) -> None:
        """Declare that ``sim_s`` is due at ``wall_s`` (after the CPU fell behind: no catch-up burst)."""
        self._sim0, self._wall0 = sim_s, wall_s


@dataclass(frozen=True)
class LockstepClock:
    """One frame of ``steps_per_frame`` physics steps per setpoint received."""

    steps_per_frame: int

    def __post_init__(self) -> None:
        if self.steps_per_frame < 1:
            raise ValueError(f"a lockstep frame needs at least one physics step, got {self.steps_per_frame}")


def frame_steps(frame_s: float, physics_dt_s: float) -> int:
    """Physics steps in a frame of ``frame_s``; the frame must be a whole number of steps."""
    if not (math.isfinite(frame_s) and frame_s > 0.0):
        raise ValueError(f"--frame-ms must be > 0, got {frame_s * 1000:g} ms")
    n = round(frame_s / physics_dt_s)
    if n < 1 or abs(n * physics_dt_s - frame_s) > 1e-9:
        raise ValueError(
            f"--frame-ms {frame_s * 1000:g} is not a whole number of physics steps of "
            f"{physics_dt_s * 1000:g} ms; use a multiple of {physics_dt_s * 1000:g}"
        )
    return n
