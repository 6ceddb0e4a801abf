"""Nondimensional form of problem (22): what the back-ends are handed, and the way back.

With channel scales ``s_i`` (the geometric mean of where the channel's answer is to be expected,
the magnitude of its unconstrained minimiser ``a_i / L_i`` clipped into its feasible range, and
the extent of that range, :func:`solvers.packed.rho_scales`), an energy scale
``c_E = max(e_max, 1/2 sum m_i s_i^2)``
and an objective scale ``c_J = max_i (L_i s_i^2, |a_i| s_i)``, the substitution
``rho_i = s_i x_i`` turns (22) into the same problem with

    L'_i = L_i s_i^2 / c_J,  a'_i = a_i s_i / c_J,  lo'_i = lo_i / s_i,  hi'_i = hi_i / s_i,
    m'_i = m_i s_i^2 / c_E,  e' = e_max / c_E,

whose largest quadratic or linear coefficient is 1, whose box and ellipse are of order one,
and whose energy multiplier is ``y' = y c_E / c_J``. The scales are powers of two, so the box
maps exactly. A solver whose tolerances are absolute (every interior-point and first-order
method here) is then tested at its best rather than at its worst: on data with weights of 1e-8,
or masses and energy of 1e-9, an unscaled interior-point method stops far from the optimum
while reporting success.

The channel scale was chosen by measurement (Clarabel's own API, optimal answers out of 452
feasible seeded instances, then out of about 250 feasible ones with every field scaled
independently over 1e+-12): no channel scaling 434 / 65, the range extent alone 441 / 90, the
answer alone 450 / 74, their geometric mean 448 / 100. A scale from the range alone leaves a
channel whose range is wide but whose answer is near 0 almost linear after scaling; one from the
answer alone does the same to a channel whose answer is near 0 but whose range is wide.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from solvers.packed import A_U, E_MAX, HI_U, L_U, LO_U, M_U, SIZE, clip, rho_scales

__all__ = ["Scales", "prescale", "unscale"]


@numba.njit(cache=True, error_model="numpy")
def _pow2(v: float) -> float:
    """The power of two nearest ``v`` from above (1 for 0 or a non-finite value)."""
    if not (v > 0.0) or not math.isfinite(v):
        return 1.0
    return math.ldexp(1.0, math.frexp(v)[1])


@numba.njit(cache=True, error_model="numpy")
def prescale(d: np.ndarray) -> tuple[np.ndarray, float, float, float, float]:
    """``(d', s_u, s_q, c_J, c_E)``: the nondimensional packed problem and its scales."""
    extent = rho_scales(d)
    e = max(d[E_MAX], 0.0)
    raw = [0.0, 0.0]
    for i in range(2):
        reach = math.sqrt(2.0 * e / d[M_U + i])
        lo = max(d[LO_U + i], -reach)
        hi = min(d[HI_U + i], reach)
        v = abs(clip(d[A_U + i] / d[L_U + i], lo, hi)) if lo <= hi else 0.0
        if not (v > 0.0 and math.isfinite(v)):
            v = extent[i]
        raw[i] = math.sqrt(v) * math.sqrt(extent[i]) if extent[i] > 0.0 else v
    s = (_pow2(raw[0]), _pow2(raw[1]))
    c_e = _pow2(max(d[E_MAX], 0.5 * (d[M_U] * s[0] * s[0] + d[M_U + 1] * s[1] * s[1])))
    c_j = _pow2(
        max(
            d[L_U] * s[0] * s[0],
            d[L_U + 1] * s[1] * s[1],
            abs(d[A_U]) * s[0],
            abs(d[A_U + 1]) * s[1],
        )
    )
    out = np.empty(SIZE)
    for i in range(2):
        out[L_U + i] = d[L_U + i] * s[i] * s[i] / c_j
        out[A_U + i] = d[A_U + i] * s[i] / c_j
        out[LO_U + i] = d[LO_U + i] / s[i]
        out[HI_U + i] = d[HI_U + i] / s[i]
        out[M_U + i] = d[M_U + i] * s[i] * s[i] / c_e
    out[E_MAX] = d[E_MAX] / c_e
    return out, s[0], s[1], c_j, c_e


@numba.njit(cache=True, error_model="numpy")
def unscale(
    x0: float, x1: float, y: float, s_u: float, s_q: float, c_j: float, c_e: float
) -> tuple[float, float, float]:
    """A nondimensional answer ``(x, y')`` in the problem's own units ``(rho, y)``."""
    return x0 * s_u, x1 * s_q, y * c_j / c_e


class Scales:
    """The scales of one problem, for back-ends that work in Python.

    Examples
    --------
    >>> from solvers import Problem
    >>> p = Problem(1e-8, 0, 1e-8, 0, u_c=0.3, u=0, q_c=0.2, q=0, lo_u=-1, hi_u=1,
    ...             lo_q=-1, hi_q=1, m_u=2, m_q=2, e_max=0.1)
    >>> sc = Scales(p.packed)
    >>> from solvers.packed import A_U, L_U
    >>> coef = max(abs(float(sc.packed[i])) for i in (L_U, L_U + 1, A_U, A_U + 1))
    >>> 0.5 < coef <= 1.0  # weights of 1e-8 become order one (scales are powers of two)
    True
    """

    def __init__(self, d: np.ndarray) -> None:
        self.packed, self.s_u, self.s_q, self.c_j, self.c_e = prescale(d)
        self.packed.flags.writeable = False

    def to_problem_units(self, x: np.ndarray, y: float) -> tuple[np.ndarray, float]:
        """``(rho, y)`` from a nondimensional answer."""
        r0, r1, yy = unscale(
            float(x[0]), float(x[1]), float(y), self.s_u, self.s_q, self.c_j, self.c_e
        )
        return np.array([r0, r1]), yy

    def to_scaled_units(self, rho, y: float) -> tuple[np.ndarray, float]:
        """A warm start in problem units as a nondimensional one."""
        return (
            np.array([float(rho[0]) / self.s_u, float(rho[1]) / self.s_q]),
            float(y) * self.c_e / self.c_j,
        )
