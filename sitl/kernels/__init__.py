"""The physics step compiled (numba): quad.py (rigid body + rotors' held speeds, RK4 sub-steps) and
asv.py (hull, RK4); the reference is sitl/models under sitl/integrator.py. How kernels are chosen and
why they give the reference's numbers: autopilot/kernels.py."""

from autopilot.kernels import KERNELS, check_kernels, njit, warm

DEFAULT_KERNELS = "compiled"

__all__ = ["DEFAULT_KERNELS", "KERNELS", "check_kernels", "njit", "warm"]
