"""Both projection neural networks (23) for n channels: numba kernels on packed arrays.

The dynamics, stopping rules, steps and budgets are those of the 2-channel networks, with the
channel pair replaced by a loop over the n channels of :mod:`solvers.packed_n`'s layout:

* the project's preconditioned network (:mod:`solvers.pnn`, registry ``pnn``): forward Euler in
  fast time on the nondimensional problem (:func:`solvers.packed_n.prescale_n`), metric
  ``D = diag(1 / (L_i + y m_i))``, multiplier gain ``s = 0.5 / |d g(rho*(y)) / dy|`` over the
  free channels with the floor :data:`solvers.pnn._KAPPA_FLOOR`, infinite bounds replaced by
  ``reach + 1``, the projection refinement at a converged stop; defaults and validation are
  :class:`solvers.pnn.PNNSolver`'s;
* the paper's network (:mod:`solvers.pnn_paper`, registry ``pnn-paper``): ``D = I``, ``s = 1``
  on the raw data, classic RK4; defaults and validation are
  :class:`solvers.pnn_paper.PNNPaperSolver`'s.

The right-hand side is (23) with rho in R^n::

    d rho / d tau = -rho + P(rho - D (grad J(rho) + s grad g(rho) yh))               (23n)
    d yh  / d tau = -yh  + (yh + s g(rho))^+

Every kernel writes into arrays its caller owns (the state ``r`` in place, scratch ``work`` of
:func:`pnn_work_size` / :func:`paper_work_size`), so the loop of a step allocates nothing. At
n = 2 the kernels perform the 2-channel kernels' floating-point operations in the same order
(sums accumulated from 0 in channel order, which is the two-term sum's order), so they return
the same bits (tests/test_nchannel_solvers.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from solvers.nchannel import ProblemN, SolutionN
from solvers.packed import TINY, clip
from solvers.packed_n import infeasible_n, prescale_n
from solvers.pnn import _KAPPA_FLOOR, ENERGY_TOL, PNNSolver
from solvers.pnn_paper import ENERGY_RTOL, PNNPaperSolver
from solvers.problem import Status

__all__ = [
    "PNNPaperSolverN",
    "PNNSolverN",
    "cold_start_n",
    "euler_kernel_n",
    "field_n",
    "paper_work_size",
    "pnn_work_size",
    "rk4_kernel_n",
    "solve_packed_n",
    "solve_paper_packed_n",
]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _field_g(
    d: np.ndarray, scaled: bool, r: np.ndarray, y: float, f: np.ndarray, t: np.ndarray
) -> tuple[float, float]:
    """:func:`field_n` and g(rho), summed in the same channel loop (for the residual)."""
    n = (d.size - 1) // 5
    e = d[5 * n]
    energy = 0.0
    md = 0.0
    for i in range(n):
        L, a, m = d[i], d[n + i], d[4 * n + i]
        ri = r[i]
        energy += m * ri * ri
        D = 1.0 / (L + y * m) if scaled else 1.0
        v = ri - D * (L * ri - a + y * m * ri)
        lo, hi = d[2 * n + i], d[3 * n + i]
        p = clip(v, lo, hi)
        f[i] = p - ri
        if scaled:
            md += m * D
            t[i] = m * m * p * p * D if lo < v < hi else 0.0
    g = 0.5 * energy - e  # (solvers.packed_n.energy_n)
    kappa = 1.0
    if scaled:
        # 1 / |d g(rho*(y)) / dy| over the channels the projection leaves free
        slope = _KAPPA_FLOOR * 2.0 * max(e, 1e-300) * md
        for i in range(n):
            if t[i] != 0.0:
                slope += t[i]
        kappa = 0.5 / max(slope, 1e-300)
    return max(y + kappa * g, 0.0) - y, g


@numba.njit(cache=True, error_model="numpy", inline="always")
def field_n(
    d: np.ndarray, scaled: bool, r: np.ndarray, y: float, f: np.ndarray, t: np.ndarray
) -> float:
    """The right-hand side of (23n): writes ``d rho / d tau`` into ``f``, returns ``d y / d tau``.

    ``t`` (length n) is scratch. ``scaled=False`` is the paper's network, ``scaled=True`` the
    variable-metric one (:func:`solvers.pnn.field`).
    """
    return _field_g(d, scaled, r, y, f, t)[0]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _field_size(r: np.ndarray, y: float, f: np.ndarray, fy: float) -> float:
    res = abs(f[0]) / (1.0 + abs(r[0]))
    for i in range(1, r.size):
        res = max(res, abs(f[i]) / (1.0 + abs(r[i])))
    return max(res, abs(fy) / (1.0 + abs(y)))


@numba.njit(cache=True, error_model="numpy", inline="always")
def _residual_n(g, r, y, f, fy) -> float:
    """:func:`solvers.pnn._residual` for n channels, g the energy at r."""
    res = _field_size(r, y, f, fy)
    if g > ENERGY_TOL:
        return math.inf
    return res


@numba.njit(cache=True, error_model="numpy", inline="always")
def _residual_paper_n(g, e, r, y, f, fy) -> float:
    """:func:`solvers.pnn_paper._residual` for n channels, g the energy at r, e = e_max."""
    res = _field_size(r, y, f, fy)
    if not (res <= math.inf) or g > ENERGY_RTOL * max(abs(e), TINY):
        return math.inf
    return res


@numba.njit(cache=True, error_model="numpy")
def euler_kernel_n(
    d: np.ndarray,
    r: np.ndarray,
    y0: float,
    h: float,
    max_iter: int,
    tol: float,
    scaled: bool,
    f: np.ndarray,
    t: np.ndarray,
) -> tuple[float, int, float]:
    """Forward Euler on (23n) from ``(r, y0)``, ``r`` in place (:func:`solvers.pnn.euler_kernel`).

    Returns ``(y, iterations, residual)``; ``iterations`` is -1 (and ``r`` NaN) for an
    infeasible problem, checked first, exactly. ``f`` and ``t`` (length n) are scratch.
    """
    if infeasible_n(d, t):
        r[:] = math.nan
        return math.nan, -1, math.inf
    y = y0
    k = 0
    n = r.size
    while True:
        fy, g = _field_g(d, scaled, r, y, f, t)
        res = _residual_n(g, r, y, f, fy)
        if res <= tol or k == max_iter:
            return y, k, res
        for i in range(n):
            r[i] += h * f[i]
        y += h * fy
        k += 1


@numba.njit(cache=True, error_model="numpy")
def pnn_work_size(n: int) -> int:
    """Length of the scratch :func:`solve_packed_n` needs for n channels."""
    return 8 * n + 1


@numba.njit(cache=True, error_model="numpy")
def solve_packed_n(
    d: np.ndarray,
    r: np.ndarray,
    y0: float,
    h: float,
    max_iter: int,
    tol: float,
    scaled: bool,
    work: np.ndarray,
) -> tuple[float, int, float]:
    """The preconditioned network on packed data, problem units in and out (the fast path).

    :func:`solvers.pnn.solve_packed` for n channels: ``r`` holds the start on entry and the
    answer on return; ``work`` is scratch of length :func:`pnn_work_size` ``(n)``. Returns
    ``(y, iterations, residual)`` as :func:`euler_kernel_n`.
    """
    n = r.size
    f = work[0:n]
    t = work[n : 2 * n]
    if not scaled:
        return euler_kernel_n(d, r, y0, h, max_iter, tol, False, f, t)
    ds = work[2 * n : 7 * n + 1]
    s = work[7 * n + 1 : 8 * n + 1]
    c_j, c_e = prescale_n(d, ds, s)
    # infinite bounds become ones the ellipse already implies (solvers.pnn.solve_packed)
    for i in range(n):
        reach = math.sqrt(2.0 * max(ds[5 * n], 0.0) / ds[4 * n + i])
        ds[2 * n + i] = max(ds[2 * n + i], -reach - 1.0)
        ds[3 * n + i] = min(ds[3 * n + i], reach + 1.0)
        r[i] = r[i] / s[i]
    ys, it, res = euler_kernel_n(ds, r, max(y0, 0.0) * c_e / c_j, h, max_iter, tol, True, f, t)
    if res <= tol:  # the projection refinement (solvers.pnn._projected)
        field_n(ds, True, r, ys, f, t)
        for i in range(n):
            r[i] = r[i] + f[i]
    for i in range(n):
        r[i] = r[i] * s[i]
    return ys * c_j / c_e, it, res


@numba.njit(cache=True, error_model="numpy")
def paper_work_size(n: int) -> int:
    """Length of the scratch :func:`rk4_kernel_n` needs for n channels."""
    return 6 * n


@numba.njit(cache=True, error_model="numpy")
def rk4_kernel_n(
    d: np.ndarray,
    r: np.ndarray,
    y0: float,
    h: float,
    max_iter: int,
    tol: float,
    work: np.ndarray,
) -> tuple[float, int, float]:
    """Classic RK4 on (23n) with ``D = I`` (:func:`solvers.pnn_paper.rk4_kernel`), ``r`` in place.

    Returns ``(y, iterations, residual)``: ``iterations`` -1 for an infeasible problem,
    ``residual`` ``inf`` while g > 0 or once the state is no longer finite. ``work`` is
    scratch of length :func:`paper_work_size` ``(n)``.
    """
    n = r.size
    f = work[0:n]
    ka = work[n : 2 * n]
    kb = work[2 * n : 3 * n]
    kc = work[3 * n : 4 * n]
    x = work[4 * n : 5 * n]
    t = work[5 * n : 6 * n]
    if infeasible_n(d, t):
        r[:] = math.nan
        return math.nan, -1, math.inf
    y = y0
    k = 0
    while True:
        fy, g = _field_g(d, False, r, y, f, t)
        res = _residual_paper_n(g, d[5 * n], r, y, f, fy)
        if res <= tol or k == max_iter:
            return y, k, res
        finite = math.isfinite(y)
        for i in range(n):
            finite = finite and math.isfinite(r[i])
        if not finite:
            return y, k, math.inf
        for i in range(n):
            x[i] = r[i] + 0.5 * h * f[i]
        ay = field_n(d, False, x, y + 0.5 * h * fy, ka, t)
        for i in range(n):
            x[i] = r[i] + 0.5 * h * ka[i]
        by = field_n(d, False, x, y + 0.5 * h * ay, kb, t)
        for i in range(n):
            x[i] = r[i] + h * kb[i]
        cy = field_n(d, False, x, y + h * by, kc, t)
        w = h / 6.0
        for i in range(n):
            r[i] = r[i] + w * (f[i] + 2.0 * ka[i] + 2.0 * kb[i] + kc[i])
        y = y + w * (fy + 2.0 * ay + 2.0 * by + cy)
        k += 1


@numba.njit(cache=True, error_model="numpy")
def solve_paper_packed_n(
    d: np.ndarray,
    r: np.ndarray,
    y0: float,
    h: float,
    max_iter: int,
    tol: float,
    work: np.ndarray,
) -> tuple[float, int, float]:
    """The paper's network on packed data from ``(r, y0)`` (:func:`solvers.pnn_paper.solve_packed`).

    The compiled fast path of :class:`PNNPaperSolverN`; returns what :func:`rk4_kernel_n` returns.
    """
    return rk4_kernel_n(d, r, max(y0, 0.0), h, max_iter, tol, work)


@numba.njit(cache=True, error_model="numpy")
def cold_start_n(d: np.ndarray, r: np.ndarray) -> float:
    """The networks' cold start into ``r``: the box point nearest the origin; returns y = 0."""
    n = r.size
    for i in range(n):
        r[i] = clip(0.0, d[2 * n + i], d[3 * n + i])
    return 0.0


