"""The clairvoyant optimal bound (mrsuspension.optimal.bound).

References: the bound is the minimum of the cost over every current history,
so it lies at or below every causal controller on the same record (a
property of the definition; Poussot-Vassal et al., Annual Reviews in Control
2012, Section 4); with an ideal unconstrained force actuator and no delay the
problem is a linear-quadratic one whose optimum with the road known is one
linear solve (finite-horizon LQ, e.g. Anderson & Moore, "Optimal Control:
Linear Quadratic Methods", 1990), computed here independently from the
exact discretisation of Eq. 4 (scipy.linalg.expm).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from mrsuspension.errors import ParameterError
from mrsuspension.model import state_space
from mrsuspension.optimal.bound import (DEFAULT_STARTS, BoundSolverError, CostWeights, builtin_controllers, gap_table,
                                        optimal_bound, replay)
from mrsuspension.params import Actuator, Vehicle
from mrsuspension.roads import Bump, make_road
from mrsuspension.simulate import Scenario

# The compiled kernel (cached after its first compile) for the simulations; the NLP interpreted
# (the tests that are refused or stopped before IPOPT iterates: nothing to compile).
FAST = dict(engine="numba", jit=False)
# The tests that solve: the NLP compiled (the default wherever a C compiler is, and the
# product's path), kept in the module's own cache (`nlp_cache`). Measured on the 2-core
# machine (0.3 s ISO-B record, 0.2 ms substeps, two starts): IPOPT 10.9 s interpreted
# (4.8 s of it expanding the NLP to SX), 5.5 s compiled with the compile, 0.8 s loaded
# from the cache; FATROP 11.6 s interpreted, 5.7 s compiled. The interpreted NLP is
# the same NLP: test_new_ipopt_defaults_and_cached_nlp_match_the_earlier_settings
# checks the two against each other.
SOLVE = dict(engine="numba", jit=True)


@pytest.fixture(scope="module")
def nlp_cache(tmp_path_factory):
    """One compiled-NLP cache (``XDG_CACHE_HOME``) for the module's solving tests: the
    bound and FATROP tests on one record solve the same IPOPT NLP (the NLP does not
    depend on the starts: test_the_compiled_nlp_does_not_depend_on_the_starts_...), so
    it is compiled once; not the user's ``~/.cache``."""
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("nlp_cache")))
    yield
    mp.undo()


def _scenario(road, delay=0.028, layout="replace"):
    return Scenario(road=road, actuator=Actuator(delay=delay), passive_damping=layout == "parallel")


# --- bad input, before any solve ---------------------------------------------------------------

@pytest.mark.parametrize("text, match", [
    ("body_acc=-1", "cannot be negative"), ("comfort=1", "NAME=VALUE"), ("body_acc=0", "at least one"),
    ("body_acc=x", "must be a number"), ("body_acc=1,body_acc=2", "twice"), ("body_acc=nan", "finite")])
def test_bad_weight_is_named(text, match):
    with pytest.raises(ParameterError, match=match):
        CostWeights.parse(text)


def test_overlong_horizon_and_short_record_are_refused():
    sc = _scenario(Bump())
    with pytest.raises(ParameterError, match="limited to"):
        optimal_bound(sc, t_end=25.0, **FAST)
    with pytest.raises(ParameterError, match="longer than the delay"):
        optimal_bound(sc, t_end=0.02, **FAST)
    with pytest.raises(ParameterError, match="whole number of substeps"):
        optimal_bound(_scenario(Bump(), delay=0.0283), t_end=0.2, **FAST)
    with pytest.raises(ParameterError, match="not registered"):
        optimal_bound(sc, t_end=0.2, starts=["nope"], **FAST)


