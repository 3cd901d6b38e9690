"""A quadcopter in GUIDED tracks any bounded velocity command without diverging: generated sequences of
rotating and reversing velocity targets (with a fixed yaw, and with the yaw following the command, as an
offboard client may send it) through the real copter firmware and the SITL physics, in process.

The case that found it (issue 10, generated mission seed 203): a path loop with one frame of delay made
the ground station's velocity reference rotate with a 2-3 s period at under 1 m/s, and on the report's
airframe (J_r = 0.044 kg m^2, nearly the airframe's Jx) the gyroscopic coupling turned that into an
8 m/s divergence. The default airframe (sitl/params/quad.toml) has a rotor-sized J_r; the report's set is
kept, and this test also pins down how it behaves, so docs/quad-step-response.md stays true.
"""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from autopilot import paramfile
from autopilot.geodetic import Home
from sitl import PARAMS_DIR
from sitl.models.quad import QuadParams
from sitl.rig import Rig

PHYSICS_DT_S = 0.01
FRAME_S = 0.1  # the ground station's 10 Hz guidance period
# Bound on the overshoot over the largest commanded speed [m/s]. The firmware slews targets at WPNAV_ACCEL
# and the velocity loop (report Table 4) overshoots a slewed reference: measured over the 24 cases below,
# worst 0.14 m/s with a fixed yaw and 0.49 m/s with the yaw reversing by 180 deg every half period (the
# loop runs in the yaw frame, so a yaw flip hands its integrators to the other axis while it turns).
# 0.6 m/s fails any divergence (the report's airframe reaches 8 m/s on a 0.7 m/s command).
OVERSHOOT_BOUND_MPS = 0.6


def _fly(params: str | None, command, seconds: float, yaw_follows: bool) -> float:
    rig = Rig("quad", params, home=Home(38.69, -9.22, 0.0), physics_dt_s=PHYSICS_DT_S, frame_s=FRAME_S)
    rig.bring_up(altitude_m=8.0)
    top = 0.0
    for k in range(round(seconds / FRAME_S)):
        vn, ve = command(k * FRAME_S)
        rig.velocity(vn, ve, yaw_rad=math.atan2(ve, vn) if yaw_follows and math.hypot(vn, ve) > 0.05 else 0.0)
        rig.frame()
        top = max(top, math.hypot(rig.nav.vn_mps, rig.nav.ve_mps))
    return top


def _case(seed: int):
    """A velocity command (t -> vn, ve) of one of three kinds, and its largest speed."""
    rng = random.Random(seed)
    amp = rng.uniform(0.3, 1.5)
    period = rng.uniform(1.0, 6.0)
    kind = ("rotating", "reversing", "path_chatter")[seed % 3]
    heading = rng.uniform(-math.pi, math.pi)
    if kind == "rotating":
        return kind, (lambda t: (amp * math.cos(2 * math.pi * t / period),
                                 amp * math.sin(2 * math.pi * t / period))), amp
    if kind == "reversing":
        return kind, (lambda t: (amp * math.cos(heading) * (1 if (t // (period / 2)) % 2 == 0 else -1),
                                 amp * math.sin(heading) * (1 if (t // (period / 2)) % 2 == 0 else -1))), amp

    # A path loop in relay: the heading reference flips between +-swing of the path every half period.
    swing = rng.uniform(0.6, math.pi / 2)

    def chatter(t: float) -> tuple[float, float]:
        side = 1 if (t // (period / 2)) % 2 == 0 else -1
        return amp * math.cos(heading + side * swing), amp * math.sin(heading + side * swing)

    return kind, chatter, amp


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("yaw_follows", [False, True], ids=["fixed_yaw", "yaw_follows"])
def test_the_default_airframe_tracks_any_bounded_velocity_command(seed: int, yaw_follows: bool) -> None:
    kind, command, amp = _case(seed)
    top = _fly(None, command, 30.0, yaw_follows)
    where = f"{kind} command of {amp:.2f} m/s: the quadcopter reached {top:.2f} m/s"
    assert top <= amp + OVERSHOOT_BOUND_MPS, where


def test_the_reports_airframe_diverges_on_a_rotating_command() -> None:
    """The report's J_r, on the sequence of seed 203: recorded so docs/quad-step-response.md is checked."""
    def rotating(t: float) -> tuple[float, float]:
        return 0.7 * math.cos(math.pi * t), 0.7 * math.sin(math.pi * t)

    top = _fly("quad-cole2018", rotating, 30.0, False)
    assert top > 3.0  # measured 8.0 m/s; the default airframe 0.52 m/s on the same command


def test_a_parameter_set_extends_another(tmp_path) -> None:
    """`extends` (autopilot/paramfile.py): the default airframe is the report's with one value changed."""
    report = paramfile.load(QuadParams, PARAMS_DIR, "quad-cole2018")
    default = paramfile.load(QuadParams, PARAMS_DIR, "quad")
    assert default.rotor_inertia_kgm2 == 6e-5 and report.rotor_inertia_kgm2 == 0.044
    assert dataclasses.replace(default, rotor_inertia_kgm2=0.044) == report
    (tmp_path / "a.toml").write_text('extends = "b"\nx = 1\n')
    (tmp_path / "b.toml").write_text('extends = "a"\n')
    with pytest.raises(paramfile.ParamError, match=r"a.toml.extends: 'b'.*cycle|b.toml.extends: 'a'.*cycle"):
        paramfile.load_file(QuadParams, tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text('extends = "nowhere"\n')
    with pytest.raises(paramfile.ParamError, match="c.toml.extends: parameter set 'nowhere' not found"):
        paramfile.load_file(QuadParams, tmp_path / "c.toml")

