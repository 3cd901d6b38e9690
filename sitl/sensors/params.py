"""The simulated sensors' parameters: ArduPilot SITL's SIM_ names, units and defaults where it has
them, ours beside them where it has not (docs/sensors.md lists which are which and how our models
differ). The runner adds ``SENSOR_SPECS`` to the firmware's parameter table, so PARAM_SET changes a
sensor live; ``*.from_table`` reads one sensor's typed parameters back in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.parameters import DEG, INT8, INT16, INT32, ParameterTable, ParamSpec

M_PER_DEG_LAT = 111_319.49  # SIM_GPS1_GLTCH_X/Y are degrees of latitude/longitude (ArduPilot); metres here
p = ParamSpec

# The defaults are the "standard" grade of grades.toml (a single-frequency receiver).
GNSS_SPECS = [
    p("SIM_GPS1_ENABLE", 1, 0, 1, ptype=INT8, description="GNSS receiver on (0: no fix, an outage)"),
    p("SIM_GPS1_LAG_MS", 100, 0, 1000, ptype=INT16, unit="ms", description="solution latency"),
    p("SIM_GPS1_HZ", 10, 1, 50, ptype=INT8, unit="Hz",
      description="solution rate (ArduPilot's default is 5; 10 as the report's MEDUSA)"),
    p("SIM_GPS1_NUMSATS", 10, 0, 40, ptype=INT8, description="satellites in view (below 4: no fix)"),
    p("SIM_GPS1_LCKTIME", 0.0, 0.0, 600.0, unit="s", description="time from boot to the first fix"),
    p("SIM_GPS1_NOISE", 0.3, 0.0, 100.0, unit="m",
      description="horizontal white noise, 1 sigma per axis (ArduPilot: a slow altitude sine)"),
    p("SIM_GPS1_NOISE_V", 0.6, 0.0, 100.0, unit="m", description="vertical white noise, 1 sigma"),
    p("SIM_GPS1_BIAS", 2.1, 0.0, 100.0, unit="m",
      description="horizontal bias (first-order Gauss-Markov), stationary 1 sigma per axis"),
    p("SIM_GPS1_BIAS_V", 3.4, 0.0, 100.0, unit="m", description="vertical bias, stationary 1 sigma"),
    p("SIM_GPS1_BTAU", 300.0, 1.0, 100_000.0, unit="s", description="bias correlation time"),
    p("SIM_GPS1_BCOM", 0.0, 0.0, 1.0,
      description="share of the bias variance common to every receiver of the run (0 = independent)"),
    p("SIM_GPS1_VERR_X", 0.05, 0.0, 10.0, unit="m/s", description="north velocity noise, 1 sigma"),
    p("SIM_GPS1_VERR_Y", 0.05, 0.0, 10.0, unit="m/s", description="east velocity noise, 1 sigma"),
    p("SIM_GPS1_VERR_Z", 0.1, 0.0, 10.0, unit="m/s", description="down velocity noise, 1 sigma"),
    p("SIM_GPS1_ACC", 2.5, 0.0, 100.0, unit="m", description="reported horizontal accuracy (h_acc)"),
    p("SIM_GPS1_GLTCH_X", 0.0, -1.0, 1.0, unit="deg", description="glitch: latitude offset"),
    p("SIM_GPS1_GLTCH_Y", 0.0, -1.0, 1.0, unit="deg", description="glitch: longitude offset"),
    p("SIM_GPS1_GLTCH_Z", 0.0, -1000.0, 1000.0, unit="m", description="glitch: altitude offset"),
    p("SIM_GPS1_FIXTYPE", 3, 3, 6, ptype=INT8,
      description="fix type while locked: 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed"),
]
IMU_SPECS = [
    p("SIM_ACC1_RND", 0.1, 0.0, 10.0, unit="m/s/s", description="accelerometer white noise, 1 sigma"),
    p("SIM_ACC1_BIAS_X", 0.0, -5.0, 5.0, unit="m/s/s", description="accelerometer bias x (initial)"),
    p("SIM_ACC1_BIAS_Y", 0.0, -5.0, 5.0, unit="m/s/s", description="accelerometer bias y (initial)"),
    p("SIM_ACC1_BIAS_Z", 0.0, -5.0, 5.0, unit="m/s/s", description="accelerometer bias z (initial)"),
    p("SIM_ACC1_BRW", 0.001, 0.0, 1.0, unit="m/s/s/rt(s)", description="accelerometer bias random walk"),
    p("SIM_GYR1_RND", 0.1, 0.0, 10.0, unit="deg/s", scale=DEG,
      description="gyro white noise, 1 sigma a sample"),
    p("SIM_GYR1_BIAS_X", 0.0, -1.0, 1.0, unit="rad/s", description="gyro bias x (initial)"),
    p("SIM_GYR1_BIAS_Y", 0.0, -1.0, 1.0, unit="rad/s", description="gyro bias y (initial)"),
    p("SIM_GYR1_BIAS_Z", 0.0, -1.0, 1.0, unit="rad/s", description="gyro bias z (initial)"),
    p("SIM_GYR1_BRW", 2e-5, 0.0, 0.01, unit="rad/s/rt(s)", description="gyro bias random walk"),
]
MAG_SPECS = [
    p("SIM_MAG_RND", 5.0, 0.0, 500.0, unit="mGauss", description="compass white noise, 1 sigma per axis"),
]
BARO_SPECS = [
    p("SIM_BARO_DISABLE", 0, 0, 1, ptype=INT8, description="barometer off"),
    p("SIM_BARO_RND", 0.2, 0.0, 100.0, unit="m", description="barometer white noise, 1 sigma"),
    p("SIM_BARO_DRIFT", 0.0, -1.0, 1.0, unit="m/s", description="barometer altitude drift rate"),
]
SEED_SPECS = [
    p("SIM_SENS_SEED", 0, 0, 2**31 - 1, ptype=INT32,
      description="sensor noise seed (with the instance number); changing it restarts the noise"),
]
SENSOR_SPECS: list[ParamSpec] = GNSS_SPECS + IMU_SPECS + MAG_SPECS + BARO_SPECS + SEED_SPECS
SENSOR_PREFIXES = ("SIM_GPS1_", "SIM_ACC1_", "SIM_GYR1_", "SIM_MAG_", "SIM_BARO_", "SIM_SENS_")


@dataclass(frozen=True, slots=True)
class GnssParams:
    enabled: bool = True
    lag_s: float = 0.1
    rate_hz: float = 10.0
    satellites: int = 10
    lock_time_s: float = 0.0
    noise_h_m: float = 0.3
    noise_v_m: float = 0.6
    bias_h_m: float = 2.1
    bias_v_m: float = 3.4
    bias_tau_s: float = 300.0
    # Share of the bias variance every receiver of the run has in common (the atmospheric, satellite
    # clock and orbit errors nearby receivers share; docs/sensors.md): 0 = each receiver its own.
    bias_common_share: float = 0.0
    vel_noise_mps: tuple[float, float, float] = (0.05, 0.05, 0.1)
    h_acc_m: float = 2.5
    glitch_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fix_type: int = 3

    @classmethod
    def from_table(cls, t: ParameterTable, home_lat_deg: float = 0.0) -> GnssParams:
        g = t.get
        m_per_deg_lon = M_PER_DEG_LAT * math.cos(math.radians(home_lat_deg))
        return cls(
            g("SIM_GPS1_ENABLE") != 0, g("SIM_GPS1_LAG_MS") / 1000.0, g("SIM_GPS1_HZ"),
            int(g("SIM_GPS1_NUMSATS")), g("SIM_GPS1_LCKTIME"), g("SIM_GPS1_NOISE"), g("SIM_GPS1_NOISE_V"),
            g("SIM_GPS1_BIAS"), g("SIM_GPS1_BIAS_V"), g("SIM_GPS1_BTAU"), g("SIM_GPS1_BCOM"),
            (g("SIM_GPS1_VERR_X"), g("SIM_GPS1_VERR_Y"), g("SIM_GPS1_VERR_Z")), g("SIM_GPS1_ACC"),
            # degrees -> metres at home (ArduPilot adds them to lat/lon); z is an altitude: down = -z
            (g("SIM_GPS1_GLTCH_X") * M_PER_DEG_LAT, g("SIM_GPS1_GLTCH_Y") * m_per_deg_lon,
             -g("SIM_GPS1_GLTCH_Z")),
            int(g("SIM_GPS1_FIXTYPE")),
        )


@dataclass(frozen=True, slots=True)
class ImuParams:
    accel_noise_mps2: float = 0.1
    accel_bias_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_brw: float = 0.001  # m/s^2 per sqrt(s)
    gyro_noise_radps: float = 0.1 / DEG
    gyro_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_brw: float = 2e-5  # rad/s per sqrt(s)

    @classmethod
    def from_table(cls, t: ParameterTable) -> ImuParams:
        g = t.get
        return cls(
            g("SIM_ACC1_RND"), (g("SIM_ACC1_BIAS_X"), g("SIM_ACC1_BIAS_Y"), g("SIM_ACC1_BIAS_Z")),
            g("SIM_ACC1_BRW"), g("SIM_GYR1_RND"),
            (g("SIM_GYR1_BIAS_X"), g("SIM_GYR1_BIAS_Y"), g("SIM_GYR1_BIAS_Z")), g("SIM_GYR1_BRW"),
        )


@dataclass(frozen=True, slots=True)
class MagParams:
    noise_mgauss: float = 5.0

    @classmethod
    def from_table(cls, t: ParameterTable) -> MagParams:
        return cls(t.get("SIM_MAG_RND"))


@dataclass(frozen=True, slots=True)
class BaroParams:
    enabled: bool = True
    noise_m: float = 0.2
    drift_mps: float = 0.0

    @classmethod
    def from_table(cls, t: ParameterTable) -> BaroParams:
        return cls(t.get("SIM_BARO_DISABLE") == 0, t.get("SIM_BARO_RND"), t.get("SIM_BARO_DRIFT"))
