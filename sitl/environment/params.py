"""The environment's SIM_* parameters (docs/environment.md, "Parameters") and the settings read from them.

ArduPilot's names, units and defaults where ArduPilot SITL has the parameter (libraries/SITL/SITL.cpp):
SIM_WIND_* (wind), SIM_WAVE_* (waves), SIM_TIDE_* (the mean water current). Ours, with no ArduPilot
counterpart: SIM_CURR_VAR / SIM_CURR_TC (the current's slow variation), SIM_WAVE_SS (the sea state of
an irregular sea, SIM_WAVE_ENABLE = 3), SIM_WAVE_DRIFT (the waves' mean drift), SIM_GUST_* (random
discrete gusts) and SIM_ENV_SEED (the disturbances' seed). Directions are the direction the wind,
the waves and the tide come FROM, in degrees true, as ArduPilot has them.
Every default leaves the vehicle in today's constant environment (the ``ideal`` preset).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

from autopilot.parameters import DEG, ParamSpec


class WindProfile(IntEnum):
    """SIM_WIND_T: how the mean wind varies with height below SIM_WIND_T_ALT (ArduPilot's values)."""

    SQUARE_LAW = 0  # speed * sqrt(h / SIM_WIND_T_ALT) below SIM_WIND_T_ALT (ArduPilot's default)
    NONE = 1  # the same speed at every height
    LINEAR = 2  # speed + (h - SIM_WIND_T_ALT) * SIM_WIND_T_COEF, never below 0


class WaveMode(IntEnum):
    """SIM_WAVE_ENABLE. ArduPilot's 1 and 2 move its boat in roll/pitch (and heave); our 3-DOF hull has
    neither, so both give the horizontal first-order motion of ArduPilot's one regular wave; 3 is ours."""

    OFF = 0
    REGULAR = 1  # one wave: SIM_WAVE_AMP, SIM_WAVE_LENGTH, SIM_WAVE_SPEED, from SIM_WAVE_DIR
    REGULAR_HEAVE = 2  # as 1 (no heave state in the 3-DOF hull)
    IRREGULAR = 3  # a Pierson-Moskowitz sea of sea state SIM_WAVE_SS, from SIM_WAVE_DIR


# WMO sea-state code -> significant wave height [m]: the middle of the code's band (WMO code table
# 3700: 0 calm-glassy 0; 1 rippled 0-0.1; 2 smooth 0.1-0.5; 3 slight 0.5-1.25; 4 moderate 1.25-2.5;
# 5 rough 2.5-4; 6 very rough 4-6).
SEA_STATE_HS_M = (0.0, 0.05, 0.3, 0.875, 1.875, 3.25, 5.0)

MAX_SPEED_MPS = 100.0  # as the SITL's --current / --wind bound: beyond it a value is a typo


def _spec(name: str, default: float, lo: float, hi: float, unit: str, text: str, *, integer: bool = False,
          scale: float = 1.0) -> ParamSpec:
    return ParamSpec(name, default, lo, hi, integer=integer, unit=unit, scale=scale, description=text)


ENVIRONMENT_SPECS: tuple[ParamSpec, ...] = (
    _spec("SIM_WIND_SPD", 0.0, 0.0, MAX_SPEED_MPS, "m/s", "mean wind speed at SIM_WIND_T_ALT"),
    _spec("SIM_WIND_DIR", 180.0, -360.0, 360.0, "deg", "direction the wind comes from (true)", scale=DEG),
    _spec("SIM_WIND_TURB", 0.0, 0.0, 20.0, "m/s",
          "turbulence intensity sigma_w (Dryden, MIL-F-8785C low altitude: 0.1 W20); 0 = none"),
    _spec("SIM_WIND_TC", 5.0, 0.0, 600.0, "s", "time constant of the mean wind following SPD/DIR changes"),
    _spec("SIM_WIND_DIR_Z", 0.0, -90.0, 90.0, "deg", "vertical direction: 0 horizontal, 90 pure updraft",
          scale=DEG),
    _spec("SIM_WIND_T", float(WindProfile.SQUARE_LAW), 0, 2, "",
          "wind profile: 0 square law, 1 none, 2 linear", integer=True),
    _spec("SIM_WIND_T_ALT", 60.0, 0.1, 1000.0, "m", "height at which the wind reaches SIM_WIND_SPD"),
    _spec("SIM_WIND_T_COEF", 0.01, -10.0, 10.0, "1/s", "linear profile: speed change per metre of height"),
    _spec("SIM_TIDE_SPEED", 0.0, 0.0, MAX_SPEED_MPS, "m/s", "mean water current (ArduPilot's tide) speed"),
    _spec("SIM_TIDE_DIR", 0.0, -360.0, 360.0, "deg", "direction the current comes from (true)", scale=DEG),
    _spec("SIM_CURR_VAR", 0.0, 0.0, 10.0, "m/s", "ours: std of the current's slow variation, per axis"),
    _spec("SIM_CURR_TC", 300.0, 1.0, 86400.0, "s", "ours: correlation time of the current's variation"),
    _spec("SIM_WAVE_ENABLE", float(WaveMode.OFF), 0, 3, "",
          "0 off, 1/2 one regular wave, 3 irregular sea (ours) of sea state SIM_WAVE_SS", integer=True),
    _spec("SIM_WAVE_LENGTH", 10.0, 0.1, 1000.0, "m", "regular wave: wave length"),
    _spec("SIM_WAVE_AMP", 0.5, 0.0, 20.0, "m", "regular wave: amplitude"),
    _spec("SIM_WAVE_DIR", 0.0, -360.0, 360.0, "deg", "direction the waves come from (true)", scale=DEG),
    _spec("SIM_WAVE_SPEED", 0.5, 0.0, 100.0, "m/s", "regular wave: phase speed"),
    _spec("SIM_WAVE_SS", 0, 0, len(SEA_STATE_HS_M) - 1, "", "ours: WMO sea state of the irregular sea",
          integer=True),
    _spec("SIM_ENV_SEED", 0, 0, 2**31 - 1, "", "ours: seed of the turbulence, current and wave phases",
          integer=True),
    _spec("SIM_WAVE_DRIFT", 0, 0, 1, "",
          "ours: 1 adds the half of the waves' Stokes drift the horizontal hull model leaves out",
          integer=True),
    _spec("SIM_GUST_SPD", 0.0, 0.0, MAX_SPEED_MPS, "m/s",
          "ours: peak of the random MIL-F-8785C 1-cosine gusts along the mean wind; 0 = none"),
    _spec("SIM_GUST_LEN", 30.0, 0.5, 1000.0, "m", "ours: gust build-up length d_m (a gust is 2 d_m long)"),
    _spec("SIM_GUST_RATE", 1.0, 0.0, 600.0, "1/min", "ours: mean gust arrivals per minute (Poisson)"),
)

ENVIRONMENT_PARAM_NAMES = frozenset(s.name for s in ENVIRONMENT_SPECS)


@dataclass(frozen=True, slots=True)
class EnvironmentSettings:
    """The SIM_* parameters in SI units (angles in radians, "from" directions as ArduPilot's)."""

    wind_speed_mps: float = 0.0
    wind_from_rad: float = math.pi
    wind_turbulence_mps: float = 0.0
    wind_tc_s: float = 5.0
    wind_dir_z_rad: float = 0.0
    wind_profile: WindProfile = WindProfile.SQUARE_LAW
    wind_profile_alt_m: float = 60.0
    wind_profile_coef: float = 0.01
    tide_speed_mps: float = 0.0
    tide_from_rad: float = 0.0
    current_var_mps: float = 0.0
    current_tc_s: float = 300.0
    wave_mode: WaveMode = WaveMode.OFF
    wave_length_m: float = 10.0
    wave_amp_m: float = 0.5
    wave_from_rad: float = 0.0
    wave_speed_mps: float = 0.5
    sea_state: int = 0
    seed: int = 0
    wave_drift: bool = False
    gust_speed_mps: float = 0.0
    gust_length_m: float = 30.0
    gust_rate_per_min: float = 1.0

    @classmethod
    def from_params(cls, get: Callable[[str], float]) -> EnvironmentSettings:
        """From a parameter table's ``get`` (SI values)."""
        return cls(
            wind_speed_mps=get("SIM_WIND_SPD"),
            wind_from_rad=get("SIM_WIND_DIR"),
            wind_turbulence_mps=get("SIM_WIND_TURB"),
            wind_tc_s=get("SIM_WIND_TC"),
            wind_dir_z_rad=get("SIM_WIND_DIR_Z"),
            wind_profile=WindProfile(int(get("SIM_WIND_T"))),
            wind_profile_alt_m=get("SIM_WIND_T_ALT"),
            wind_profile_coef=get("SIM_WIND_T_COEF"),
            tide_speed_mps=get("SIM_TIDE_SPEED"),
            tide_from_rad=get("SIM_TIDE_DIR"),
            current_var_mps=get("SIM_CURR_VAR"),
            current_tc_s=get("SIM_CURR_TC"),
            wave_mode=WaveMode(int(get("SIM_WAVE_ENABLE"))),
            wave_length_m=get("SIM_WAVE_LENGTH"),
            wave_amp_m=get("SIM_WAVE_AMP"),
            wave_from_rad=get("SIM_WAVE_DIR"),
            wave_speed_mps=get("SIM_WAVE_SPEED"),
            sea_state=int(get("SIM_WAVE_SS")),
            seed=int(get("SIM_ENV_SEED")),
            wave_drift=bool(int(get("SIM_WAVE_DRIFT"))),
            gust_speed_mps=get("SIM_GUST_SPD"),
            gust_length_m=get("SIM_GUST_LEN"),
            gust_rate_per_min=get("SIM_GUST_RATE"),
        )

    @property
    def wind_active(self) -> bool:
        return self.wind_speed_mps > 0.0 or self.wind_turbulence_mps > 0.0 or self.gusts_active

    @property
    def gusts_active(self) -> bool:
        return self.gust_speed_mps > 0.0 and self.gust_rate_per_min > 0.0

    @property
    def current_active(self) -> bool:
        return self.tide_speed_mps > 0.0 or self.current_var_mps > 0.0

    @property
    def waves_active(self) -> bool:
        if self.wave_mode == WaveMode.IRREGULAR:
            return SEA_STATE_HS_M[self.sea_state] > 0.0
        return self.wave_mode != WaveMode.OFF and self.wave_amp_m > 0.0

    @property
    def active(self) -> bool:
        """Anything at all beyond the constant --current / --wind (else the vehicle is left alone)."""
        return self.wind_active or self.current_active or self.waves_active

    @property
    def significant_wave_height_m(self) -> float:
        return SEA_STATE_HS_M[self.sea_state]
