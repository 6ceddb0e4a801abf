"""Every solver against hand-worked answers, the exact oracle and each other.

References: the hand derivations of ``conftest.HAND_CASES``; the exact oracle, itself checked
against the hand cases and against cvxpy-clarabel at tight tolerances; and properties every
answer must have (feasibility, KKT residuals, infeasibility reported as such).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from solvers import InvalidSettings, Status, UnknownSolver, available_solvers, make_solver, solve
from solvers.check import FEAS_RTOL
from solvers.instances import CASES, active_set, instance_set
from solvers.packed import objective_scale
from solvers.pnn import field

from .conftest import kkt_scale, make, problems

# Interior-point answers are accurate to about sqrt(tolerance) in rho along the active
# constraint (the objective is flat to first order there), so conic solvers are compared on rho
# at 1e-4 and on the objective at 1e-7 (relative to max(1, |J*|)) at their default tolerances.
CONIC = [
    s for s in ("clarabel", "cvxpy-clarabel", "cvxpy-ecos", "cvxpy-scs") if s in available_solvers()
]
# Tighter than this, Clarabel through cvxpy mostly stops at "AlmostSolved" on these problems.
TIGHT_CLARABEL = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)

INSTANCES = instance_set(n_per_case=300, seed=1)


def rel_gap(a: float, b: float) -> float:
    return abs(a - b) / max(1.0, abs(b))


# -- hand-worked cases -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["exact", "pnn", "pnn-reference", *CONIC])
def test_hand_cases(name, hand_case):
    case, p, rho_star, y_star = hand_case
    s = make_solver(name).solve(p)
    assert s.status is Status.OPTIMAL, s.message
    # exact and the PNN reach rounding level; interior-point methods sqrt(1e-8) of the
    # channel's scale in their nondimensional units (4 here: the reach sqrt(10) to a power of 2)
    tol = 1e-9 if name in ("exact", "pnn", "pnn-reference") else 4e-4
    np.testing.assert_allclose(s.rho, rho_star, atol=tol)
    assert s.y == pytest.approx(y_star, abs=tol * 10)
    assert active_set(p, make_solver("exact").solve(p)) == case


@pytest.mark.parametrize("name", ["exact", "pnn", "pnn-reference", *CONIC])
@pytest.mark.parametrize("overrides", [{"lo_u": 2.0}, {"e_max": -1.0}, {"lo_q": 1.0, "hi_q": 0.0}])
def test_hand_infeasible(name, overrides):
    s = make_solver(name).solve(make(**overrides))
    assert s.status is Status.INFEASIBLE
    assert math.isnan(s.u_o) and math.isnan(s.q_o)


def test_exact_without_slater_point():
    # lo_u = 1 and m_u/2 * 1 = e_max: the only feasible point is (1, 0); no finite multiplier.
    s = make_solver("exact").solve(make(lo_u=1.0, q_c=0.0))
    assert s.status is Status.OPTIMAL
    np.testing.assert_array_equal(s.rho, [1.0, 0.0])
    assert math.isinf(s.y)


# -- the oracle against an independent solver ------------------------------------------------
def test_exact_matches_tight_cvxpy_clarabel_on_every_case():
    cvx = make_solver("cvxpy-clarabel", **TIGHT_CLARABEL)
    exact = make_solver("exact")
    compared = dict.fromkeys(CASES, 0)
    for case, p in INSTANCES:
        e, c = exact.solve(p), cvx.solve(p)
        if c.status is not Status.OPTIMAL:
            continue
        assert e.status is Status.OPTIMAL
        # gap tolerance 1e-10: objective to 1e-7 (worst seen 2e-8, on badly scaled data) and
        # rho to 5e-5 relative (about sqrt(1e-10) times the conditioning; worst seen 2e-5)
        assert rel_gap(e.objective, c.objective) <= 1e-7
        np.testing.assert_allclose(e.rho, c.rho, atol=5e-5 * (1 + np.abs(e.rho)).max())
        # the oracle is never beaten, except by what the competitor's own violation buys:
        # |grad J| times a box violation (seen: 1e-11 from 1.3e-12), y times an energy violation
        # (seen: 2e-9 from 6e-14 at y = 3.4e4)
        slack = (
            np.abs(p.gradient(c.rho)).max() * c.max_violation + e.y * max(p.energy(c.rho), 0.0)
        ) * 10 + 1e-14
        assert e.objective <= c.objective + slack + 1e-13 * max(1.0, abs(c.objective))
        compared[case] += 1
    assert all(compared[c] >= 250 for c in CASES if c not in ("infeasible", "badly_scaled"))


def test_exact_kkt_at_machine_precision():
    exact = make_solver("exact")
    for _case, p in INSTANCES:
        s = exact.solve(p)
        if s.status is not Status.OPTIMAL or math.isinf(s.y):
            continue
        r = p.kkt_residuals(s.rho, s.y)
        scale = kkt_scale(p, s.rho, s.y)
        assert r.primal <= 1e-14 * (1.0 + p.e_max + abs(p.hi).min())
        assert r.dual <= 1e-13 * scale  # a few ulps of the largest term
        assert r.complementarity <= 1e-12 * (1.0 + s.y * (1.0 + p.e_max))


@given(problems(tiny=False))
@settings(max_examples=1500)
def test_exact_matches_clarabel_property(p):
    e = make_solver("exact").solve(p)
    c = solve(p, "clarabel")
    if e.status is Status.INFEASIBLE:
        assert c.status is not Status.OPTIMAL
        return
    assert e.status is Status.OPTIMAL
    if c.status is Status.OPTIMAL and math.isinf(e.y):
        # no Slater point (e_max = 0 with 0 in the box): degenerate for an IPM, which stops a few
        # 1e-6 away from the single feasible point (seen: gap 1.1e-6)
        assert rel_gap(c.objective, e.objective) <= 1e-4
    elif c.status is Status.OPTIMAL:
        # at its default tolerances (gap 1e-8) the IPM's objective is within 1e-5 either way on
        # data spread over six decades (seen: 1.1e-6 where the answer sits on a bound with a
        # zero multiplier and the curvatures differ 100-fold); the strict comparison is the
        # tight-tolerance test above. Relative to the objective's own scale at the point: where
        # J* = 0 an IPM stops 1e-4 of the channel's range away (seen: J = 1e-5 on a scale of 1e3)
        scale = max(1.0, objective_scale(p.packed, *c.rho))
        assert abs(c.objective - e.objective) <= 1e-5 * scale


# -- the PNN --------------------------------------------------------------------------------
@pytest.mark.parametrize("case", CASES)
def test_pnn_euler_agrees_with_exact(case):
    pnn, exact = make_solver("pnn"), make_solver("exact")
    for c, p in INSTANCES:
        if c != case:
            continue
        e, s = exact.solve(p), pnn.solve(p)
        if e.status is Status.INFEASIBLE:
            assert s.status is Status.INFEASIBLE
            continue
        assert s.status is Status.OPTIMAL, (p, s)
        assert rel_gap(s.objective, e.objective) <= 1e-8  # target is 1e-6
        assert s.rel_violation <= FEAS_RTOL
        assert s.extras["fast_time"] == pytest.approx(s.iterations * pnn.step)


def check_network_against_exact(p, name: str) -> None:
    """A PNN answer matches the oracle's (objective to 1e-8 relative, feasible to 1e-7)."""
    e = make_solver("exact").solve(p)
    s = solve(p, name)
    if e.status is Status.INFEASIBLE:
        assert s.status is Status.INFEASIBLE
        return
    if math.isinf(e.y):
        # no Slater point (e.g. e_max = 0 with 0 in the box): the network has no equilibrium,
        # y grows without bound; it must not claim a wrong optimum
        assert s.status is not Status.OPTIMAL or rel_gap(s.objective, e.objective) <= 1e-6
        return
    assert s.status is Status.OPTIMAL
    assert rel_gap(s.objective, e.objective) <= 1e-8
    assert s.rel_violation <= FEAS_RTOL


