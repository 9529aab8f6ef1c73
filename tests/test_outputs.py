"""Outputs: the one atomic writer under concurrent writers, the --out lock of a
live run, and the output pre-check that tries instead of asking os.access."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from mrsuspension._files import DirectoryLock, save_npz, write_atomic
from mrsuspension.cli import main

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")


def _writer(path, value: float, n: int) -> None:
    for _ in range(n):
        save_npz(path, a=np.full(20_000, value), b=np.arange(5000) * value)


def test_concurrent_writers_never_leave_a_corrupt_file(tmp_path):
    """Two processes write the same npz 30 times each while this one reads it back:
    every read is one writer's complete file (the rename is atomic, and each writer
    has its own temporary file)."""
    path = tmp_path / "timeseries.npz"
    _writer(path, 0.0, 1)
    pids = []
    for value in (1.0, 2.0):
        pid = os.fork()
        if pid == 0:  # pragma: no cover - child
            try:
                _writer(path, value, 30)
            finally:
                os._exit(0)
        pids.append(pid)
    reads, alive = 0, set(pids)
    while alive or reads < 5:
        with np.load(path) as z:
            a, b = z["a"], z["b"]
        v = a[0]
        assert v in (0.0, 1.0, 2.0) and np.all(a == v) and np.array_equal(b, np.arange(5000) * v)
        reads += 1
        for p in list(alive):
            done, status = os.waitpid(p, os.WNOHANG)
            if done:
                assert status == 0
                alive.discard(p)
    with np.load(path) as z:
        assert z["a"][0] in (1.0, 2.0)
    assert not list(tmp_path.glob("*.tmp"))       # no temporary file left behind


def test_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "x.txt"
    write_atomic(path, lambda fh: fh.write(b"old"))

    def boom(fh):
        fh.write(b"half")
        raise RuntimeError("disk full")
    with pytest.raises(RuntimeError):
        write_atomic(path, boom)
    assert path.read_bytes() == b"old" and not list(tmp_path.glob("*.tmp"))


def test_a_second_live_run_into_one_out_refuses_in_one_line(tmp_path, capsys, lock_held_elsewhere):
    out = tmp_path / "out"
    out.mkdir()
    pid = lock_held_elsewhere(out)
    try:
        assert main(["simulate", "--t-end", "0.05", "--engine", "numpy", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert "--out" in err and "in use by another live run" in err and f"pid {pid}" in err
        assert not (out / "timeseries.npz").exists()
    finally:
        os.kill(pid, signal.SIGKILL)       # a killed run leaves no stale lock
        os.waitpid(pid, 0)
    lk = DirectoryLock(out)
    assert lk.acquire()
    lk.release()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_read_only_folder_is_refused_as_the_current_user(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["simulate", "--out", str(ro / "x")]) == 2
        assert "--out" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


def _dead(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return any(line.startswith("State:") and ("Z" in line or "X" in line) for line in fh)
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_forked_worker_dies_with_its_killed_parent():
    """The bound's workers call die_with_parent: a SIGKILL of the parent (here a
    stand-in for `reproduce`) ends the worker instead of orphaning it."""
    from mrsuspension._process import die_with_parent

    r, w = os.pipe()
    parent = os.fork()
    if parent == 0:  # pragma: no cover - the stand-in parent
        me = os.getpid()
        worker = os.fork()
        if worker == 0:
            die_with_parent(me)
            time.sleep(60)
            os._exit(0)
        os.write(w, f"{worker}\n".encode())
        time.sleep(60)
        os._exit(0)
    os.close(w)
    worker = int(os.read(r, 64).decode())
    os.close(r)
    time.sleep(0.2)
    assert not _dead(worker)
    os.kill(parent, signal.SIGKILL)
    os.waitpid(parent, 0)
    deadline = time.monotonic() + 5.0
    while not _dead(worker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _dead(worker)


def test_figures_go_through_the_atomic_writer_in_their_format(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mrsuspension._files import save_figure_atomic

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    png = save_figure_atomic(fig, tmp_path / "a.png", dpi=50)
    svg = save_figure_atomic(fig, tmp_path / "a.svg")
    plt.close(fig)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and b"<svg" in svg.read_bytes()[:400]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "a.svg"]
