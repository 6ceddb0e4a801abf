"""The extended state observer (13), one per channel, discretised exactly at the control period.

Per channel with measured speed v and input tau (nominal mass m)::

    v_hat'     = -k1 (v_hat - v) + sigma_hat + tau / m        (13)
    sigma_hat' = -k2 (v_hat - v)

is linear, ``X' = A X + B (v, tau/m)``; with v and tau held over a period (zero-order hold) the
update ``X+ = Ad X + Bd (v, tau/m)`` is exact, with Ad, Bd from one matrix exponential.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["ESO", "eso_matrices"]


def eso_matrices(k1: float, k2: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of one channel of (13): state (v_hat, sigma_hat), inputs (v, tau/m)."""
    A = np.array([[-k1, 1.0], [-k2, 0.0]])
    B = np.array([[k1, 1.0], [k2, 0.0]])
    return A, B


class ESO:
    """One channel of the ESO (13)."""

    def __init__(self, k1: float, k2: float, mass: float, dt: float, v0: float) -> None:
        A, B = eso_matrices(k1, k2)
        M = np.zeros((4, 4))
        M[:2, :2], M[:2, 2:] = A * dt, B * dt
        E = expm(M)
        self._Ad, self._Bd = E[:2, :2].tolist(), E[:2, 2:].tolist()
        self.mass = mass
        self.v_hat, self.sigma_hat = v0, 0.0

    def update(self, v: float, tau: float) -> None:
        """Advance one period with the measurement v and the input tau held."""
        (a11, a12), (a21, a22) = self._Ad
        (b11, b12), (b21, b22) = self._Bd
        f = tau / self.mass
        vh, sh = self.v_hat, self.sigma_hat
        self.v_hat = a11 * vh + a12 * sh + b11 * v + b12 * f
        self.sigma_hat = a21 * vh + a22 * sh + b21 * v + b22 * f
