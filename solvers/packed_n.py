"""Problem (22n) in packed form: one float64 array of length ``5 n + 1``, the n-channel layout.

The blocks of n entries are those of :mod:`solvers.packed` with every channel in place of the
two, in the same order::

    d[0 n : 1 n]   curvatures L_i = lam1_i + lam2_i
    d[1 n : 2 n]   linear terms a_i = lam1_i c_i + lam2_i v_i
    d[2 n : 3 n]   lower bounds of the box (21n) (may be -inf)
    d[3 n : 4 n]   upper bounds (may be +inf)
    d[4 n : 5 n]   masses m_i of the energy constraint
    d[5 n]         e_max

so at n = 2 the array is exactly :attr:`Problem.packed <solvers.problem.Problem.packed>`
(``L_U, L_Q, A_U, A_Q, ...``). The kernels here are the n-channel forms of
:mod:`solvers.packed`'s and of :mod:`solvers.scaling`'s, written so that at n = 2 they perform
the same floating-point operations in the same order (a channel loop accumulating from 0 where
those write a two-term sum), hence give the same bits. None allocates: results go into arrays
the caller owns, the only exception being the exact sign's expansion, formed only when g is
within 1e-12 of its terms (:func:`solvers.nchannel.energy_sign_n`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from solvers.nchannel import _energy_sign
from solvers.packed import clip
from solvers.scaling import _pow2

__all__ = [
    "channels",
    "dual_function_n",
    "energy_n",
    "energy_scale_n",
    "infeasible_n",
    "pack_n",
    "prescale_n",
    "rho_scales_n",
]


def pack_n(L, a, lo, hi, m, e_max: float) -> np.ndarray:
    """The packed array of (22n) from curvatures, linear terms, box, masses and ``e_max``."""
    return np.concatenate([L, a, lo, hi, m, [float(e_max)]]).astype(float)


@numba.njit(cache=True, error_model="numpy")
def channels(d: np.ndarray) -> int:
    """n, from the length ``5 n + 1`` of a packed array."""
    return (d.size - 1) // 5


@numba.njit(cache=True, error_model="numpy", inline="always")
def energy_n(d: np.ndarray, r: np.ndarray) -> float:
    """g(rho) of (22n): ``1/2 sum_i m_i rho_i^2 - e_max`` (:func:`solvers.packed.energy`)."""
    n = (d.size - 1) // 5
    s = 0.0
    for i in range(n):
        s += d[4 * n + i] * r[i] * r[i]
    return 0.5 * s - d[5 * n]


@numba.njit(cache=True, error_model="numpy")
def energy_scale_n(d: np.ndarray, r: np.ndarray) -> float:
    """``max(e_max, 1/2 sum m_i rho_i^2)`` (:func:`solvers.packed.energy_scale`)."""
    n = (d.size - 1) // 5
    s = 0.0
    for i in range(n):
        s += d[4 * n + i] * r[i] * r[i]
    return max(d[5 * n], 0.5 * s)


@numba.njit(cache=True, error_model="numpy")
def infeasible_n(d: np.ndarray, c0: np.ndarray) -> bool:
    """The exact certificate (:func:`solvers.packed.infeasible`); ``c0`` receives clip(0)."""
    n = (d.size - 1) // 5
    for i in range(n):
        if d[2 * n + i] > d[3 * n + i]:
            return True
    if d[5 * n] < 0.0:
        return True
    for i in range(n):
        c0[i] = clip(0.0, d[2 * n + i], d[3 * n + i])
    return _energy_sign(d[4 * n : 5 * n], d[5 * n], c0) > 0


@numba.njit(cache=True, error_model="numpy")
def dual_function_n(d: np.ndarray, y: float) -> float:
    """The Lagrangian dual (reduced) at ``y >= 0`` (:func:`solvers.packed.dual_function`)."""
    if not (y >= 0.0) or y == math.inf:
        return -math.inf
    n = (d.size - 1) // 5
    out = -y * d[5 * n]
    for i in range(n):
        s = d[i] + y * d[4 * n + i]
        r = clip(d[n + i] / s, d[2 * n + i], d[3 * n + i])
        out += 0.5 * s * r * r - d[n + i] * r
    return out


@numba.njit(cache=True, error_model="numpy")
def rho_scales_n(d: np.ndarray, out: np.ndarray) -> None:
    """Each channel's scale into ``out`` (:func:`solvers.packed.rho_scales`)."""
    n = (d.size - 1) // 5
    e = max(d[5 * n], 0.0)
    for i in range(n):
        reach = math.sqrt(2.0 * e / d[4 * n + i])
        lo, hi = d[2 * n + i], d[3 * n + i]
        s = max(abs(clip(-reach, lo, hi)), abs(clip(reach, lo, hi))) if reach > 0.0 else 0.0
        if not (s > 0.0) or not math.isfinite(s):
            s = 0.0
            if math.isfinite(lo):
                s = max(s, abs(lo))
            if math.isfinite(hi):
                s = max(s, abs(hi))
        out[i] = s


@numba.njit(cache=True, error_model="numpy")
def prescale_n(d: np.ndarray, out: np.ndarray, s: np.ndarray) -> tuple[float, float]:
    """The nondimensional problem of :func:`solvers.scaling.prescale` for n channels.

    Writes the scaled packed problem into ``out`` (length ``5 n + 1``) and the channel scales
    into ``s`` (length n); returns ``(c_J, c_E)``.
    """
    n = (d.size - 1) // 5
    rho_scales_n(d, s)  # the extents first; s[i] is overwritten by channel i's scale below
    e = max(d[5 * n], 0.0)
    for i in range(n):
        extent = s[i]
        reach = math.sqrt(2.0 * e / d[4 * n + i])
        lo = max(d[2 * n + i], -reach)
        hi = min(d[3 * n + i], reach)
        v = abs(clip(d[n + i] / d[i], lo, hi)) if lo <= hi else 0.0
        if not (v > 0.0 and math.isfinite(v)):
            v = extent
        raw = math.sqrt(v) * math.sqrt(extent) if extent > 0.0 else v
        s[i] = _pow2(raw)
    energy = 0.0
    for i in range(n):
        energy += d[4 * n + i] * s[i] * s[i]
    c_e = _pow2(max(d[5 * n], 0.5 * energy))
    big = 0.0
    for i in range(n):
        big = max(big, d[i] * s[i] * s[i], abs(d[n + i]) * s[i])
    c_j = _pow2(big)
    for i in range(n):
        out[i] = d[i] * s[i] * s[i] / c_j
        out[n + i] = d[n + i] * s[i] / c_j
        out[2 * n + i] = d[2 * n + i] / s[i]
        out[3 * n + i] = d[3 * n + i] / s[i]
        out[4 * n + i] = d[4 * n + i] * s[i] * s[i] / c_e
    out[5 * n] = d[5 * n] / c_e
    return c_j, c_e