def _start(problem: ProblemN, warm_start) -> tuple[np.ndarray, float]:
    r = np.empty(problem.n)
    if warm_start is None:
        return r, cold_start_n(problem.packed, r)
    rho0, y0 = warm_start
    r[:] = np.asarray(rho0, dtype=float).reshape(problem.n)
    return r, max(float(y0), 0.0)


def _infeasible(name: str, n: int) -> SolutionN:
    return SolutionN(
        Status.INFEASIBLE,
        np.full(n, math.nan),
        math.nan,
        0,
        solver=name,
        raw_status=Status.INFEASIBLE.value,
        message="exact infeasibility certificate",
    )


class PNNSolverN:
    """The preconditioned network (23n), compiled forward Euler (:class:`solvers.pnn.PNNSolver`).

    Parameters
    ----------
    step, max_iter, tol, scaling
        As :class:`solvers.pnn.PNNSolver` (same defaults, same validation).

    Raises
    ------
    InvalidSettings
        As :class:`solvers.pnn.PNNSolver`.
    """

    name = "pnn"

    def __init__(self, **settings) -> None:
        cfg = PNNSolver(**settings)
        self.step, self.max_iter, self.tol, self.scaling = (
            cfg.step,
            cfg.max_iter,
            cfg.tol,
            cfg.scaling,
        )

    def solve(self, problem: ProblemN, warm_start=None, max_iter: int | None = None) -> SolutionN:
        """Run the network from ``warm_start = (rho0, y0)`` or from clip(0)."""
        r, y0 = _start(problem, warm_start)
        budget = self.max_iter if max_iter is None else int(max_iter)
        work = np.empty(pnn_work_size(problem.n))
        y, it, res = solve_packed_n(
            problem.packed, r, y0, self.step, budget, self.tol, self.scaling, work
        )
        if it < 0:
            return _infeasible(self.name, problem.n)
        status = Status.OPTIMAL if res <= self.tol else Status.MAX_ITERATIONS
        return SolutionN(
            status, r, float(y), int(it), solver=self.name, raw_status=status.value, residual=res
        )


