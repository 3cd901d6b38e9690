"""Coordination laws: the coordination state gamma, the error eps against the neighbours, and v_corr.

A vehicle's speed reference is U_ref = U_nominal + v_corr (the report's section 6). Laws, by name:

- ``cole2018`` (eq. 74): v_corr = -k_sync asin(clip(eps / (|gamma_i| + k_s), -1, 1)) 2/pi. The report's
  code divides by |eps| + k_s instead (seed-code.md sections 6 and 8.2); ``denominator = "eps"`` selects
  that, the default ``"gamma"`` is the report's. The clip keeps asin defined at start-up, where gamma ~ 0.
- ``cole2018_modified`` (eq. 75): the same term - K_D d(eps)/dt - K_I int eps. The derivative is a
  first-order filtered difference (time constant ``derivative_filter_s``; 0 = plain backward difference);
  the integral is clamped so that K_I |int eps| <= ``integral_limit_mps`` and it does not grow while the
  output is at its limit in the same direction (conditional integration).
- ``tanh`` (the ISR MEDUSA stack's CPF): v_corr = -k_eps tanh(eps).

Neighbour prediction (default on for ``tanh``, as ISR's): a neighbour's gamma is taken as
gamma_j + gamma_rate_j x (now - t_j), clipped to [0, 1], so an old message still counts for where the
neighbour is now. Neighbour states older than ``neighbour_timeout_s`` are ignored.

Same-segment rule (the report's section 6.2.2), ``same_segment = true``: eps uses only the neighbours on
the vehicle's own segment. If none is, v_corr = 0 and the derivative and integral memories hold (they do
not see the jump); so a vehicle ahead that has switched segment neither brakes nor drives the others.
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

LAWS = ("none", "cole2018", "cole2018_modified", "tanh")


class CoordinationError(ValueError):
    """Bad coordination set-up: the message names the field and the fix."""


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


@dataclass(frozen=True)
class CoordinationGains:
    """Gains of every law; each law reads the ones it needs. Report values: k_sync = U_nominal,
    k_s = 0.1 (code 0.01), K_D = 5, K_I = 1; ISR: k_eps = 1."""

    law: str = "cole2018"
    k_sync_mps: float = 0.25
    k_s: float = 0.1
    denominator: str = "gamma"  # "gamma": eq. 74 |gamma_i| + k_s; "eps": the report's code |eps_i| + k_s
    k_d: float = 5.0  # [m/s per (1/s)]
    k_i: float = 1.0  # [m/s per s]
    derivative_filter_s: float = 0.5
    integral_limit_mps: float = 0.1
    k_eps_mps: float = 0.25
    # tanh law: eps is divided by this before tanh. 1 is the ISR form (gamma in path-length units);
    # with the report's per-segment gamma (0..1) errors are ~0.01, so ~0.01 puts them in tanh's knee.
    tanh_eps_scale: float = 1.0
    predict_neighbours: bool | None = None  # None: on for tanh, off otherwise
    same_segment: bool = True
    whole_path: str = "off"  # "off" | "count" | "length"
    include_self: bool = False
    neighbour_timeout_s: float = math.inf

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise CoordinationError(f"coordination.law = {self.law!r}: unknown; use one of {', '.join(LAWS)}")
        if self.denominator not in ("gamma", "eps"):
            raise CoordinationError(
                f"coordination.denominator = {self.denominator!r}: "
                "use 'gamma' (eq. 74) or 'eps' (the report's code)"
            )
        if self.whole_path not in ("off", "count", "length"):
            raise CoordinationError(
                f"coordination.whole_path = {self.whole_path!r}: use 'off', 'count' or 'length'"
            )
        for name in (
            "k_sync_mps",
            "k_s",
            "k_d",
            "k_i",
            "derivative_filter_s",
            "integral_limit_mps",
            "k_eps_mps",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise CoordinationError(f"coordination.{name} = {value!r}: must be a finite number >= 0")
        if self.law in ("cole2018", "cole2018_modified") and self.k_s <= 0.0 and self.denominator == "eps":
            raise CoordinationError("coordination.k_s = 0 with denominator 'eps' divides 0 by 0; use k_s > 0")
        if not (math.isfinite(self.tanh_eps_scale) and self.tanh_eps_scale > 0.0):
            raise CoordinationError(
                f"coordination.tanh_eps_scale = {self.tanh_eps_scale!r}: must be a finite number > 0"
            )
        if not self.neighbour_timeout_s > 0.0:
            raise CoordinationError(
                f"coordination.neighbour_timeout_s = {self.neighbour_timeout_s!r}: must be > 0 (inf = never)"
            )

    @property
    def predicts(self) -> bool:
        return self.law == "tanh" if self.predict_neighbours is None else self.predict_neighbours

    @property
    def max_slowdown_mps(self) -> float:
        """The largest speed reduction the law's main term can ask for."""
        if self.law == "tanh":
            return self.k_eps_mps
        if self.law == "none":
            return 0.0
        return self.k_sync_mps


def validate_no_reverse(gains: CoordinationGains, nominal_speeds_mps: Mapping[str, float]) -> None:
    """Raise unless every vehicle's nominal speed is at least the law's largest slowdown (report 6.1)."""
    name = "k_eps_mps" if gains.law == "tanh" else "k_sync_mps"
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


