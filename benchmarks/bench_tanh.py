"""The package's tanh against libm's and numpy's, in one process.

    python benchmarks/bench_tanh.py

Throughput (evaluations per second, best of 5) of

* numpy's ``np.tanh`` and the package's :func:`mrsuspension.mathfn.tanh` (its
  compiled ufunc) on a 10^6-element array (the numpy engine's case, whose rows
  are short: it also times 8-element arrays, where the call overhead counts);
* a numba loop of scalar libm ``math.tanh`` against the same loop of the
  package's tanh (the scalar kernels' case);
* a numba loop over groups of eight values, written as the kernel's lanes
  compile it (``engine.lanes``: one ``<8 x double>`` vector per group), with
  the package's tanh against ``np.tanh`` (libm lane by lane): the case of the
  quarter-car kernel's plant step.

and the largest difference from ``np.tanh`` in ulp. The kernels' own rates
are in ``bench_simulate.py`` and ``bench_predictor.py``.
"""
from __future__ import annotations

import math
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402

from mrsuspension.engine import jit  # noqa: E402,F401  (registers the compiled forms)
from mrsuspension.engine import lanes  # noqa: E402
from mrsuspension.mathfn import tanh, use_compiled_ufunc  # noqa: E402


def best(fn, *args, reps: int = 5) -> float:
    fn(*args)
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t)
    return min(out)


def _scalar_loop(fn):
    """A numba loop of ``fn`` on each value (the scalar kernels' case)."""
    @numba.njit(**jit.NJIT)
    def loop(x, out):
        for i in range(x.size):
            out[i] = fn(x[i])
    return loop


def _lanes_loop(fn):
    """A numba loop over groups of eight values as lanes, ``fn`` applied in a chain of 4
    dependent evaluations per group (as the RK4 stages of the plant step)."""
    idx = (0, 1, 2, 3, 4, 5, 6, 7)

    @numba.njit(**jit.NJIT)
    def loop(x, s):
        x8 = x.reshape(-1, 8)
        for g in range(x8.shape[0]):
            v = lanes.gather_row(s, 0, idx)
            for _ in range(4):
                v = fn(v + lanes.gather_row(x8, g, idx))
            lanes.to_scratch(v, s, 0)
    return loop


def main() -> None:
    use_compiled_ufunc()
    n = 1_000_000
    x = np.random.default_rng(0).normal(size=n) * 3.0
    out = np.empty_like(x)
    load = os.getloadavg()[0]
    print(f"# tanh throughput, {n} values, load {load:.1f}")
    a, b = best(np.tanh, x), best(tanh, x)
    print(f"numpy array:     np.tanh {n / a:.3g}/s, package {n / b:.3g}/s, ratio {a / b:.2f}")
    x8 = x[:8].copy()
    a8 = best(lambda: [np.tanh(x8) for _ in range(10000)])
    b8 = best(lambda: [tanh(x8) for _ in range(10000)])
    print(f"numpy 8 values:  np.tanh {a8 / 10000 * 1e6:.2f} us, package {b8 / 10000 * 1e6:.2f} us per call")
    a, b = best(_scalar_loop(math.tanh), x, out), best(_scalar_loop(tanh), x, out)
    print(f"numba scalar:    libm {n / a:.3g}/s, package {n / b:.3g}/s, ratio {a / b:.2f}")
    s = np.zeros((1, 8))
    a, b = best(_lanes_loop(np.tanh), x, s), best(_lanes_loop(tanh), x, s)
    print(f"numba 8 lanes:   libm lane by lane {4 * n / a:.3g}/s, package {4 * n / b:.3g}/s, ratio {a / b:.2f}")
    ulp = np.abs(tanh(x) - np.tanh(x)) / np.spacing(np.abs(np.tanh(x)))
    print(f"largest difference from np.tanh: {ulp.max():.2f} ulp; equal for {np.mean(ulp == 0):.1%} of the values")


if __name__ == "__main__":
    main()
