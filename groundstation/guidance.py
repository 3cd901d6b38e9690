"""Path-following guidance laws: tracker state in, (heading_ref_rad, speed_ref_mps) out.

One interface for both vehicle classes (the report's section 5.2: only the gains differ): for the ASV the
heading reference is a yaw reference; for the quadcopter, which keeps its own yaw, it is the direction of
its horizontal velocity setpoint (speed_ref_mps along heading_ref_rad). Sign convention from
:mod:`groundstation.path`: cross-track error e > 0 to starboard of the direction of travel, headings from
North toward East. Every law here steers to port (lower heading) when e > 0, so e converges.

Laws (select by name with :func:`make_guidance`):

- ``cole2018``: the report's eq. 62-63. psi_c = -(K_Pe e + K_Ie int e) / U_ref, clipped to |psi_c| <= 1,
  psi_d = psi_path + asin(psi_c). The report writes psi_d = beta + asin(psi_c) for a line along X; its arc
  figures only make sense with the term ADDED to the path heading, which is what is done here. beta (the
  vehicle's sideslip, course - heading) is subtracted when ``compensate_sideslip`` is set, so that the
  course rather than the bow follows the law (ASV only: a quadcopter's yaw is not its course). The
  integral stops growing while psi_c is saturated (conditional integration) and is clamped so that
  K_Ie |int e| / U_ref <= 1.
- ``los``: psi_d = psi_path - atan(e / Delta).
- ``ilos``: integral LOS in the form of MSS ``ILOSpsi`` (sim-anchors.md 1.2): psi_d = psi_path -
  atan(K_p (e + kappa y_int)), K_p = 1/Delta, y_int' = Delta e / (Delta^2 + (e + kappa y_int)^2).

Curvature feed-forward (``los`` and ``ilos``; optional for ``cole2018``): on an arc the vehicle's heading
lags its reference, so a pure feedback law settles off the path. The term curvature x U_ref x
``curvature_ff_time_s`` (the heading change the path makes in that time) is added to psi_d; set the time
to the inner heading loop's time constant. It is limited to +/- 45 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple, Protocol

from groundstation.path import wrap_pi

FF_LIMIT_RAD = math.pi / 4.0


class GuidanceError(ValueError):
    """Bad guidance law name or gains: the message names the field and the fix."""


class PathInput(NamedTuple):
    """The part of a :class:`groundstation.path.TrackState` guidance needs (a TrackState works as is)."""

    segment_index: int
    cross_track_error_m: float
    path_heading_rad: float
    curvature_1pm: float


class VehicleKinematics(NamedTuple):
    """The vehicle as telemetry shows it, NED."""

    north_m: float
    east_m: float
    yaw_rad: float
    speed_mps: float
    course_rad: float | None = None  # direction of the velocity over ground; None if unknown


class GuidanceOutput(NamedTuple):
    heading_ref_rad: float  # [-pi, pi)
    speed_ref_mps: float  # >= 0


@dataclass(frozen=True)
class Cole2018Gains:
    """Report eq. 62-63. Report values: ASV K_Pe 5, K_Ie 0.2; quadcopter K_Pe 10, K_Ie 1."""

    k_p_e: float = 5.0  # [m/s per m]
    k_i_e: float = 0.2  # [m/s per m s]
    min_speed_mps: float = 0.05  # U_ref floor in the division, so a stopped vehicle does not divide by 0
    compensate_sideslip: bool = False
    curvature_ff_time_s: float = 0.0
    reset_integral_on_switch: bool = True  # the report's code resets int e at every segment change


@dataclass(frozen=True)
class LosGains:
    lookahead_m: float = 3.0  # Delta
    curvature_ff_time_s: float = 1.0


@dataclass(frozen=True)
class IlosGains:
    lookahead_m: float = 3.0  # Delta (MSS: typically 5-20 m for ships; a few metres for MEDUSA-size craft)
    kappa: float = 0.5  # integral gain (MSS SIMotter: 0.001 for the Otter; 0.5 in our MEDUSA anchor)
    curvature_ff_time_s: float = 1.0
    integral_limit_m: float = 50.0  # |y_int| bound; the integrator is self-limiting, this is a backstop
    reset_integral_on_switch: bool = False  # keep the crab-angle estimate across segments


def _check_positive(obj: Any, name: str, allow_zero: bool = False) -> None:
    value = getattr(obj, name)
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (isinstance(value, int | float) and math.isfinite(value) and ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise GuidanceError(f"{type(obj).__name__}.{name} = {value!r}: must be a finite number {bound}")


def _feed_forward(curvature_1pm: float, speed_mps: float, time_s: float) -> float:
    ff = curvature_1pm * speed_mps * time_s
    return min(FF_LIMIT_RAD, max(-FF_LIMIT_RAD, ff))


class Guidance(Protocol):
    name: str

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput: ...

    def reset(self) -> None: ...


class _IntegratingLaw:
    """The memory an integrating law keeps: its integral [m s or m], cleared on a segment switch when
    the gains ask (``reset_integral_on_switch``), so one segment's offset does not bias the next."""

    def __init__(self) -> None:
        self.integral = 0.0
        self._segment: int | None = None

    def reset(self) -> None:
        self.integral = 0.0
        self._segment = None

    def _on_segment(self, segment_index: int, reset_on_switch: bool) -> None:
        if reset_on_switch and self._segment is not None and segment_index != self._segment:
            self.integral = 0.0
        self._segment = segment_index


