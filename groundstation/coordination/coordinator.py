"""One vehicle's coordinator: which neighbour states count, the coordination error eps (eq. 73), and the
law that turns it into v_corr (:mod:`groundstation.coordination.laws`).

Two progress variables (``progress`` in :class:`CoordinationSettings`):

- ``"schedule"`` (the default): theta [s], the vehicle's place on the fleet's common timetable
  (:mod:`groundstation.coordination.schedule`). eps_i = theta_i - mean over N_i of theta_j is in seconds
  whatever the segment; theta is continuous across segment switches, so no same-segment rule is needed
  and a vehicle alone on a segment keeps coordinating with everyone. A neighbour is predicted forward,
  theta_j + theta_rate_j x age for an age up to ``prediction_horizon_s`` and on the schedule beyond it
  (what the neighbour's law steers it back to), with the deviations its own planned switch transitions
  give it (``progress_models``; groundstation.coordination.prediction), never past the end of the schedule.
- ``"segment"``: the report's machinery (eq. 71-74), gamma per segment with the same-segment rule
  (section 6.2.2: if nobody is on the vehicle's segment, v_corr = 0 and the law's memories hold) or one
  gamma over the whole path (``whole_path``). Prediction gamma_j + gamma_rate_j x age (the ISR
  estimator) is clipped to the neighbour's segment, so it never extrapolates across a switch; the
  gamma rate on the wire is the one of the segment it is sent with.

eps_i (eq. 73) is the own progress minus the mean over N_i. N_i excludes the vehicle itself unless
``include_self`` (the report's code averaged over all vehicles, itself included, which halves eps for two
vehicles). N_i may change in time windows (``windows``: mission topology changes).

The speed reference is U_ref = u_ff + v_corr, u_ff the feed-forward speed (the speed profile, or the
nominal speed with ``feed_forward = false``). With the speed profile the law's output is scaled by
u_ff / U_fleet (U_fleet: the fleet's smallest nominal speed), so every vehicle's correction of its
progress rate, theta' = 1 + law / U_fleet, hence the loop gain, is the same on every segment and for
every vehicle, whatever its own nominal speed (with the profile off the ratio is 1: the report's form).
No vehicle may reverse: the law's largest slowdown (k_sync, k_eps) must not exceed the nominal speed,
and v_corr is clamped to [-u_ff, U_max - u_ff], so U_ref stays in [0, U_max] even with integral terms.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from groundstation.coordination.laws import CoordinationLaw, LawGains
from groundstation.coordination.prediction import NO_MODEL, ProgressModel, predict_theta
from groundstation.coordination.settings import CoordinationError, CoordinationSettings


@dataclass(frozen=True, slots=True)
class NeighbourState:
    """A vehicle's coordination state as it travels on the bus (same field names as the bus's
    ``groundstation.coordination.state.CoordState``, so either can be passed to
    :meth:`Coordinator.update`)."""

    vehicle_id: str
    segment: int  # index of the path segment the vehicle is on
    gamma: float  # progress on the segment, [0, 1]
    gamma_rate: float  # d(gamma)/dt [1/s] on that segment, for prediction
    sim_time_s: float  # simulation time the state was taken
    theta_s: float = 0.0  # progress on the fleet's schedule [s]
    theta_rate: float = 0.0  # d(theta)/dt [s/s]
    z: float = 0.0  # the law's integrator state (PI consensus)


def validate_no_reverse(gains: LawGains, nominal_speeds_mps: Mapping[str, float]) -> None:
    """Raise unless every vehicle's nominal speed is at least the law's largest slowdown (report 6.1)."""
    name = gains.SLOWDOWN_FIELD
    for vid, u in nominal_speeds_mps.items():
        if gains.max_slowdown_mps > u + 1e-12:
            raise CoordinationError(
                f"coordination.{name} = {gains.max_slowdown_mps} m/s exceeds the nominal speed of vehicle "
                f"{vid!r} ({u} m/s), so it could be told to reverse; set {name} <= {u}"
            )


def coordination_error(own: float, neighbours: Sequence[float]) -> float:
    """eq. 73: eps_i = own progress - mean of the neighbours' (0 with no neighbours)."""
    if not neighbours:
        return 0.0
    return own - math.fsum(neighbours) / len(neighbours)


@dataclass(frozen=True)
class NeighbourWindow:
    """N_i between ``start_s`` (inclusive) and ``end_s`` (exclusive) of sim time."""

    start_s: float
    end_s: float
    neighbours: frozenset[str]


class Coordinator:
    """One vehicle's coordination controller around its ``law`` (an instance of its own: laws keep memory).

    ``progress_tables`` (segment progress with ``whole_path`` only): per vehicle id, that vehicle's
    whole-path progress at each segment boundary (:meth:`groundstation.mission.path.Path.progress_table`).
    ``theta_max_s``: the end of the schedule (a prediction never goes past it). ``progress_models``: per
    vehicle id, its speed profile's deviations from the schedule through its switches (a neighbour
    without one is predicted at 1 s/s beyond the horizon).
    """

    def __init__(
        self,
        vehicle_id: str,
        law: CoordinationLaw,
        nominal_speed_mps: float,
        neighbours: Sequence[str] | None = None,
        progress_tables: Mapping[str, Sequence[float]] | None = None,
        max_speed_up_mps: float = math.inf,
        *,
        settings: CoordinationSettings | None = None,
        theta_max_s: float = math.inf,
        windows: Sequence[NeighbourWindow] = (),
        reference_speed_mps: float | None = None,
        progress_models: Mapping[str, ProgressModel] | None = None,
    ) -> None:
        settings = CoordinationSettings() if settings is None else settings
        validate_no_reverse(law.gains, {vehicle_id: nominal_speed_mps})
        self._schedule = settings.progress == "schedule"
        if not self._schedule and settings.whole_path != "off":
            if progress_tables is None or vehicle_id not in progress_tables:
                raise CoordinationError(
                    f"whole_path = {settings.whole_path!r} needs progress_tables for {vehicle_id!r} "
                    "and its neighbours"
                )
        self.vehicle_id = vehicle_id
        self.law = law
        self.settings = settings
        self.nominal_speed_mps = nominal_speed_mps
        # U_ref of the speed-profile scaling: the fleet's (its smallest nominal speed, the mission's), so
        # that theta' = 1 + law / U_ref for every vehicle alike; default this vehicle's own.
        self.reference_speed_mps = nominal_speed_mps if reference_speed_mps is None else reference_speed_mps
        self.neighbours = None if neighbours is None else frozenset(neighbours)
        self.windows = tuple(windows)
        self.progress_tables = progress_tables
        self.max_speed_up_mps = max_speed_up_mps
        self.theta_max_s = theta_max_s
        self.progress_models = dict(progress_models or {})
        # Read once here: update() runs every frame for every vehicle.
        self._whole = not self._schedule and settings.whole_path != "off"
        self._predicts = settings.predicts(law)
        self._horizon_s = settings.prediction_horizon_s
        self._scaled = settings.feed_forward
        self.eps = 0.0
        self.v_corr_mps = 0.0
        self.active = False  # eps had at least one neighbour in the last update
        self.reset()

    def reset(self) -> None:
        self.law.reset()
        self.eps = 0.0
        self.v_corr_mps = 0.0
        self.active = False

    def neighbours_at(self, time_s: float) -> frozenset[str] | None:
        """N_i at ``time_s``: a topology window's, else the mission's (None: everybody heard)."""
        for w in self.windows:
            if w.start_s <= time_s < w.end_s:
                return w.neighbours
        return self.neighbours

    def _total(self, vid: str, segment: int, gamma: float) -> float:
        assert self.progress_tables is not None
        table = self.progress_tables.get(vid)
        if table is None:
            raise CoordinationError(f"no progress table for vehicle {vid!r}; pass one per vehicle")
        k = min(max(segment, 0), len(table) - 2)
        return table[k] + gamma * (table[k + 1] - table[k])

    def _predicted_theta(self, n: NeighbourState, age_s: float) -> float:
        if not self._predicts:
            return n.theta_s
        model = self.progress_models.get(n.vehicle_id, NO_MODEL)
        return predict_theta(n.theta_s, n.theta_rate, age_s, self._horizon_s, self.theta_max_s, model)

    def update(
        self,
        segment_index: int,
        gamma: float,
        time_s: float,
        neighbour_states: Iterable[NeighbourState],
        dt_s: float,
        *,
        theta_s: float = 0.0,
        feed_forward_mps: float | None = None,
        profile_speed_mps: float | None = None,
    ) -> float:
        """v_corr [m/s] from the vehicle's own progress at ``time_s`` (its (segment, gamma), and theta_s on
        the schedule) and the latest neighbour states (any iterable; states of vehicles outside N_i, of
        itself, or older than the timeout are skipped). ``feed_forward_mps``: the speed the correction is
        added to (default: the nominal speed); ``profile_speed_mps``: the speed profile's speed on the
        vehicle's segment, which scales the law's output (default: ``feed_forward_mps``)."""
        law = self.law
        if not law.listens:
            self.v_corr_mps = 0.0
            return 0.0
        s = self.settings
        u_ff = self.nominal_speed_mps if feed_forward_mps is None else feed_forward_mps
        neighbours = self.neighbours_at(time_s) if self.windows else self.neighbours
        if self._schedule:
            own = theta_s
        elif self._whole:
            own = self._total(self.vehicle_id, segment_index, gamma)
        else:
            own = gamma
        others: list[float] = []
        z_sum = 0.0
        for n in neighbour_states:
            if n.vehicle_id == self.vehicle_id:
                continue
            if neighbours is not None and n.vehicle_id not in neighbours:
                continue
            age = time_s - n.sim_time_s
            if age > s.neighbour_timeout_s:
                continue
            if self._schedule:
                others.append(self._predicted_theta(n, age))
                z_sum += n.z
                continue
            gj = n.gamma
            if self._predicts and age > 0.0:
                # Clipped to the neighbour's own segment: never extrapolated across its next switch.
                gj = min(1.0, max(0.0, gj + n.gamma_rate * age))
            if self._whole:
                others.append(self._total(n.vehicle_id, n.segment, gj))
                z_sum += n.z
            elif not s.same_segment or n.segment == segment_index:
                others.append(gj)
                z_sum += n.z
        if not others:
            # Nobody to coordinate with (or, segment progress, nobody on this segment): no correction,
            # memories held.
            self.active = False
            self.eps = 0.0
            law.hold()
            self.v_corr_mps = 0.0
            return 0.0
        z_mean = z_sum / len(others)
        if s.include_self:
            others.append(own)
        eps = coordination_error(own, others)  # eq. 73
        self.eps = eps
        self.active = True
        # With the speed profile the law's m/s are scaled by u_ff / U (same progress-rate gain everywhere).
        u_profile = u_ff if profile_speed_mps is None else profile_speed_mps
        scale = u_profile / self.reference_speed_mps if self._scaled else 1.0
        lo = -u_ff
        hi = self.nominal_speed_mps + self.max_speed_up_mps - u_ff
        if scale > 0.0:
            v = scale * law.correction(eps, own, dt_s, lo / scale, hi / scale, z_mean)
        else:
            v = 0.0
            law.hold()
        self.v_corr_mps = min(hi, max(lo, v))
        return self.v_corr_mps
