"""MEDUSA ASV: 3-DOF surge/sway/yaw equations of motion (report section 3.1.1, eq. 18-20).

State x = [north_m, east_m, yaw_rad, u_mps, v_mps, r_radps]: NED position, yaw from North toward
East, and the WATER-RELATIVE body velocities u_r (surge, forward), v_r (sway, starboard) and the
yaw rate r. With diagonal mass M = diag(m_u, m_v, m_r) (rigid body plus added mass, centre of
gravity at the origin) the Coriolis/centripetal matrix is

    C(nu) = [[0, 0, -m_v v], [0, 0, m_u u], [m_v v, -m_u u, 0]]

so M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = tau gives

    m_u u' - m_v v r + d_u u = tau_x
    m_v v' + m_u u r + d_v v = 0                 (eq. 20 sway; the report's "-m_u" is a typo)
    m_r r' - m_uv u v + d_r r = tau_psi,  m_uv = m_u - m_v   (Munk moment)

For a constant, irrotational current this relative form is exact (Fossen 2011, sec. 10.3), and the
kinematics (eq. 18) move the vehicle with the water-relative velocity plus the current. A right
turn (r > 0) at forward speed makes v < 0: the hull slips outward, as a turning ship does. With no
input the kinetic energy relative to the water, (m_u u^2 + m_v v^2 + m_r r^2)/2, can only decay:
the Coriolis terms do no work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from autopilot.paramfile import ParamError
from sitl.environment import Current
from sitl.models.thruster import ThrusterParams


@dataclass(frozen=True)
class AsvParams:
    """One MEDUSA parameter set, SNAME notation; hydrodynamic derivatives are negative numbers."""

    mass_kg: float
    iz_kgm2: float  # yaw moment of inertia
    x_udot_kg: float  # added mass in surge (negative)
    y_vdot_kg: float  # added mass in sway (negative)
    n_rdot_kgm2: float  # added inertia in yaw (negative)
    x_u_kgps: float  # linear surge damping [N s/m]
    y_v_kgps: float  # linear sway damping [N s/m]
    n_r_kgm2ps: float  # linear yaw damping [N m s/rad]
    x_uu_kgpm: float  # quadratic surge damping [N s^2/m^2]
    y_vv_kgpm: float  # quadratic sway damping [N s^2/m^2]
    n_rr_kgm2: float  # quadratic yaw damping [N m s^2/rad^2]
    arm_m: float  # lateral distance of each thruster from the centre line (moment arm of eq. 19)
    thruster: ThrusterParams

    def __post_init__(self) -> None:
        for name in ("mass_kg", "iz_kgm2", "arm_m"):
            if getattr(self, name) <= 0.0:
                raise ParamError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("x_u_kgps", "y_v_kgps", "n_r_kgm2ps", "x_uu_kgpm", "y_vv_kgpm", "n_rr_kgm2"):
            if getattr(self, name) > 0.0:
                raise ParamError(
                    f"{name}: damping derivatives are <= 0 in SNAME notation (a positive value "
                    f"adds energy), got {getattr(self, name)!r}"
                )
        if self.mass_kg - self.x_udot_kg <= 0.0 or self.mass_kg - self.y_vdot_kg <= 0.0:
            raise ParamError("x_udot_kg / y_vdot_kg: mass minus added mass must be > 0 (added mass is < 0)")
        if self.iz_kgm2 - self.n_rdot_kgm2 <= 0.0:
            raise ParamError("n_rdot_kgm2: iz_kgm2 minus n_rdot_kgm2 must be > 0 (added inertia is < 0)")

    @property
    def m_u_kg(self) -> float:
        return self.mass_kg - self.x_udot_kg

    @property
    def m_v_kg(self) -> float:
        return self.mass_kg - self.y_vdot_kg

    @property
    def m_r_kgm2(self) -> float:
        return self.iz_kgm2 - self.n_rdot_kgm2


def derivatives(
    params: AsvParams, x: Sequence[float], tau_x_n: float, tau_psi_nm: float, current: Current
) -> list[float]:
    """dx/dt of the 3-DOF model for surge force ``tau_x_n`` [N] and yaw moment ``tau_psi_nm`` [N m]."""
    yaw, u, v, r = x[2], x[3], x[4], x[5]
    m = params.mass_kg
    m_u = m - params.x_udot_kg
    m_v = m - params.y_vdot_kg
    m_r = params.iz_kgm2 - params.n_rdot_kgm2
    d_u = -params.x_u_kgps - params.x_uu_kgpm * abs(u)
    d_v = -params.y_v_kgps - params.y_vv_kgpm * abs(v)
    d_r = -params.n_r_kgm2ps - params.n_rr_kgm2 * abs(r)
    c = math.cos(yaw)
    s = math.sin(yaw)
    return [
        c * u - s * v + current.north_mps,  # eq. 18 plus current (eq. 20's v_c)
        s * u + c * v + current.east_mps,
        r,
        (tau_x_n + m_v * v * r - d_u * u) / m_u,
        (-m_u * u * r - d_v * v) / m_v,
        (tau_psi_nm + (m_u - m_v) * u * v - d_r * r) / m_r,
    ]


def allocate(arm_m: float, port_n: float, stbd_n: float) -> tuple[float, float]:
    """Eq. 19: surge force [N] and yaw moment [N m] of the two thrusters; port > starboard turns to
    starboard (positive yaw rate, North toward East)."""
    return port_n + stbd_n, arm_m * (port_n - stbd_n)


def kinetic_energy_j(params: AsvParams, x: Sequence[float]) -> float:
    """Kinetic energy of hull plus entrained water relative to the water [J]."""
    return 0.5 * (params.m_u_kg * x[3] ** 2 + params.m_v_kg * x[4] ** 2 + params.m_r_kgm2 * x[5] ** 2)


def terminal_surge_speed_mps(params: AsvParams, tau_x_n: float) -> float:
    """Straight-line speed where thrust equals damping: tau = -X_u u - X_uu u|u| (positive tau)."""
    a = -params.x_uu_kgpm
    b = -params.x_u_kgps
    if a == 0.0:
        return tau_x_n / b
    return (-b + math.sqrt(b * b + 4.0 * a * tau_x_n)) / (2.0 * a)
