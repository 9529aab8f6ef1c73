"""Start-up of one CLI call: the heavy libraries load only where they are used.

The Wk design of the running metrics uses :func:`mrsuspension.metrics._bilinear`
instead of ``scipy.signal.bilinear`` so that a simulation does not load
``scipy.signal``; the reference here is scipy's own function.
"""
import math
import subprocess
import sys

import numpy as np
import pytest

from mrsuspension.metrics import WE_PARAMETERS, WK_PARAMETERS, _bilinear, _wk_sections


@pytest.mark.parametrize("parameters", [WK_PARAMETERS, WE_PARAMETERS])
@pytest.mark.parametrize("fs", [1e4, 2e3, 500.0])
def test_bilinear_matches_scipy(parameters, fs):
    from scipy import signal
    for b, a, wp in _wk_sections(parameters):
        fw = wp / (2.0 * math.tan(wp / (2.0 * fs)))
        bz, az = _bilinear(b, a, fw)
        bs, as_ = signal.bilinear(b, a, fs=fw)
        np.testing.assert_allclose(bz, bs, rtol=1e-13, atol=1e-15 * np.abs(bs).max())
        np.testing.assert_allclose(az, as_, rtol=1e-13, atol=1e-15)
    assert _bilinear([1.0], [1.0, 2.0], 100.0)[0].size == 2   # numerator of lower order


def test_simulate_call_loads_no_heavy_library():
    """One subprocess (the point is a fresh interpreter): parser, a 1 ms passive run."""
    code = ("import sys, io, contextlib\n"
            "import mrsuspension.cli as c\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
            "    rc = c.main(['simulate', '--controller', 'passive', '--road', 'bump', '--t-end', '0.001',"
            " '--engine', 'numpy', '--json'])\n"
            "heavy = ('scipy.signal', 'casadi', 'cvxpy', 'optuna', 'matplotlib', 'dask', 'numba')\n"
            "print(rc, [m for m in heavy if m in sys.modules])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[0] == "0 []", out.stdout + out.stderr


def test_simulate_vehicle_call_loads_no_heavy_library():
    """The full car through the CLI without --out on the compiled kernel (which steps the
    ISO road's tracks itself): the ISO 2631 seat metrics come from the engine's running
    filters, so scipy.signal (the record-based filters) is not loaded, nor scipy.special
    (the coherent tracks' Bessel function) for the default road."""
    code = ("import sys, io, contextlib\n"
            "import mrsuspension.cli as c\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
            "    rc = c.main(['simulate', '--vehicle', 'examples/vehicle_full.toml', '--controller', 'skyhook',"
            " '--road', 'iso-C', '--t-end', '0.001', '--engine', 'numba', '--json'])\n"
            "heavy = ('scipy.signal', 'scipy.special', 'scipy.stats', 'casadi', 'cvxpy', 'optuna', 'matplotlib',"
            " 'dask')\n"
            "print(rc, [m for m in heavy if m in sys.modules])\n")
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert out.stdout.split("\n")[0] == "0 []", out.stdout + out.stderr
