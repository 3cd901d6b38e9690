"""Constant environmental disturbances (the SITL's ``--current`` and ``--wind``): ocean current for the
ASV, wind for the quadcopter; the environment that holds them both."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Current:
    """Constant ocean current in the NED frame [m/s] (enters the ASV's eq. 20 as v_c)."""

    north_mps: float = 0.0
    east_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class Wind:
    """Constant wind in the NED frame [m/s]; drag acts on the air-relative velocity."""

    north_mps: float = 0.0
    east_mps: float = 0.0
    down_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class Environment:
    """Everything around the vehicles; each vehicle class's profile says which part it feels."""

    current: Current = Current()
    wind: Wind = Wind()
