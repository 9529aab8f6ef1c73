"""Resuming long jobs: experiments.resume.StepStore (the `reproduce` rerun is in test_reproduce)."""
from __future__ import annotations

import threading

import numpy as np
import pytest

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


def test_unstorable_result_is_returned_and_computed_again(tmp_path):
    said = []
    store = StepStore(tmp_path, {}, said.append)
    lock = threading.Lock()
    assert store.run("lock", lambda: lock) is lock
    assert any("not kept" in m for m in said)
    assert StepStore(tmp_path, {}).run("lock", lambda: 7) == 7


def test_damaged_file_is_computed_again(tmp_path):
    StepStore(tmp_path, {}).run("s", lambda: 1)
    for f in tmp_path.glob("*.npz"):
        f.write_bytes(b"not a pickle")
    said = []
    assert StepStore(tmp_path, {}, said.append).run("s", lambda: 2) == 2
    assert any("not used" in m for m in said)


def test_a_step_kept_under_another_key_is_computed_again(tmp_path):
    """A self-consistent file of another step (other inputs, here) renamed to this step's
    name passed its hash and was loaded as this step's result."""
    StepStore(tmp_path / "a", {"quick": False}).run("s", lambda: 1)
    target = StepStore(tmp_path / "b", {"quick": True})
    target.run("s", lambda: 2)
    (mine,) = (tmp_path / "b").glob("*.npz")
    (theirs,) = (tmp_path / "a").glob("*.npz")
    mine.write_bytes(theirs.read_bytes())
    said = []
    assert StepStore(tmp_path / "b", {"quick": True}, said.append).run("s", lambda: 2) == 2
    assert any("another step" in m for m in said)


def test_code_stamp_is_stable():
    assert code_stamp() == code_stamp() and len(code_stamp()) == 64


def test_one_kept_result_per_step(tmp_path):
    StepStore(tmp_path, {"quick": True}).run("step", lambda: 1)
    StepStore(tmp_path, {"quick": False}).run("step", lambda: 2)
    StepStore(tmp_path, {"quick": False}).run("step two", lambda: 3)
    names = sorted(f.name for f in tmp_path.glob("*.npz"))
    assert len(names) == 2 and sum(not n.startswith("step-two-") for n in names) == 1
    assert StepStore(tmp_path, {"quick": False}).run("step", lambda: 9) == 2


def test_unwritable_directory_still_returns_the_result(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    said = []
    assert StepStore(blocker / "sub", {}, said.append).run("s", lambda: 5) == 5
    assert any("not kept" in m for m in said)


class _Payload:
    """A pickle whose loading creates a file (what a crafted results folder could hold)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_planted_pickle_runs_nothing_and_is_recomputed(tmp_path):
    import pickle
    import zipfile

    store = StepStore(tmp_path, {"quick": True})
    path = store._path("step")
    marker = tmp_path / "pwned"
    payload = pickle.dumps({"result": _Payload(marker), "compute_s": 1.0})
    # the old pickle name, the store's own name, and a zip member holding a pickled object array
    path.with_suffix(".pkl").write_bytes(payload)
    path.write_bytes(payload)
    said = []
    assert StepStore(tmp_path, {"quick": True}, said.append).run("step", lambda: 41) == 41
    assert not marker.exists() and any("not used" in m for m in said)
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("__document__.npy", payload)
        z.writestr("__sha256__.npy", payload)
    assert StepStore(tmp_path, {"quick": True}).run("step", lambda: 42) == 42
    assert not marker.exists()
    # the planted .pkl is gone once the step is kept again
    assert not path.with_suffix(".pkl").exists()


def test_tampered_content_fails_its_hash(tmp_path):
    import io

    store = StepStore(tmp_path, {})
    store.run("s", lambda: {"x_m": np.arange(4.0)})
    (path,) = tmp_path.glob("*.npz")
    with np.load(path) as z:
        parts = {k: z[k] for k in z.files}
    arr_key = next(k for k in parts if not k.startswith("__"))
    parts[arr_key] = parts[arr_key] + 1.0      # the hash is not updated
    buf = io.BytesIO()
    np.savez(buf, **parts)
    path.write_bytes(buf.getvalue())
    said = []
    out = StepStore(tmp_path, {}, said.append).run("s", lambda: {"x_m": np.zeros(1)})
    np.testing.assert_array_equal(out["x_m"], np.zeros(1))
    assert any("hash" in m for m in said)


def test_package_dataclasses_round_trip(tmp_path):
    from mrsuspension.experiments.resume import decode_result, encode_result
    from mrsuspension.experiments.setup import Setup

    value = {"setup": Setup(), "t": (1, 2.5, float("nan")), (0.0, "x"): [np.arange(3), None, True]}
    doc, arrays = encode_result(value)
    back = decode_result(doc, arrays)
    assert back["setup"] == Setup() and back["t"][:2] == (1, 2.5) and np.isnan(back["t"][2])
    np.testing.assert_array_equal(back[(0.0, "x")][0], np.arange(3))
    import pytest
    with pytest.raises(ValueError, match="outside the package"):
        decode_result({"__dataclass__": "os:system", "fields": {}}, {})


def test_a_loaded_step_keeps_the_order_of_its_dicts(tmp_path):
    """A resumed run reads a step's dicts in the order they were computed in (the report's
    figures draw its controllers in that order: a sorted reload recoloured the curves and
    reordered the legends of a resumed run against a fresh one)."""
    order = ["passive", "dd_smc", "smc", "ADD", "clipped_lqr"]
    value = {"series": {name: np.full(3, i, dtype=float) for i, name in enumerate(order)}, "z": 1, "a": 2}
    StepStore(tmp_path, {"x": 1}).run("step", lambda: value)
    back = StepStore(tmp_path, {"x": 1}).run("step", lambda: pytest.fail("loaded, not computed"))
    assert list(back) == ["series", "z", "a"]
    assert list(back["series"]) == order
    for i, name in enumerate(order):
        np.testing.assert_array_equal(back["series"][name], np.full(3, i, dtype=float))
