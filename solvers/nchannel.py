"""The reference governor's problem (22) for n channels, its exact oracle and a Clarabel check.

With rho in R^n the problem is::

    minimise   J(rho) = sum_i lam1_i/2 (rho_i - c_i)^2 + lam2_i/2 (rho_i - v_i)^2     (22n)
    subject to lo_i <= rho_i <= hi_i                                                (21n)
               g(rho) = sum_i m_i rho_i^2 / 2 - e_max <= 0,

the n-channel form of (21)-(22) (:mod:`solvers.problem` is n = 2). Channel i has curvature
``L_i = lam1_i + lam2_i`` and linear term ``a_i = lam1_i c_i + lam2_i v_i``; only g couples the
channels. Nothing here knows what the channels mean physically.

The oracle (:func:`solve_exact_n`) is :mod:`solvers.exact`'s method with the channel loop
unrolled to n: for an energy multiplier ``mu >= 0`` the Lagrangian's minimiser over the box is::

    rho_i(mu) = clip(a_i / (L_i + mu m_i), lo_i, hi_i),                             (K1)

and ``phi(mu) = g(rho(mu))`` is continuous and nonincreasing. Infeasible iff a box is empty,
``e_max < 0`` or ``g(clip(0)) > 0`` (exact sign); ``mu = 0`` if ``phi(0) <= 0`` (exact sign);
no Slater point (``mu = inf``) if ``g(clip(0)) = 0``; otherwise the root of phi lies on one
piece between the breakpoints where a channel reaches a bound, where the free channels give
``S(mu) = sum_free m_i a_i^2 / (2 (L_i + mu m_i)^2) = rest``, solved in closed form for one
free channel and by Newton on ``F = S^(-1/2)`` inside the finite bracket
``mu <= sqrt(sum_free a_i^2 / (2 m_i) / rest)`` for several (bisection, geometric over wide
brackets, whenever Newton leaves it).

:func:`solvers.packed.energy_sign` and :func:`solvers.packed.infeasible` take the two channels
as scalars, not arrays, so the exact sign is replicated here for n channels from the same
error-free building blocks (:func:`solvers.packed._two_prod`, :func:`solvers.packed._grow`,
imported, not copied).

The kernel is :func:`exact_packed_n` on the packed layout of :mod:`solvers.packed_n`
(:attr:`ProblemN.packed`), writing into arrays the caller owns (breakpoints sorted in place),
so a loop of solves allocates nothing; :func:`exact_kernel_n` packs and calls it. The rest of
the n-channel toolkit: both networks (:mod:`solvers.pnn_n`), the conic back-ends
(:mod:`solvers.conic_n`), the status check (:mod:`solvers.check_n`), the registry
(:mod:`solvers.registry_n`), ``verify --channels`` (:mod:`solvers.verify_n`) and the timing of
n = 2 and 3 against the 2-channel kernels (:mod:`solvers.bench_n`, also reachable here as
``bench_channels``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from solvers.errors import InvalidProblem
from solvers.packed import _grow, _two_prod
from solvers.problem import MAGNITUDE_MAX, MAGNITUDE_MIN, Problem, Status

__all__ = [
    "ProblemN",
    "SolutionN",
    "energy_sign_n",
    "exact_kernel_n",
    "exact_packed_n",
    "exact_work_size",
    "random_problem_n",
    "solve_clarabel_n",
    "solve_exact_n",
]

# Newton on the free channels: stop when F is this close to its target (as solvers.exact).
_NEWTON_RTOL = 4e-16
_NEWTON_MAX = 300

# Codes returned by the kernel (as solvers.exact).
OPTIMAL, INFEASIBLE, NO_SLATER = 0, 1, 2

_ARRAYS = ("lam1", "lam2", "c", "v", "lo", "hi", "m")


def _as_array(name: str, value) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float, ndmin=1)
    except (TypeError, ValueError):
        raise InvalidProblem(f"{name} must be an array of real numbers, got {value!r}") from None
    if arr.ndim != 1:
        raise InvalidProblem(f"{name} must be one-dimensional, got shape {arr.shape}")
    arr.flags.writeable = False
    return arr


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


@dataclass(frozen=True, eq=False)
class ProblemN:
    """Validated data of the n-channel governor problem (22n).

    Parameters
    ----------
    lam1, lam2 : array_like, shape (n,)
        Nonnegative weights on the distance to the command and to the current value;
        ``lam1_i + lam2_i > 0`` in every channel.
    c, v : array_like, shape (n,)
        Command and current value of each channel (finite).
    lo, hi : array_like, shape (n,)
        Box bounds (21n); may be ``-inf``/``+inf`` but not NaN. ``lo_i > hi_i`` is allowed and
        makes the problem infeasible.
    m : array_like, shape (n,)
        Positive, finite masses of the energy constraint.
    e_max : float
        Energy bound (finite). A negative value makes the problem infeasible.

    Raises
    ------
    InvalidProblem
        One line naming the field and index: a length that differs or is 0, NaN, an infinite
        value where it must be finite, a magnitude outside Problem's range, a negative weight,
        ``lam1_i + lam2_i == 0`` or a mass that is not positive.

    Examples
    --------
    >>> p = ProblemN([1, 1, 1], [1, 0, 0], [0.5, 0, 1], [0.1, 0, 0], [-1] * 3, [1] * 3,
    ...              [30, 8, 8], 10.0)
    >>> p.n, p.unconstrained_minimiser().tolist()
    (3, [0.3, 0.0, 1.0])
    """

    lam1: np.ndarray
    lam2: np.ndarray
    c: np.ndarray
    v: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    m: np.ndarray
    e_max: float
    curvature: np.ndarray = field(init=False, repr=False)
    linear: np.ndarray = field(init=False, repr=False)
    packed: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        setter = object.__setattr__
        arrays = {name: _as_array(name, getattr(self, name)) for name in _ARRAYS}
        n = arrays["lam1"].size
        if n < 1:
            raise InvalidProblem("lam1 must hold at least one channel, got length 0")
        for name, arr in arrays.items():
            if arr.size != n:
                raise InvalidProblem(f"{name} has length {arr.size}, lam1 has {n}")
        e = self.e_max
        if isinstance(e, bool) or not isinstance(e, int | float | np.number):
            raise InvalidProblem(f"e_max must be a real number, got {e!r}")
        e = float(e)
        if not math.isfinite(e):
            raise InvalidProblem(f"e_max must be finite, got {e}")
        if e != 0.0 and not (MAGNITUDE_MIN <= abs(e) <= MAGNITUDE_MAX):
            raise InvalidProblem(f"e_max = {e!r} is outside the supported magnitude range")
        for name, arr in arrays.items():
            if np.isnan(arr).any():
                raise InvalidProblem(f"{name}[{_first(np.isnan(arr))}] is NaN")
            if name not in ("lo", "hi") and np.isinf(arr).any():
                i = _first(np.isinf(arr))
                raise InvalidProblem(f"{name}[{i}] must be finite, got {arr[i]}")
            mag = np.abs(arr)
            bad = np.isfinite(mag) & (arr != 0.0) & ((mag < MAGNITUDE_MIN) | (mag > MAGNITUDE_MAX))
            if bad.any():
                i = _first(bad)
                raise InvalidProblem(
                    f"{name}[{i}] = {arr[i]!r} is outside the supported magnitude range "
                    f"[{MAGNITUDE_MIN:g}, {MAGNITUDE_MAX:g}]"
                )
        for name in ("lam1", "lam2"):
            if (arrays[name] < 0.0).any():
                i = _first(arrays[name] < 0.0)
                raise InvalidProblem(f"{name}[{i}] must be >= 0, got {arrays[name][i]}")
        total = arrays["lam1"] + arrays["lam2"]
        if (total <= 0.0).any():
            i = _first(total <= 0.0)
            raise InvalidProblem(
                f"lam1[{i}] + lam2[{i}] must be > 0 (channel {i} has no objective), got "
                f"lam1[{i}]={arrays['lam1'][i]}, lam2[{i}]={arrays['lam2'][i]}"
            )
        if (arrays["m"] <= 0.0).any():
            i = _first(arrays["m"] <= 0.0)
            raise InvalidProblem(f"m[{i}] must be > 0, got {arrays['m'][i]}")
        for name, arr in arrays.items():
            setter(self, name, arr)
        setter(self, "e_max", e)
        lin = arrays["lam1"] * arrays["c"] + arrays["lam2"] * arrays["v"]
        total.flags.writeable = False
        lin.flags.writeable = False
        setter(self, "curvature", total)
        setter(self, "linear", lin)
        # the layout of solvers.packed_n (at n = 2 that of Problem.packed)
        packed = np.concatenate([total, lin, arrays["lo"], arrays["hi"], arrays["m"], [e]])
        packed.flags.writeable = False
        setter(self, "packed", packed)

    # -- the 2-channel problem -----------------------------------------------------------
    @classmethod
    def from_problem(cls, p: Problem) -> ProblemN:
        """The same problem with n = 2, channel 0 = u, channel 1 = q."""
        return cls(
            [p.lam1_u, p.lam1_q],
            [p.lam2_u, p.lam2_q],
            [p.u_c, p.q_c],
            [p.u, p.q],
            [p.lo_u, p.lo_q],
            [p.hi_u, p.hi_q],
            [p.m_u, p.m_q],
            p.e_max,
        )

    def to_problem(self) -> Problem:
        """The 2-channel :class:`~solvers.problem.Problem` (u = channel 0, q = channel 1).

        Raises
        ------
        InvalidProblem
            If n is not 2.
        """
        if self.n != 2:
            raise InvalidProblem(f"to_problem needs n = 2 channels, this problem has {self.n}")
        f = [float(x) for x in (*self.lam1, *self.lam2)]
        return Problem(
            f[0], f[2], f[1], f[3],
            u_c=float(self.c[0]), u=float(self.v[0]), q_c=float(self.c[1]), q=float(self.v[1]),
            lo_u=float(self.lo[0]), hi_u=float(self.hi[0]),
            lo_q=float(self.lo[1]), hi_q=float(self.hi[1]),
            m_u=float(self.m[0]), m_q=float(self.m[1]), e_max=self.e_max,
        )  # fmt: skip

    # -- functions of the problem --------------------------------------------------------
    @property
    def n(self) -> int:
        """The number of channels."""
        return int(self.lam1.size)

    def unconstrained_minimiser(self) -> np.ndarray:
        """``a / L`` per channel: the minimiser of J without constraints."""
        return self.linear / self.curvature

    def objective(self, rho: np.ndarray) -> float:
        """J(rho) of (22n) as a sum of squares."""
        rho = np.asarray(rho, dtype=float)
        dc, dv = rho - self.c, rho - self.v
        return float(0.5 * np.sum(self.lam1 * dc * dc + self.lam2 * dv * dv))

    def gradient(self, rho: np.ndarray) -> np.ndarray:
        """grad J(rho) = L rho - a."""
        return self.curvature * np.asarray(rho, dtype=float) - self.linear

    def energy(self, rho: np.ndarray) -> float:
        """g(rho) of (22n); negative inside the ellipse."""
        rho = np.asarray(rho, dtype=float)
        return float(0.5 * np.sum(self.m * rho * rho) - self.e_max)

    def closest_to_origin(self) -> np.ndarray:
        """The box point nearest the origin, where g is smallest over the box."""
        return np.clip(0.0, self.lo, self.hi)

    def infeasibility(self) -> str | None:
        """Why the problem is infeasible (the exact certificate), or ``None`` if feasible."""
        if (self.lo > self.hi).any():
            i = _first(self.lo > self.hi)
            return f"empty box in channel {i}: lo[{i}]={self.lo[i]} > hi[{i}]={self.hi[i]}"
        if self.e_max < 0.0:
            return f"negative energy bound e_max={self.e_max}"
        c0 = self.closest_to_origin()
        if energy_sign_n(self.m, self.e_max, c0) > 0:
            g_min = max(self.energy(c0), math.ulp(0.0))
            return f"the box misses the energy ellipse (min of g over the box is {g_min:.6g} > 0)"
        return None


@dataclass(frozen=True, slots=True)
class SolutionN:
    """An answer to (22n).

    Attributes
    ----------
    status : Status
        ``OPTIMAL`` or ``INFEASIBLE`` from the oracle; Clarabel's own word mapped as
        :mod:`solvers.clarabel_solver` maps it.
    rho : numpy.ndarray
        The point, shape (n,); NaN where there is none.
    multiplier : float
        The energy multiplier mu of (K1); ``inf`` with no Slater point, NaN where there is none.
    iterations : int
        Newton/bisection steps of the oracle, interior-point iterations of Clarabel, steps of a
        network.
    solver : str
        Registry name (:mod:`solvers.registry_n`); empty from the bare functions.
    raw_status : str
        The back-end's own word before the project's check (:func:`solvers.check_n.verdict_n`).
    claimed_status : str
        Where the check changed the status, the status the solver claimed; empty otherwise.
    message : str
        Free text: the infeasibility reason, the check's figures, a back-end's error.
    objective, rel_violation, rel_gap : float
        J(rho) and the check's measures (:mod:`solvers.check`); NaN until checked.
    residual : float
        A network's residual at its stop; NaN for the other solvers.
    wall_time_s : float
        Wall time of the back-end's call measured by the registry's wrapper; NaN otherwise.
    """

    status: Status
    rho: np.ndarray
    multiplier: float
    iterations: int
    solver: str = ""
    raw_status: str = ""
    claimed_status: str = ""
    message: str = ""
    objective: float = math.nan
    rel_violation: float = math.nan
    rel_gap: float = math.nan
    residual: float = math.nan
    wall_time_s: float = math.nan

    @property
    def ok(self) -> bool:
        """``True`` when the status is optimal."""
        return self.status is Status.OPTIMAL


# -- the exact sign of g ------------------------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def _energy(m: np.ndarray, e_max: float, r: np.ndarray) -> float:
    s = 0.0
    for i in range(m.size):
        s += m[i] * r[i] * r[i]
    return 0.5 * s - e_max


@numba.njit(cache=True, error_model="numpy")
def _energy_sign(m: np.ndarray, e_max: float, r: np.ndarray) -> int:
    # solvers.packed.energy_sign with the channel loop over n: the float value decides where it
    # is clear of its rounding, an exact expansion (Shewchuk) otherwise
    g = _energy(m, e_max, r)
    terms = 0.0
    for i in range(m.size):
        terms += m[i] * r[i] * r[i]
    terms = 0.5 * terms + abs(e_max)
    if abs(g) > 1e-12 * terms:
        return 1 if g > 0.0 else -1
    h = np.zeros(8 * m.size + 1)  # 4 components per channel and e_max; Grow never exceeds
    k = 0
    for i in range(m.size):
        p, e = _two_prod(r[i], r[i])
        for val in (p, e):
            q, f = _two_prod(m[i], val)
            k = _grow(h, k, 0.5 * q)
            k = _grow(h, k, 0.5 * f)
    k = _grow(h, k, -e_max)
    if k == 0:
        return 0
    return 1 if h[k - 1] > 0.0 else -1


def energy_sign_n(m: np.ndarray, e_max: float, rho: np.ndarray) -> int:
    """The exact sign (-1, 0, 1) of g(rho) of (22n), data and point taken as exact binaries."""
    return int(_energy_sign(np.asarray(m, float), float(e_max), np.asarray(rho, float)))


# -- the oracle ---------------------------------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def _point_packed(d, y, out):
    n = (d.size - 1) // 5
    for i in range(n):
        out[i] = min(max(d[n + i] / (d[i] + y * d[4 * n + i]), d[2 * n + i]), d[3 * n + i])  # (K1)
    return out


@numba.njit(cache=True, error_model="numpy")
def exact_packed_n(d: np.ndarray, rho: np.ndarray, work: np.ndarray) -> tuple[float, int, int]:
    """The oracle on a packed problem (:mod:`solvers.packed_n`), allocating nothing.

    The compiled fast path: ``rho`` (length n) receives the point, ``work`` is scratch of
    length at least :func:`exact_work_size` ``(n)``. At n = 2, ``d`` is
    :attr:`Problem.packed <solvers.problem.Problem.packed>` and the answer is
    :func:`solvers.exact.exact_kernel`'s, bit for bit.

    Returns
    -------
    (mu, code, iterations)
        ``code`` is :data:`OPTIMAL`, :data:`INFEASIBLE` (NaN point) or :data:`NO_SLATER`.
    """
    n = (d.size - 1) // 5
    m = d[4 * n : 5 * n]
    e_max = d[5 * n]
    c0 = work[0:n]
    bp = work[n : 3 * n + 1]
    free = work[3 * n + 1 : 4 * n + 1]  # 1.0 where the channel is free on the root's piece
    tmp = work[4 * n + 1 : 5 * n + 1]
    for i in range(n):
        if d[2 * n + i] > d[3 * n + i]:
            rho[:] = math.nan
            return math.nan, INFEASIBLE, 0
    if e_max < 0.0:
        rho[:] = math.nan
        return math.nan, INFEASIBLE, 0
    for i in range(n):
        c0[i] = min(max(0.0, d[2 * n + i]), d[3 * n + i])
    if _energy_sign(m, e_max, c0) > 0:
        rho[:] = math.nan
        return math.nan, INFEASIBLE, 0
    _point_packed(d, 0.0, rho)
    if _energy_sign(m, e_max, rho) <= 0:
        return 0.0, OPTIMAL, 0
    if _energy_sign(m, e_max, c0) == 0:
        rho[:] = c0
        return math.inf, NO_SLATER, 0

    # Breakpoints mu > 0 where a channel's free value a/(L + mu m) reaches a finite bound.
    k = 0
    for i in range(n):
        for j in range(2):
            b = d[(2 + j) * n + i]
            if b != 0.0 and math.isfinite(b):
                q = d[n + i] / b
                if q > d[i]:
                    y_b = (q - d[i]) / m[i]
                    if math.isfinite(y_b):
                        bp[k] = y_b
                        k += 1
    bp[k] = 0.0
    k += 1
    for j in range(1, k):  # insertion sort: a handful of entries, no allocation
        v = bp[j]
        t = j - 1
        while t >= 0 and bp[t] > v:
            bp[t + 1] = bp[t]
            t -= 1
        bp[t + 1] = v
    left = 0.0
    right = math.inf
    for j in range(k):
        if _energy(m, e_max, _point_packed(d, bp[j], tmp)) > 0.0:
            left = bp[j]
        else:
            right = bp[j]
            break
    # Which channels are free inside (left, right), and the energy left for them.
    mid = 2.0 * left + 1.0 if right == math.inf else left + 0.5 * (right - left)
    rest = e_max
    n_free = 0
    last = -1
    for i in range(n):
        f = d[n + i] / (d[i] + mid * m[i])
        if d[2 * n + i] < f < d[3 * n + i]:
            free[i] = 1.0
            n_free += 1
            last = i
        else:
            free[i] = 0.0
            v = min(max(f, d[2 * n + i]), d[3 * n + i])
            rest -= 0.5 * m[i] * v * v
    it = 0
    if rest <= 0.0 or n_free == 0:  # only through rounding at a breakpoint: the left end
        y = left
    elif n_free == 1:
        i = last
        y = (abs(d[n + i]) * math.sqrt(m[i] / (2.0 * rest)) - d[i]) / m[i]
    else:
        # F(y) = S^(-1/2) rises towards target = rest^(-1/2); the bracket is always finite
        target = 1.0 / math.sqrt(rest)
        up = 0.0
        for i in range(n):
            if free[i] != 0.0:
                up += 0.5 * (d[n + i] / m[i]) * d[n + i]
        lo_b = left
        hi_b = min(right, math.sqrt(up / rest) * (1.0 + 1e-12))
        y = lo_b
        while it < _NEWTON_MAX:
            it += 1
            S = 0.0
            dS = 0.0  # -dS/dy
            for i in range(n):
                if free[i] != 0.0:
                    s = d[i] + y * m[i]
                    f = d[n + i] / s  # through the free value: a^2 alone underflows
                    S += m[i] * f * f
                    dS += m[i] * m[i] * f * f / s
            S *= 0.5
            F = 1.0 / math.sqrt(S)
            err = F - target
            if err < 0.0:
                lo_b = y
            else:
                hi_b = y
            if abs(err) <= _NEWTON_RTOL * target or hi_b - lo_b <= 4e-16 * hi_b:
                break
            dF = 0.5 * dS * F * F * F
            y_new = y - err / dF
            if not (lo_b < y_new < hi_b):
                if lo_b > 0.0 and hi_b > 4.0 * lo_b:
                    y_new = math.sqrt(lo_b) * math.sqrt(hi_b)  # geometric: decades at a time
                else:
                    y_new = lo_b + 0.5 * (hi_b - lo_b)
            y = y_new
    y = min(max(y, left), right)
    _point_packed(d, y, rho)
    return y, OPTIMAL, it


@numba.njit(cache=True, error_model="numpy")
def exact_work_size(n: int) -> int:
    """Length of the scratch array :func:`exact_packed_n` needs for n channels."""
    return 5 * n + 1


@numba.njit(cache=True, error_model="numpy")
def exact_kernel_n(L, a, lo, hi, m, e_max):
    """Solve (22n) from curvature, linear term, box, masses and e_max (module docstring).

    Packs the data and calls :func:`exact_packed_n` (new arrays: for single calls; loops use
    the packed kernel with their own arrays).

    Returns
    -------
    (rho, mu, code, iterations)
        ``code`` is :data:`OPTIMAL`, :data:`INFEASIBLE` (NaN point) or :data:`NO_SLATER`.
    """
    n = L.size
    d = np.empty(5 * n + 1)
    d[0:n] = L
    d[n : 2 * n] = a
    d[2 * n : 3 * n] = lo
    d[3 * n : 4 * n] = hi
    d[4 * n : 5 * n] = m
    d[5 * n] = e_max
    rho = np.empty(n)
    mu, code, it = exact_packed_n(d, rho, np.empty(exact_work_size(n)))
    return rho, mu, code, it


def solve_exact_n(p: ProblemN) -> SolutionN:
    """The exact oracle for (22n) (module docstring).

    Examples
    --------
    >>> s = solve_exact_n(ProblemN([1], [0], [3], [0], [-10], [10], [2], 1.0))
    >>> s.status.value, s.rho.tolist(), s.multiplier
    ('optimal', [1.0], 1.0)
    """
    rho = np.empty(p.n)
    mu, code, it = exact_packed_n(p.packed, rho, np.empty(exact_work_size(p.n)))
    status = Status.INFEASIBLE if code == INFEASIBLE else Status.OPTIMAL
    return SolutionN(status, rho, float(mu), int(it))


# -- Clarabel -----------------------------------------------------------------------------
def solve_clarabel_n(p: ProblemN, **settings) -> SolutionN:
    """(22n) as a second-order-cone program through ``clarabel.DefaultSolver``.

    The cone form of :mod:`solvers.conic` with n columns: ``x = rho``, objective
    ``1/2 x' diag(L) x - a' x``; one nonnegative row per finite box bound; the ellipse as
    ``(s_0, W x, s_last)`` in SOC(n + 2) with ``W = diag(sqrt(m / 2))``,
    ``s_0 = (k e + 1/(2k)) / sqrt 2``, ``s_last = (k e - 1/(2k)) / sqrt 2`` and
    ``k = 1 / sqrt(2 e)`` (1 for ``e <= 0``), so ``s_0^2 - s_last^2 = e`` and a negative e_max
    is an infeasible cone program. Unlike :class:`~solvers.clarabel_solver.ClarabelSolver` the
    data are not prescaled (:mod:`solvers.scaling` is written for two channels): this is a
    cross-check for data of governor-like magnitudes, not a production back-end. The status is
    Clarabel's own word, mapped as :mod:`solvers.clarabel_solver` maps it, unchecked.

    Parameters
    ----------
    p : ProblemN
    **settings
        ``clarabel.DefaultSettings`` attributes (``tol_gap_abs``, ...).
    """
    import clarabel
    from scipy import sparse

    from solvers.clarabel_solver import _status

    n = p.n
    rows, cols, vals, b = [], [], [], []
    for i in range(n):
        if math.isfinite(p.hi[i]):  # hi - x >= 0
            rows.append(len(b))
            cols.append(i)
            vals.append(1.0)
            b.append(float(p.hi[i]))
        if math.isfinite(p.lo[i]):  # x - lo >= 0
            rows.append(len(b))
            cols.append(i)
            vals.append(-1.0)
            b.append(-float(p.lo[i]))
    n_box = len(b)
    e = p.e_max
    k = 1.0 / math.sqrt(2.0 * e) if e > 0.0 else 1.0
    s0 = (k * e + 0.5 / k) / math.sqrt(2.0)
    b.append(s0)
    w = np.sqrt(0.5 * p.m)
    for i in range(n):
        rows.append(n_box + 1 + i)
        cols.append(i)
        vals.append(-float(w[i]))
        b.append(0.0)
    b.append((k * e - 0.5 / k) / math.sqrt(2.0))
    A = sparse.csc_matrix((vals, (rows, cols)), shape=(len(b), n))
    P = sparse.diags(p.curvature).tocsc()
    cones = [clarabel.SecondOrderConeT(n + 2)]
    if n_box:
        cones.insert(0, clarabel.NonnegativeConeT(n_box))
    st = clarabel.DefaultSettings()
    st.verbose = False
    for key, value in settings.items():
        setattr(st, key, value)
    sol = clarabel.DefaultSolver(P, -p.linear.copy(), A, np.array(b), cones, st).solve()
    status = _status(str(sol.status).split(".")[-1])
    if status is Status.INFEASIBLE:
        return SolutionN(status, np.full(n, math.nan), math.nan, int(sol.iterations))
    z = np.asarray(sol.z)
    mu = float(z[n_box]) / (2.0 * s0)  # the cone dual's first entry over 2 s_0 (solvers.conic)
    return SolutionN(status, np.asarray(sol.x, dtype=float).copy(), mu, int(sol.iterations))


# -- random instances ---------------------------------------------------------------------
def random_problem_n(rng: np.random.Generator, n: int) -> ProblemN:
    """One random n-channel problem drawn as :func:`solvers.instances.random_problem` draws two.

    Governor magnitudes (values of order 1, masses of order 10, energies of order 1), weights
    sometimes 0, about one bound in eight infinite; boxes are never empty (the infeasible
    cases are built by hand).
    """
    lam = rng.uniform(0.0, 2.0, (2, n))
    lam[rng.random((2, n)) < 0.15] = 0.0
    lam[0, lam.sum(axis=0) == 0.0] = 1.0
    cv = rng.normal(0.0, 1.0, (2, n))
    lo = rng.uniform(-1.5, 0.1, n)
    hi = np.maximum(lo, -0.1) + rng.uniform(0.05, 1.5, n)
    lo[rng.random(n) < 0.12] = -np.inf
    hi[rng.random(n) < 0.12] = np.inf
    m = rng.uniform(1.0, 40.0, n)
    e = float(rng.uniform(0.0, 3.0))
    return ProblemN(lam[0], lam[1], cv[0], cv[1], lo, hi, m, e)


def __getattr__(name: str):
    """``bench_channels`` and ``ChannelTiming`` from :mod:`solvers.bench_n`, imported on use."""
    if name in ("bench_channels", "ChannelTiming"):
        from solvers import bench_n

        return getattr(bench_n, name)
    raise AttributeError(f"module 'solvers.nchannel' has no attribute {name!r}")
