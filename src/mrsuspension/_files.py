"""Writing a file so that no reader, and no interrupted run, ever sees it half-written."""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import BinaryIO, Callable

__all__ = ["write_atomic"]


def write_atomic(path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` through ``write(fh)``: into ``<path>.tmp`` beside it (binary),
    flushed and synced to disk, then renamed over ``path`` (``os.replace`` is
    atomic on POSIX). On any failure the temporary file is removed and the
    error raised; ``path`` is then as it was."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path
