"""One vehicle's coordinator: which neighbour states count, the coordination error eps (eq. 73), and the
law that turns it into v_corr (:mod:`groundstation.coordination.laws`).

A vehicle's speed reference is U_ref = U_nominal + v_corr (the report's section 6).

Neighbour prediction (default on for ``tanh``, as ISR's): a neighbour's gamma is taken as
gamma_j + gamma_rate_j x (now - t_j), clipped to [0, 1], so an old message still counts for where the
neighbour is now. Neighbour states older than ``neighbour_timeout_s`` are ignored.

Same-segment rule (the report's section 6.2.2), ``same_segment = true``: eps uses only the neighbours on
the vehicle's own segment. If none is, v_corr = 0 and the law's memories hold (they do not see the
jump); so a vehicle ahead that has switched segment neither brakes nor drives the others.
``whole_path = "count" | "length"`` instead uses one gamma over the whole path,
gamma_total = (segment index + gamma) / n_segments or the fraction of the path length, and then the
same-segment rule is not needed (it is ignored).

eps_i (eq. 73) is gamma_i minus the mean over N_i. N_i excludes the vehicle itself unless ``include_self``
(the report's code averaged over all vehicles, itself included, which halves eps for two vehicles).

No vehicle may reverse: k_sync (and k_eps) must not exceed the nominal speed, and v_corr is clamped to
>= -U_nominal, so U_ref >= 0 even with the eq. 75 terms. k_sync = U_nominal (the report's choice) is
allowed: at the worst the vehicle stops.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from groundstation.coordination.laws import CoordinationLaw, LawGains
from groundstation.coordination.settings import CoordinationError, CoordinationSettings


@dataclass(frozen=True, slots=True)
class NeighbourState:
    """A vehicle's coordination state as it travels on the bus (same field names as the bus's
    ``groundstation.coordination.state.CoordState``, so either can be passed to
    :meth:`Coordinator.update`)."""

    vehicle_id: str
    segment: int  # index of the path segment the vehicle is on
    gamma: float  # progress on the segment, [0, 1]
    gamma_rate: float  # d(gamma)/dt [1/s], for prediction
    sim_time_s: float  # simulation time the state was taken


def validate_no_reverse(gains: LawGains, nominal_speeds_mps: Mapping[str, float]) -> None:
    """Raise unless every vehicle's nominal speed is at least the law's largest slowdown (report 6.1)."""
    name = gains.SLOWDOWN_FIELD
    for vid, u in nominal_speeds_mps.items():
        if gains.max_slowdown_mps > u + 1e-12:
            raise CoordinationError(
                f"coordination.{name} = {gains.max_slowdown_mps} m/s exceeds the nominal speed of vehicle "
                f"{vid!r} ({u} m/s), so it could be told to reverse; set {name} <= {u}"
            )


def coordination_error(gamma_i: float, neighbour_gammas: Sequence[float]) -> float:
    """eq. 73: eps_i = gamma_i - mean of the neighbours' gammas (0 with no neighbours)."""
    if not neighbour_gammas:
        return 0.0
    return gamma_i - math.fsum(neighbour_gammas) / len(neighbour_gammas)


class Coordinator:
    """One vehicle's coordination controller around its ``law`` (an instance of its own: laws keep memory).

    ``progress_tables`` (needed for ``whole_path``): per vehicle id, that vehicle's whole-path progress at
    each segment boundary (:meth:`groundstation.mission.path.Path.progress_table`), so neighbours'
    (segment, gamma) can be turned into gamma_total even on paths of other lengths.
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
    ) -> None:
        settings = CoordinationSettings() if settings is None else settings
        validate_no_reverse(law.gains, {vehicle_id: nominal_speed_mps})
        if settings.whole_path != "off":
            if progress_tables is None or vehicle_id not in progress_tables:
                raise CoordinationError(
                    f"whole_path = {settings.whole_path!r} needs progress_tables for {vehicle_id!r} "
                    "and its neighbours"
                )
        self.vehicle_id = vehicle_id
        self.law = law
        self.settings = settings
        self.nominal_speed_mps = nominal_speed_mps
        self.neighbours = None if neighbours is None else frozenset(neighbours)
        self.progress_tables = progress_tables
        self.max_speed_up_mps = max_speed_up_mps
        # Read once here: update() runs every frame for every vehicle.
        self._whole = settings.whole_path != "off"
        self._predicts = settings.predicts(law)
        self.eps = 0.0
        self.v_corr_mps = 0.0
        self.active = False  # eps had at least one neighbour in the last update
        self.reset()

    def reset(self) -> None:
        self.law.reset()
        self.eps = 0.0
        self.v_corr_mps = 0.0
        self.active = False

    def _total(self, vid: str, segment: int, gamma: float) -> float:
        assert self.progress_tables is not None
        table = self.progress_tables.get(vid)
        if table is None:
            raise CoordinationError(f"no progress table for vehicle {vid!r}; pass one per vehicle")
        k = min(max(segment, 0), len(table) - 2)
        return table[k] + gamma * (table[k + 1] - table[k])

    def update(
        self,
        segment_index: int,
        gamma: float,
        time_s: float,
        neighbour_states: Iterable[NeighbourState],
        dt_s: float,
    ) -> float:
        """v_corr [m/s] from the vehicle's own (segment, gamma) at ``time_s`` and the latest neighbour
        states (any iterable; states of vehicles outside N_i, of itself, or older than the timeout are
        skipped)."""
        law = self.law
        if not law.listens:
            self.v_corr_mps = 0.0
            return 0.0
        s = self.settings
        whole = self._whole
        own = self._total(self.vehicle_id, segment_index, gamma) if whole else gamma
        others: list[float] = []
        for n in neighbour_states:
            if n.vehicle_id == self.vehicle_id:
                continue
            if self.neighbours is not None and n.vehicle_id not in self.neighbours:
                continue
            age = time_s - n.sim_time_s
            if age > s.neighbour_timeout_s:
                continue
            gj = n.gamma
            if self._predicts and age > 0.0:
                gj = min(1.0, max(0.0, gj + n.gamma_rate * age))
            if whole:
                others.append(self._total(n.vehicle_id, n.segment, gj))
            elif not s.same_segment or n.segment == segment_index:
                others.append(gj)
        if not others:
            # Nobody to coordinate with (or nobody on this segment): no correction, memories held.
            self.active = False
            self.eps = 0.0
            law.hold()
            self.v_corr_mps = 0.0
            return 0.0
        if s.include_self:
            others.append(own)
        eps = coordination_error(own, others)  # eq. 73
        self.eps = eps
        self.active = True
        lo, hi = -self.nominal_speed_mps, self.max_speed_up_mps
        v = law.correction(eps, own, dt_s, lo, hi)
        self.v_corr_mps = min(hi, max(lo, v))
        return self.v_corr_mps