def test_ideal_actuator_bad_starts_are_refused_before_the_nlp_is_built(monkeypatch):
    # A current law as a start of the ideal force actuator was refused only once the NLP had
    # been built (seconds to compile); a non-finite constant force reached IPOPT as NaN.
    from mrsuspension.optimal import bound as bound_module

    def no_build(*a, **k):
        raise AssertionError("the NLP was built before the arguments were checked")
    monkeypatch.setattr(bound_module._Setup, "ipopt_solvers", no_build)
    sc = Scenario(road=Bump(), actuator=Actuator(delay=0.0), ideal_actuator=True)
    with pytest.raises(ParameterError, match="'pred_lqr' commands a current"):
        optimal_bound(sc, t_end=0.2, starts=["constant", "pred_lqr"], **FAST)
    with pytest.raises(ParameterError, match="constant_current"):
        optimal_bound(sc, t_end=0.2, starts=["constant"], constant_current=float("nan"), **FAST)


# --- the bound against every built-in controller, and its replay ------------------------------

RECORDS = [("bump", Bump(speed=20.0, start=0.05), 0.3),
           ("iso-B seed 100", make_road("iso-B", speed=20.0, seed=100), 0.3),
           ("iso-C seed 101", make_road("iso-C", speed=15.0, seed=101), 0.3)]


@pytest.mark.slow
@pytest.mark.parametrize("label, road, t_end", RECORDS, ids=[r[0] for r in RECORDS])
def test_bound_is_below_every_builtin_controller_and_replays(label, road, t_end, nlp_cache):
    sc = _scenario(road)
    # 0.2 ms substeps: on records this short the default 0.5 ms replays within 0.1-1.1 %.
    res = optimal_bound(sc, t_end=t_end, substep=2e-4, **SOLVE)
    assert res.success and res.label == "best found"
    assert res.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level", "start_kept")
    assert {s.name for s in res.starts} == set(DEFAULT_STARTS)   # the controllers below are not all starts
    assert np.all((res.current >= 0) & (res.current <= sc.damper.max_current))
    # The commanded history replayed through the simulator at its plant step (dt = 0.1 ms,
    # against the transcription's 0.5 ms RK4 substeps) gives the bound's metrics within 1 %.
    check = replay(res, engine="numba")
    assert check.success, check.message
    rows = gap_table(res, reference=check.metrics, engine="numba")
    names = {r["controller"] for r in rows}
    assert names == set(builtin_controllers())
    for r in rows:
        assert r["status"] == "ok"
        if r["car"] == "c_s alone":
            continue  # the passive car has no MR damper: another plant, reported, not bounded
        assert r["gap_body_acc_rms_m_s2"] >= 0.0, (label, r["controller"], r["gap_body_acc_rms_m_s2"])


def test_solver_failure_names_the_status_and_keeps_the_best_iterate():
    res = optimal_bound(_scenario(make_road("iso-B", seed=100, speed=20.0)), t_end=0.1, starts=["constant"],
                        max_iter=1, **FAST)
    assert not res.success
    assert "Maximum_Iterations_Exceeded" in res.message
    assert np.all(np.isfinite(res.current)) and np.isfinite(res.cost)
    # Unsolved, the kept history is still never above its start's own history.
    assert res.cost <= min(st.start_cost for st in res.starts) * (1 + 1e-12)
    with pytest.raises(BoundSolverError, match="Maximum_Iterations_Exceeded") as info:
        res.raise_if_failed()
    assert info.value.result is res


# --- the linear-quadratic special case ---------------------------------------------------------

