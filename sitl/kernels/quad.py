"""The quadcopter's physics step compiled: ``sitl.models.quad.derivatives`` under
``sitl.integrator.rk4_step``, ``n_sub`` RK4 sub-steps in one call.

Same operations, same order as the reference (see sitl/kernels/__init__.py), so keep the two in step:
a change to either is a change to both (tests/sitl/test_kernels.py compares them).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.kernels import njit
from sitl.models.quad import QuadParams


def pack_params(p: QuadParams) -> tuple[float, ...]:
    """The parameters the derivative reads, as the flat tuple the kernel takes."""
    return (p.thrust_coeff, p.arm_m, p.drag_torque_coeff, p.drag_x, p.drag_y, p.drag_z, p.mass_kg,
            p.gravity_mps2, p.jx_kgm2, p.jy_kgm2, p.jz_kgm2, p.gyroscopic_scale, p.rotor_inertia_kgm2)


def _derivatives(prm, x, w, wind, out):
    kt, arm, kd, kdx, kdy, kdz, mass, g, jx, jy, jz, gscale, jr = prm
    vn, ve, vd = x[3], x[4], x[5]
    roll, pitch, yaw = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    w1, w2, w3, w4 = w
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    thrust = kt * (s1 + s2 + s3 + s4)  # eq. 37
    lk = arm * kt
    tau_roll = lk * (s4 - s2)  # eq. 45
    tau_pitch = lk * (s1 - s3)
    tau_yaw = kd * (s1 - s2 + s3 - s4)  # eq. 44
    omega_sum = w1 - w2 + w3 - w4  # eq. 47

    sf, cf = math.sin(roll), math.cos(roll)
    st, ct = math.sin(pitch), math.cos(pitch)
    sp, cp = math.sin(yaw), math.cos(yaw)
    r11, r12, r13 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    r21, r22, r23 = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    r31, r32, r33 = -st, ct * sf, ct * cf

    an, ae, ad = vn - wind[0], ve - wind[1], vd - wind[2]  # eq. 38, air-relative
    fx = -kdx * (r11 * an + r21 * ae + r31 * ad)
    fy = -kdy * (r12 * an + r22 * ae + r32 * ad)
    fz = -kdz * (r13 * an + r23 * ae + r33 * ad)
    inv_m = 1.0 / mass
    out[0] = vn
    out[1] = ve
    out[2] = vd
    out[3] = (-r13 * thrust + r11 * fx + r12 * fy + r13 * fz) * inv_m  # eq. 35/49
    out[4] = (-r23 * thrust + r21 * fx + r22 * fy + r23 * fz) * inv_m
    out[5] = (-r33 * thrust + r31 * fx + r32 * fy + r33 * fz) * inv_m + g

    tt = st / ct  # eq. 39/50
    out[6] = p + sf * tt * q + cf * tt * r
    out[7] = cf * q - sf * r
    out[8] = (sf * q + cf * r) / ct

    h = gscale * jr * omega_sum  # eq. 40/51, gyroscopic J_r Omega (q, -p, 0)
    out[9] = ((jy - jz) * q * r + h * q + tau_roll) / jx
    out[10] = ((jz - jx) * p * r - h * p + tau_pitch) / jy
    out[11] = ((jx - jy) * p * q + tau_yaw) / jz


_derivatives_c = njit(_derivatives)


def _rk4_steps(prm, x0, w, wind, n_sub, h):
    n = 12
    x = np.empty(n)
    for i in range(n):
        x[i] = x0[i]
    xt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    hh = 0.5 * h
    s = h / 6.0
    for _ in range(n_sub):
        _derivatives_c(prm, x, w, wind, k1)
        for i in range(n):
            xt[i] = x[i] + hh * k1[i]
        _derivatives_c(prm, xt, w, wind, k2)
        for i in range(n):
            xt[i] = x[i] + hh * k2[i]
        _derivatives_c(prm, xt, w, wind, k3)
        for i in range(n):
            xt[i] = x[i] + h * k3[i]
        _derivatives_c(prm, xt, w, wind, k4)
        for i in range(n):
            x[i] = x[i] + s * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    # A tuple boxes to Python floats faster than an array does.
    return (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11])


rk4_steps = njit(_rk4_steps)
"""``rk4_steps(params, x, speeds, wind, n_sub, h_s)`` -> the state after ``n_sub`` RK4 steps of ``h_s``
(a 12-tuple of floats). params from ``pack_params``,
x a 12-tuple, speeds the 4 held rotor speeds [rad/s], wind (north, east, down) [m/s]."""
