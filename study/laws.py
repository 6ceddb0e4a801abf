"""Kinetic control laws: the disturbance-rejection law (17) and the PI baseline of Sec. IV."""

from __future__ import annotations

__all__ = ["PI", "eso_law"]


def eso_law(mass: float, k: float, v: float, v_o: float, sigma_hat: float) -> float:
    """tau = m (-k (v - v_o) - sigma_hat) of (17); the ESO baseline uses v_o = v_c."""
    return mass * (-k * (v - v_o) - sigma_hat)


class PI:
    """tau = -K_P (v - v_c) - K_I int (v - v_c) dt, the integral by the rectangle rule."""

    def __init__(self, kp: float, ki: float, dt: float) -> None:
        self.kp, self.ki, self.dt, self.integral = kp, ki, dt, 0.0

    def __call__(self, v: float, v_c: float) -> float:
        e = v - v_c
        self.integral += e * self.dt
        return -self.kp * e - self.ki * self.integral