def _lq_reference(road, t_end, h, m, weights, vehicle):
    """Finite-horizon LQ optimum with the road known: exact ZOH/FOH discretisation of Eq. 4
    at the substep h, cost sampled like the bound's (every substep start and the last
    sample), force held over each controller sample of m substeps; one linear solve."""
    ss = state_space(vehicle)
    A, B, E = ss.A, ss.B[:, 0], ss.E[:, 0]
    n = 4
    MB = np.zeros((5, 5))
    MB[:4, :4], MB[:4, 4] = A, B
    Bd = expm(MB * h)[:4, 4]
    ME = np.zeros((6, 6))
    ME[:4, :4], ME[:4, 4], ME[4, 5] = A, E, 1.0 / h
    PE = expm(ME * h)
    Ad, G1, G2 = PE[:4, :4], PE[:4, 4], PE[:4, 5]
    K = int(round(t_end / h))
    N = K // m
    z = road.sample(K + 1, h)
    mb, kb, kt, cs = vehicle.sprung_mass, vehicle.spring_stiffness, vehicle.tire_stiffness, vehicle.passive_damping
    rows, rhs = [], []
    S, s = np.zeros((n, N)), np.zeros(n)
    wa, wd, wl = np.sqrt(weights)
    for k in range(K + 1):
        j = min(k // m, N - 1)
        eu = np.zeros(N)
        eu[j] = 1.0
        # a_b = -(k_b x1 + c_s x3 + u)/m_b, deflection x1, tyre load k_t (x0 - x1 - z_r) (Eq. 3-4).
        ca = np.array([0.0, -kb / mb, 0.0, -cs / mb])
        rows += [wa * (ca @ S - eu / mb), wd * S[1], wl * kt * (S[0] - S[1])]
        rhs += [-wa * (ca @ s), -wd * s[1], -wl * kt * (s[0] - s[1] - z[k])]
        if k < K:
            S = Ad @ S + np.outer(Bd, eu)
            s = Ad @ s + G1 * z[k] + G2 * (z[k + 1] - z[k])
    M, r = np.array(rows), np.array(rhs)
    u = np.linalg.solve(M.T @ M, M.T @ r)
    return u, float(np.sum((M @ u - r) ** 2) / (K + 1))


def test_ideal_force_actuator_without_delay_equals_the_lq_optimum():
    road = Bump(speed=20.0, start=0.02)
    veh = Vehicle()
    sc = Scenario(road=road, vehicle=veh, ideal_actuator=True, passive_damping=True)
    w = (1.0, 1e4, 1e-6)
    res = optimal_bound(sc, t_end=0.3, weights=CostWeights(body_acc=w[0], deflection=w[1], tire_load=w[2]),
                        starts=["constant"], **FAST)
    assert res.success
    u_ref, j_ref = _lq_reference(road, 0.3, 5e-4, 2, w, veh)
    # RK4 (the bound) against the exact discretisation: an O(h^4) difference at h = 0.5 ms.
    assert abs(res.cost - j_ref) / j_ref < 1e-3
    u = res.current[: u_ref.size]
    assert np.max(np.abs(u - u_ref)) < 1e-2 * np.max(np.abs(u_ref))


@pytest.mark.slow
def test_cli_bound_then_simulate_open_loop_reproduces_the_metrics(tmp_path, capsys):
    import json
    from mrsuspension.cli import main
    common = ["--road", "iso-B", "--speed", "20", "--t-end", "0.3", "--layout", "replace",
              "--delay-ms", "28", "--engine", "numba"]
    rc = main(["bound", *common, "--seed", "100", "--weight", "body_acc=1", "--starts", "constant,skyhook",
               "--substep", "2e-4",
               "--no-jit", "--no-gap", "--json", "--out", str(tmp_path)])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"body_acc_rms_m_s2", "tire_load_rms_N", "deflection_rms_m", "cost"} <= set(doc)
    head = (tmp_path / "current.csv").read_text().splitlines()[0]
    assert head == "time,current"
    rc = main(["simulate", "--controller", "open_loop", "--current-file", str(tmp_path / "current.csv"),
               *common, "--seeds", "100,", "--json"])
    assert rc == 0
    sim = json.loads(capsys.readouterr().out)["scenarios"][0]["metrics"]
    for key in ("body_acc_rms_m_s2", "tire_load_rms_N", "deflection_rms_m"):
        assert sim[key] == pytest.approx(doc[key], rel=1e-2), key


def test_cli_bad_weight_exits_2_before_solving(capsys):
    from mrsuspension.cli import main
    assert main(["bound", "--weight", "body_acc=-1"]) == 2
    err = capsys.readouterr().err
    assert "weight" in err and err.count("\n") == 1


# --- the starts solved side by side in forked workers -------------------------------------------

