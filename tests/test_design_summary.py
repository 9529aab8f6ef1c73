"""The report's critical-delay table (plain data)."""
from __future__ import annotations

import json

import pytest

from mrsuspension.design.summary import critical_delay_table


@pytest.mark.slow
def test_critical_delay_table_is_plain_consistent_data():
    t = critical_delay_table()
    json.dumps(t, allow_nan=False)           # plain data: the report renders it as is
    rows = t["rows"]
    keys = {"quantity", "method", "ours_ms", "paper_ms", "status", "delay_independent", "note"}
    assert all(keys <= set(r) for r in rows)
    assert rows[0]["paper_ms"] == 32.4       # Section V
    by = {(r["quantity"], r["method"]): r for r in rows}
    eq19 = by[("LMI critical delay, K designed", "repaired Eq. 19 (T = L), nominal")]
    assert eq19["status"] == "ok" and 0 < eq19["ours_ms"] < 32.4
    # Controller I with tau_d fixed: exact channel margin == collocation cross-check
    q = "exact margin of the loop: Controller I, tau_d = 28 ms"
    exact = by[(q, "exact channel margin")]["ours_ms"]
    spec = [r for r in rows if r["quantity"] == q and r["method"].startswith("rightmost")][0]
    assert spec["ours_ms"] == pytest.approx(exact, abs=2e-3)
    # every controller loop is listed
    loops = [r for r in rows if r["quantity"].startswith("exact margin of the loop")]
    assert len(loops) == 6
    assert t["sdp_solves"] > 0
