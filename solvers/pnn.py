"""The projection neural network (23) for problem (22), with its sign corrected.

The network of Xia and Wang, as the paper intends it (the printed sign of (23) is unstable; see
``study/reproduction_notes.md``), in fast time ``tau = t / eps``::

    d rho / d tau = -rho + P(rho - D (grad J(rho) + s grad g(rho) yh))               (23)
    d yh  / d tau = -yh  + (yh + s g(rho))^+

with ``P`` the clip to the box (21) (the "middle of three numbers" of the paper) and the energy
multiplier ``y = s * yh``. Its equilibria are exactly the KKT points of (22) for any positive
diagonal ``D`` and positive ``s``: ``rho_i = clip(rho_i - d_i r_i)`` holds for one ``d_i > 0`` iff
it holds for all, and scaling ``g`` by ``s`` only rescales its multiplier.

**Scaling.** ``D = I, s = 1`` on the raw data is the paper's network. Its linearisation has
rates ``L_i + y m_i`` in rho and a coupling ``m_i rho_i`` to y, so when weights, masses and
energies differ by orders of magnitude the network is stiff: forward Euler needs a step below
``2 / max(L + y m)`` and then ``~ 1 / min(rate)`` steps, i.e. it converges slowly or, with a
fixed step, not at all. ``scaling=True`` (the default) does two things:

* it runs the network on the nondimensional problem of :mod:`solvers.scaling` (channel,
  energy and objective scales that are powers of two, mapped back exactly), so its tolerances
  mean the same at every scale of the data;
* it uses the state-dependent metric ``D = diag(1 / (L_i + y m_i))`` (every channel's rate
  becomes one along the whole trajectory, whatever y) and a multiplier gain
  ``s = 0.5 / |d g(rho*(y)) / dy|`` over the channels the projection leaves free, with a floor
  (:data:`_KAPPA_FLOOR`), which makes the coupling between rho and y of order one on ``g = 0``.

For any positive D and s the equilibria are still exactly the KKT points, so the scaling
changes the trajectory and the fast time to converge, not the answer. The paper's network
itself, D = I on the raw data, is the registry's ``pnn-paper`` (:mod:`solvers.pnn_paper`:
the same :func:`field`, integrated by classic RK4).

Two integrators of the same vector field (:func:`field`):

* :class:`PNNReferenceSolver`, faithful: SciPy's adaptive ``solve_ivp`` in fast time, tight
  tolerances, until the network's own residual falls below ``tol`` (the paper's continuous
  network; slow, for checking);
* :class:`PNNSolver`, production: fixed-step forward Euler in fast time, compiled by numba,
  with step ``h``, an iteration budget, a tolerance on the residual and a warm start.

Both, scaled and converged, answer the projection ``P(rho - D grad L)`` of the final state (the
Lagrangian's minimiser over the box at the network's multiplier, :func:`_projected`) rather
than the state itself: a refinement that removes what the stopping rule leaves.

The network cannot tell an infeasible problem (y just grows); both wrappers first check the exact
infeasibility certificate of :meth:`Problem.infeasibility` and report ``infeasible`` from it.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from solvers.base import failed, infeasible, result
from solvers.errors import InvalidSettings
from solvers.packed import A_U, E_MAX, HI_U, L_U, LO_U, M_U, clip, energy
from solvers.packed import infeasible as infeasible_kernel
from solvers.problem import Problem, Solution, Status
from solvers.scaling import Scales, prescale, unscale

__all__ = ["PNNReferenceSolver", "PNNSolver", "euler_kernel", "field", "solve_packed"]


# Floor of the multiplier gain's denominator, as a fraction of its value on the ellipse: keeps
# the y-step finite when every channel is clamped (then g does not depend on y locally).
_KAPPA_FLOOR = 1e-2
# Energy violation (in the units the network runs in: relative to the energy scale when
# scaled) under which a converged state counts as feasible; below the check's 1e-7.
ENERGY_TOL = 1e-9


@numba.njit(cache=True, error_model="numpy")
def field(
    d: np.ndarray, scaled: bool, r0: float, r1: float, y: float
) -> tuple[float, float, float]:
    """The right-hand side of (23) in fast time for packed data ``d``: (drho0, drho1, dy).

    ``scaled=False`` is the paper's network; ``scaled=True`` the variable-metric one of the
    module docstring.
    """
    L0, L1, a0, a1 = d[L_U], d[L_U + 1], d[A_U], d[A_U + 1]
    m0, m1, e = d[M_U], d[M_U + 1], d[E_MAX]
    g = energy(d, r0, r1)
    if scaled:
        D0 = 1.0 / (L0 + y * m0)
        D1 = 1.0 / (L1 + y * m1)
    else:
        D0 = 1.0
        D1 = 1.0
    v0 = r0 - D0 * (L0 * r0 - a0 + y * m0 * r0)
    v1 = r1 - D1 * (L1 * r1 - a1 + y * m1 * r1)
    p0 = clip(v0, d[LO_U], d[HI_U])
    p1 = clip(v1, d[LO_U + 1], d[HI_U + 1])
    kappa = 1.0
    if scaled:
        # 1 / |d g(rho*(y)) / dy| over the channels the projection leaves free
        slope = _KAPPA_FLOOR * 2.0 * max(e, 1e-300) * (m0 * D0 + m1 * D1)
        if d[LO_U] < v0 < d[HI_U]:
            slope += m0 * m0 * p0 * p0 * D0
        if d[LO_U + 1] < v1 < d[HI_U + 1]:
            slope += m1 * m1 * p1 * p1 * D1
        kappa = 0.5 / max(slope, 1e-300)
    return p0 - r0, p1 - r1, max(y + kappa * g, 0.0) - y


@numba.njit(cache=True, error_model="numpy")
def _residual(d, r0, r1, y, f0, f1, fy) -> float:
    """Relative size of the field, and +inf while the energy constraint is violated.

    Relative (``|f_i| / (1 + |x_i|)``) on data that the scaled network sees as order one; the
    energy clause keeps ``optimal`` answers feasible (:data:`ENERGY_TOL`).
    """
    res = max(abs(f0) / (1.0 + abs(r0)), abs(f1) / (1.0 + abs(r1)), abs(fy) / (1.0 + abs(y)))
    if energy(d, r0, r1) > ENERGY_TOL:
        return math.inf
    return res


@numba.njit(cache=True, error_model="numpy")
def _projected(d: np.ndarray, r0: float, r1: float, y: float) -> tuple[float, float]:
    """The answer of a converged scaled network: ``P(rho - D grad_rho L(rho, y))``.

    With the scaled metric ``D = 1 / (L + y m)`` this projection is the Lagrangian's minimiser
    over the box at the network's multiplier, ``clip(a / (L + y m))``, the point the rho
    dynamics head for: at an equilibrium it is rho itself. Taken at the stop, it removes the
    part of the residual the stopping rule allows (``tol (1 + |x|)``, coarse for a channel
    whose nondimensional answer is far below one: with an inactive ``e_max = 1e40`` the state
    stopped 1.6 % off). A refinement of the answer, not a change of the network.
    """
    f0, f1, _ = field(d, True, r0, r1, y)
    return r0 + f0, r1 + f1


@numba.njit(cache=True, error_model="numpy")
def euler_kernel(
    d: np.ndarray,
    r0: float,
    r1: float,
    y0: float,
    h: float,
    max_iter: int,
    tol: float,
    scaled: bool,
) -> tuple[float, float, float, int, float]:
    """Forward Euler on (23) from (r0, r1, y0) with step ``h`` in fast time.

    Stops when the relative residual of the field (zero exactly at a KKT point) is at most
    ``tol`` with the energy constraint met to ``ENERGY_TOL``, or after ``max_iter`` steps.

    Returns
    -------
    (u_o, q_o, y, iterations, residual)
        ``residual`` is the relative field size at the returned state (``inf`` while g > 1e-9);
        ``iterations`` is -1 when the problem is infeasible (checked first, exactly).
    """
    if infeasible_kernel(d):
        return math.nan, math.nan, math.nan, -1, math.inf
    y = y0
    k = 0
    while True:
        f0, f1, fy = field(d, scaled, r0, r1, y)
        res = _residual(d, r0, r1, y, f0, f1, fy)
        if res <= tol or k == max_iter:
            return r0, r1, y, k, res
        r0 += h * f0
        r1 += h * f1
        y += h * fy
        k += 1


@numba.njit(cache=True, error_model="numpy")
def solve_packed(
    d: np.ndarray,
    r0: float,
    r1: float,
    y0: float,
    h: float,
    max_iter: int,
    tol: float,
    scaled: bool,
) -> tuple[float, float, float, int, float]:
    """The network on packed data, in the problem's units in and out (the compiled fast path).

    With ``scaled`` the state is mapped into the nondimensional problem of
    :mod:`solvers.scaling`, the variable-metric network runs there, and the answer is mapped
    back; without, the paper's network runs on the raw data. ``(r0, r1, y0)`` is the start
    (a warm start, or :func:`cold_start`). Returns what :func:`euler_kernel` returns.
    """
    if not scaled:
        return euler_kernel(d, r0, r1, y0, h, max_iter, tol, False)
    ds, s_u, s_q, c_j, c_e = prescale(d)
    # infinite bounds become ones the ellipse already implies (reach + 1 in scaled units): the
    # feasible set and the KKT points stay the same, and a nearly linear channel (tiny L') can
    # no longer jump to 1e19 before the multiplier has grown
    reach = math.sqrt(2.0 * max(ds[E_MAX], 0.0) / ds[M_U])
    ds[LO_U] = max(ds[LO_U], -reach - 1.0)
    ds[HI_U] = min(ds[HI_U], reach + 1.0)
    reach = math.sqrt(2.0 * max(ds[E_MAX], 0.0) / ds[M_U + 1])
    ds[LO_U + 1] = max(ds[LO_U + 1], -reach - 1.0)
    ds[HI_U + 1] = min(ds[HI_U + 1], reach + 1.0)
    x0, x1, ys, it, res = euler_kernel(
        ds, r0 / s_u, r1 / s_q, max(y0, 0.0) * c_e / c_j, h, max_iter, tol, True
    )
    if res <= tol:
        x0, x1 = _projected(ds, x0, x1, ys)
    u_o, q_o, y = unscale(x0, x1, ys, s_u, s_q, c_j, c_e)
    return u_o, q_o, y, it, res


@numba.njit(cache=True, error_model="numpy")
def cold_start(d: np.ndarray) -> tuple[float, float, float]:
    """The network's cold start: the box point nearest the origin, multiplier 0."""
    return clip(0.0, d[LO_U], d[HI_U]), clip(0.0, d[LO_U + 1], d[HI_U + 1]), 0.0