@pytest.mark.slow
def test_workers_give_the_same_bound_as_one_process(nlp_cache):
    """The forked workers solve the same NLP: the same history, cost and statuses."""
    sc = _scenario(make_road("iso-B", speed=20.0, seed=100))
    one = optimal_bound(sc, t_end=0.2, workers=1, **SOLVE)
    two = optimal_bound(sc, t_end=0.2, workers=2, **SOLVE)
    assert two.settings["workers"] == 2 and one.settings["workers"] == 1
    np.testing.assert_array_equal(one.current, two.current)
    assert [(s.name, s.cost, s.status, s.iterations) for s in one.starts] == \
        [(s.name, s.cost, s.status, s.iterations) for s in two.starts]


def test_failed_worker_is_replaced_by_solving_here():
    import os

    from mrsuspension.optimal.bound import _map_starts
    parent = os.getpid()

    def solve(i):
        if os.getpid() != parent:
            raise RuntimeError("worker broke")
        return i * i

    said = []
    assert _map_starts(solve, list(range(5)), 2, said.append) == [0, 1, 4, 9, 16]
    assert any("worker broke" in m for m in said)
    with pytest.raises(ParameterError, match="workers"):
        optimal_bound(_scenario(make_road("iso-B", seed=100, speed=20.0)), t_end=0.1, workers=0, **FAST)


# --- FATROP (the same NLP in stage form) against IPOPT, the reference -------------------------

@pytest.mark.slow
@pytest.mark.parametrize("label, road, t_end", RECORDS, ids=[r[0] for r in RECORDS])
def test_fatrop_matches_ipopt_and_replays(label, road, t_end, nlp_cache):
    """Reference: IPOPT on the same transcription (the bound's reference solver).

    FATROP solves the same NLP ordered stage by stage, so from the same start its
    cost lies within 0.5 % of IPOPT's; its history replays through the simulator
    with every weighted RMS within 1 %, like IPOPT's."""
    sc = _scenario(road)
    # 0.2 ms substeps: on records this short the default 0.5 ms replays within 0.1-1.1 %.
    kw = dict(t_end=t_end, substep=2e-4, starts=["constant", "skyhook"], workers=1, **SOLVE)
    ref = optimal_bound(sc, solver="ipopt", **kw)
    res = optimal_bound(sc, solver="fatrop", **kw)
    assert res.success and res.settings["solver"] == "fatrop"
    assert abs(res.cost - ref.cost) <= 0.005 * ref.cost, (res.cost, ref.cost)
    assert res.cost <= min(s.start_cost for s in res.starts) + 1e-12   # never above its starts
    check = replay(res, engine="numba")
    assert check.success, check.message      # every weighted RMS within 1 % (the cost within ~2 %)


def test_bad_solver_is_named():
    with pytest.raises(ParameterError, match="`solver` must be one of"):
        optimal_bound(_scenario(Bump()), t_end=0.2, solver="snopt", **FAST)


# --- IPOPT's options and the compiled-NLP cache -----------------------------------------------

@pytest.mark.parametrize("options, match", [
    ([("mu_init", 0.1)], "must be a dict"), ({"max_iter": 5}, "set by the bound"),
    ({"tol": 1e-3}, "set by the bound"), ({"mu_init": float("nan")}, "finite number"),
    ({"mu_init": None}, "string, integer or finite"), ({"": 1}, "option names")])
def test_bad_ipopt_options_are_named(options, match):
    with pytest.raises(ParameterError, match=match):
        optimal_bound(_scenario(Bump()), t_end=0.2, ipopt_options=options, **FAST)


