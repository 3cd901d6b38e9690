"""Fixed-step integrators, kept outside the vehicle models.

RK4 is the default: the vehicles' fastest closed-loop poles (quad rate loop, ~30-60 rad/s;
thruster pole 7.2 rad/s) sit well inside its stability region at h = 0.01 s, it is fourth-order
accurate so a 60 s trajectory changes by far less than a centimetre when the step is halved, and it
costs four derivative evaluations per step with no allocation beyond small lists (scipy's
``solve_ivp`` costs ~250 us of call overhead per step on a 12-state system; see
docs/reference/literature.md §2). Inputs are held constant over the step
(zero-order hold), as a digital autopilot's outputs are.

States are plain sequences of floats: scalar ``math`` on lists is several times faster than
NumPy on 3- to 13-element vectors.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

Derivative = Callable[[Sequence[float]], Sequence[float]]


def rk4_step(f: Derivative, x: Sequence[float], h_s: float) -> list[float]:
    """One classical Runge-Kutta step of ``dx/dt = f(x)`` over ``h_s`` seconds."""
    k1 = f(x)
    # 0.5 h hoisted (same floats: 0.5 * h * k is (0.5 * h) * k); no strict check in the hot loop,
    # the derivative always returns len(x) values. Together ~20 % of the step's list work.
    hh = 0.5 * h_s
    k2 = f([xi + hh * ki for xi, ki in zip(x, k1, strict=False)])
    k3 = f([xi + hh * ki for xi, ki in zip(x, k2, strict=False)])
    k4 = f([xi + h_s * ki for xi, ki in zip(x, k3, strict=False)])
    s = h_s / 6.0
    return [
        xi + s * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=False)
    ]


def euler_step(f: Derivative, x: Sequence[float], h_s: float) -> list[float]:
    """Forward Euler, as the report's Matlab code used; kept for comparison tests only."""
    return [xi + h_s * ki for xi, ki in zip(x, f(x), strict=True)]