class PNNPaperSolverN:
    """The paper's network (23n): ``D = I`` on the raw data, classic RK4.

    Parameters
    ----------
    step, max_iter, tol
        As :class:`solvers.pnn_paper.PNNPaperSolver` (same defaults: h = 0.02 and the fast
        time of one control period, 5,000 steps; same validation).

    Raises
    ------
    InvalidSettings
        As :class:`solvers.pnn_paper.PNNPaperSolver`.
    """

    name = "pnn-paper"

    def __init__(self, **settings) -> None:
        cfg = PNNPaperSolver(**settings)
        self.step, self.max_iter, self.tol = cfg.step, cfg.max_iter, cfg.tol

    def solve(self, problem: ProblemN, warm_start=None, max_iter: int | None = None) -> SolutionN:
        """Run the network from ``warm_start = (rho0, y0)`` or from clip(0)."""
        r, y0 = _start(problem, warm_start)
        budget = self.max_iter if max_iter is None else int(max_iter)
        work = np.empty(paper_work_size(problem.n))
        y, it, res = solve_paper_packed_n(problem.packed, r, y0, self.step, budget, self.tol, work)
        if it < 0:
            return _infeasible(self.name, problem.n)
        if not (np.all(np.isfinite(r)) and math.isfinite(y)):
            return SolutionN(
                Status.ERROR,
                r,
                float(y),
                int(it),
                solver=self.name,
                raw_status=Status.ERROR.value,
                message=f"pnn-paper: the RK4 integration diverged after {it} steps "
                f"(h = {self.step:g} is beyond this instance's stability limit)",
                residual=res,
            )
        status = Status.OPTIMAL if res <= self.tol else Status.MAX_ITERATIONS
        return SolutionN(
            status, r, float(y), int(it), solver=self.name, raw_status=status.value, residual=res
        )
