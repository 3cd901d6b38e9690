"""MAVLink 2 signing: the key a user gives, the timestamp origin, and what passes unsigned."""

from __future__ import annotations

import hashlib
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# Unsigned messages accepted on insecure links under signing (ArduPilot GCS_Signing.cpp).
UNSIGNED_OK = {mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO}
SIGNING_EPOCH_S = 1420070400  # 2015-01-01, the signing timestamp's origin (10 us units)


def signing_key_from_text(text: str) -> bytes:
    """The 32-byte signing key: 64 hex digits are the raw key; anything else is a passphrase,
    hashed with SHA-256 as MAVProxy's ``signing setup <passphrase>`` does."""
    text = text.strip()
    if not text:
        raise ValueError("signing key is empty; give a passphrase or 64 hex digits")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def signing_timestamp_now() -> int:
    return int((max(time.time(), SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * 100_000)


def accept_all(mav: Any, msg_id: int) -> bool:
    return True


def accept_radio(mav: Any, msg_id: int) -> bool:
    return msg_id in UNSIGNED_OK