@given(problems())
@settings(max_examples=1500)
def test_pnn_euler_property(p):
    check_network_against_exact(p, "pnn")


@given(problems(spread=2.0, tiny=False))
@settings(max_examples=40)
def test_pnn_reference_integrator_agrees_with_exact(p):
    check_network_against_exact(p, "pnn-reference")


def test_both_integrators_follow_the_same_field():
    # Euler with a tiny step over a short horizon tracks the adaptive integrator of the same
    # field: the difference is O(h) (first-order method), here h = 1e-3.
    p = make(hi_u=0.5)
    ref = make_solver("pnn-reference")
    from solvers.pnn import euler_kernel

    r0, r1, y, _, _ = euler_kernel(p.packed, 0.0, 0.0, 0.0, 1e-3, 3000, 0.0, True)  # tau = 3
    from scipy.integrate import solve_ivp

    sol = solve_ivp(
        lambda t, v: field(p.packed, True, *v), (0.0, 3.0), [0.0, 0.0, 0.0], rtol=1e-11, atol=1e-13
    )
    np.testing.assert_allclose([r0, r1, y], sol.y[:, -1], atol=5e-3)
    assert ref.solve(p).status is Status.OPTIMAL


def test_field_vanishes_exactly_at_kkt_points():
    exact = make_solver("exact")
    for _c, p in INSTANCES[:600]:
        s = exact.solve(p)
        if s.status is not Status.OPTIMAL or math.isinf(s.y):
            continue
        for scaled in (True, False):
            f = field(p.packed, scaled, s.rho[0], s.rho[1], s.y)
            assert max(abs(v) for v in f[:2]) <= 1e-12 * kkt_scale(p, s.rho, s.y)


def test_pnn_warm_start_at_solution_needs_no_steps():
    p = make(hi_u=0.5)
    e = make_solver("exact").solve(p)
    s = make_solver("pnn").solve(p, warm_start=(e.rho, e.y))
    assert s.status is Status.OPTIMAL
    assert s.iterations <= 2
    cold = make_solver("pnn").solve(p)
    assert cold.iterations > 10 * max(s.iterations, 1)


