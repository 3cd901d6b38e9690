"""The physics step compiled (numba): quad.py (rigid body + rotors' held speeds, RK4 sub-steps) and
asv.py (hull, RK4); the reference is sitl/models under sitl/integrator.py. How kernels are chosen and
why they give the reference's numbers: autopilot/kernels.py."""

from autopilot.kernels import KERNELS, check_kernels, njit, warm

# --kernels auto (the default) compiles the quad only: its kernels repay numba's import and cache load
# (~0.45 s of CPU a process) after ~180 s of flight. The ASV's (thrusters and hull, asv.py; its loops,
# autopilot/control/asv_kernels.py) save ~15 us a step for ~0.3 s more at start-up, repaid after ~200 s,
# longer than most short runs
# (the tests) last: the ground station asks for `compiled` itself for runs of 300 s or more
# (groundstation/run/bringup.py, COMPILED_KERNELS_AFTER_S; docs/performance.md).
AUTO_COMPILED = ("quad",)
# The classes with compiled physics (this package); any other (a plug-in) runs its own Python.
COMPILED_CLASSES = ("quad", "asv")
DEFAULT_KERNELS = "auto"
SITL_KERNELS = ("auto", *KERNELS)


def check_sitl_kernels(name: str) -> str:
    """``name`` if it is a --kernels value, else a ValueError naming the flag, the value and the fix."""
    if name not in SITL_KERNELS:
        raise ValueError(f"--kernels {name!r} unknown; use {' or '.join(repr(k) for k in SITL_KERNELS)}")
    return name


def resolve_kernels(name: str, vehicle_class: str) -> str:
    """The kernels ("python" or "compiled") a vehicle of ``vehicle_class`` runs for --kernels ``name``."""
    check_sitl_kernels(name)
    if vehicle_class not in COMPILED_CLASSES:
        return "python"
    if name == "auto":
        return "compiled" if vehicle_class in AUTO_COMPILED else "python"
    return name


__all__ = ["AUTO_COMPILED", "COMPILED_CLASSES", "DEFAULT_KERNELS", "KERNELS", "SITL_KERNELS", "check_kernels",
           "check_sitl_kernels", "njit", "resolve_kernels", "warm"]