def _initial_state(problem: Problem, warm_start) -> tuple[float, float, float]:
    if warm_start is None:  # the box point nearest the origin (NaN-free even for an empty box)
        return cold_start(problem.packed)
    rho0, y0 = warm_start
    return float(rho0[0]), float(rho0[1]), max(float(y0), 0.0)


class PNNSolver:
    """Production PNN: compiled fixed-step forward Euler on (23).

    Parameters
    ----------
    step : float
        Euler step ``h`` in fast time (units of ``eps``). With ``scaling=True`` every rate of the
        linearised network is about one, and ``h = 0.5`` is safe; unscaled, ``h`` must stay below
        ``2 / max_i (L_i + y m_i)``.
    max_iter : int
        Iteration budget. The fast time used is ``iterations * step`` (network time
        ``iterations * step * eps``); a governor with control period ``dt`` gives the network
        ``dt / eps`` of fast time.
    tol : float
        Stop when the network's residual ``max |d(rho, yh)/d tau|`` is at most ``tol``.
    scaling : bool
        Diagonal scaling of the network (module docstring). Without it the network converges
        slowly or not at all on badly scaled problems.

    Raises
    ------
    InvalidSettings
        If ``step`` is not in (0, 1], ``max_iter < 1`` or ``tol <= 0``.

    Notes
    -----
    The status is ``optimal`` when the residual reached ``tol`` and the answer is feasible to
    ``1e-7``, ``max_iterations`` when the budget ran out, ``infeasible`` from the exact
    certificate. ``extras`` holds ``fast_time`` and ``residual``.
    """

    name = "pnn"

    def __init__(
        self, step: float = 0.5, max_iter: int = 20_000, tol: float = 1e-12, scaling: bool = True
    ) -> None:
        if not (0.0 < step <= 1.0):
            raise InvalidSettings(f"pnn step must be in (0, 1], got {step}")
        if int(max_iter) < 1:
            raise InvalidSettings(f"pnn max_iter must be >= 1, got {max_iter}")
        if not (tol > 0.0):
            raise InvalidSettings(f"pnn tol must be > 0, got {tol}")
        self.step, self.max_iter, self.tol, self.scaling = (
            float(step),
            int(max_iter),
            float(tol),
            bool(scaling),
        )

    def solve(self, problem: Problem, warm_start=None, max_iter: int | None = None) -> Solution:
        """Run the network on ``problem`` from ``warm_start = (rho0, y0)`` or from clip(0).

        ``max_iter`` overrides the budget for this call (the governor's per-period budget).
        """
        t0 = time.perf_counter()
        r0, r1, y0 = _initial_state(problem, warm_start)
        budget = self.max_iter if max_iter is None else int(max_iter)
        t1 = time.perf_counter()
        u_o, q_o, y, it, res = solve_packed(
            problem.packed, r0, r1, y0, self.step, budget, self.tol, self.scaling
        )
        t2 = time.perf_counter()
        if it < 0:
            return infeasible(
                self.name,
                "exact infeasibility certificate",
                build_time_s=t1 - t0,
                solve_time_s=t2 - t1,
            )
        status = Status.OPTIMAL if res <= self.tol else Status.MAX_ITERATIONS
        return result(
            self.name,
            (u_o, q_o),
            y,
            status,
            iterations=it,
            build_time_s=t1 - t0,
            solve_time_s=t2 - t1,
            extras={"fast_time": it * self.step, "residual": res},
        )

    def solve_packed(
        self, d: np.ndarray, start: tuple[float, float, float], max_iter: int | None = None
    ) -> tuple[float, float, float, int, float]:
        """The compiled network on packed data from ``start = (r0, r1, y0)``: no Problem built.

        Returns ``(u_o, q_o, y, iterations, residual)``; ``iterations`` is -1 for an infeasible
        problem, and the answer is converged when ``residual <= tol``.
        """
        budget = self.max_iter if max_iter is None else int(max_iter)
        return solve_packed(
            d, start[0], start[1], start[2], self.step, budget, self.tol, self.scaling
        )


