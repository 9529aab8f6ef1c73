"""Forked workers that die with their parent."""
from __future__ import annotations

import contextlib
import os
import signal

__all__ = ["die_with_parent"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Call first thing in a forked child: the kernel sends it SIGKILL when the
    parent ends, even by SIGKILL (Linux ``prctl(PR_SET_PDEATHSIG)``). If the
    parent is already gone (it died between the fork and this call) the child
    exits at once. Elsewhere this only does the last check."""
    with contextlib.suppress(OSError, AttributeError):
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:
        os._exit(1)
