"""Compiled kernels (numba) for the hot loops, beside the pure-Python reference they reproduce.

A SITL chooses with ``--kernels python|compiled`` (sitl/kernels/ for the physics,
autopilot/control/quad_kernels.py for the quadcopter's inner loops). A kernel is the reference's
operations in the reference's order on IEEE doubles, without fast-math (no reassociation, no fused
multiply-add), calling the same C library's sin/cos and reproducing Python's ``min``/``max`` and ``%``,
so on one machine it gives the reference's numbers bit for bit (tests/sitl/test_kernels.py checks it
over 60 s of flight). numba is imported only when ``compiled`` is asked for (~0.4 s of CPU), and the
machine code is cached on disk (``cache=True``: __pycache__ beside the module, or numba's user cache
where that is read-only), so only the first process on a fresh checkout compiles (~2 s of CPU).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import Any

KERNELS = ("python", "compiled")


def check_kernels(name: str) -> str:
    """``name`` if it is a known kernel set, else a ValueError naming the flag, the value and the fix."""
    if name not in KERNELS:
        raise ValueError(f"--kernels {name!r} unknown; use {' or '.join(repr(k) for k in KERNELS)}")
    return name


def njit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """numba's ``njit`` as the kernels use it: cached on disk, IEEE semantics (no fastmath), and
    Python's error model (a division by zero raises, as in the reference)."""
    import numba

    return numba.njit(cache=True, fastmath=False, error_model="python")(fn)


def warm(kernel: Callable[..., Any], *args: Any) -> None:
    """Call ``kernel`` once (compiling it, or loading it from the on-disk cache), one process of this
    user at a time: SITLs started together on a fresh checkout then compile once and load the others
    from the cache, instead of each compiling the same code at once (4 x ~2 s of CPU on 2 cores ran past
    the launcher's 20 s ready bound on a loaded machine)."""
    try:
        import fcntl
    except ImportError:  # not a POSIX system: no lock, each compiles
        kernel(*args)
        return
    path = os.path.join(tempfile.gettempdir(), f"coopsim-kernels-{os.getuid()}.lock")
    with open(path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            kernel(*args)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` exactly (the first unless the second is larger: -0.0 and NaN as Python)."""
    return b if b > a else a


def py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` exactly."""
    return b if b < a else a