def v_corr_cole2018(
    eps: float, gamma_i: float, k_sync_mps: float, k_s: float, denominator: str = "gamma"
) -> float:
    """eq. 74, asin argument clipped to [-1, 1]; ``denominator`` 'gamma' (report) or 'eps' (its code)."""
    base = abs(gamma_i) if denominator == "gamma" else abs(eps)
    den = base + k_s
    if den <= 0.0:
        arg = 0.0 if eps == 0.0 else math.copysign(1.0, eps)
    else:
        arg = min(1.0, max(-1.0, eps / den))
    return -k_sync_mps * math.asin(arg) * 2.0 / math.pi


def v_corr_tanh(eps: float, k_eps_mps: float, eps_scale: float = 1.0) -> float:
    """ISR CPF: v_c = -k_eps tanh(eps / eps_scale) (eps_scale = 1 is the ISR stack's form)."""
    return -k_eps_mps * math.tanh(eps / eps_scale)


# --- per-vehicle controller ----------------------------------------------------------------------------


class Coordinator:
    """One vehicle's coordination controller.

    ``progress_tables`` (needed for ``whole_path``): per vehicle id, that vehicle's whole-path progress at
    each segment boundary (:meth:`groundstation.mission.path.Path.progress_table`), so neighbours'
    (segment, gamma) can be turned into gamma_total even on paths of other lengths.
    """

    def __init__(
        self,
        vehicle_id: str,
        gains: CoordinationGains,
        nominal_speed_mps: float,
        neighbours: Sequence[str] | None = None,
        progress_tables: Mapping[str, Sequence[float]] | None = None,
        max_speed_up_mps: float = math.inf,
    ) -> None:
        validate_no_reverse(gains, {vehicle_id: nominal_speed_mps})
        if gains.whole_path != "off":
            if progress_tables is None or vehicle_id not in progress_tables:
                raise CoordinationError(
                    f"whole_path = {gains.whole_path!r} needs progress_tables for {vehicle_id!r} "
                    "and its neighbours"
                )
        self.vehicle_id = vehicle_id
        self.gains = gains
        self.nominal_speed_mps = nominal_speed_mps
        self.neighbours = None if neighbours is None else frozenset(neighbours)
        self.progress_tables = progress_tables
        self.max_speed_up_mps = max_speed_up_mps
        self.eps = 0.0
        self.v_corr_mps = 0.0
        self.active = False  # eps had at least one neighbour in the last update
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0
        self._eps_rate = 0.0
        self._eps_prev: float | None = None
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
        g = self.gains
        if g.law == "none":
            self.v_corr_mps = 0.0
            return 0.0
        whole = g.whole_path != "off"
        own = self._total(self.vehicle_id, segment_index, gamma) if whole else gamma
        others: list[float] = []
        for s in neighbour_states:
            if s.vehicle_id == self.vehicle_id:
                continue
            if self.neighbours is not None and s.vehicle_id not in self.neighbours:
                continue
            age = time_s - s.sim_time_s
            if age > g.neighbour_timeout_s:
                continue
            gj = s.gamma
            if g.predicts and age > 0.0:
                gj = min(1.0, max(0.0, gj + s.gamma_rate * age))
            if whole:
                others.append(self._total(s.vehicle_id, s.segment, gj))
            elif not g.same_segment or s.segment == segment_index:
                others.append(gj)
        if not others:
            # Nobody to coordinate with (or nobody on this segment): no correction, memories held.
            self.active = False
            self.eps = 0.0
            self._eps_prev = None
            self.v_corr_mps = 0.0
            return 0.0
        if g.include_self:
            others.append(own)
        eps = coordination_error(own, others)  # eq. 73
        self.eps = eps
        self.active = True
        if g.law == "tanh":
            v = v_corr_tanh(eps, g.k_eps_mps, g.tanh_eps_scale)
        else:
            v = v_corr_cole2018(eps, own, g.k_sync_mps, g.k_s, g.denominator)  # eq. 74
        lo, hi = -self.nominal_speed_mps, self.max_speed_up_mps
        if g.law == "cole2018_modified" and dt_s > 0.0:
            # eq. 75: filtered derivative (no spike on re-entry: the first sample primes the filter)
            if self._eps_prev is not None:
                raw = eps - self._eps_prev
                self._eps_rate = (g.derivative_filter_s * self._eps_rate + raw) / (
                    g.derivative_filter_s + dt_s
                )
            self._eps_prev = eps
            # Conditional integration: hold the integral while the output is already at a limit in the
            # direction eps pushes it; otherwise integrate, clamped so K_I |int eps| <= integral_limit.
            out = v - g.k_d * self._eps_rate - g.k_i * self._integral
            if not ((out <= lo and eps > 0.0) or (out >= hi and eps < 0.0)):
                self._integral += eps * dt_s
                if g.k_i > 0.0:
                    lim = g.integral_limit_mps / g.k_i
                    self._integral = min(lim, max(-lim, self._integral))
            v = v - g.k_d * self._eps_rate - g.k_i * self._integral
        self.v_corr_mps = min(hi, max(lo, v))
        return self.v_corr_mps
