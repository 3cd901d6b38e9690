"""Seeded standard normal draws, taken in blocks (one numpy call per few thousand draws: a draw per
call would cost more than the sensor models themselves). The sequence depends on the seed only, not
on the parameters, so a parameter changed live rescales the same draws (deterministic in lockstep)."""

from __future__ import annotations

import numpy as np

BLOCK = 4096


class Normals:
    def __init__(self, seed: int, instance: int) -> None:
        self._rng = np.random.default_rng([int(seed), int(instance), 15])
        self._block: list[float] = []
        self._i = 0

    def take(self, n: int) -> list[float]:
        """The next ``n`` draws (n <= BLOCK)."""
        i = self._i
        if i + n > len(self._block):
            rest = self._block[i:]
            self._block = rest + self._rng.standard_normal(BLOCK).tolist()
            i = 0
        self._i = i + n
        return self._block[i:i + n]

    def next(self) -> float:
        i = self._i
        if i >= len(self._block):
            self._block = self._rng.standard_normal(BLOCK).tolist()
            i = 0
        self._i = i + 1
        return self._block[i]