class _OutOfBudget(Exception):
    """Raised from inside the integration when the evaluation or time budget is spent."""


class PNNReferenceSolver:
    """Faithful PNN: the continuous network (23) integrated by SciPy's adaptive ``solve_ivp``.

    Parameters
    ----------
    method : str
        A ``solve_ivp`` method. The default ``"RK45"`` copes with the field's kinks (the
        projection); LSODA, tried first, crawled on them (minutes for one instance).
    rtol, atol : float
        Integrator tolerances.
    tol : float
        Stop when the network's residual ``max |d(rho, yh)/d tau|`` is at most ``tol``.
    horizon : float
        Largest fast time to integrate; ``max_iterations`` beyond it.
    max_fev : int
        Largest number of field evaluations, counted at every evaluation inside the
        integration; ``max_iterations`` beyond.
    time_limit : float or None
        Wall-clock seconds one solve may take, checked at every field evaluation inside the
        integration (an adaptive step on a stiff stretch can take minutes between two chunk
        ends); beyond it the answer is ``error`` with ``raw_status = "timeout"``. ``None``: no
        limit.
    scaling : bool
        As for :class:`PNNSolver`; the default (scaled) makes it the same network as the
        production path, ``False`` gives the paper's literal network (stiff on badly scaled data:
        one such instance took 30 s here).
    """

    name = "pnn-reference"

    def __init__(
        self,
        method: str = "RK45",
        rtol: float = 1e-10,
        atol: float = 1e-12,
        tol: float = 1e-10,
        horizon: float = 1e4,
        scaling: bool = True,
        max_fev: int = 200_000,
        time_limit: float | None = 10.0,
    ) -> None:
        if not (tol > 0.0 and horizon > 0.0 and rtol > 0.0 and atol > 0.0):
            raise InvalidSettings("pnn-reference tolerances and horizon must be > 0")
        if time_limit is not None and not (time_limit > 0.0):
            raise InvalidSettings(f"pnn-reference time_limit must be > 0, got {time_limit}")
        self.method, self.rtol, self.atol = method, float(rtol), float(atol)
        self.tol, self.horizon, self.scaling = float(tol), float(horizon), bool(scaling)
        self.max_fev = int(max_fev)
        self.time_limit = None if time_limit is None else float(time_limit)

    def solve(self, problem: Problem, warm_start=None) -> Solution:
        """Integrate the network on ``problem`` until its residual is below ``tol``."""
        t0 = time.perf_counter()
        reason = problem.infeasibility()
        if reason is not None:
            return infeasible(self.name, reason, solve_time_s=time.perf_counter() - t0)
        scaled = self.scaling
        x = np.array(_initial_state(problem, warm_start))
        sc = Scales(problem.packed) if scaled else None
        if sc is not None:
            rho0, y0 = sc.to_scaled_units(x[:2], x[2])
            x = np.array([rho0[0], rho0[1], y0])
        d = sc.packed if sc is not None else problem.packed

        deadline = math.inf if self.time_limit is None else t0 + self.time_limit
        count = [0]

        def rhs(_tau, v):
            count[0] += 1  # the budget is checked here, inside the integrator's steps
            if count[0] > self.max_fev or time.perf_counter() > deadline:
                raise _OutOfBudget
            return np.array(field(d, scaled, v[0], v[1], v[2]))

        def residual(v):
            f = field(d, scaled, v[0], v[1], v[2])
            return _residual(d, v[0], v[1], v[2], f[0], f[1], f[2])

        from scipy.integrate import solve_ivp  # here: SciPy costs 0.7 s to import

        t1 = time.perf_counter()
        tau, chunk, res = 0.0, 10.0, residual(x)
        while res > self.tol and tau < self.horizon:
            # only the chunk's end is kept: a stiff run takes millions of steps
            try:
                sol = solve_ivp(
                    rhs,
                    (tau, tau + chunk),
                    x,
                    method=self.method,
                    t_eval=[tau + chunk],
                    rtol=self.rtol,
                    atol=self.atol,
                )
            except _OutOfBudget:
                break
            if not sol.success:
                return failed(self.name, Status.ERROR, f"solve_ivp: {sol.message}")
            x, tau = sol.y[:, -1], tau + chunk
            res = residual(x)
            chunk = min(2.0 * chunk, self.horizon - tau) if tau < self.horizon else chunk
        nfev = count[0]
        if res > self.tol and time.perf_counter() > deadline:
            out = failed(
                self.name,
                Status.ERROR,
                f"pnn-reference: time limit of {self.time_limit:g} s reached at fast time "
                f"{tau:g} ({nfev} field evaluations)",
                iterations=nfev,
                build_time_s=t1 - t0,
                solve_time_s=time.perf_counter() - t1,
            )
            out.raw_status = "timeout"
            return out
        t2 = time.perf_counter()
        status = Status.OPTIMAL if res <= self.tol else Status.MAX_ITERATIONS
        if scaled and res <= self.tol:  # the same refinement as the Euler path's
            x = np.array([*_projected(d, x[0], x[1], x[2]), x[2]])
        rho, y = sc.to_problem_units(x[:2], x[2]) if sc is not None else (x[:2], x[2])
        return result(
            self.name,
            rho,
            y,
            status,
            iterations=nfev,
            build_time_s=t1 - t0,
            solve_time_s=t2 - t1,
            extras={"fast_time": tau, "residual": res},
        )
