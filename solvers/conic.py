"""The second-order-cone form of problem (22), shared by the conic back-ends.

Variables ``x = rho`` (nondimensional, :mod:`solvers.scaling`). Objective
``1/2 x' diag(L) x - a' x``. Constraints as ``h - G x in K``:

* the box (21): ``hi - x >= 0`` and ``x - lo >= 0`` (nonnegative cone, 4 rows);
* the energy ellipse as a rotated cone, ``2 (k e_max) (1 / (2k)) >= ||W x||^2`` with
  ``W = diag(sqrt(m / 2))``, written as the standard cone ``(s_0, W x, s_3)`` in SOC(4) with
  ``s_0 = (k e_max + 1/(2k)) / sqrt 2`` and ``s_3 = (k e_max - 1/(2k)) / sqrt 2``. The scale
  ``k = 1 / sqrt(2 e_max)`` (1 when ``e_max <= 0``) balances the two rotated coordinates, so for
  ``e_max > 0`` the cone is the plain ``sqrt(e_max) >= ||W x||``.

``e_max`` enters only ``h``, so a negative ``e_max`` is an infeasible cone program a solver can
detect itself, and the sparsity of P and G is the same for every instance (solvers reuse one
object through their update calls). Infinite box bounds are replaced by bounds the ellipse
already implies (:func:`solvers.base.finite_box`). The energy multiplier is the cone dual's
first entry over ``2 s_0``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from solvers.base import finite_box
from solvers.packed import A_U, E_MAX, L_U, M_U

__all__ = ["G_COLS", "G_ROWS", "ConeForm", "cone_form", "cone_matrices"]

_SQRT2 = math.sqrt(2.0)
# G in CSC order: column 0 holds rows (0: hi_u, 2: -lo_u, 5: -W_u), column 1 rows
# (1: hi_q, 3: -lo_q, 6: -W_q); the cone rows 4 and 7 have no entries.
G_ROWS = np.array([0, 2, 5, 1, 3, 6])
G_COLS = np.array([0, 0, 0, 1, 1, 1])
# The same structure as CSC index arrays (built from them once), and P's diagonal.
_G_INDPTR = np.searchsorted(G_COLS, np.arange(3)).astype(np.int64)
_P_INDICES = np.array([0, 1])
_P_INDPTR = np.array([0, 1, 2])


class ConeForm(NamedTuple):
    P_diag: np.ndarray  # (2,)
    c: np.ndarray  # (2,) the linear term
    G_vals: np.ndarray  # (6,) in the CSC order of G_ROWS / G_COLS
    h: np.ndarray  # (8,)

    def multiplier(self, z0: float) -> float:
        """The energy multiplier (nondimensional) from the cone dual's first entry."""
        return z0 / (2.0 * self.h[4])


def cone_form(d: np.ndarray) -> ConeForm:
    """The cone data of packed (nondimensional) problem ``d``."""
    lo, hi = finite_box(d)
    w = np.sqrt(0.5 * d[M_U : M_U + 2])
    e = d[E_MAX]
    k = 1.0 / math.sqrt(2.0 * e) if e > 0.0 else 1.0
    s0 = (k * e + 0.5 / k) / _SQRT2
    s3 = (k * e - 0.5 / k) / _SQRT2
    return ConeForm(
        d[L_U : L_U + 2].copy(),
        -d[A_U : A_U + 2].copy(),
        np.array([1.0, -1.0, -w[0], 1.0, -1.0, -w[1]]),
        np.array([hi[0], hi[1], -lo[0], -lo[1], s0, 0.0, 0.0, s3]),
    )


def cone_matrices(cf: ConeForm):
    """``(P, G)`` of ``cf`` as new SciPy CSC matrices, built from the fixed index arrays.

    New arrays every call (a back-end may keep what it is given); straight from the CSC arrays,
    which costs a third of building them from coordinates (measured: 73 against 248 us here).
    """
    from scipy import sparse

    P = sparse.csc_matrix((cf.P_diag.copy(), _P_INDICES, _P_INDPTR), shape=(2, 2))
    G = sparse.csc_matrix((cf.G_vals.copy(), G_ROWS, _G_INDPTR), shape=(8, 2))
    return P, G
