"""Quadcopter 6-DOF equations of motion (report section 3.2, eq. 35-51), pure functions only.

The report's model with the corrections of docs/reference/report-code.md §8:

- Y acceleration uses the second column of the thrust direction (eq. 49 repeats the X row);
- r-dot carries pq(Jx - Jy) (eq. 41's "(Jy - Jz)" is a typo) and acts on body rates p, q, r;
- the Euler-rate matrix has cos(phi) tan(theta) in element (1,3) (eq. 39/50 lost the tan);
- yaw torque is K_d(w1^2 - w2^2 + w3^2 - w4^2) (squares, eq. 44/45; eq. 51 dropped them);
- roll/pitch torque is l K_T (w4^2 - w2^2) and l K_T (w1^2 - w3^2): the arm enters once (eq. 45;
  the Matlab code applied l twice);
- gyroscopic torque from the ACTUAL rotor speeds, with signs consistent with the yaw torque (below).

Frames: NED world {G}, body {B} x forward (rotor 1), y right (rotor 2), z down; ZYX Euler angles.

State ``x = [n, e, d, vn, ve, vd, roll, pitch, yaw, p, q, r]`` (m, m/s in NED; rad; rad/s body).
Euler angles rather than a quaternion because the report, its gain tables and the firmware's
NavState are all in Euler angles, and the controllers clamp roll/pitch references to +-pi/4, so the
pitch singularity of eq. 39 (theta = +-pi/2) is never approached in flight; R built from the angles
is orthonormal by construction, so it cannot drift.

Rotor spin directions: the body feels a yaw torque +K_d w_i^2 about z_B from rotors 1 and 3, so by
reaction those rotors spin about -z_B, and rotors 2 and 4 about +z_B. The rotors' angular momentum
is then h_r = -J_r * Omega * z_B with Omega = w1 - w2 + w3 - w4, and the term -omega x h_r of
Euler's equation gives tau_g = J_r * Omega * (q, -p, 0). (The report's eq. 47/40 has the opposite
sign, which belongs to the opposite spin directions; the Matlab code swapped p and q and held
Omega at 0.) The reaction to rotor acceleration (J_r dOmega/dt about z) is not modelled: the report
has no motor model for the quad, and with J_r = 0.044 kg m^2 it would dwarf every other torque.

Drag (eq. 38): the report defines the coefficients [K_dx, K_dy, K_dz] in {B} and "rotates to {G}".
Applied literally, R * diag(K) * v^G mixes a world vector through a body rotation; we apply the
coefficients to the body-frame AIR-relative velocity and rotate the force back,
F_d^G = R diag(K) R^T (v^G - wind^G). Level and at yaw 0 this equals the Matlab code's unrotated
drag; it stays frame-consistent when the vehicle yaws (K_dx != K_dy).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from sitl.environment import Wind


@dataclass(frozen=True)
class QuadParams:
    """Physical quadcopter parameters (report section 3.2; values of docs/reference/report-code.md §3)."""

    mass_kg: float
    gravity_mps2: float
    arm_m: float  # l (the report's d or r): rotor to centre of mass
    thrust_coeff: float  # K_T [N s^2]: rotor thrust = K_T w^2 (eq. 34)
    drag_torque_coeff: float  # K_d [N m s^2]: rotor drag torque = K_d w^2 (eq. 43)
    drag_x: float  # K_dx [kg/s], body x (eq. 38)
    drag_y: float  # K_dy [kg/s], body y
    drag_z: float  # K_dz [kg/s], body z
    jx_kgm2: float
    jy_kgm2: float
    jz_kgm2: float
    rotor_inertia_kgm2: float  # J_r, gyroscopic term (eq. 46-47)
    # Multiplies the gyroscopic torque: 1 = the physical term with J_r; see the parameter file.
    gyroscopic_scale: float
    rotor_speed_min_radps: float
    rotor_speed_max_radps: float
    motor_lag: bool  # first-order lag from commanded to actual rotor speed
    motor_time_constant_s: float

    def __post_init__(self) -> None:
        for name in ("mass_kg", "gravity_mps2", "arm_m", "thrust_coeff", "drag_torque_coeff",
                     "jx_kgm2", "jy_kgm2", "jz_kgm2"):
            if getattr(self, name) <= 0.0 and not (name == "gravity_mps2" and self.gravity_mps2 == 0.0):
                raise ValueError(f"QuadParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.rotor_speed_min_radps < self.rotor_speed_max_radps:
            raise ValueError(
                "QuadParams.rotor_speed_min_radps/rotor_speed_max_radps: need 0 <= min < max, got "
                f"{self.rotor_speed_min_radps!r}, {self.rotor_speed_max_radps!r}"
            )
        if self.motor_lag and self.motor_time_constant_s <= 0.0:
            raise ValueError("QuadParams.motor_time_constant_s must be > 0 when motor_lag is true")

    @property
    def hover_rotor_speed_radps(self) -> float:
        """Rotor speed at which four rotors carry the weight: sqrt(m g / (4 K_T))."""
        return math.sqrt(self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coeff))


def rotation_body_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[tuple[float, ...], ...]:
    """R_B^G for ZYX Euler angles, rows of a 3x3 matrix (v^G = R v^B)."""
    sf, cf = math.sin(roll_rad), math.cos(roll_rad)
    st, ct = math.sin(pitch_rad), math.cos(pitch_rad)
    sp, cp = math.sin(yaw_rad), math.cos(yaw_rad)
    return (
        (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
        (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
        (-st, ct * sf, ct * cf),
    )


def control_inputs(
    params: QuadParams, rotor_speeds_radps: Sequence[float]
) -> tuple[float, float, float, float]:
    """Eq. 56 (forward): rotor speeds -> (u1 thrust N, u2 roll torque, u3 pitch torque, u4 yaw torque N m)."""
    w1, w2, w3, w4 = rotor_speeds_radps
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    kt = params.thrust_coeff
    lk = params.arm_m * kt
    return (
        kt * (s1 + s2 + s3 + s4),
        lk * (s4 - s2),
        lk * (s1 - s3),
        params.drag_torque_coeff * (s1 - s2 + s3 - s4),
    )


def derivatives(
    params: QuadParams, x: Sequence[float], rotor_speeds_radps: Sequence[float], wind: Wind
) -> list[float]:
    """dx/dt of the 12-state model for actual rotor speeds [w1..w4] rad/s (1 front, 2 right, 3 rear,
    4 left) and a constant wind (drag acts on the air-relative velocity)."""
    _, _, _, vn, ve, vd, roll, pitch, yaw, p, q, r = x
    w1, w2, w3, w4 = rotor_speeds_radps
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    kt = params.thrust_coeff
    thrust = kt * (s1 + s2 + s3 + s4)  # eq. 37
    lk = params.arm_m * kt
    tau_roll = lk * (s4 - s2)  # eq. 45
    tau_pitch = lk * (s1 - s3)
    tau_yaw = params.drag_torque_coeff * (s1 - s2 + s3 - s4)  # eq. 44
    omega_sum = w1 - w2 + w3 - w4  # eq. 47, signed by spin direction

    sf, cf = math.sin(roll), math.cos(roll)
    st, ct = math.sin(pitch), math.cos(pitch)
    sp, cp = math.sin(yaw), math.cos(yaw)
    r11, r12, r13 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    r21, r22, r23 = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    r31, r32, r33 = -st, ct * sf, ct * cf

    # Eq. 38 (see module docstring): body-frame drag on the air-relative velocity.
    an, ae, ad = vn - wind.north_mps, ve - wind.east_mps, vd - wind.down_mps
    fx = -params.drag_x * (r11 * an + r21 * ae + r31 * ad)
    fy = -params.drag_y * (r12 * an + r22 * ae + r32 * ad)
    fz = -params.drag_z * (r13 * an + r23 * ae + r33 * ad)
    inv_m = 1.0 / params.mass_kg
    # Eq. 35/49 (corrected Y row): thrust along -z_B.
    an_dot = (-r13 * thrust + r11 * fx + r12 * fy + r13 * fz) * inv_m
    ae_dot = (-r23 * thrust + r21 * fx + r22 * fy + r23 * fz) * inv_m
    ad_dot = (-r33 * thrust + r31 * fx + r32 * fy + r33 * fz) * inv_m + params.gravity_mps2

    # Eq. 39/50 with the tan(theta) term restored.
    tt = st / ct
    roll_dot = p + sf * tt * q + cf * tt * r
    pitch_dot = cf * q - sf * r
    yaw_dot = (sf * q + cf * r) / ct

    # Eq. 40/51 corrected; gyroscopic torque J_r Omega (q, -p, 0).
    jx, jy, jz = params.jx_kgm2, params.jy_kgm2, params.jz_kgm2
    h = params.gyroscopic_scale * params.rotor_inertia_kgm2 * omega_sum
    p_dot = ((jy - jz) * q * r + h * q + tau_roll) / jx
    q_dot = ((jz - jx) * p * r - h * p + tau_pitch) / jy
    r_dot = ((jx - jy) * p * q + tau_yaw) / jz

    return [vn, ve, vd, an_dot, ae_dot, ad_dot, roll_dot, pitch_dot, yaw_dot, p_dot, q_dot, r_dot]
