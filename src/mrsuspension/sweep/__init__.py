"""Design studies at scale: study files, local and dask runners, Parquet storage, resume, reports.

* :func:`load_study` -- parse and validate a TOML study file (:mod:`.study`);
* :func:`run_sweep` -- run its scenarios in chunks, in process or on
  dask.distributed, writing each finished chunk to Parquet (:mod:`.runner`,
  :mod:`.store`);
* :func:`make_report` -- metric-against-parameter plots, a sensitivity
  ranking, the worst cases and diverged runs with the parameters that
  reproduce them (:mod:`.report`).
"""
from __future__ import annotations

from .runner import SweepResult, resolve_engine, run_chunk, run_sweep
from .store import SweepStore, read_results
from .study import Axis, Plan, Study, load_study, parse_study, study_to_toml

__all__ = ["load_study", "parse_study", "Study", "Axis", "Plan", "run_sweep", "run_chunk",
           "SweepResult", "resolve_engine", "SweepStore", "read_results", "study_to_toml",
           "make_report"]


def __getattr__(name: str):
    if name == "make_report":  # matplotlib only when a report is asked for
        from .report import make_report
        return make_report
    raise AttributeError(name)