def test_pnn_budget_exhausted_is_not_optimal():
    s = make_solver("pnn", max_iter=3).solve(make())
    assert s.status is Status.MAX_ITERATIONS
    assert s.iterations == 3


def test_unscaled_network_fails_where_scaling_succeeds():
    # curvature 100: forward Euler on the paper's network needs h < 2/100; h = 0.5 diverges.
    p = make(lam1_u=100.0, lam1_q=100.0, u_c=0.003, q_c=0.004, m_u=200.0, m_q=200.0, e_max=1e-3)
    assert make_solver("pnn", scaling=False, max_iter=5000).solve(p).status is not Status.OPTIMAL
    assert make_solver("pnn").solve(p).status is Status.OPTIMAL
    # with a step inside its stability limit 2/(L + y m) = 2/158 the paper's network gets there
    # too, in far more steps (7.8e5 here against about 100 scaled)
    slow = make_solver("pnn", scaling=False, step=0.01, max_iter=2_000_000).solve(p)
    exact = make_solver("exact").solve(p)
    assert slow.status is Status.OPTIMAL
    assert rel_gap(slow.objective, exact.objective) <= 1e-8
    assert slow.iterations > 1000 * make_solver("pnn").solve(p).iterations


@pytest.mark.parametrize(
    ("settings_", "match"),
    [
        ({"step": 0.0}, r"step must be in \(0, 1\]"),
        ({"max_iter": 0}, r"max_iter must be >= 1"),
        ({"tol": -1.0}, r"tol must be > 0"),
        ({"nonsense": 1}, r"pnn: .*nonsense"),
    ],
)
def test_pnn_bad_settings(settings_, match):
    with pytest.raises(InvalidSettings, match=match):
        make_solver("pnn", **settings_)


# -- conic solvers ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", CONIC)
def test_conic_solvers_on_well_scaled_cases(name):
    solver, exact = make_solver(name), make_solver("exact")
    ecos_misses = 0
    for case, p in INSTANCES:
        if case == "badly_scaled":
            continue
        e, s = exact.solve(p), solver.solve(p)
        if e.status is Status.INFEASIBLE:
            if name == "cvxpy-ecos" and s.status is Status.ERROR:
                # ECOS calls a few of these "unbounded", impossible for a strongly convex
                # objective: a wrong certificate, reported as error, never as optimal
                assert "unbounded" in s.message
                ecos_misses += 1
                continue
            assert s.status is Status.INFEASIBLE, (name, p, s)
            continue
        if s.status is Status.OPTIMAL:
            assert rel_gap(s.objective, e.objective) <= 1e-6
            assert s.rel_violation <= FEAS_RTOL
        else:
            assert s.status in (Status.INACCURATE, Status.MAX_ITERATIONS), s
    assert ecos_misses <= 10  # out of 300 infeasible instances (3 seen)


@pytest.mark.parametrize("name", ["exact", "pnn", *CONIC])
def test_no_solver_says_optimal_on_badly_scaled_infeasible(name):
    solver, exact = make_solver(name), make_solver("exact")
    for case, p in INSTANCES:
        if case == "badly_scaled" and exact.solve(p).status is Status.INFEASIBLE:
            assert solver.solve(p).status is not Status.OPTIMAL


def test_clarabel_update_path_matches_fresh_solver():
    reused, fresh = make_solver("clarabel"), make_solver("clarabel", reuse=False)
    for _case, p in INSTANCES[::7]:
        a, b = reused.solve(p), fresh.solve(p)
        assert a.status is b.status
        if a.ok:
            # equilibration off: update() carries no state between problems, so the reused solver
            # answers exactly as a fresh one (with it on, rho drifted by 2.8e-3)
            np.testing.assert_array_equal(a.rho, b.rho)


def test_clarabel_exception_becomes_error_status(monkeypatch):
    s = make_solver("clarabel")
    s.solve(make())

    class Boom:
        def update(self, **_):
            raise RuntimeError("simulated failure")

    monkeypatch.setattr(s.inner, "_solver", Boom())
    out = s.solve(make())
    assert out.status is Status.ERROR
    assert "simulated failure" in out.message


def test_cvxpy_exception_becomes_error_status(monkeypatch):
    s = make_solver("cvxpy-clarabel")
    import cvxpy as cp

    def boom(*_a, **_k):
        raise cp.error.SolverError("simulated failure")

    monkeypatch.setattr(s._problem, "solve", boom)
    out = s.solve(make())
    assert out.status is Status.ERROR
    assert "simulated failure" in out.message


def test_unknown_solver_and_setting():
    with pytest.raises(UnknownSolver, match=r"unknown solver 'gurobi'; available: exact"):
        make_solver("gurobi")
    with pytest.raises(InvalidSettings, match=r"clarabel has no setting 'bogus'"):
        make_solver("clarabel", bogus=1)
