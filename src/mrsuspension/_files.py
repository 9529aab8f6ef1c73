"""Writing files so that no reader, no interrupted run and no concurrent run
ever sees one half-written, and keeping two live runs out of one folder."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable

__all__ = ["write_atomic", "write_text", "read_text", "save_npz", "save_figure_atomic", "DirectoryLock",
           "LOCK_NAME"]

#: Name of the lock file a run holds in its output folder.
LOCK_NAME = ".mrsuspension.lock"


def write_atomic(path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` through ``write(fh)``: into a temporary file of its own
    beside it (binary; a unique name, so concurrent writers never share one),
    flushed and synced to disk, then renamed over ``path`` (``os.replace`` is
    atomic on POSIX: a reader sees the old file or the new one, never a mix).
    On any failure the temporary file is removed and the error raised; ``path``
    is then as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """``Path.write_text`` through :func:`write_atomic`."""
    data = text.encode(encoding)
    return write_atomic(path, lambda fh: fh.write(data))


def save_npz(path, *, compressed: bool = True, **arrays) -> Path:
    """``numpy.savez[_compressed]`` through :func:`write_atomic` (no pickled objects)."""
    import numpy as np
    save = np.savez_compressed if compressed else np.savez
    return write_atomic(path, lambda fh: save(fh, **arrays))


def save_figure_atomic(fig, path, **kw) -> Path:
    """``fig.savefig`` through :func:`write_atomic` (format from the suffix).

    ``fig.tight_layout()`` leaves the figure a placeholder layout engine, for
    which ``savefig`` draws the whole figure once more before rendering it; the
    placeholder lays nothing out, so it is removed first: the same file, in
    about half the time."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        fig.set_layout_engine(None)
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or None
    return write_atomic(path, lambda fh: fig.savefig(fh, format=fmt, **kw))


class DirectoryLock:
    """An exclusive lock on a folder, held by one live run (``flock`` on
    ``DIR/.mrsuspension.lock``; the kernel drops it when the process ends, so a
    killed run never leaves a stale lock).

    ``acquire()`` returns False when another live process holds it. Within one
    process the lock is re-entrant: a command that holds its ``--out`` folder
    and then calls an API function that locks the same folder (``run_sweep``)
    nests, and only the outermost ``release()`` unlocks.
    """

    #: Folders (resolved) this process holds -> [file descriptor, nesting depth].
    _held: dict = {}

    def __init__(self, directory):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self._key = os.path.realpath(self.directory)
        self._fd: int | None = None

    def acquire(self) -> bool:
        held = DirectoryLock._held.get(self._key)
        if held is not None:          # this process holds it already
            held[1] += 1
            self._fd = held[0]
            return True
        import fcntl
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return False
        except BaseException:
            os.close(fd)
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        DirectoryLock._held[self._key] = [fd, 1]
        return True

    def holder(self) -> str:
        """The pid written by the holder (or '?')."""
        try:
            return self.path.read_text().strip() or "?"
        except OSError:
            return "?"

    def refusal(self, option: str) -> str:
        """The one-line refusal of a folder another live run holds (``option`` names it)."""
        return (f"`{option}` {str(self.directory)!r} is in use by another live run (pid {self.holder()}, "
                f"{LOCK_NAME}); wait for it to finish or choose another directory")

    def release(self) -> None:
        """Drop this hold; the folder is unlocked when the process's last hold on it ends."""
        if self._fd is None:
            return
        self._fd = None
        held = DirectoryLock._held.get(self._key)
        if held is None:
            return
        held[1] -= 1
        if held[1] > 0:
            return
        del DirectoryLock._held[self._key]
        import fcntl
        with contextlib.suppress(OSError):
            fcntl.flock(held[0], fcntl.LOCK_UN)
        os.close(held[0])


def require_file(path, what: str = "file") -> Path:
    """``path`` as a Path when it is a file; else FileNotFoundError naming it (and a
    directory as a directory: ``what`` says which file was wanted)."""
    path = Path(path)
    if path.is_dir():
        raise FileNotFoundError(f"{what} {str(path)!r} is a directory, not a file; give the file's path")
    if not path.is_file():
        raise FileNotFoundError(f"{what} {str(path)!r} does not exist")
    return path


def read_text(path, what: str = "file") -> str:
    """The UTF-8 text of ``path``; a file that is not UTF-8 raises
    :class:`~mrsuspension.errors.DataFileError` naming the path and the byte."""
    from .errors import DataFileError
    try:
        return Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{str(path)}: the {what} is not UTF-8 text ({exc.reason} at byte "
                            f"{exc.start}); save it as UTF-8") from None
