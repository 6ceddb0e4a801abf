"""What a third channel costs: the compiled kernels at n = 2 and 3 against the 2-channel ones.

One seeded batch of 3-channel problems (:func:`solvers.nchannel.random_problem_n`) and, as the
2-channel batch, the same problems restricted to their first two channels (same weights,
commands, boxes, masses and ``e_max``). Each kernel solves its whole batch inside one compiled
loop (no interpreter between solves, the arrays of the n-channel kernels allocated once
before it), cold-started as the solvers start; the per-solve time of a repeat is its wall time
over the batch size, and the figure kept is the median over the repeats. Timings depend on the
machine and its load: they are measurements to report, never to assert on.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np

from solvers import exact, pnn, pnn_paper
from solvers.nchannel import ProblemN, exact_packed_n, exact_work_size, random_problem_n
from solvers.pnn_n import (
    cold_start_n,
    paper_work_size,
    pnn_work_size,
    solve_packed_n,
    solve_paper_packed_n,
)

__all__ = ["ChannelTiming", "bench_channels"]


@dataclass(frozen=True)
class ChannelTiming:
    """Median per-solve times in nanoseconds, and the steps the networks took.

    ``*_2ch`` are the 2-channel kernels (:func:`solvers.exact.exact_kernel`,
    :func:`solvers.pnn.solve_packed`, :func:`solvers.pnn_paper.solve_packed`) on the 2-channel
    batch, ``*_n2`` the n-channel kernels on the same batch, ``*_n3`` the n-channel kernels on
    the 3-channel batch. ``*_steps_*`` are the networks' total steps over the batch.
    """

    n_problems: int
    seed: int
    repeats: int
    exact_2ch: float
    exact_n2: float
    exact_n3: float
    pnn_2ch: float
    pnn_n2: float
    pnn_n3: float
    paper_2ch: float
    paper_n2: float
    paper_n3: float
    pnn_steps_2: int
    pnn_steps_3: int
    paper_steps_2: int
    paper_steps_3: int

    @property
    def exact_ratio(self) -> float:
        """n-channel oracle at n = 3 over the 2-channel oracle, per solve."""
        return self.exact_n3 / self.exact_2ch

    @property
    def pnn_ratio(self) -> float:
        """n-channel preconditioned network at n = 3 over the 2-channel one, per solve."""
        return self.pnn_n3 / self.pnn_2ch

    @property
    def paper_ratio(self) -> float:
        """n-channel paper network at n = 3 over the 2-channel one, per solve."""
        return self.paper_n3 / self.paper_2ch

    @property
    def pnn_step_ratio(self) -> float:
        """The same per network step (the 3-channel problems may need more or fewer steps)."""
        return (self.pnn_n3 / max(self.pnn_steps_3, 1)) / (self.pnn_2ch / max(self.pnn_steps_2, 1))

    @property
    def paper_step_ratio(self) -> float:
        """:attr:`pnn_step_ratio` for the paper's network."""
        return (self.paper_n3 / max(self.paper_steps_3, 1)) / (
            self.paper_2ch / max(self.paper_steps_2, 1)
        )


@numba.njit(cache=True)
def _exact_2ch(D):
    acc = 0.0
    for j in range(D.shape[0]):
        u, q, y, code, it = exact.exact_kernel(D[j])
        acc += u + code
    return acc, 0


@numba.njit(cache=True)
def _exact_n(D, rho, work):
    acc = 0.0
    for j in range(D.shape[0]):
        y, code, it = exact_packed_n(D[j], rho, work)
        acc += rho[0] + code
    return acc, 0


@numba.njit(cache=True)
def _pnn_2ch(D, h, max_iter, tol, paper):
    acc = 0.0
    steps = 0
    for j in range(D.shape[0]):
        r0, r1, y0 = pnn.cold_start(D[j])
        if paper:
            u, q, y, it, res = pnn_paper.solve_packed(D[j], r0, r1, y0, h, max_iter, tol)
        else:
            u, q, y, it, res = pnn.solve_packed(D[j], r0, r1, y0, h, max_iter, tol, True)
        acc += u
        steps += max(it, 0)
    return acc, steps


@numba.njit(cache=True)
def _pnn_n(D, r, work, h, max_iter, tol, paper):
    acc = 0.0
    steps = 0
    for j in range(D.shape[0]):
        y0 = cold_start_n(D[j], r)
        if paper:
            y, it, res = solve_paper_packed_n(D[j], r, y0, h, max_iter, tol, work)
        else:
            y, it, res = solve_packed_n(D[j], r, y0, h, max_iter, tol, True, work)
        acc += r[0]
        steps += max(it, 0)
    return acc, steps


def _batches(n_problems: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    three = [random_problem_n(rng, 3) for _ in range(n_problems)]
    two = [
        ProblemN(p.lam1[:2], p.lam2[:2], p.c[:2], p.v[:2], p.lo[:2], p.hi[:2], p.m[:2], p.e_max)
        for p in three
    ]
    return np.stack([p.packed for p in two]), np.stack([p.packed for p in three])


def _medians(runs: dict, n: int, repeats: int) -> tuple[dict[str, float], dict[str, int]]:
    """Median ns per solve of each run; the runs interleaved so a change of load hits all."""
    for run in runs.values():
        run()  # compile or load, and warm the caches
    times: dict[str, list[float]] = {k: [] for k in runs}
    steps: dict[str, int] = {}
    for _ in range(repeats):
        for key, run in runs.items():
            t0 = time.perf_counter_ns()
            _, steps[key] = run()
            times[key].append((time.perf_counter_ns() - t0) / n)
    return {k: float(np.median(v)) for k, v in times.items()}, steps


def bench_channels(n_problems: int = 2000, seed: int = 0, repeats: int = 7) -> ChannelTiming:
    """Time the oracle and both networks at n = 2 and 3 against the 2-channel kernels.

    Parameters
    ----------
    n_problems : int
        Problems in the batch.
    seed : int
        Seed of the batch.
    repeats : int
        Timed passes over the batch per kernel; the median is kept.
    """
    D2, D3 = _batches(n_problems, seed)
    h, budget, tol = 0.5, 20_000, 1e-12  # PNNSolver's defaults
    hp, budget_p, tol_p = pnn_paper.STEP, round(pnn_paper.PAPER_FAST_TIME / pnn_paper.STEP), 1e-12
    runs = {
        "exact_2ch": lambda: _exact_2ch(D2),
        "pnn_2ch": lambda: _pnn_2ch(D2, h, budget, tol, False),
        "paper_2ch": lambda: _pnn_2ch(D2, hp, budget_p, tol_p, True),
    }
    for n, D in ((2, D2), (3, D3)):
        rho, w = (
            np.empty(n),
            np.empty(max(pnn_work_size(n), paper_work_size(n), exact_work_size(n))),
        )
        runs[f"exact_n{n}"] = lambda D=D, r=rho, w=w: _exact_n(D, r, w)
        runs[f"pnn_n{n}"] = lambda D=D, r=rho, w=w: _pnn_n(D, r, w, h, budget, tol, False)
        runs[f"paper_n{n}"] = lambda D=D, r=rho, w=w: _pnn_n(D, r, w, hp, budget_p, tol_p, True)
    ns, steps = _medians(runs, n_problems, repeats)
    return ChannelTiming(
        n_problems,
        seed,
        repeats,
        **ns,
        pnn_steps_2=steps["pnn_n2"],
        pnn_steps_3=steps["pnn_n3"],
        paper_steps_2=steps["paper_n2"],
        paper_steps_3=steps["paper_n3"],
    )
