"""Angles in the NED plane (headings from North toward East, radians).

A leaf module, apart from ``mission.path``: the path geometry, the guidance laws and the agent all wrap
headings, and the guidance package must not import the mission package (whose reader imports guidance).
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi
