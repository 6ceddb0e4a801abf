"""Kinetic control laws: the disturbance-rejection law (17) and the PI baseline of Sec. IV."""

from __future__ import annotations

import numba

__all__ = ["eso_law", "pi_law"]


@numba.njit(cache=True)
def eso_law(mass: float, k: float, v: float, v_o: float, sigma_hat: float) -> float:
    """tau = m (-k (v - v_o) - sigma_hat) of (17); the ESO baseline uses v_o = v_c."""
    return mass * (-k * (v - v_o) - sigma_hat)


@numba.njit(cache=True)
def pi_law(
    kp: float, ki: float, dt: float, integral: float, v: float, v_c: float
) -> tuple[float, float]:
    """tau = -K_P (v - v_c) - K_I int (v - v_c) dt (the integral by the rectangle rule).

    Returns ``(tau, integral)`` with the integral advanced by one period.
    """
    e = v - v_c
    integral += e * dt
    return -kp * e - ki * integral, integral