@pytest.mark.slow
def test_new_ipopt_defaults_and_cached_nlp_match_the_earlier_settings(tmp_path, monkeypatch):
    """Reference: the earlier settings in the same run (IPOPT's default MUMPS work space,
    ``mumps_mem_percent`` 1000, and the NLP compiled for the solve): the 5 % work space
    and the compiled NLP loaded from the cache give the same iterations and the cost
    within 0.5 %, and the history replays within 1 %."""
    from mrsuspension.optimal.bound import jit_cache_dir
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    sc = _scenario(make_road("iso-B", speed=20.0, seed=100))
    kw = dict(t_end=0.3, substep=2e-4, workers=1, engine="numba", jit=True)
    old = optimal_bound(sc, ipopt_options={"mumps_mem_percent": 1000}, **kw)
    libs = sorted(jit_cache_dir().glob("nlp_*.so"))
    assert len(libs) == 1                               # compiled once, kept
    new = optimal_bound(sc, **kw)
    assert sorted(jit_cache_dir().glob("nlp_*.so")) == libs   # loaded, not compiled again
    assert new.success and old.success
    assert abs(new.cost - old.cost) <= 0.005 * old.cost, (new.cost, old.cost)
    assert [s.iterations for s in new.starts] == [s.iterations for s in old.starts]
    assert new.cost <= min(s.start_cost for s in new.starts) + 1e-12
    check = replay(new, engine="numba")
    assert check.success, check.message
    # The interpreted NLP (no compiler) is the same NLP: the same cost within 0.5 %.
    plain = optimal_bound(sc, **{**kw, "jit": False})
    assert abs(plain.cost - new.cost) <= 0.005 * new.cost, (plain.cost, new.cost)


def test_the_compiled_nlp_does_not_depend_on_the_starts_and_can_be_prepared(tmp_path, monkeypatch):
    """``prepare_bound`` compiles, without simulating, the NLP the bound solves: a bound
    after it compiles nothing (one cached library). The NLP's cost is J / j_ref with
    j_ref (the best start's cost) a parameter of the NLP, not a constant in it: a bound
    from other starts on the same record, whose best start and so j_ref differ
    (skyhook's history beats the constant current's here), loads that same library
    too, and its constant start reaches the first bound's optimum. (One compile of
    about 5 s serves the whole test.)"""
    from mrsuspension.optimal.bound import jit_cache_dir, prepare_bound
    sc = _scenario(make_road("iso-B", speed=20.0, seed=100))
    kw = dict(t_end=0.2, substep=2e-4, jit=True)
    run = dict(workers=1, engine="numba", **kw)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "prepared"))
    assert prepare_bound(sc, **kw) > 0
    libs = sorted(jit_cache_dir().glob("nlp_*.so"))
    assert len(libs) == 1
    one = optimal_bound(sc, starts=("constant",), **run)
    assert sorted(jit_cache_dir().glob("nlp_*.so")) == libs     # loaded, not compiled again
    two = optimal_bound(sc, starts=("constant", "skyhook"), **run)
    assert sorted(jit_cache_dir().glob("nlp_*.so")) == libs
    assert one.success and two.success
    by_name = {st.name: st for st in two.starts}
    assert by_name["skyhook"].start_cost < by_name["constant"].start_cost == one.starts[0].start_cost
    # The same optimum from the same start (IPOPT's tol = 1e-6 on the NLP, whose
    # scaling j_ref differs between the two bounds, so not iteration for iteration).
    assert by_name["constant"].cost == pytest.approx(one.starts[0].cost, rel=1e-5)
    with pytest.raises(ParameterError, match="weight"):
        prepare_bound(sc, t_end=0.2, weights="body_acc=-1")


#: The bound of the README record (ISO B, 20 m/s, seed 100, 5 s, 28 ms, layout replace,
#: body_acc=1) with the earlier IPOPT settings, measured on 2026-12-17 at commit d9cabbd:
#: ``mrsuspension bound --road iso-B --speed 20 --seed 100 --t-end 5 --layout replace
#: --delay-ms 28 --weight body_acc=1 --json`` (its "starts": skyhook 264 iterations,
#: pred_lqr 240).
README_RECORD_COST = 0.2411185923533857


@pytest.mark.slow
def test_readme_record_bound_matches_the_stored_earlier_cost():
    """Reference: :data:`README_RECORD_COST` (the earlier settings' IPOPT run, see there)."""
    sc = Scenario(road=make_road("iso-B", speed=20.0, seed=100), passive_damping=False,
                  actuator=Actuator(delay=0.028, max_delay=0.1))     # as the CLI builds it
    res = optimal_bound(sc, t_end=5.0, engine="numba")
    assert res.success
    assert abs(res.cost - README_RECORD_COST) <= 0.005 * README_RECORD_COST, res.cost
    assert res.cost <= min(s.start_cost for s in res.starts) + 1e-12
    check = replay(res, engine="numba")
    assert check.success, check.message
