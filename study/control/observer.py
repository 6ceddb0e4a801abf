"""The extended state observer (13), one per channel, discretised exactly at the control period.

Per channel with measured speed v and input tau (nominal mass m)::

    v_hat'     = -k1 (v_hat - v) + sigma_hat + tau / m        (13)
    sigma_hat' = -k2 (v_hat - v)

is linear, ``X' = A X + B (v, tau/m)``; with v and tau held over a period (zero-order hold) the
update ``X+ = Ad X + Bd (v, tau/m)`` is exact, with Ad, Bd from one matrix exponential.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numba
import numpy as np
from scipy.linalg import expm

__all__ = ["EsoChannel", "eso_channel_params", "eso_matrices", "eso_update"]


class EsoChannel(NamedTuple):
    """One channel's exact discrete update: ``Ad`` and ``Bd`` by rows, and the nominal mass."""

    a11: float
    a12: float
    a21: float
    a22: float
    b11: float
    b12: float
    b21: float
    b22: float
    mass: float


def eso_matrices(k1: float, k2: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of one channel of (13): state (v_hat, sigma_hat), inputs (v, tau/m)."""
    A = np.array([[-k1, 1.0], [-k2, 0.0]])
    B = np.array([[k1, 1.0], [k2, 0.0]])
    return A, B


@functools.lru_cache(maxsize=256)
def eso_channel_params(k1: float, k2: float, mass: float, dt: float) -> EsoChannel:
    """The zero-order-hold discretisation of (13) at period dt (cached: a matrix exponential
    per channel and run is a third of a short run's set-up; the record is immutable)."""
    A, B = eso_matrices(k1, k2)
    M = np.zeros((4, 4))
    M[:2, :2], M[:2, 2:] = A * dt, B * dt
    E = expm(M)
    return EsoChannel(
        *(float(v) for v in E[:2, :2].ravel()), *(float(v) for v in E[:2, 2:].ravel()), float(mass)
    )


@numba.njit(cache=True)
def eso_update(
    p: EsoChannel, v_hat: float, sigma_hat: float, v: float, tau: float
) -> tuple[float, float]:
    """Advance one period with the measurement v and the input tau held."""
    f = tau / p.mass
    return (
        p.a11 * v_hat + p.a12 * sigma_hat + p.b11 * v + p.b12 * f,
        p.a21 * v_hat + p.a22 * sigma_hat + p.b21 * v + p.b22 * f,
    )
