"""GNSS grades as data (``grades.toml``): named parameter sets for the receiver and its EKF tuning."""

from __future__ import annotations

import tomllib
from pathlib import Path

GRADES_FILE = Path(__file__).with_name("grades.toml")


def gnss_grades() -> dict[str, dict[str, float]]:
    with GRADES_FILE.open("rb") as f:
        data = tomllib.load(f)
    return {name: {k: float(v) for k, v in values.items()} for name, values in data.items()}


def gnss_grade(name: str) -> dict[str, float]:
    """The parameter values of grade ``name``; a ValueError naming the known grades otherwise."""
    grades = gnss_grades()
    if name not in grades:
        known = " or ".join(repr(g) for g in grades)
        raise ValueError(f"GNSS grade {name!r} unknown; use {known} ({GRADES_FILE.name})")
    return grades[name]
