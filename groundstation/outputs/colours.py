"""One colour per vehicle, the same in the Rerun recording and the report's figures."""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

# matplotlib's tab10, so colours match between the Rerun viewer and the PNG figures.
PALETTE_RGB: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)


def natural_key(vehicle_id: str) -> list[Any]:
    """Sort key that orders ``asv2`` before ``asv10``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", vehicle_id)]


def vehicle_colours(vehicle_ids: Sequence[str]) -> dict[str, tuple[int, int, int]]:
    """One stable RGB colour per vehicle: palette index by natural sort order of the ids."""
    ordered = sorted(set(vehicle_ids), key=natural_key)
    return {vid: PALETTE_RGB[k % len(PALETTE_RGB)] for k, vid in enumerate(ordered)}
