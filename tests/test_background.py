"""The background worker of ``reproduce`` and the timed steps of the resume store."""
from __future__ import annotations

import math
import os
from concurrent.futures.process import BrokenProcessPool

import pytest

from mrsuspension.experiments.background import Background
from mrsuspension.experiments.resume import StepStore


def test_background_task_returns_its_result_and_its_own_time():
    with Background() as bg:
        job = bg.submit(math.fsum, [0.1] * 10)
        failing = bg.submit(math.sqrt, -1.0)
        out, seconds = bg.result(job)
        with pytest.raises(ValueError):
            bg.result(failing)
    assert out == 1.0            # fsum is exact: 10 x 0.1 rounds to 1.0
    assert 0.0 <= seconds < 60.0


def test_a_dead_worker_fails_the_later_tasks_instead_of_raising_at_submit():
    """A worker that dies (here it exits; on a user's machine the out-of-memory killer)
    fails every task queued after it: ``submit`` still returns a future, whose result
    raises, so ``reproduce`` computes those sections itself instead of stopping with a
    traceback."""
    with Background() as bg:
        dead = bg.submit(os._exit, 3)
        with pytest.raises(BrokenProcessPool):
            bg.result(dead)
        later = bg.submit(math.fsum, [0.5, 0.5])
        with pytest.raises(BrokenProcessPool):
            bg.result(later)


def test_timed_step_keeps_the_reported_compute_time(tmp_path):
    store = StepStore(tmp_path, {"x": 1})
    assert not store.has("step")
    assert store.run("step", lambda: ({"a": 1.0}, 12.5), timed=True) == {"a": 1.0}
    assert store.compute_s["step"] == 12.5
    again = StepStore(tmp_path, {"x": 1})
    assert again.has("step")
    assert again.run("step", lambda: pytest.fail("loaded, not computed")) == {"a": 1.0}
    assert again.compute_s["step"] == 12.5
