"""Simulation clocks: paced (real time or K times faster) and lockstep.

Sim time is always counted in whole physics steps (steps x dt), so it is exact over long runs.
A paced clock maps wall time to the sim time the physics should have reached; lockstep has no
wall-time relation at all: the runner advances one frame per setpoint it receives
(docs/lockstep.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

MAX_SPEEDUP = 1e6  # far beyond what a CPU reaches (it then runs flat out); keeps the arithmetic sane
MAX_FRAME_STEPS = 1000  # a lockstep frame runs in one go: this keeps it well under a second of CPU
LATE_PER_SIM_S_SPAN_S = 3600  # DeadlineStats keeps late steps per sim second for the first hour


class PacedClock:
    """sim time = speedup x (wall time since start). speedup 1 = real time."""

    def __init__(self, speedup: float = 1.0, start_wall_s: float | None = None) -> None:
        if not (math.isfinite(speedup) and 0.0 < speedup <= MAX_SPEEDUP):
            raise ValueError(
                f"--speedup {speedup:g}: must be a finite number in (0, {MAX_SPEEDUP:g}]; 1 is real time"
            )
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
    """Physics steps in a frame of ``frame_s``: a whole number, 1..MAX_FRAME_STEPS."""
    step_ms = physics_dt_s * 1000
    if not (math.isfinite(frame_s) and 0.0 < frame_s <= MAX_FRAME_STEPS * physics_dt_s):
        raise ValueError(
            f"--frame-ms {frame_s * 1000:g}: must be a multiple of the physics step ({step_ms:g} ms) "
            f"from {step_ms:g} to {MAX_FRAME_STEPS * step_ms:g} ms"
        )
    n = round(frame_s / physics_dt_s)
    if n < 1 or abs(n * physics_dt_s - frame_s) > 1e-9:
        raise ValueError(
            f"--frame-ms {frame_s * 1000:g} is not a whole number of physics steps of "
            f"{step_ms:g} ms; use a multiple of {step_ms:g}"
        )
    return n


@dataclass
class DeadlineStats:
    """Missed deadlines of a paced clock: a step is *late* when it starts more than
    ``threshold_s`` (one physics step of wall time) after the wall time it fell due at."""

    threshold_s: float
    steps_timed: int = 0
    late_steps: int = 0
    worst_lateness_s: float = 0.0
    worst_at_sim_s: float = 0.0
    rebases: int = 0  # times the clock gave up catching up (more than 0.25 s x speed-up behind)
    busy_s: float = 0.0  # wall time spent in physics + firmware + telemetry
    late_by_ms: dict[str, int] = field(default_factory=dict)  # histogram of late steps, "<=1", "<=10"...
    # Late steps per whole second of sim time (the first LATE_PER_SIM_S_SPAN_S seconds, so a long run
    # holds at most an hour of entries), and the sim times of rebases (the first 1000): a bench can
    # judge a window (a flight) apart from the process's start-up.
    late_per_sim_s: dict[int, int] = field(default_factory=dict)
    rebase_at_sim_s: list[float] = field(default_factory=list)

    def record(self, lateness_s: float, sim_s: float) -> None:
        self.steps_timed += 1
        if lateness_s > self.threshold_s:
            self.late_steps += 1
            ms = lateness_s * 1000.0
            key = "<=1" if ms <= 1 else "<=10" if ms <= 10 else "<=100" if ms <= 100 else ">100"
            self.late_by_ms[key] = self.late_by_ms.get(key, 0) + 1
            second = int(sim_s)
            if second < LATE_PER_SIM_S_SPAN_S:
                self.late_per_sim_s[second] = self.late_per_sim_s.get(second, 0) + 1
        if lateness_s > self.worst_lateness_s:
            self.worst_lateness_s = lateness_s
            self.worst_at_sim_s = sim_s

    def rebased(self, sim_s: float) -> None:
        self.rebases += 1
        if len(self.rebase_at_sim_s) < 1000:
            self.rebase_at_sim_s.append(sim_s)

    @property
    def late_fraction(self) -> float:
        return self.late_steps / self.steps_timed if self.steps_timed else 0.0
