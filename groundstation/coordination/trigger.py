"""Event-triggered broadcasting (ISR's EventTriggered CPF, docs/reference/literature.md §1.3; Kang et al.,
§3): a vehicle sends its state only when its neighbours' prediction of it would be off by more than a
threshold, and at least every ``max_silence_s``.

The sender runs the receivers' own predictor (:func:`groundstation.coordination.prediction.predict_theta`)
on the last state it sent, so "would be off" is exact for every neighbour that received that state; a
neighbour that lost it predicts from an older one, which the maximum silence bounds. The floor of one
guidance period between events comes from the loop itself (no Zeno behaviour).

With the safety filter on, the neighbours also predict the vehicle's position (its last position moved
on at its last velocity, groundstation.safety.filter S4). The trigger then also sends when that
prediction would be off by more than ``position_m`` or the velocity it assumes by more than
``velocity_mps``: so until the next state is due, every receiver of the last one knows where the vehicle
is to within ``position_m``, whatever its age (docs/safety.md, S4e).
"""

from __future__ import annotations

import math

from groundstation.coordination.prediction import NO_MODEL, ProgressModel, predict_theta


class EventTrigger:
    def __init__(
        self,
        threshold_s: float,
        max_silence_s: float,
        horizon_s: float,
        theta_max_s: float = math.inf,
        position_m: float | None = None,
        velocity_mps: float | None = None,
        model: ProgressModel = NO_MODEL,
    ) -> None:
        self.threshold_s = threshold_s
        self.max_silence_s = max_silence_s
        self.horizon_s = horizon_s
        self.theta_max_s = theta_max_s
        self.position_m = position_m  # None: the neighbours do not predict the position (safety off)
        self.velocity_mps = velocity_mps
        self.model = model  # the sender's own progress model: the one its receivers predict it with
        self._last: tuple[float, float, float] | None = None  # (t, theta, theta_rate) of the last send
        # (north, east, down, vn, ve) of the last send, when the position is predicted
        self._motion: tuple[float, float, float, float, float] | None = None

    def due(
        self,
        t_s: float,
        theta_s: float,
        ned: tuple[float, float, float] | None = None,
        vel_ne: tuple[float, float] | None = None,
    ) -> bool:
        """Whether the state at ``t_s`` with progress ``theta_s`` (and position ``ned``, velocity
        ``vel_ne``, mission-frame NED) must be sent."""
        if self._last is None:
            return True
        t0, theta0, rate0 = self._last
        age = t_s - t0
        if age >= self.max_silence_s - 1e-9:
            return True
        predicted = predict_theta(theta0, rate0, age, self.horizon_s, self.theta_max_s, self.model)
        if abs(theta_s - predicted) > self.threshold_s:
            return True
        return self._motion_off(age, ned, vel_ne)

    def _motion_off(
        self, age_s: float, ned: tuple[float, float, float] | None, vel_ne: tuple[float, float] | None
    ) -> bool:
        """The receivers' constant-velocity prediction (safety filter S4) would be off."""
        if self.position_m is None or self._motion is None or ned is None or vel_ne is None:
            return False
        n0, e0, d0, vn0, ve0 = self._motion
        off = math.sqrt(
            (ned[0] - n0 - vn0 * age_s) ** 2 + (ned[1] - e0 - ve0 * age_s) ** 2 + (ned[2] - d0) ** 2
        )
        if off > self.position_m:
            return True
        if self.velocity_mps is None:
            return False
        return math.hypot(vel_ne[0] - vn0, vel_ne[1] - ve0) > self.velocity_mps

    def sent(
        self,
        t_s: float,
        theta_s: float,
        theta_rate: float,
        ned: tuple[float, float, float] | None = None,
        vel_ne: tuple[float, float] | None = None,
    ) -> None:
        self._last = (t_s, theta_s, theta_rate)
        if ned is not None and vel_ne is not None:
            self._motion = (ned[0], ned[1], ned[2], vel_ne[0], vel_ne[1])
