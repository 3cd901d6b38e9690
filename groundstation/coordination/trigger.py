"""Event-triggered broadcasting (ISR's EventTriggered CPF, docs/reference/literature.md §1.3; Kang et al.,
§3): a vehicle sends its state only when its neighbours' prediction of it would be off by more than a
threshold, and at least every ``max_silence_s``.

The sender runs the receivers' own predictor (:func:`groundstation.coordination.prediction.predict_theta`)
on the last state it sent, so "would be off" is exact for every neighbour that received that state; a
neighbour that lost it predicts from an older one, which the maximum silence bounds. The floor of one
guidance period between events comes from the loop itself (no Zeno behaviour).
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
        model: ProgressModel = NO_MODEL,
    ) -> None:
        self.threshold_s = threshold_s
        self.max_silence_s = max_silence_s
        self.horizon_s = horizon_s
        self.theta_max_s = theta_max_s
        self.model = model  # the sender's own progress model: the one its receivers predict it with
        self._last: tuple[float, float, float] | None = None  # (t, theta, theta_rate) of the last send

    def due(self, t_s: float, theta_s: float) -> bool:
        """Whether the state at ``t_s`` with progress ``theta_s`` must be sent."""
        if self._last is None:
            return True
        t0, theta0, rate0 = self._last
        age = t_s - t0
        if age >= self.max_silence_s - 1e-9:
            return True
        predicted = predict_theta(theta0, rate0, age, self.horizon_s, self.theta_max_s, self.model)
        return abs(theta_s - predicted) > self.threshold_s

    def sent(self, t_s: float, theta_s: float, theta_rate: float) -> None:
        self._last = (t_s, theta_s, theta_rate)
