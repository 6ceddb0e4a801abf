"""Kinetic control laws: the disturbance-rejection law (17) and the PI baseline of Sec. IV."""

from __future__ import annotations

import numba

__all__ = ["eso_law", "pi_law", "pi_law_clamped"]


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


@numba.njit(cache=True)
def pi_law_clamped(
    kp: float, ki: float, dt: float, integral: float, v: float, v_c: float, lo: float, hi: float
) -> tuple[float, float]:
    """:func:`pi_law` with conditional integration, the anti-windup a PI loop is deployed with
    on saturating actuators: the integral is held in a period where the output lies beyond
    ``[lo, hi]`` and the error would drive it further (tau = -K_P e - K_I int e: a negative e
    raises tau).

    Returns ``(tau, integral)``.
    """
    e = v - v_c
    advanced = integral + e * dt
    tau = -kp * e - ki * advanced
    if (tau > hi and e < 0.0) or (tau < lo and e > 0.0):
        return -kp * e - ki * integral, integral
    return tau, advanced
