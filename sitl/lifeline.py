"""The launcher's lifeline: a SITL started with ``--lifeline-fd N`` stops when file descriptor N,
the read end of a pipe whose write end only the launcher holds, reads end-of-file.

The kernel closes every descriptor of a process that dies, however it dies (SIGKILL included), so
when the launcher goes the pipe's last write end goes with it and the read end turns readable with
nothing to read: the SITL's poll loop wakes at once. We chose this over Linux's
``prctl(PR_SET_PDEATHSIG)``: that signal fires when the *thread* that forked the child exits (a
launcher may fork from any thread), it is Linux-only, and it needs a signal handler; a pipe's EOF is
exact, works on every POSIX system, and the launcher can hand the same pipe to all its vehicles.
The launcher must keep the write end out of its children (Python's ``os.pipe`` makes both ends
non-inheritable; pass only the read end with ``pass_fds``), or a child would keep the pipe alive.
"""

from __future__ import annotations

import os
import stat


class Lifeline:
    """File descriptor ``fd`` watched for end-of-file; whatever the launcher writes is discarded."""

    def __init__(self, fd: int) -> None:
        fix = "pass the read end of a pipe whose write end the launcher keeps (subprocess pass_fds)"
        try:
            mode = os.fstat(fd).st_mode
        except OSError:
            raise ValueError(f"--lifeline-fd {fd}: not an open file descriptor; {fix}") from None
        if not (stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)):
            raise ValueError(f"--lifeline-fd {fd}: not a pipe or socket; {fix}")
        os.set_blocking(fd, False)
        self.fd = fd
        self.cut = False

    def fileno(self) -> int:
        return self.fd

    def check(self) -> bool:
        """True once the launcher has gone (end-of-file, or the descriptor failed)."""
        if self.cut:
            return True
        try:
            while True:
                data = os.read(self.fd, 4096)
                if not data:
                    break
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:
            pass  # a descriptor that cannot be read any more is a lifeline lost
        self.cut = True
        return True
