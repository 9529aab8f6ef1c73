"""How the suite is shared among the pytest-xdist workers (``--dist loadgroup``).

Each test file is one group (as ``--dist loadfile`` would have it: a module's
fixtures are computed once), except:

* the vehicle files (``test_vehicle*.py``), which form one group: they compile
  the half and full cars' kernels, and two workers starting two of those files
  at once compiled the same kernel twice (about 25 s each, cold). In one group
  the first file compiles and the others load from the disk cache, while the
  other worker runs the rest of the suite;
* the files that run the ``mpc`` law on the numpy engine, and those that run
  the sensed loop's observer (the sensing, fault and runtime files):
  :data:`SHARED`. The numpy engine compiles those functions on their first use
  (``simulate.engine._scalar_law``, ``sensing.closed_loop._batch_function``,
  through ``engine.jit.compiled``: about 4 s each on the 2-core machine) and
  keeps them in numba's disk cache; on a cold cache (a clean CI run) two
  workers would compile the same ones side by side, so each set shares one
  worker.

The kernels compile at optimisation level 1 (below).
"""
from __future__ import annotations

import os

import pytest

# The kernels compile at LLVM optimisation level 1, as `reproduce` compiles them
# (numba's documented NUMBA_OPT, 3 by default): the kernels' arithmetic is written on
# explicit lanes without fast-math, so the code gives the same bits, and the compile
# takes about 15 % less (benchmarks/README.md, Measurement log). Set here, before anything imports numba.
os.environ.setdefault("NUMBA_OPT", "1")


#: Test file -> the group it shares (module docstring); the other files are groups of their own.
SHARED = {
    "test_predict.py": "numpy-mpc-law", "test_controllers.py": "numpy-mpc-law",
    "test_preview_benchmark.py": "numpy-mpc-law",
    "test_sensing.py": "observer-and-runtime", "test_faults.py": "observer-and-runtime",
    "test_runtime_export.py": "observer-and-runtime", "test_cli_runtime.py": "observer-and-runtime",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        name = os.path.basename(path)
        group = "vehicle-kernels" if name.startswith("test_vehicle") else SHARED.get(name, path)
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture
def vehicle_engine_for_quarter_cars(monkeypatch):
    """Run quarter-kind vehicle batches on the vehicle engine, its one-corner case,
    instead of the quarter car's engine (``run_vehicles`` routes them there:
    ``mrsuspension.vehicle.quarter``), so that a test can check the vehicle engine
    against :func:`mrsuspension.simulate.simulate`."""
    import mrsuspension.vehicle.quarter as quarter
    monkeypatch.setattr(quarter, "routes_to_quarter_engine", lambda scenarios: False)


@pytest.fixture
def lock_held_elsewhere():
    """``hold(directory)`` forks a child process that holds the directory's run lock
    (``mrsuspension._files.DirectoryLock``) until it is killed, and returns its pid;
    the test may kill it itself (a killed run leaves no stale lock), else the
    fixture does at the end."""
    import signal
    import time

    from mrsuspension._files import DirectoryLock
    pids = []

    def hold(directory) -> int:
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - child
            os.close(r)
            DirectoryLock(directory).acquire()
            os.write(w, b"1")
            time.sleep(60)
            os._exit(0)
        os.close(w)
        assert os.read(r, 1) == b"1"
        os.close(r)
        pids.append(pid)
        return pid

    yield hold
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass

