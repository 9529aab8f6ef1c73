"""Running sweeps: in process against simulate(), a real dask LocalCluster, kill and resume, progress.

Reference sources: every number a sweep stores is checked against an
independent path through the public API -- :func:`mrsuspension.simulate.simulate`
called directly on the scenario the study describes -- or against another
executor of the same chunks (bit for bit: same batches, same engine, same
machine). No stored golden numbers.
"""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mrsuspension.summary import RUNNING_METRICS
from mrsuspension.simulate import simulate
from mrsuspension.sweep import SweepStore, load_study, parse_study, read_results, run_sweep
from mrsuspension.sweep import runner as runner_mod
from mrsuspension.sweep.runner import Progress, resolve_engine

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# A tiny study: 0.3 s at dt = 0.5 ms on a random road, 12 scenarios in 4 chunks.
TINY = """
[study]
name = "tiny"
t_end_s = {t_end}
dt_ms = 0.5
control_dt_ms = 1.0
engine = "numpy"
chunk_size = {chunk}

[base.vehicle]
sprung_mass_kg = 320
[base.actuator]
delay_ms = 20
[base.controller]
name = "dd_smc"
design_delay_ms = 20
[base.road]
type = "iso8608"
road_class = "D"
method = "filtered"
speed_m_per_s = 20
seed = 5

[axes]
actuator.delay_ms = [0, 10, 20, 30]
vehicle.sprung_mass_kg = {{ distribution = "uniform", low = 280, high = 400 }}
road.seed = {{ distribution = "integers", low = 0, high = 1000 }}

[sampling]
samples = {samples}
seed = 11
"""


def tiny(tmp_path: Path, t_end: float = 0.3, chunk: int = 3, samples: int = 3, name="tiny.toml") -> Path:
    p = tmp_path / name
    p.write_text(TINY.format(t_end=t_end, chunk=chunk, samples=samples))
    return p


def test_in_process_rows_match_direct_simulation(tmp_path):
    study = load_study(tiny(tmp_path))
    res = run_sweep(study, tmp_path / "out", workers=1, progress=None)
    assert res.success and res.n_scenarios == 12 and res.n_chunks == 4 and res.n_run == 12
    table, manifest = read_results(tmp_path / "out")
    assert manifest["state"] == "complete" and manifest["completed"] == [0, 1, 2, 3]
    assert table.column("scenario").to_pylist() == list(range(12))
    plan = study.plan()
    scenarios = [study.build_scenario({k: v[i] for k, v in plan.columns.items()}) for i in range(12)]
    direct = simulate(scenarios, t_end=0.3, dt=5e-4, control_dt=1e-3, record=False)
    for m in study.metrics:
        np.testing.assert_allclose(table.column(m).to_numpy(), direct.summary[RUNNING_METRICS[m]],
                                   rtol=1e-12, atol=0)
    assert table.column("status").to_pylist() == list(direct.status)
    np.testing.assert_array_equal(table.column("vehicle.sprung_mass_kg").to_numpy(),
                                  plan.columns["vehicle.sprung_mass_kg"])
    assert table.schema.field("actuator.delay_ms").metadata == {b"unit": b"ms"}
    assert table.schema.field("body_acc_rms_m_s2").metadata == {b"unit": b"m/s^2"}


@pytest.mark.slow
def test_local_cluster_is_bit_identical_to_in_process(tmp_path):
    from distributed import LocalCluster

    study = load_study(tiny(tmp_path))
    ref = run_sweep(study, tmp_path / "local", workers=1, progress=None)
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        res = run_sweep(study, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=None)
    assert res.executor.startswith("dask cluster at tcp://")
    a = pq.read_table(ref.results_path)
    b = pq.read_table(res.results_path)
    assert a.equals(b)
    for m in study.metrics:   # bit for bit, not within a tolerance
        assert a.column(m).to_numpy().tobytes() == b.column(m).to_numpy().tobytes()
    assert ref.results_path.read_bytes() == res.results_path.read_bytes()


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_same_file(tmp_path):
    study_path = tiny(tmp_path, t_end=0.5, chunk=2, samples=3)   # 6 chunks of 2 scenarios
    study = load_study(study_path)
    ref = run_sweep(study, tmp_path / "ref", workers=1, progress=None)

    out = tmp_path / "killed"
    code = ("import sys; from mrsuspension.cli import main; "
            f"sys.exit(main(['sweep', {str(study_path)!r}, '--out', {str(out)!r}, '--workers', '1', "
            "'--quiet']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    chunk_dir = out / "chunks"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if chunk_dir.is_dir() and len(list(chunk_dir.glob("chunk-*.parquet"))) >= 2:
            break
        if proc.poll() is not None:
            pytest.fail(f"sweep ended before it could be killed: {proc.stderr.read().decode()}")
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    kept = sorted(chunk_dir.glob("chunk-*.parquet"))
    assert 2 <= len(kept) < 6, "the kill must land mid-run"
    assert not (out / "results.parquet").exists()
    mtimes = {p.name: p.stat().st_mtime_ns for p in kept}

    with pytest.raises(ValueError, match="already holds a sweep; pass --resume"):
        run_sweep(study, out, workers=1, progress=None)
    res = run_sweep(study, out, workers=1, resume=True, progress=None)
    assert res.n_skipped == 2 * len(kept) and res.n_run == 12 - 2 * len(kept)
    # Finished chunks were kept, not recomputed.
    assert {p.name: p.stat().st_mtime_ns for p in kept} == mtimes
    a = pq.read_table(ref.results_path)
    b = pq.read_table(res.results_path)
    assert b.column("scenario").to_pylist() == list(range(12))   # no duplicate, no missing row
    assert a.equals(b)
    assert ref.results_path.read_bytes() == res.results_path.read_bytes()


def test_resume_refuses_a_changed_study_and_reruns_a_damaged_chunk(tmp_path):
    study = load_study(tiny(tmp_path, samples=1))   # 4 scenarios, 2 chunks
    out = tmp_path / "out"
    run_sweep(study, out, workers=1, progress=None)
    changed = parse_study(tiny(tmp_path, samples=1, chunk=4, name="other.toml").read_text())
    with pytest.raises(ValueError, match="holds a sweep of a different study"):
        run_sweep(changed, out, resume=True, workers=1, progress=None)
    store = SweepStore(out)
    before = pq.read_table(store.results_path)
    store.chunk_path(1).write_bytes(b"not parquet")      # a damaged file
    (store.chunk_dir / "chunk-000000.parquet.tmp").write_bytes(b"partial")
    res = run_sweep(study, out, resume=True, workers=1, progress=None)
    assert res.n_run == 1 and res.n_skipped == 3
    assert not list(store.chunk_dir.glob("*.tmp"))
    assert pq.read_table(store.results_path).equals(before)


def test_resume_reruns_a_chunk_copied_from_another_study(tmp_path):
    """A chunk file of another sweep with the same chunk ranges (its scenario numbers match)
    was kept: rows of another study in the results, or a failed concatenation."""
    study = load_study(tiny(tmp_path, samples=1, chunk=2))      # 4 scenarios, 2 chunks
    out = tmp_path / "out"
    run_sweep(study, out, workers=1, progress=None)
    before = pq.read_table(SweepStore(out).results_path)
    other = parse_study(tiny(tmp_path, samples=1, chunk=2, name="other.toml").read_text()
                        .replace("seed = 11", "seed = 12"))
    run_sweep(other, tmp_path / "other", workers=1, progress=None)
    store = SweepStore(out)
    store.chunk_path(1).write_bytes(SweepStore(tmp_path / "other").chunk_path(1).read_bytes())
    store.results_path.unlink()                     # a partial sweep reads its chunks
    partial, _ = read_results(out)
    assert partial.equals(before.slice(0, 2))       # the foreign chunk left out
    res = run_sweep(study, out, resume=True, workers=1, progress=None)
    assert res.n_run == 2 and res.n_skipped == 2
    assert pq.read_table(store.results_path).equals(before)


def test_progress_reports_done_rate_and_eta():
    now = [0.0]
    out = io.StringIO()
    p = Progress(total=10, already=2, stream=out, interval=0.0, clock=lambda: now[0])
    now[0] = 2.0
    p.advance(4, diverged=1)
    line = out.getvalue().strip().splitlines()[-1]
    # 4 scenarios in 2 s this session: 2 scenarios/s; 4 left -> 2 s.
    assert line == "sweep: 6/10 scenarios (60.0 %), 2 scenarios/s, ETA 2s, 1 diverged"
    now[0] = 4.0
    p.advance(4)
    assert out.getvalue().strip().splitlines()[-1].startswith("sweep: 10/10 scenarios (100.0 %)")


def test_engine_option(monkeypatch):
    assert resolve_engine("numpy") == "numpy"
    monkeypatch.setattr(runner_mod, "numba_available", lambda: False)
    assert resolve_engine("auto") == "numpy"
    with pytest.raises(ValueError, match=r"`study.engine` = \"numba\" but the compiled kernel"):
        resolve_engine("numba")
    monkeypatch.setattr(runner_mod, "numba_available", lambda: True)
    assert resolve_engine("auto") == "numba"


def test_bad_run_arguments(tmp_path):
    study = load_study(tiny(tmp_path, samples=1))
    with pytest.raises(ValueError, match="`--workers` must be a positive integer"):
        run_sweep(study, tmp_path / "a", workers=0, progress=None)
    with pytest.raises(ValueError, match="give one of the two"):
        run_sweep(study, tmp_path / "b", workers=2, scheduler="tcp://127.0.0.1:1", progress=None)


def test_api_sweep_refuses_a_directory_another_live_run_writes(tmp_path, lock_held_elsewhere):
    """run_sweep from the API holds the directory's lock as the CLI does: a second
    live process writing into the same --out is refused before anything is written,
    and the same process holding the lock already (the CLI) nests."""
    from mrsuspension._files import DirectoryLock
    study = load_study(tiny(tmp_path, samples=1))
    out = tmp_path / "out"
    out.mkdir()
    pid = lock_held_elsewhere(out)
    with pytest.raises(ValueError, match=rf"`out` .* in use by another live run \(pid {pid}"):
        run_sweep(study, out, workers=1, progress=None)
    assert sorted(p.name for p in out.iterdir()) == [".mrsuspension.lock"]
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    outer = DirectoryLock(out)
    assert outer.acquire()
    try:
        assert run_sweep(study, out, workers=1, progress=None).success
        assert DirectoryLock._held[os.path.realpath(out)][1] == 1   # the sweep's hold has ended, ours not
    finally:
        outer.release()
    assert os.path.realpath(out) not in DirectoryLock._held


def test_cli_sweep_prints_json_summary_and_warnings(tmp_path):
    # design delay 14.5 ms is not a whole number of 1 ms samples: simulate warns, the sweep reports it.
    text = tiny(tmp_path, samples=1).read_text().replace("design_delay_ms = 20", "design_delay_ms = 14.5")
    text = text.replace("actuator.delay_ms = [0, 10, 20, 30]", "actuator.delay_ms = [0, 10]")
    path = tmp_path / "warn.toml"
    path.write_text(text)
    from mrsuspension.cli import main
    err = io.StringIO()
    old = sys.stderr
    sys.stderr = err
    try:
        import contextlib
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1"])
    finally:
        sys.stderr = old
    assert rc == 0
    summary = json.loads(buf.getvalue())
    assert summary["n_scenarios"] == 2 and summary["executor"] == "in-process"
    assert any("design_delay" in w and "rounded" in w for w in summary["warnings"])
    assert "sweep: 2/2 scenarios (100.0 %)" in err.getvalue()


@pytest.mark.slow
def test_example_study_runs_shortened(tmp_path):
    # The example as shipped, cut to 0.2 s and pinned to the numpy engine to keep the test short.
    import tomllib

    data = tomllib.loads((EXAMPLES / "study_robustness.toml").read_text())
    data["study"].update(t_end_s=0.2, metrics_start_s=0.0, engine="numpy")
    study = parse_study(data)
    res = run_sweep(study, tmp_path / "example", workers=1, progress=None)
    assert res.success and res.n_scenarios == 36 and res.n_diverged == 0
    table = pq.read_table(res.results_path)
    assert table.num_rows == 36 and set(table.column_names) >= {
        "actuator.delay_ms", "controller.design_delay_ms", "vehicle.sprung_mass_kg", "body_acc_rms_m_s2"}
    # The stored study file is the study that ran (it was given as a mapping here).
    assert load_study(tmp_path / "example" / "study.toml").digest == study.digest