class Cole2018Guidance(_IntegratingLaw):
    """Report eq. 62-63 (see the module docstring)."""

    name = "cole2018"

    def __init__(self, gains: Cole2018Gains) -> None:
        for f in ("k_p_e", "min_speed_mps"):
            _check_positive(gains, f)
        for f in ("k_i_e", "curvature_ff_time_s"):
            _check_positive(gains, f, allow_zero=True)
        super().__init__()
        self.gains = gains

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput:
        g = self.gains
        self._on_segment(track.segment_index, g.reset_integral_on_switch)
        u_ref = max(speed_ref_mps, g.min_speed_mps)
        e = track.cross_track_error_m
        candidate = self.integral + e * dt_s  # [m s]
        if g.k_i_e > 0.0:
            limit = u_ref / g.k_i_e
            candidate = min(limit, max(-limit, candidate))
        psi_c = -(g.k_p_e * e + g.k_i_e * candidate) / u_ref  # eq. 63
        if abs(psi_c) <= 1.0 or (psi_c > 0.0) != (e < 0.0):
            self.integral = candidate  # conditional integration: hold while saturated the same way
        else:
            psi_c = -(g.k_p_e * e + g.k_i_e * self.integral) / u_ref
        psi_c = min(1.0, max(-1.0, psi_c))  # |psi_c| <= 1
        psi = track.path_heading_rad + math.asin(psi_c)  # eq. 62, added to the path heading
        if g.compensate_sideslip and vehicle.course_rad is not None:
            psi -= wrap_pi(vehicle.course_rad - vehicle.yaw_rad)
        psi += _feed_forward(track.curvature_1pm, u_ref, g.curvature_ff_time_s)
        return GuidanceOutput(wrap_pi(psi), max(0.0, speed_ref_mps))


class LosGuidance:
    name = "los"

    def __init__(self, gains: LosGains) -> None:
        _check_positive(gains, "lookahead_m")
        _check_positive(gains, "curvature_ff_time_s", allow_zero=True)
        self.gains = gains

    def reset(self) -> None:
        pass

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput:
        g = self.gains
        psi = track.path_heading_rad - math.atan(track.cross_track_error_m / g.lookahead_m)
        psi += _feed_forward(track.curvature_1pm, max(speed_ref_mps, 0.0), g.curvature_ff_time_s)
        return GuidanceOutput(wrap_pi(psi), max(0.0, speed_ref_mps))


class IlosGuidance(_IntegratingLaw):
    name = "ilos"

    def __init__(self, gains: IlosGains) -> None:
        _check_positive(gains, "lookahead_m")
        _check_positive(gains, "integral_limit_m")
        for f in ("kappa", "curvature_ff_time_s"):
            _check_positive(gains, f, allow_zero=True)
        super().__init__()
        self.gains = gains

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput:
        g = self.gains
        self._on_segment(track.segment_index, g.reset_integral_on_switch)
        e = track.cross_track_error_m
        delta = g.lookahead_m
        y_int = self.integral  # [m]
        psi = track.path_heading_rad - math.atan((e + g.kappa * y_int) / delta)
        psi += _feed_forward(track.curvature_1pm, max(speed_ref_mps, 0.0), g.curvature_ff_time_s)
        # MSS ILOSpsi: the update shrinks as the LOS angle saturates, which limits windup by itself.
        y_int += dt_s * delta * e / (delta * delta + (e + g.kappa * y_int) ** 2)
        self.integral = min(g.integral_limit_m, max(-g.integral_limit_m, y_int))
        return GuidanceOutput(wrap_pi(psi), max(0.0, speed_ref_mps))


GUIDANCE_LAWS: dict[str, tuple[type, type]] = {
    "cole2018": (Cole2018Gains, Cole2018Guidance),
    "los": (LosGains, LosGuidance),
    "ilos": (IlosGains, IlosGuidance),
}


def gains_from_mapping(law: str, values: dict[str, Any], where: str = "guidance") -> Any:
    """Gains dataclass of ``law`` from a mapping of field values (missing fields take the defaults)."""
    if law not in GUIDANCE_LAWS:
        raise GuidanceError(f"{where}.law = {law!r}: unknown; use one of {', '.join(sorted(GUIDANCE_LAWS))}")
    cls = GUIDANCE_LAWS[law][0]
    allowed = {f.name: f for f in fields(cls)}
    for key, value in values.items():
        if key not in allowed:
            raise GuidanceError(
                f"{where}.{key}: unknown gain for law {law!r}; allowed: {', '.join(sorted(allowed))}"
            )
        want = allowed[key].type
        if want in (bool, "bool"):
            if not isinstance(value, bool):
                raise GuidanceError(f"{where}.{key} = {value!r}: expected true or false")
        elif isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise GuidanceError(f"{where}.{key} = {value!r}: expected a finite number, e.g. {key} = 1.0")
    kwargs = {k: (float(v) if not isinstance(v, bool) else v) for k, v in values.items()}
    return cls(**kwargs)


def make_guidance(law: str, gains: Any = None) -> Guidance:
    """A guidance law by name ("cole2018", "los", "ilos"); ``gains`` is its gains dataclass, a mapping of
    gain values, or None for the defaults."""
    if law not in GUIDANCE_LAWS:
        raise GuidanceError(f"guidance law {law!r}: unknown; use one of {', '.join(sorted(GUIDANCE_LAWS))}")
    gains_cls, law_cls = GUIDANCE_LAWS[law]
    if gains is None:
        gains = gains_cls()
    elif isinstance(gains, dict):
        gains = gains_from_mapping(law, gains)
    elif not isinstance(gains, gains_cls):
        raise GuidanceError(f"guidance law {law!r} takes {gains_cls.__name__}, got {type(gains).__name__}")
    return law_cls(gains)
