"""The n-channel solvers (pnn_n, conic_n, check_n, registry_n, verify_n) against references.

n = 2 against the 2-channel solvers, check and verify (same data, so the same answers); n = 3
against the exact oracle; the check and the registry against deliberately wrong answers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import Problem, make_solver
from solvers.check import check_kernel
from solvers.check_n import check_kernel_n, verdict_n
from solvers.errors import InvalidSettings, UnknownSolver
from solvers.instances import instance_set
from solvers.nchannel import ProblemN, SolutionN, random_problem_n, solve_exact_n
from solvers.packed_n import prescale_n, rho_scales_n
from solvers.problem import Status
from solvers.registry_n import (
    available_solvers_n,
    make_solver_n,
    register_solver_n,
    solve_n,
    unregister_solver_n,
)
from solvers.scaling import prescale
from solvers.verify import generate, run_verify
from solvers.verify_n import generate_n, reference_n, run_verify_n
from study.cli import main

# (a) At n = 2 every n-channel kernel performs the 2-channel kernel's floating-point operations
# in the same order (a channel loop accumulating from 0 where those write a two-term sum; no
# fast-math, so the compiler may not reorder them): measured bit for bit on 800 problems. A
# network's answer is allowed its own stopping tolerance, tol (1 + |rho|) with tol = 1e-12, so
# that a one-ulp difference of a compiled sum, which could move the stop by one step, would
# not fail, while a channel's term dropped or mixed up (what a generalisation gets wrong) is
# orders of magnitude larger.
NET_TOL = 1e-12
# The conic back-ends are handed the same data at n = 2 (measured: the same bits); their own
# stopping tolerances are about 1e-8, and 1e-9 of the channel scale is below that.
CONIC_SAME_RTOL = 1e-9
# (b) At n = 3 a converged network's residual is at most 1e-12 in nondimensional units, where
# its rates are of order one, so its point is within about 1e-12 of the channel's scale from
# the optimum (measured worst over 300 seeded problems: 8.0e-12 pnn, 1.2e-11 pnn-paper);
# 1e-9 leaves a factor of 80.
NET_RHO_RTOL = 1e-9
# Interior-point methods stop at a relative gap of ~1e-8; the objective is strongly convex,
# so the point is off by up to ~sqrt(gap) ~ 1e-4 of its scale (measured worst over 80 problems
# at n = 3: qoco 4.8e-4, Clarabel 1.3e-4, ECOS 4.4e-5, SCS at 1e-8 1.0e-7); 2e-3 allows 4x.
CONIC_RHO_RTOL = 2e-3


def _two_channel_problems() -> list[Problem]:
    return [p for _, p in instance_set(n_per_case=15, seed=11)] + [
        p for _, p in generate(150, seed=4)
    ]


def _close(got, want, rtol: float, scale) -> bool:
    got, want = np.asarray(got, float), np.asarray(want, float)
    same = (got == want) | (np.isnan(got) & np.isnan(want))  # NaN where none, inf: no Slater
    finite = np.isfinite(want) & np.isfinite(got)
    diff = np.abs(np.where(finite, got, 0.0) - np.where(finite, want, 0.0))
    near = diff <= rtol * (1.0 + np.abs(np.where(finite, scale, 0.0)))
    return bool(np.all(same | (finite & near)))


# -- (a) n = 2: the 2-channel answers -----------------------------------------------------
def test_the_packed_layout_and_the_scaling_are_the_two_channel_ones_at_n2():
    for p in _two_channel_problems()[:120]:
        q = ProblemN.from_problem(p)
        assert np.array_equal(q.packed, p.packed)
        ds, s = np.empty(11), np.empty(2)
        c_j, c_e = prescale_n(q.packed, ds, s)
        want = prescale(p.packed)
        assert np.array_equal(ds, want[0], equal_nan=True)
        assert (s[0], s[1], c_j, c_e) == want[1:]


@pytest.mark.parametrize("name", ["exact", "pnn", "pnn-paper"])
def test_exact_and_both_networks_give_the_two_channel_answers_at_n2(name):
    two, many = make_solver(name), make_solver_n(name)
    statuses = set()
    for p in _two_channel_problems():
        want = two.solve(p)
        got = many.solve(ProblemN.from_problem(p))
        assert got.status is want.status, (name, p, got.message, want.message)
        assert got.raw_status == want.raw_status
        statuses.add(got.status)
        tol = 0.0 if name == "exact" else NET_TOL
        assert _close(got.rho, want.rho, tol, want.rho), (name, got.rho, want.rho)
        if want.status is Status.OPTIMAL:
            assert _close(got.multiplier, want.y, tol, want.y)
    assert {Status.OPTIMAL, Status.INFEASIBLE} <= statuses  # both kinds were exercised
    if name == "pnn-paper":
        assert Status.MAX_ITERATIONS in statuses


@pytest.mark.parametrize(
    "name", [n for n in available_solvers_n() if n not in ("exact", "pnn", "pnn-paper")]
)
def test_every_conic_back_end_gives_the_two_channel_answers_at_n2(name):
    two, many = make_solver(name), make_solver_n(name)
    for p in _two_channel_problems()[::3]:
        want = two.solve(p)
        got = many.solve(ProblemN.from_problem(p))
        assert got.status is want.status, (name, p)
        assert _close(got.rho, want.rho, CONIC_SAME_RTOL, want.rho), (name, got.rho, want.rho)


def test_the_check_gives_the_two_channel_figures_at_n2():
    rng = np.random.default_rng(5)
    for p in _two_channel_problems()[:200]:
        y_ref = solve_exact_n(ProblemN.from_problem(p)).multiplier
        for _ in range(3):
            r = rng.normal(0.0, 1.0, 2)
            y = abs(float(rng.normal()))
            assert check_kernel_n(p.packed, r, y, y_ref) == check_kernel(
                p.packed, r[0], r[1], y, y_ref
            )


# -- (b) n = 3: the oracle's optimum ------------------------------------------------------
def _three_channel_problems(k: int = 150) -> list[ProblemN]:
    rng = np.random.default_rng(7)
    return [random_problem_n(rng, 3) for _ in range(k)]


@pytest.mark.parametrize("name", ["pnn", "pnn-paper"])
def test_both_networks_reach_the_oracles_optimum_at_n3(name):
    solver = make_solver_n(name)
    converged = 0
    problems = _three_channel_problems()
    for p in problems:
        want = solve_exact_n(p)
        got = solver.solve(p)
        if want.status is Status.INFEASIBLE:
            assert got.status is Status.INFEASIBLE
            continue
        if got.status is Status.MAX_ITERATIONS and name == "pnn-paper":
            continue  # the paper's network out of its period's fast time: a finding, not here
        assert got.status is Status.OPTIMAL, (name, p, got.message)
        converged += 1
        scale = np.empty(3)
        rho_scales_n(p.packed, scale)
        assert np.all(np.abs(got.rho - want.rho) <= NET_RHO_RTOL * scale), (got.rho, want.rho)
    assert converged >= 0.9 * len(problems)


@pytest.mark.parametrize(
    "name", [n for n in available_solvers_n() if n not in ("exact", "pnn", "pnn-paper")]
)
def test_every_conic_back_end_reaches_the_oracles_optimum_at_n3(name):
    solver = make_solver_n(name)
    for p in _three_channel_problems(40):
        want = solve_exact_n(p)
        got = solver.solve(p)
        assert got.status is want.status, (name, got.message)
        if want.status is Status.OPTIMAL:
            scale = np.empty(3)
            rho_scales_n(p.packed, scale)
            assert np.all(np.abs(got.rho - want.rho) <= CONIC_RHO_RTOL * scale)


# -- the check and the registry can fail --------------------------------------------------
def _circle(n: int = 3) -> ProblemN:
    # by hand: minimise |rho - (3, 4, 0)|^2 / 2 on |rho|^2 <= 1 (m = 2): rho = (3, 4, 0) /
    # (1 + 2 mu) on the sphere, so 5 / (1 + 2 mu) = 1: rho = (0.6, 0.8, 0), mu = 2
    return ProblemN([1] * n, [0] * n, [3, 4] + [0] * (n - 2), [0] * n, [-9] * n, [9] * n,
                    [2] * n, 1.0)  # fmt: skip


def test_the_hand_case_at_n3():
    s = solve_n(_circle())
    assert s.status is Status.OPTIMAL
    assert np.allclose(s.rho, [0.6, 0.8, 0.0], rtol=0, atol=1e-15)
    assert abs(s.multiplier - 2.0) <= 1e-14  # a few ulps of the closed form


class _Origin:
    def solve(self, problem, warm_start=None):
        return SolutionN(Status.OPTIMAL, np.zeros(problem.n), 0.0, 0)


class _SaysInfeasible:
    def solve(self, problem, warm_start=None):
        return SolutionN(Status.INFEASIBLE, np.full(problem.n, math.nan), math.nan, 0)


class _Raises:
    def solve(self, problem, warm_start=None):
        raise RuntimeError("boom")


class _TwoNumbers:
    def solve(self, problem, warm_start=None):
        return SolutionN(Status.OPTIMAL, np.zeros(2), 0.0, 0)


@pytest.fixture
def wrong_solvers():
    solvers = {"t-origin": _Origin, "t-infeasible": _SaysInfeasible, "t-raises": _Raises,
               "t-two": _TwoNumbers}  # fmt: skip
    for name, cls in solvers.items():
        register_solver_n(name, cls, replace=True)
    yield list(solvers)
    for name in solvers:
        unregister_solver_n(name)


def test_the_registry_checks_every_answer(wrong_solvers):
    p = _circle()
    origin = solve_n(p, "t-origin")
    assert (origin.raw_status, origin.status) == ("optimal", Status.INACCURATE)
    assert origin.claimed_status == "optimal" and origin.rel_gap > 0.1
    said = solve_n(p, "t-infeasible")
    assert (said.raw_status, said.status) == ("infeasible", Status.ERROR)
    raised = solve_n(p, "t-raises")
    assert raised.status is Status.ERROR and "RuntimeError: boom" in raised.message
    two = solve_n(p, "t-two")
    assert two.status is Status.ERROR and two.raw_status == "malformed"
    # optimal claimed on an infeasible problem: the certificate wins
    bad = ProblemN([1] * 3, [0] * 3, [0] * 3, [0] * 3, [1] * 3, [2] * 3, [2] * 3, 1.0)
    assert solve_n(bad, "t-origin").status is Status.INFEASIBLE
    assert "t-origin" in available_solvers_n()


def test_the_registry_refuses_bad_names_and_settings():
    with pytest.raises(UnknownSolver, match="did you mean 'pnn'"):
        make_solver_n("pnm")
    with pytest.raises(InvalidSettings, match="step"):
        make_solver_n("pnn", step=2.0)
    with pytest.raises(InvalidSettings, match="built-in"):
        register_solver_n("exact", _Origin)


def test_the_cheap_names_are_the_n_channel_builtins():
    from solvers.names import BUILTIN_SOLVER_NAMES_N
    from solvers.registry_n import SOLVER_NAMES_N

    assert BUILTIN_SOLVER_NAMES_N == SOLVER_NAMES_N


def test_verdict_n_keeps_a_right_answer():
    p = _circle()
    s = verdict_n(p, solve_exact_n(p), "exact")
    assert s.status is Status.OPTIMAL and s.rel_gap <= 1e-12 and s.rel_violation == 0.0


# -- verify --channels ----------------------------------------------------------------------
def test_verify_at_n2_is_the_two_channel_verify():
    names = ["exact", "pnn"]
    a = run_verify(60, 3, names)
    b = run_verify_n(60, 2, 3, names)
    cols = [c for c in a.table.columns if c != "us_per_solve"]
    assert a.table[cols].equals(b.table[cols])
    assert a.by_category.equals(b.by_category)


def test_verify_n3_categories_and_judge(wrong_solvers):
    problems = generate_n(60, 3, seed=2)
    cats = [c for c, _ in problems]
    assert set(cats) == {"random", "badly_scaled", "wide", "degenerate", "infeasible"}
    assert all(p.n == 3 for _, p in problems)
    ref, _ = reference_n([p for _, p in problems])
    infeasible = [not f for c, f in zip(cats, ref.feasible, strict=True) if c == "infeasible"]
    assert all(infeasible)
    r = run_verify_n(60, 3, 2, ["exact", "t-origin", "t-infeasible"], slow_count=60)
    target = dict(zip(r.table["solver"], r.table["target"], strict=True))
    assert target["exact"] == "met"
    assert target["t-origin"].startswith("NOT met")
    assert target["t-infeasible"].startswith("NOT met: false_infeasible")


def test_verify_channels_on_the_command_line(capsys):
    assert main(["verify", "--channels", "3", "--instances", "15", "--solvers", "exact"]) == 0
    assert "15 problems with 3 channels" in capsys.readouterr().out
    for bad in ("1", "two"):
        assert main(["verify", "--channels", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--channels" in err[0], err


def test_bench_channels_returns_its_figures():
    from solvers import ChannelTiming, bench_channels

    t = bench_channels(20, seed=1, repeats=1)
    assert isinstance(t, ChannelTiming) and t.n_problems == 20
    for v in (t.exact_ratio, t.pnn_ratio, t.paper_ratio, t.pnn_step_ratio):
        assert math.isfinite(v) and v > 0.0
    assert t.pnn_steps_2 > 0 and t.paper_steps_3 > 0
