"""Resuming long jobs: experiments.resume.StepStore (the `reproduce` rerun is in test_reproduce)."""
from __future__ import annotations

import threading

import numpy as np

from mrsuspension.experiments.resume import StepStore, code_stamp


def _counting():
    calls = []

    def compute():
        calls.append(1)
        return {"a_m_s2": np.arange(3.0)}
    return calls, compute


def test_identical_step_is_loaded_and_other_inputs_compute(tmp_path):
    calls, compute = _counting()
    first = StepStore(tmp_path, {"quick": True})
    out1 = first.run("step one", compute)
    again = StepStore(tmp_path, {"quick": True})
    out2 = again.run("step one", compute)
    assert len(calls) == 1 and again.loaded == ["step one"] and first.computed == ["step one"]
    np.testing.assert_array_equal(out1["a_m_s2"], out2["a_m_s2"])
    assert again.compute_s["step one"] == first.compute_s["step one"]
    StepStore(tmp_path, {"quick": False}).run("step one", compute)   # other inputs
    StepStore(tmp_path, {"quick": True}).run("step two", compute)    # other step
    StepStore(tmp_path, {"quick": True}, reuse=False).run("step one", compute)   # --fresh
    assert len(calls) == 4


def test_unpicklable_result_is_returned_and_computed_again(tmp_path):
    said = []
    store = StepStore(tmp_path, {}, said.append)
    lock = threading.Lock()
    assert store.run("lock", lambda: lock) is lock
    assert any("not kept" in m for m in said)
    assert StepStore(tmp_path, {}).run("lock", lambda: 7) == 7


def test_damaged_file_is_computed_again(tmp_path):
    StepStore(tmp_path, {}).run("s", lambda: 1)
    for f in tmp_path.glob("*.pkl"):
        f.write_bytes(b"not a pickle")
    said = []
    assert StepStore(tmp_path, {}, said.append).run("s", lambda: 2) == 2
    assert any("unreadable" in m for m in said)


def test_code_stamp_is_stable():
    assert code_stamp() == code_stamp() and len(code_stamp()) == 64


def test_one_kept_result_per_step(tmp_path):
    StepStore(tmp_path, {"quick": True}).run("step", lambda: 1)
    StepStore(tmp_path, {"quick": False}).run("step", lambda: 2)
    StepStore(tmp_path, {"quick": False}).run("step two", lambda: 3)
    names = sorted(f.name for f in tmp_path.glob("*.pkl"))
    assert len(names) == 2 and sum(not n.startswith("step-two-") for n in names) == 1
    assert StepStore(tmp_path, {"quick": False}).run("step", lambda: 9) == 2


def test_unwritable_directory_still_returns_the_result(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    said = []
    assert StepStore(blocker / "sub", {}, said.append).run("s", lambda: 5) == 5
    assert any("not kept" in m for m in said)
