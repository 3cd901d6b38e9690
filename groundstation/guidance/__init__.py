"""Path-following guidance laws: tracker state in, (heading_ref_rad, speed_ref_mps) out.

One interface for both vehicle classes (the report's section 5.2: only the gains differ): for the ASV the
heading reference is a yaw reference; for the quadcopter, which keeps its own yaw, it is the direction of
its horizontal velocity setpoint (speed_ref_mps along heading_ref_rad). Sign convention from
:mod:`groundstation.mission.path`: cross-track error e > 0 to starboard of the direction of travel,
headings from North toward East. Every law here steers to port (lower heading) when e > 0, so e converges.

Laws (select by name with :func:`make_guidance`):

- ``cole2018``: the report's eq. 62-63. psi_c = -(K_Pe e + K_Ie int e) / U_ref, clipped to |psi_c| <= 1,
  psi_d = psi_path + asin(psi_c). The report writes psi_d = beta + asin(psi_c) for a line along X; its arc
  figures only make sense with the term ADDED to the path heading, which is what is done here. beta (the
  vehicle's sideslip, course - heading) is subtracted when ``compensate_sideslip`` is set, so that the
  course rather than the bow follows the law (ASV only: a quadcopter's yaw is not its course). The
  integral stops growing while psi_c is saturated (conditional integration) and is clamped so that
  K_Ie |int e| / U_ref <= 1.
- ``los``: psi_d = psi_path - atan(e / Delta).
- ``ilos``: integral LOS in the form of MSS ``ILOSpsi`` (docs/reference/literature.md §1.2):
  psi_d = psi_path - atan(K_p (e + kappa y_int)), K_p = 1/Delta,
  y_int' = Delta e / (Delta^2 + (e + kappa y_int)^2).

Curvature feed-forward (``los`` and ``ilos``; optional for ``cole2018``): on an arc the vehicle's heading
lags its reference, so a pure feedback law settles off the path. The term curvature x U_ref x
``curvature_ff_time_s`` (the heading change the path makes in that time) is added to psi_d; set the time
to the inner heading loop's time constant. It is limited to +/- 45 deg.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Protocol

from groundstation.guidance.base import (
    FF_LIMIT_RAD,
    GuidanceError,
    GuidanceOutput,
    PathInput,
    VehicleKinematics,
)
from groundstation.guidance.cole2018 import Cole2018Gains, Cole2018Guidance
from groundstation.guidance.ilos import IlosGains, IlosGuidance
from groundstation.guidance.los import LosGains, LosGuidance

__all__ = [
    "FF_LIMIT_RAD",
    "GUIDANCE_LAWS",
    "Cole2018Gains",
    "Cole2018Guidance",
    "Guidance",
    "GuidanceError",
    "GuidanceOutput",
    "IlosGains",
    "IlosGuidance",
    "LosGains",
    "LosGuidance",
    "PathInput",
    "VehicleKinematics",
    "gains_from_mapping",
    "make_guidance",
]


class Guidance(Protocol):
    name: str

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput: ...

    def reset(self) -> None: ...


GUIDANCE_LAWS: dict[str, tuple[type, type]] = {
    "cole2018": (Cole2018Gains, Cole2018Guidance),
    "los": (LosGains, LosGuidance),
    "ilos": (IlosGains, IlosGuidance),
}


def gains_from_mapping(law: str, values: dict[str, Any], where: str = "guidance") -> Any:
    """Gains dataclass of ``law`` from a mapping of field values (missing fields take the defaults)."""
    if law not in GUIDANCE_LAWS:
        raise GuidanceError(f"{where}.law = {law!r}: unknown; use one of {', '.join(sorted(GUIDANCE_LAWS))}")
    cls = GUIDANCE_LAWS[law][0]
    allowed = {f.name: f for f in fields(cls)}
    for key, value in values.items():
        if key not in allowed:
            raise GuidanceError(
                f"{where}.{key}: unknown gain for law {law!r}; allowed: {', '.join(sorted(allowed))}"
            )
        want = allowed[key].type
        if want in (bool, "bool"):
            if not isinstance(value, bool):
                raise GuidanceError(f"{where}.{key} = {value!r}: expected true or false")
        elif isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise GuidanceError(f"{where}.{key} = {value!r}: expected a finite number, e.g. {key} = 1.0")
    kwargs = {k: (float(v) if not isinstance(v, bool) else v) for k, v in values.items()}
    return cls(**kwargs)


def make_guidance(law: str, gains: Any = None) -> Guidance:
    """A guidance law by name ("cole2018", "los", "ilos"); ``gains`` is its gains dataclass, a mapping of
    gain values, or None for the defaults."""
    if law not in GUIDANCE_LAWS:
        raise GuidanceError(f"guidance law {law!r}: unknown; use one of {', '.join(sorted(GUIDANCE_LAWS))}")
    gains_cls, law_cls = GUIDANCE_LAWS[law]
    if gains is None:
        gains = gains_cls()
    elif isinstance(gains, dict):
        gains = gains_from_mapping(law, gains)
    elif not isinstance(gains, gains_cls):
        raise GuidanceError(f"guidance law {law!r} takes {gains_cls.__name__}, got {type(gains).__name__}")
    return law_cls(gains)
