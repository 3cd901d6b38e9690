"""SIGINT and SIGTERM during a run: finish the frame, bring the vehicles to a safe state, keep the results.

The first signal only sets a flag that the frame clock reads once per frame (so a frame is never cut
half-way and every result file stays consistent); a second signal of either kind raises
KeyboardInterrupt at once, for a user who really wants out. The exit status is the shell's 128 + signal
(130 for SIGINT, 143 for SIGTERM), as for a process the signal had killed.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType

HANDLED = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(Exception):
    """Raised by the frame clock at the first frame boundary after a signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class Interrupts:
    """Context manager: while inside, SIGINT/SIGTERM are recorded instead of killing the process."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> Interrupts:
        # Signal handlers can only be installed from the main thread; elsewhere (a run inside a test
        # thread) the defaults stay and Ctrl-C is a KeyboardInterrupt as before.
        if threading.current_thread() is threading.main_thread():
            for s in HANDLED:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)  # type: ignore[arg-type]
        self._previous.clear()

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self) -> None:
        """Raise :class:`RunInterrupted` if a signal has come."""
        if self.signum is not None:
            raise RunInterrupted(self.signum)


def exit_status(signum: int) -> int:
    return 128 + signum
