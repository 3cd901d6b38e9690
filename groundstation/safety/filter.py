"""The safety filter: a control-barrier-function (CBF) filter between guidance and the setpoint.

Each agent commands a horizontal velocity u (eq. 59), so the filter models the vehicle as a single
integrator p' = u and keeps, for every neighbour j it hears on the coordination bus, the barrier

    h_ij = |p_i - p_j|^2 - D_ij^2                                              (S1)

non-negative with the CBF condition h' >= -alpha h (S2) (Ames et al. 2019, "Control barrier functions:
theory and applications"). h' = 2 (p_i - p_j).(u_i - u_j) is shared between the two agents, each taking
``share`` of it (the reciprocal split of Wang, Ames and Egerstedt 2017, "Safety barrier certificates
for collision-free multirobot systems"), so agent i's own constraint is linear in u_i:

    2 (p_i - p_j)_h . u_i  >=  share x (-alpha h_ij) - c_j - 2 (d_i - d_j) vd_i    (S3)

(the vertical term only for 3-D pairs; the altitude hold keeps vd). c_j credits the part of the
neighbour's own motion that opens the pair, which the split alone would ignore (a vehicle following one
that moves away from it at the same speed would otherwise be held back as if the other stood still):

    c_j = max(0, -2 (p_i - p_j)_h . v_j - 2 |p_i - p_j|_h sigma_v)                 (S3c)

with v_j the neighbour's reported velocity and sigma_v how far its velocity can have changed until the
next state is due: a_max (age + dt), or, event-triggered, the sender's bound plus a_max over the time the
bound cannot be counted on (as S4e). Only motion that opens the pair is credited: one that closes it is
the neighbour's to share (its own filter takes its part), so two vehicles meeting head-on do not each
brake for both. The filter returns the u nearest the
nominal command that meets every (S3) and the class's limits (a quadratic programme: minimal deviation,
solved by Dykstra's alternating projections, exact for this intersection of convex sets), or the
nominal command untouched when it already meets them.

D_ij and the neighbour's position:
- the neighbour's state is ``age`` old: its position is predicted at its reported velocity, and the
  prediction may be off by rho(age) = min(a_max age^2 / 2, (v_max + |v_j|) age) (S4), with a_max and
  v_max of the neighbour's class, counted while the pair closes (c > 0): loss makes the filter more
  cautious, never blind, without holding vehicles on parallel or parting tracks off their paths;
- with event-triggered broadcasting a silent neighbour is the normal case, not an uncertain one: the
  sender guarantees that, until its next state is due (``max_silence_s``), the receivers' prediction of
  its position is off by at most ``event_position_m`` and of its velocity by at most
  ``event_velocity_mps`` (groundstation.coordination.trigger). What it does not guarantee is the time
  between the last moment the guarantee can be counted on and now, tau = max(L + dt, age - max_silence)
  (L: the state's latency, the largest first-seen age of that neighbour's states; dt the guidance
  period), over which the error grows at most as g(tau) = min(v_e tau + a_max tau^2 / 2,
  (v_max + |v_j|) tau). So rho_e = min(rho(age), p_e + g(tau)) (S4e): a constant while states come on
  time, and growth only once one is overdue (lost);
- (S4n) near a partner the guidance rate again: a vehicle whose filter sees an in-scope neighbour within
  its minimum + ``event_near_m`` sends every period (``near``), and a receiver counts (S4) for a
  neighbour that near by its own view (valid whatever the sender did). Out of every neighbour's
  horizon (``in_range`` False) a sender drops its position trigger: nobody's filter uses its position;
- (S4g) a vehicle navigating on GNSS is where its estimate says only to within its position uncertainty
  sigma (the receiver's h_acc, on the bus as ``nav_std_m``): the pair's minimum grows by the navigation
  margin k sqrt(sigma_i^2 + sigma_j^2) (k = ``nav_error_sigmas``), counted closing or not; inside it the
  estimates open at most at NAV_OPEN_FRACTION of the top speed (the margin is statistical); lane
  spacing (S11, groundstation.safety.spacing) keeps partners on close lanes out of it;
- the vehicles respond to a velocity command with their speed loop's lag T, and the filter changes
  the command at most at the class's speed ramp a_r (S8): a closing pair needs T c + c^2 / (4 a_r)
  more room for a closing speed c (S5: the lag, then each vehicle braking its half of c);
- D0 = d_min + T x closing (S5) and Du = D0 + rho (S4) give two barriers, h0 and hu, and (S2) uses
  rhs = -alpha max(hu, min(h0, 0)): with slack on both it is the usual condition on hu; inside the
  uncertainty margin only (hu < 0 <= h0) the pair may not close (h' >= 0) but is not pushed apart for a
  neighbour that is probably where it was; inside the minimum itself (h0 < 0) it is pushed out.

Deadlock: two vehicles met head-on would both just slow down (the nearest safe command is on the line
between them) and stop nose to nose, or, with guidance pulling each back onto its lane, circle each
other. When a constraint is violated by a nominal command that heads at that neighbour (within
``starboard_bias_deg`` of the line of sight), the filter projects instead the same speed at
``starboard_bias_deg`` to starboard of the line of sight (S6): both give way to starboard and pass port
to port (as COLREGs rule 14), an overtaking vehicle passes the one ahead on that one's port side while
the one ahead stands on (its nominal command points away). The constraints themselves are never
loosened, so the bias costs deviation, never safety.

Limits (each class's profile): |u| <= max speed. A class that cannot reverse (the ASV) moves along its
hull, not along the command: its velocity is the part of the solution within +-psi of its heading,
psi = min(90 deg, turn rate x speed lag) (what it turns while its speed responds), and its heading
reference the direction of the solution without that limit, to which it turns (S7). Stopping (u = 0)
is within every class's limits and meets every (S3) while h >= 0, so the problem is feasible whenever
the pair is outside its distance. When it is not (a pair inside its minimum whose escape the limits
forbid), the filter returns the command within the limits that violates the constraints least and says
so (``feasible`` False).

Rate (S8): in a conflict the velocity sent changes by at most a_r dt per period (the profile's speed
ramp, the rate guidance's own speed reference obeys; the S5 braking term allows for it): a
quadcopter's velocity loop overshoots a faster change. After it, the filter's offset from the nominal
command (u - u_nom) dies away at a_r dt per period while guidance's own changes pass unslowed (a lag in
them would destabilise path following).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from groundstation.profiles import VehicleProfile, vehicle_profile
from groundstation.safety.pairs import PairRule, pair_rule
from groundstation.safety.settings import SafetySettings

ITERATIONS = 80  # Dykstra passes (converges in a few tens for the 2-5 sets of one frame)
# (S4g) Inside the navigation margin a pair opens at most at this fraction of the class's top speed: well
# above the drift of two receivers' relative error (0.1-0.3 m/s measured under `moderate`), half the
# speed left to guidance.
NAV_OPEN_FRACTION = 0.5
TOL_MPS = 1e-6  # constraint slack accepted [m^2/s, on 2 p.u], and the convergence test


@dataclass(frozen=True, slots=True)
class Limits:
    """What the filter may ask of the vehicle (from its class's profile)."""

    max_speed_mps: float
    reverses: bool
    max_turn_rate_radps: float
    lag_s: float
    ramp_mps2: float = math.inf  # how fast the filter may change the command (the profile's speed ramp)

    @classmethod
    def of(cls, profile: VehicleProfile) -> Limits:
        return cls(
            profile.max_speed_mps,
            profile.reverses,
            profile.max_turn_rate_radps,
            profile.speed_lag_s,
            profile.speed_ramp_mps2,
        )


@dataclass(frozen=True, slots=True)
class Neighbour:
    """What the filter knows of one neighbour: its last state on the bus (mission-frame NED)."""

    vehicle_id: str
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    age_s: float  # how old the state is (receiver's sim time - sender's)
    rule: PairRule
    max_accel_mps2: float  # the neighbour's class
    max_speed_mps: float
    rho_m: float | None = None  # the prediction's error bound (S4e); None: from the age alone (S4)
    # How far its velocity can be from the reported one until its next state is due (S3c); None: from
    # the age alone (a_max x age).
    sigma_v_mps: float | None = None
    # (S4g) The pair's navigation margin: how far apart the two estimates may be from the truth along
    # the line between them (k sigmas of the two position uncertainties); 0: both exact.
    nav_margin_m: float = 0.0
    nav_std_m: float | None = None  # its own position uncertainty (S4g, S11)


@dataclass(frozen=True, slots=True)
class Constraint:
    """a . u >= b (u horizontal NED velocity)."""

    a_n: float
    a_e: float
    b: float
    vehicle_id: str


@dataclass(frozen=True, slots=True)
class FilterResult:
    vn_mps: float
    ve_mps: float
    heading_rad: float | None  # where to point the hull (a class that cannot reverse); None: along u
    deviation_mps: float  # |u - u_nominal|
    active: bool  # the nominal command was changed
    feasible: bool  # every constraint met within the limits
    binding: str | None  # the neighbour whose constraint was most violated by the nominal command


def uncertainty_m(age_s: float, max_accel_mps2: float, max_speed_mps: float, speed_mps: float) -> float:
    """(S4): how far a neighbour can be from its constant-velocity prediction after ``age_s``."""
    if age_s <= 0.0:
        return 0.0
    return min(0.5 * max_accel_mps2 * age_s * age_s, (max_speed_mps + speed_mps) * age_s)


def nav_factor(settings: SafetySettings) -> float:
    """(S4g) k sqrt(1 - common share): the navigation margin per metre of hypot(sigma_i, sigma_j)."""
    return settings.nav_error_sigmas * math.sqrt(1.0 - (settings.nav_common_share or 0.0))


def velocity_uncertainty_mps(
    age_s: float, max_accel_mps2: float, max_speed_mps: float, speed_mps: float
) -> float:
    """(S3c): how far a neighbour's velocity can be from the one it reported ``age_s`` ago."""
    if age_s <= 0.0:
        return 0.0
    return min(max_accel_mps2 * age_s, max_speed_mps + speed_mps)


def event_velocity_uncertainty_mps(
    age_s: float,
    guarantee: EventGuarantee,
    latency_s: float,
    max_accel_mps2: float,
    max_speed_mps: float,
    speed_mps: float,
) -> float:
    """(S3c) for an event-triggered neighbour: the sender's velocity bound plus the growth over the time
    it cannot be counted on (the ``tau`` of S4e). Never above the age's own bound."""
    bound = velocity_uncertainty_mps(age_s, max_accel_mps2, max_speed_mps, speed_mps)
    tau = max(latency_s, age_s - guarantee.max_silence_s)
    return min(bound, guarantee.velocity_mps + max_accel_mps2 * max(tau, 0.0))


@dataclass(frozen=True, slots=True)
class EventGuarantee:
    """What an event-triggered sender guarantees its receivers (groundstation.coordination.trigger)."""

    max_silence_s: float  # a state at least this often
    position_m: float  # the position predicted from the last state is off by at most this
    velocity_mps: float  # and the velocity by at most this


def event_uncertainty_m(
    age_s: float,
    guarantee: EventGuarantee,
    latency_s: float,
    max_accel_mps2: float,
    max_speed_mps: float,
    speed_mps: float,
) -> float:
    """(S4e): how far an event-triggered neighbour can be from its constant-velocity prediction after
    ``age_s``: the sender's bound, plus the growth over the time the bound cannot be counted on (the
    latency of the next state, or since the state became overdue). Never above (S4)."""
    if age_s <= 0.0:
        return 0.0
    tau = max(latency_s, age_s - guarantee.max_silence_s)
    grown = min(
        guarantee.velocity_mps * tau + 0.5 * max_accel_mps2 * tau * tau, (max_speed_mps + speed_mps) * tau
    )
    return min(uncertainty_m(age_s, max_accel_mps2, max_speed_mps, speed_mps), guarantee.position_m + grown)


def constraints(
    own_ned: tuple[float, float, float],
    own_vel_ne: tuple[float, float],
    own_vd_mps: float,
    neighbours: Iterable[Neighbour],
    limits: Limits,
    settings: SafetySettings,
) -> list[Constraint]:
    """The (S3) constraint of every neighbour in range."""
    out = []
    alpha, share = settings.alpha_1ps, settings.share
    for nb in neighbours:
        # The neighbour now: its last position moved on at its last velocity (S4).
        pn = nb.north_m + nb.vn_mps * max(nb.age_s, 0.0)
        pe = nb.east_m + nb.ve_mps * max(nb.age_s, 0.0)
        dn, de = own_ned[0] - pn, own_ned[1] - pe
        dz = own_ned[2] - nb.down_m if nb.rule.three_d else 0.0
        rule = nb.rule
        if rule.ceiling_m is not None and min(own_ned[2], nb.down_m) < -rule.ceiling_m:
            continue  # a flying vehicle above the surface clearance: this pair cannot collide
        d2 = dn * dn + de * de + dz * dz
        d = math.sqrt(d2)
        speed_j = math.hypot(nb.vn_mps, nb.ve_mps)
        rho = nb.rho_m
        if rho is None:
            rho = uncertainty_m(nb.age_s, nb.max_accel_mps2, nb.max_speed_mps, speed_j)
        d_min = rule.min_separation_m
        if d > d_min + nb.nav_margin_m + rho + settings.horizon_m:
            continue
        closing = 0.0
        if d > 1e-9:
            closing = max(0.0, -(dn * (own_vel_ne[0] - nb.vn_mps) + de * (own_vel_ne[1] - nb.ve_mps)) / d)
        # (S5): the speed loop's lag, then braking this vehicle's half of the closing speed.
        d0 = d_min + limits.lag_s * closing + closing * closing / (4.0 * limits.ramp_mps2)
        # (S4): the uncertainty counts for a pair that closes; parallel or parting neighbours (adjacent
        # lanes in a burst of loss) are not held off their paths by what they might do.
        # (S4g): so does the navigation margin, whether or not the pair closes (the errors are offsets).
        dn_ = d0 + nb.nav_margin_m
        du = dn_ + (rho if closing > 0.0 else 0.0)
        h0, hu = d2 - d0 * d0, d2 - du * du  # (S1)
        rhs = -alpha * max(hu, min(h0, 0.0))  # (S2), see the module's docstring
        if nb.nav_margin_m > 0.0 and d < dn_:
            # (S4g) Inside the navigation margin the estimates open, at most at NAV_OPEN_FRACTION of the
            # top speed (the barrier's own rate for a statistical margin 7 m wide threw a quadcopter
            # started inside it 7 m back along its lane at 3 m/s); never slower than the minimum asks.
            rhs = max(rhs, 2.0 * d * min(alpha * (dn_ - d), NAV_OPEN_FRACTION * limits.max_speed_mps))
        a_n, a_e = 2.0 * dn, 2.0 * de
        if a_n == 0.0 and a_e == 0.0:
            a_n = 2.0 * 1e-3  # exactly on top of each other: any direction is as good; pick north
        sigma_v = nb.sigma_v_mps
        if sigma_v is None:
            sigma_v = velocity_uncertainty_mps(nb.age_s, nb.max_accel_mps2, nb.max_speed_mps, speed_j)
        d_h = math.hypot(dn, de)
        credit = max(0.0, -2.0 * (dn * nb.vn_mps + de * nb.ve_mps) - 2.0 * d_h * sigma_v)  # (S3c)
        b = share * rhs - credit - 2.0 * dz * own_vd_mps  # (S3)
        out.append(Constraint(a_n, a_e, b, nb.vehicle_id))
    return out


def _halfspace(c: Constraint):
    norm2 = c.a_n * c.a_n + c.a_e * c.a_e

    def project(x: tuple[float, float]) -> tuple[float, float]:
        slack = c.a_n * x[0] + c.a_e * x[1] - c.b
        if slack >= 0.0:
            return x
        k = -slack / norm2
        return (x[0] + k * c.a_n, x[1] + k * c.a_e)

    return project


def _disc(radius: float):
    def project(x: tuple[float, float]) -> tuple[float, float]:
        r = math.hypot(x[0], x[1])
        if r <= radius:
            return x
        return (x[0] * radius / r, x[1] * radius / r)

    return project


def _cone(axis_rad: float, half_rad: float):
    """Projection on the cone of directions within +-half_rad of axis_rad (with its apex, 0)."""
    cn, ce = math.cos(axis_rad), math.sin(axis_rad)

    def project(x: tuple[float, float]) -> tuple[float, float]:
        along = x[0] * cn + x[1] * ce
        across = -x[0] * ce + x[1] * cn
        angle = math.atan2(across, along)
        if abs(angle) <= half_rad:
            return x
        if abs(angle) >= half_rad + math.pi / 2.0:
            return (0.0, 0.0)
        edge = math.copysign(half_rad, angle)
        en, ee = math.cos(axis_rad + edge), math.sin(axis_rad + edge)
        t = max(0.0, x[0] * en + x[1] * ee)
        return (t * en, t * ee)

    return project


GIVE_WAY_HYSTERESIS_RAD = math.radians(20.0)  # giving way goes on until the command is this much wider


def _give_way(
    nominal: tuple[float, float], c: Constraint, bias_rad: float, giving_way: bool, side: int = 1
) -> tuple[tuple[float, float], bool]:
    """(S6): a nominal command within ``bias_rad`` of the line of sight to the neighbour (against its
    constraint's normal; once giving way, within bias + GIVE_WAY_HYSTERESIS_RAD, so the side chosen
    does not flicker) is turned to ``bias_rad`` starboard of that line (the heading increases: clockwise
    seen from above in NED), at its speed; any other is left as it is. Returns it and whether it gave way.
    ``side`` -1: to port instead (a pass on the neighbour's starboard side, S9)."""
    speed = math.hypot(nominal[0], nominal[1])
    if speed < 1e-9 or bias_rad <= 0.0:
        return nominal, False
    los = math.atan2(-c.a_e, -c.a_n)
    off = math.atan2(nominal[1], nominal[0]) - los
    off = (off + math.pi) % (2.0 * math.pi) - math.pi
    if abs(off) >= bias_rad + (GIVE_WAY_HYSTERESIS_RAD if giving_way else 0.0):
        return nominal, False
    turn = side * bias_rad
    return (speed * math.cos(los + turn), speed * math.sin(los + turn)), True


def _violation(cs: Sequence[Constraint], u: tuple[float, float]) -> float:
    return max((c.b - (c.a_n * u[0] + c.a_e * u[1]) for c in cs), default=0.0)


def _dykstra(start: tuple[float, float], sets: list) -> tuple[float, float]:
    x = start
    incs = [(0.0, 0.0)] * len(sets)
    for _ in range(ITERATIONS):
        x_start = x
        for k, project in enumerate(sets):
            y = (x[0] + incs[k][0], x[1] + incs[k][1])
            x = project(y)
            incs[k] = (y[0] - x[0], y[1] - x[1])
        if abs(x[0] - x_start[0]) + abs(x[1] - x_start[1]) < TOL_MPS:
            break
    return x


def solve(
    nominal: tuple[float, float], cs: Sequence[Constraint], limit_sets: list
) -> tuple[tuple[float, float], bool]:
    """The command nearest ``nominal`` meeting every constraint and the limit sets (Dykstra), and whether
    it meets them all; if none does, the one within the limits that violates them least."""
    x = _dykstra(nominal, [_halfspace(c) for c in cs] + limit_sets)
    for project in limit_sets:  # exactly within the limits (cone then disc: the disc keeps the cone)
        x = project(x)
    if _violation(cs, x) <= TOL_MPS:
        return x, True
    stop = (0.0, 0.0)
    best = min((x, stop), key=lambda u: _violation(cs, u))
    return best, _violation(cs, best) <= TOL_MPS


class SafetyFilter:
    """One vehicle's safety filter. ``classes``: every vehicle's class (the mission's), which gives the
    pair rules and the neighbours' bounds."""

    def __init__(
        self,
        vehicle_id: str,
        classes: Mapping[str, str],
        settings: SafetySettings | None = None,
        *,
        event_max_silence_s: float | None = None,
        dt_s: float = 0.1,
        lanes: Mapping[str, object] | None = None,
    ) -> None:
        """``event_max_silence_s``: the neighbours broadcast event-triggered with this maximum silence
        (their guarantee is S4e); None: periodic (S4)."""
        self.vehicle_id = vehicle_id
        self.settings = settings or SafetySettings()
        self.guarantee: EventGuarantee | None = None
        if event_max_silence_s is not None:
            self.guarantee = EventGuarantee(
                event_max_silence_s, self.settings.event_position_m, self.settings.event_velocity_mps
            )
        self._dt_s = dt_s
        # Set by each filter() call, read by the sender's trigger (S4n): an in-scope neighbour within
        # the minimum + event_near_m, and any in the filter's problem (within its horizon).
        self.near = False
        self.in_range = False
        # Per neighbour: the send time of the last state seen and the largest latency seen (S4e).
        self._seen: dict[str, float] = {}
        self._latency: dict[str, float] = {}
        own = classes[vehicle_id]
        self.limits = Limits.of(vehicle_profile(own))
        self._rules = {v: pair_rule(own, c, self.settings) for v, c in classes.items() if v != vehicle_id}
        profiles = {v: vehicle_profile(c) for v, c in classes.items()}
        self._bounds = {v: (p.max_accel_mps2, p.max_speed_mps) for v, p in profiles.items()}
        self.last: FilterResult | None = None
        self._giving_way: set[str] = set()  # neighbours this vehicle is giving way to (S6)
        self._offset = (0.0, 0.0)  # the last change made to the nominal command (rate limit, S8)
        self._out: tuple[float, float] | None = None  # the last velocity sent
        # Passes of vehicles ahead on the own lane (S9): the offset guidance holds, and their sides.
        from groundstation.safety.passing import Passing  # built on this module's types

        self.passing = Passing(
            self.limits,
            self.settings.pass_margin_m,
            self.settings.pass_angle_deg,
            self.settings.share * self.settings.alpha_1ps,
            lanes,
        )
        # Parallel lanes too close for the distance the filter keeps (S11): flown spread apart.
        from groundstation.safety.spacing import LaneSpacing

        rules = {
            (a, b): pair_rule(ca, cb, self.settings) for a, ca in classes.items() for b, cb in classes.items()
        }
        self.spacing = LaneSpacing(
            vehicle_id,
            lanes,
            lambda a, b: rules[(a, b)].min_separation_m,
            nav_factor(self.settings),
            self.settings.pass_margin_m,
            self.settings.horizon_m,
        )

    def neighbours(
        self,
        states: Iterable[object],
        t_s: float,
        own_ned: tuple[float, float, float] | None = None,
        own_nav_std_m: float | None = None,
    ) -> list[Neighbour]:
        """The neighbours known from bus states (``CoordState``: those carrying position, velocity and
        down; a state without them cannot be used and is left out). ``own_ned``: this vehicle's
        position, for the near rule (S4n); None: every neighbour counted as apart. ``own_nav_std_m``:
        this vehicle's position uncertainty (S4g; None: exact)."""
        out = []
        k_nav = nav_factor(self.settings)
        for s in states:
            vid = getattr(s, "vehicle_id", None)
            rule = self._rules.get(vid)
            north = getattr(s, "north_m", None)
            vn = getattr(s, "vn_mps", None)
            if rule is None or north is None or vn is None:
                continue
            down = getattr(s, "down_m", None)
            accel, speed = self._bounds[vid]
            their_std = getattr(s, "nav_std_m", None)
            nav_margin = 0.0
            if own_nav_std_m is not None or their_std is not None:
                nav_margin = k_nav * math.hypot(own_nav_std_m or 0.0, their_std or 0.0)
            age = t_s - s.sim_time_s
            rho = None
            speed_j = math.hypot(vn, s.ve_mps)
            # (S3c) until the next state is due: one guidance period on.
            sigma_v = velocity_uncertainty_mps(age + self._dt_s, accel, speed, speed_j)
            near = own_ned is not None and self._near(
                own_ned, north, s.east_m, down, vn, s.ve_mps, age, rule, nav_margin
            )
            if self.guarantee is not None and not near:
                latency = self._latency_of(vid, s.sim_time_s, age)
                rho = event_uncertainty_m(age, self.guarantee, latency, accel, speed, speed_j)
                sigma_v = event_velocity_uncertainty_mps(age, self.guarantee, latency, accel, speed, speed_j)
            out.append(
                Neighbour(
                    vid,
                    north,
                    s.east_m,
                    0.0 if down is None else down,
                    vn,
                    s.ve_mps,
                    age,
                    rule,
                    accel,
                    speed,
                    rho,
                    sigma_v,
                    nav_margin,
                    their_std,
                )
            )
        return out

    def _near(self, own_ned, north, east, down, vn, ve, age_s, rule: PairRule, nav_margin_m=0.0) -> bool:
        """(S4n): whether the neighbour, at its predicted position, is in scope and within the pair's
        minimum + event_near_m."""
        pn, pe = north + vn * max(age_s, 0.0), east + ve * max(age_s, 0.0)
        d_down = 0.0 if down is None else down
        if rule.ceiling_m is not None and min(own_ned[2], d_down) < -rule.ceiling_m:
            return False
        dz = own_ned[2] - d_down if rule.three_d else 0.0
        d = math.sqrt((own_ned[0] - pn) ** 2 + (own_ned[1] - pe) ** 2 + dz * dz)
        return d < rule.min_separation_m + nav_margin_m + self.settings.event_near_m

    def _latency_of(self, vid: str, sent_s: float, age_s: float) -> float:
        """The latency to count for ``vid``'s next state (S4e): the largest age at which one of its
        states was first seen, plus a guidance period (the sender checks its bound once a period)."""
        if self._seen.get(vid) != sent_s:
            self._seen[vid] = sent_s
            self._latency[vid] = max(self._latency.get(vid, 0.0), age_s)
        return self._latency[vid] + self._dt_s

    def filter(
        self,
        own_ned: tuple[float, float, float],
        own_vel_ne: tuple[float, float],
        yaw_rad: float,
        nominal_ne: tuple[float, float],
        vd_mps: float,
        neighbours: Iterable[Neighbour],
        dt_s: float = 0.1,
    ) -> FilterResult:
        neighbours = list(neighbours)
        cs = constraints(own_ned, own_vel_ne, vd_mps, neighbours, self.limits, self.settings)
        self.in_range = bool(cs)
        self.near = any(
            self._near(
                own_ned,
                nb.north_m,
                nb.east_m,
                nb.down_m,
                nb.vn_mps,
                nb.ve_mps,
                nb.age_s,
                nb.rule,
                nb.nav_margin_m,
            )
            for nb in neighbours
        )
        worst = max(cs, key=lambda c: c.b - (c.a_n * nominal_ne[0] + c.a_e * nominal_ne[1]), default=None)
        if worst is None or _violation(cs, nominal_ne) <= 0.0:
            self._giving_way.clear()
            u = self._decayed(nominal_ne, dt_s)
            dev = math.hypot(u[0] - nominal_ne[0], u[1] - nominal_ne[1])
            # Still catching up with the nominal command after a conflict: active, but nothing binds.
            result = FilterResult(u[0], u[1], None, dev, dev > 1e-9, True, None)
        else:
            target, gave = _give_way(
                nominal_ne,
                worst,
                math.radians(self.settings.starboard_bias_deg),
                worst.vehicle_id in self._giving_way,
                self.passing.sides.get(worst.vehicle_id, 1),
            )
            self._giving_way = {worst.vehicle_id} if gave else set()
            disc = _disc(self.limits.max_speed_mps)
            u, ok = solve(target, cs, [disc])
            heading = None
            if not self.limits.reverses:
                # (S7) A hull moves along its heading: the velocity it is given is the part it can make
                # now (within +-psi of its heading), the heading it is given the free solution's, to
                # which it turns (pivoting, if it has to stop first).
                if math.hypot(u[0], u[1]) > 1e-3:
                    heading = math.atan2(u[1], u[0])
                psi = min(math.pi / 2.0, self.limits.max_turn_rate_radps * self.limits.lag_s)
                u, ok = solve(target, cs, [_cone(yaw_rad, psi), disc])
            u = self._rate_limited(u, dt_s)
            self._offset = (u[0] - nominal_ne[0], u[1] - nominal_ne[1])
            dev = math.hypot(u[0] - nominal_ne[0], u[1] - nominal_ne[1])
            result = FilterResult(u[0], u[1], heading, dev, True, ok, worst.vehicle_id)
        self.last = result
        self._out = (result.vn_mps, result.ve_mps)
        return result

    def _rate_limited(self, u: tuple[float, float], dt_s: float) -> tuple[float, float]:
        """(S8), in a conflict: the velocity sent changes by at most a_r dt per period."""
        if self._out is None:
            return u
        dn, de = u[0] - self._out[0], u[1] - self._out[1]
        step = math.hypot(dn, de)
        limit = self.limits.ramp_mps2 * dt_s
        if step <= limit:
            return u
        return (self._out[0] + dn * limit / step, self._out[1] + de * limit / step)

    def _decayed(self, nominal: tuple[float, float], dt_s: float) -> tuple[float, float]:
        """(S8), after a conflict: the filter's offset from the nominal command dies away at a_r dt per
        period; guidance's own changes pass unslowed (a lag in them would destabilise path following)."""
        size = math.hypot(*self._offset)
        limit = self.limits.ramp_mps2 * dt_s
        k = max(0.0, size - limit) / size if size > 0.0 else 0.0
        self._offset = (self._offset[0] * k, self._offset[1] * k)
        return (nominal[0] + self._offset[0], nominal[1] + self._offset[1])
