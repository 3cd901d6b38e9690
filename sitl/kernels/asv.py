"""The ASV hull's physics step compiled: ``sitl.models.asv.derivatives`` under
``sitl.integrator.rk4_step``. The thruster chains stay in Python (a few operations each).

Same operations, same order as the reference (see sitl/kernels/__init__.py), so keep the two in step:
a change to either is a change to both (tests/sitl/test_kernels.py compares them).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.kernels import njit
from sitl.models.asv import AsvParams


def pack_params(p: AsvParams) -> tuple[float, ...]:
    """The parameters the derivative reads, as the flat tuple the kernel takes."""
    return (p.mass_kg, p.x_udot_kg, p.y_vdot_kg, p.iz_kgm2, p.n_rdot_kgm2, p.x_u_kgps, p.x_uu_kgpm,
            p.y_v_kgps, p.y_vv_kgpm, p.n_r_kgm2ps, p.n_rr_kgm2)


def _derivatives(prm, x, tau_x_n, tau_psi_nm, cur_n, cur_e, out):
    m, x_udot, y_vdot, iz, n_rdot, x_u, x_uu, y_v, y_vv, n_r, n_rr = prm
    yaw, u, v, r = x[2], x[3], x[4], x[5]
    m_u = m - x_udot
    m_v = m - y_vdot
    m_r = iz - n_rdot
    d_u = -x_u - x_uu * abs(u)
    d_v = -y_v - y_vv * abs(v)
    d_r = -n_r - n_rr * abs(r)
    c = math.cos(yaw)
    s = math.sin(yaw)
    out[0] = c * u - s * v + cur_n  # eq. 18 plus current
    out[1] = s * u + c * v + cur_e
    out[2] = r
    out[3] = (tau_x_n + m_v * v * r - d_u * u) / m_u  # eq. 20
    out[4] = (-m_u * u * r - d_v * v) / m_v
    out[5] = (tau_psi_nm + (m_u - m_v) * u * v - d_r * r) / m_r


_derivatives_c = njit(_derivatives)


def _rk4_step(prm, x0, tau_x_n, tau_psi_nm, cur_n, cur_e, h):
    n = 6
    x = np.empty(n)
    for i in range(n):
        x[i] = x0[i]
    xt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    hh = 0.5 * h
    _derivatives_c(prm, x, tau_x_n, tau_psi_nm, cur_n, cur_e, k1)
    for i in range(n):
        xt[i] = x[i] + hh * k1[i]
    _derivatives_c(prm, xt, tau_x_n, tau_psi_nm, cur_n, cur_e, k2)
    for i in range(n):
        xt[i] = x[i] + hh * k2[i]
    _derivatives_c(prm, xt, tau_x_n, tau_psi_nm, cur_n, cur_e, k3)
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    _derivatives_c(prm, xt, tau_x_n, tau_psi_nm, cur_n, cur_e, k4)
    s = h / 6.0
    for i in range(n):
        x[i] = x[i] + s * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return (x[0], x[1], x[2], x[3], x[4], x[5])  # a tuple boxes to Python floats faster than an array


rk4_step = njit(_rk4_step)
"""``rk4_step(params, x, tau_x_n, tau_psi_nm, current_n, current_e, h_s)`` -> the hull state after one
RK4 step (a 6-tuple of floats). params from ``pack_params``, x a 6-tuple."""
