"""Field clamps shared by the telemetry builders: every value lands in its wire range, a
non-finite one is sent as 0; nothing here raises."""

from __future__ import annotations

import math


def _boot_ms(now_s: float) -> int:
    return int(round(now_s * 1000.0)) & 0xFFFFFFFF


def _finite_or(v: float, default: float = 0.0) -> float:
    return v if math.isfinite(v) else default


def _i16(v: float) -> int:
    return int(max(-32768, min(32767, round(_finite_or(v)))))


def _u16(v: float) -> int:
    return int(max(0, min(65535, round(_finite_or(v)))))


def _i32(v: float) -> int:
    return int(max(-2147483648, min(2147483647, round(_finite_or(v)))))


def _deg7(deg: float) -> int:
    return _i32(deg * 1e7)


def _cdeg(rad: float) -> int:
    return int(round(math.degrees(_finite_or(rad)) * 100)) % 36000


def _pwm(v: float) -> int:
    return int(max(0, min(65535, round(_finite_or(v)))))
