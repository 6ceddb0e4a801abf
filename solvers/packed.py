"""Problem (22) in packed form: the public layout shared by `Problem`, the kernels and callers.

A packed problem is one float64 array of length :data:`SIZE`; the named indices below are the
only way code outside this module addresses it::

    L_U, L_Q     curvatures L_i = lam1_i + lam2_i
    A_U, A_Q     linear terms a_i = lam1_i c_i + lam2_i v_i (c the command, v the current value)
    LO_U, LO_Q   box (21), lower bounds (may be -inf)
    HI_U, HI_Q   box (21), upper bounds (may be +inf)
    M_U, M_Q     masses of the energy constraint
    E_MAX        energy bound

In these terms ``J(rho) = 1/2 sum_i L_i rho_i^2 - a_i rho_i + const`` and
``g(rho) = 1/2 sum_i m_i rho_i^2 - e_max``. Every function here is a numba kernel, callable from
Python and from other kernels; each formula of (22) is written once, here.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "A_Q",
    "A_U",
    "E_MAX",
    "HI_Q",
    "HI_U",
    "L_Q",
    "L_U",
    "LO_Q",
    "LO_U",
    "M_Q",
    "M_U",
    "SIZE",
    "TINY",
    "clip",
    "dual_function",
    "energy",
    "energy_scale",
    "energy_sign",
    "infeasible",
    "objective_scale",
    "pack",
    "reduced_objective",
    "rho_scales",
]

L_U, L_Q, A_U, A_Q, LO_U, LO_Q, HI_U, HI_Q, M_U, M_Q, E_MAX = range(11)
SIZE = 11

# Smallest scale a relative measure divides by: keeps 0/0 finite where a problem has no scale
# (a box {0} with e_max = 0), so any nonzero violation of such a problem counts in full.
TINY = 1e-300


@numba.njit(cache=True, error_model="numpy")
def pack(
    lam1_u: float,
    lam2_u: float,
    lam1_q: float,
    lam2_q: float,
    u_c: float,
    u: float,
    q_c: float,
    q: float,
    lo_u: float,
    hi_u: float,
    lo_q: float,
    hi_q: float,
    m_u: float,
    m_q: float,
    e_max: float,
) -> np.ndarray:
    """The packed array of problem (22) from its fields (the column order of ``solve``)."""
    d = np.empty(SIZE)
    d[L_U] = lam1_u + lam2_u
    d[L_Q] = lam1_q + lam2_q
    d[A_U] = lam1_u * u_c + lam2_u * u
    d[A_Q] = lam1_q * q_c + lam2_q * q
    d[LO_U] = lo_u
    d[LO_Q] = lo_q
    d[HI_U] = hi_u
    d[HI_Q] = hi_q
    d[M_U] = m_u
    d[M_Q] = m_q
    d[E_MAX] = e_max
    return d


@numba.njit(cache=True, error_model="numpy")
def clip(v: float, lo: float, hi: float) -> float:
    """The middle of three numbers (the projection P of (23) on one channel)."""
    return min(max(v, lo), hi)


@numba.njit(cache=True, error_model="numpy")
def energy(d: np.ndarray, r0: float, r1: float) -> float:
    """g(rho) of (22): ``m_u u_o^2/2 + m_q q_o^2/2 - e_max`` (negative inside the ellipse)."""
    return 0.5 * (d[M_U] * r0 * r0 + d[M_Q] * r1 * r1) - d[E_MAX]


@numba.njit(cache=True, error_model="numpy")
def reduced_objective(d: np.ndarray, r0: float, r1: float) -> float:
    """J of (22) minus its constant: ``1/2 sum L_i rho_i^2 - a_i rho_i``.

    Differences of J need no constant; the constant is :meth:`Problem.objective_constant`.
    """
    return 0.5 * (d[L_U] * r0 * r0 + d[L_Q] * r1 * r1) - d[A_U] * r0 - d[A_Q] * r1


@numba.njit(cache=True, error_model="numpy")
def _two_sum(a: float, b: float) -> tuple[float, float]:
    """``s + e == a + b`` exactly, ``s = fl(a + b)`` (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@numba.njit(cache=True, error_model="numpy")
def _two_prod(a: float, b: float) -> tuple[float, float]:
    """``p + e == a * b`` exactly, ``p = fl(a * b)`` (Dekker's split; no overflow in range)."""
    p = a * b
    c = 134217729.0 * a  # 2^27 + 1
    a1 = c - (c - a)
    a2 = a - a1
    c = 134217729.0 * b
    b1 = c - (c - b)
    b2 = b - b1
    return p, ((a1 * b1 - p) + a1 * b2 + a2 * b1) + a2 * b2


@numba.njit(cache=True, error_model="numpy")
def _grow(h: np.ndarray, n: int, b: float) -> int:
    """Add b to the nonoverlapping expansion ``h[:n]`` (Shewchuk's Grow-Expansion, zeros out)."""
    q = b
    k = 0
    for i in range(n):
        q, e = _two_sum(q, h[i])
        if e != 0.0:
            h[k] = e
            k += 1
    if q != 0.0:
        h[k] = q
        k += 1
    return k


@numba.njit(cache=True, error_model="numpy")
def energy_sign(d: np.ndarray, r0: float, r1: float) -> int:
    """The exact sign (-1, 0, 1) of g(r0, r1), the data and the point taken as exact binary numbers.

    Where the float value is clear of its rounding it decides; otherwise g is summed exactly as
    an expansion of error-free products and sums (Shewchuk, 1997), whose largest component
    carries the sign. Valid for the magnitudes :class:`~solvers.problem.Problem` admits (no
    product over- or underflows).
    """
    g = energy(d, r0, r1)
    terms = 0.5 * (d[M_U] * r0 * r0 + d[M_U + 1] * r1 * r1) + abs(d[E_MAX])
    if abs(g) > 1e-12 * terms:
        return 1 if g > 0.0 else -1
    h = np.zeros(16)
    n = 0
    for m, r in ((d[M_U], r0), (d[M_U + 1], r1)):
        p, e = _two_prod(r, r)
        for v in (p, e):
            q, f = _two_prod(m, v)
            n = _grow(h, n, 0.5 * q)  # halving is exact: no term is near underflow
            n = _grow(h, n, 0.5 * f)
    n = _grow(h, n, -d[E_MAX])
    if n == 0:
        return 0
    return 1 if h[n - 1] > 0.0 else -1


@numba.njit(cache=True, error_model="numpy")
def infeasible(d: np.ndarray) -> bool:
    """The exact infeasibility certificate: empty box, ``e_max < 0``, or g(clip(0)) > 0.

    g is smallest over the box at the box point nearest the origin; its sign there is settled
    exactly (:func:`energy_sign`), so a single feasible point on the ellipse is feasible.
    """
    if d[LO_U] > d[HI_U] or d[LO_Q] > d[HI_Q] or d[E_MAX] < 0.0:
        return True
    return energy_sign(d, clip(0.0, d[LO_U], d[HI_U]), clip(0.0, d[LO_Q], d[HI_Q])) > 0


@numba.njit(cache=True, error_model="numpy")
def dual_function(d: np.ndarray, y: float) -> float:
    """The Lagrangian dual of (22) (reduced: without J's constant) at ``y >= 0``.

    ``D(y) = min over the box of J(rho) + y g(rho)``, separable: each channel's minimiser is
    ``clip(a_i / (L_i + y m_i))``. By weak duality ``D(y) <= J(rho)`` for every feasible rho and
    every ``y >= 0``, whoever computed y: a certified lower bound. ``-inf`` for y < 0 or NaN.
    """
    if not (y >= 0.0) or y == math.inf:
        return -math.inf
    out = -y * d[E_MAX]
    for i in range(2):
        s = d[L_U + i] + y * d[M_U + i]
        r = clip(d[A_U + i] / s, d[LO_U + i], d[HI_U + i])
        out += 0.5 * s * r * r - d[A_U + i] * r
    return out


@numba.njit(cache=True, error_model="numpy")
def rho_scales(d: np.ndarray) -> tuple[float, float]:
    """Each channel's own scale: the largest magnitude in its feasible range, as the data tell.

    The range is the box cut by the channel's reach on the ellipse, ``sqrt(2 e_max / m_i)``;
    where that leaves no extent (e_max = 0), the largest finite bound magnitude. Violations of
    the box are measured against it, and the nondimensional form divides by it.
    """
    e = max(d[E_MAX], 0.0)
    out0 = 0.0
    out1 = 0.0
    for i in range(2):
        reach = math.sqrt(2.0 * e / d[M_U + i])
        lo, hi = d[LO_U + i], d[HI_U + i]
        s = max(abs(clip(-reach, lo, hi)), abs(clip(reach, lo, hi))) if reach > 0.0 else 0.0
        if not (s > 0.0) or not math.isfinite(s):
            s = 0.0
            if math.isfinite(lo):
                s = max(s, abs(lo))
            if math.isfinite(hi):
                s = max(s, abs(hi))
        if i == 0:
            out0 = s
        else:
            out1 = s
    return out0, out1


@numba.njit(cache=True, error_model="numpy")
def energy_scale(d: np.ndarray, r0: float, r1: float) -> float:
    """The magnitude of the terms of g at rho, ``max(e_max, 1/2 sum m_i rho_i^2)``.

    The energy constraint's violation is measured against it: relative to ``e_max`` for a point
    near the ellipse, whatever the other channel's box allows.
    """
    return max(d[E_MAX], 0.5 * (d[M_U] * r0 * r0 + d[M_Q] * r1 * r1))


@numba.njit(cache=True, error_model="numpy")
def objective_scale(d: np.ndarray, r0: float, r1: float) -> float:
    """The magnitude of the terms of the reduced J at rho: what its rounding error scales with.

    ``1/2 sum_i (L_i rho_i^2 + 2 |a_i rho_i| + a_i^2 / L_i)``; the last term is the depth of the
    unconstrained minimum, so the scale is positive whenever the objective is not identically
    flat.
    """
    out = 0.0
    for i, r in enumerate((r0, r1)):
        L, a = d[L_U + i], d[A_U + i]
        out += 0.5 * (L * r * r + 2.0 * abs(a * r) + a * (a / L))
    return out
