"""Speed-loop step responses of each vehicle class, as the ground station's coordination sees them: the
speed over ground after a step of the velocity setpoint's magnitude (SET_POSITION_TARGET velocity + yaw,
as the agent sends it), through the real firmware and physics in-process (the same code the SITL runs),
at 10 Hz guidance. Prints the 10/63/90 % times, a first-order + dead-time fit and the step response's
area (the lag the speed profile anticipates); the figures behind ``speed_time_constant_s`` and
``speed_dead_time_s`` in groundstation/profiles.py (docs/coordination.md).

    .venv/bin/python -m bench.speed_step
"""

from __future__ import annotations

import math

from autopilot.geodetic import Home
from groundstation.profiles import vehicle_profile
from sitl.rig import Rig

PHYSICS_DT_S = 0.01
FRAME_S = 0.1
STEPS = ((0.25, 0.35), (0.35, 0.25), (0.5, 0.6), (0.25, 0.5), (0.5, 0.09), (0.09, 0.5))


def step_response(vclass: str, params: str, u0: float, u1: float, altitude_m: float = 10.0) -> list[float]:
    """Speed over ground [m/s] each frame after the setpoint steps from ``u0`` to ``u1`` (north)."""
    rig = Rig(vclass, params, home=Home(38.6936, -9.2232, 0.0), physics_dt_s=PHYSICS_DT_S, frame_s=FRAME_S,
              yaw_rad=0.0)
    flight = vehicle_profile(vclass).flight
    rig.bring_up(altitude_m if flight is not None else None, tolerance_m=0.3)
    frame = rig.frame

    def setpoint(u: float) -> None:
        rig.velocity(u, 0.0)

    for k in range(300):  # up to u0 gently, then 20 s there
        setpoint(min(u0, 0.02 * k))
        frame()
    for _ in range(200):
        setpoint(u0)
        frame()
    out = []
    for _ in range(300):
        setpoint(u1)
        frame()
        out.append(math.hypot(rig.nav.vn_mps, rig.nav.ve_mps))
    return out


def fit(out: list[float], u0: float, u1: float) -> dict[str, float]:
    """10/63/90 % times, first order + dead time (tau from 10-90 %, dead = t63 - tau), step-response area."""
    d = u1 - u0

    def cross(fraction: float) -> float:
        return next((k + 1) * FRAME_S for k, v in enumerate(out) if (v - u0) / d >= fraction)

    t10, t63, t90 = cross(0.1), cross(0.632), cross(0.9)
    tau = (t90 - t10) / math.log(9.0)
    # The first sample is one frame after the step: the area counts that frame as all lag.
    area = FRAME_S + sum((1.0 - (v - u0) / d) * FRAME_S for v in out)
    return {"t10": t10, "t63": t63, "t90": t90, "tau": tau, "dead": t63 - tau, "area": area}


def main() -> int:
    print(f"{'class':>5} {'params':>16} {'step m/s':>12} {'t10':>5} {'t63':>5} {'t90':>5} {'tau':>5} "
          f"{'dead':>5} {'area':>5}")
    for vclass in ("asv", "quad"):
        profile = vehicle_profile(vclass)
        for params in ((profile.params, "medusa-cole2018") if vclass == "asv" else (profile.params,)):
            for u0, u1 in STEPS:
                f = fit(step_response(vclass, params, u0, u1), u0, u1)
                print(f"{vclass:>5} {params:>16} {u0:5.2f}->{u1:4.2f} {f['t10']:5.2f} {f['t63']:5.2f} "
                      f"{f['t90']:5.2f} {f['tau']:5.2f} {f['dead']:5.2f} {f['area']:5.2f}")
        print(f"      profile: speed_time_constant_s {profile.speed_time_constant_s}, speed_dead_time_s "
              f"{profile.speed_dead_time_s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
