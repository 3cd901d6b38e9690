"""Flat-earth (local tangent plane) conversion between the NED frame {G} and WGS-84 lat/lon.

Home is the origin of {G}. At the few-kilometre ranges of a mission the error of a tangent plane
is centimetres, and it keeps GLOBAL_POSITION_INT, GPS_RAW_INT and LOCAL_POSITION_NED consistent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# WGS-84 semi-major axis and flattening.
_A_M = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)


@dataclass(frozen=True, slots=True)
class Home:
    """Origin of {G}: latitude/longitude in degrees, altitude above mean sea level in metres and
    the initial heading in degrees from North."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m", "heading_deg"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"home {name} must be finite, got {getattr(self, name)!r}")
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"home lat_deg must be in (-90, 90), got {self.lat_deg}")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"home lon_deg must be in [-180, 180], got {self.lon_deg}")

    @property
    def meters_per_rad(self) -> tuple[float, float]:
        """(north, east) metres per radian of latitude / longitude at home."""
        lat = math.radians(self.lat_deg)
        s = math.sin(lat)
        w = math.sqrt(1.0 - _E2 * s * s)
        r_meridian = _A_M * (1.0 - _E2) / (w * w * w)
        r_normal = _A_M / w
        return r_meridian, r_normal * math.cos(lat)

    @classmethod
    def parse(cls, text: str) -> Home:
        """Parse ``LAT,LON,ALT,HDG`` (ALT and HDG optional), as ArduPilot's ``--home``."""
        parts = [p.strip() for p in text.split(",")]
        if not 2 <= len(parts) <= 4:
            raise ValueError(f"--home {text!r}: expected LAT,LON[,ALT[,HDG]] in degrees and metres")
        try:
            values = [float(p) for p in parts]
        except ValueError as exc:
            raise ValueError(f"--home {text!r}: every field must be a number ({exc})") from None
        return cls(*values)


# Lisbon harbour (Doca de Pedroucos), near ISR's MEDUSA trials: a plausible default home.
DEFAULT_HOME = Home(38.6936, -9.2200, 0.0, 0.0)


def ned_to_geodetic(home: Home, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
    """NED position relative to home -> (lat_deg, lon_deg, alt_m above mean sea level)."""
    m_n, m_e = home.meters_per_rad
    lat = home.lat_deg + math.degrees(north_m / m_n)
    lon = home.lon_deg + math.degrees(east_m / m_e)
    return lat, lon, home.alt_m - down_m


def geodetic_to_ned(home: Home, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m above mean sea level) -> NED position relative to home."""
    m_n, m_e = home.meters_per_rad
    d_lon = (lon_deg - home.lon_deg + 180.0) % 360.0 - 180.0
    return math.radians(lat_deg - home.lat_deg) * m_n, math.radians(d_lon) * m_e, home.alt_m - alt_m
