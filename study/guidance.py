"""LOS guidance with backstepping: errors (5), commands (9) and the filtered path update.

Pure functions of measurements, estimates and the previous governor output; no plant model.
"""

from __future__ import annotations

import math

from study.path import Path
from study.scenario import Gains

__all__ = ["Guidance", "commands", "path_errors", "path_update", "wrap", "zeta_over_theta_e"]


def wrap(angle: float) -> float:
    """The angle in (-pi, pi]: pitch is not unwrapped when a vehicle loops."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def path_errors(x: float, z: float, xd: float, zd: float, th_d: float) -> tuple[float, float]:
    """(x_e, z_e) of (5): the position error rotated into the path frame (z down)."""
    c, s = math.cos(th_d), math.sin(th_d)
    return c * (x - xd) - s * (z - zd), s * (x - xd) + c * (z - zd)


def zeta_over_theta_e(a: float, theta_e: float) -> float:
    """zeta / theta_e of (9) without the division.

    zeta = sin(a) - sin(a + theta_e) with a = theta_c - theta_d - beta equals
    -2 cos(a + theta_e/2) sin(theta_e/2), so
    zeta / theta_e = -cos(a + theta_e/2) sinc(theta_e/2), bounded by 1 in magnitude.
    """
    h = 0.5 * theta_e
    sinc = math.sin(h) / h if abs(h) > 1e-8 else 1.0 - h * h / 6.0
    return -math.cos(a + h) * sinc


def commands(path: Path, g: Gains, v_s: float, chi: float, xi: float, x: float, z: float,
             theta: float, u: float, w: float, u_hat_e: float, q_hat_e: float):
    """The LOS commands (9) at one instant: a pure function shared by both simulators.

    ``xi`` is the state of the dirty derivative of theta_c (``theta_dot_c = (theta_c - xi)/T_f``).

    Returns
    -------
    tuple
        (u_c, q_c, x_d, z_d, x_e, z_e, theta_e, theta_d, theta_c)
    """
    xd, zd = path.point(chi)
    th_d = path.theta_d(chi)
    x_e, z_e = path_errors(x, z, xd, zd, th_d)
    e_th = wrap(theta - th_d)
    beta = math.atan2(w, u)  # (7); atan2(0, 0) = 0 at rest
    U = math.hypot(u, w)
    w_bar = 2.0 * u * math.sin(0.5 * e_th) ** 2 - w * math.sin(e_th)  # after (8)
    theta_c = math.atan(z_e / g.delta) + th_d + beta  # (9), look-ahead Delta
    theta_dot_c = (theta_c - xi) / g.theta_dot_filter
    theta_e = wrap(theta - theta_c)  # (7)
    a = theta_c - th_d - beta
    u_c = -g.k_x * x_e + path.u_d_star(chi) * v_s + w_bar - u_hat_e  # (9)
    q_c = (-g.k_theta * theta_e + theta_dot_c
           - z_e * U * zeta_over_theta_e(a, theta_e) - q_hat_e)  # (9)  # fmt: skip
    return u_c, q_c, xd, zd, x_e, z_e, theta_e, th_d, theta_c


def path_update(g: Gains, v_s: float, chi_s: float, x_e: float) -> tuple[float, float]:
    """(chi', chi_s'): chi' = v_s - chi_s (7) and the filtered chi_s' = -k_chi (chi_s + mu x_e)."""
    return v_s - chi_s, -g.k_chi * (chi_s + g.mu * x_e)


class Guidance:
    """The kinematic loop: path parameter chi and chi_s, theta_c's filtered derivative.

    theta_dot_c is a dirty derivative of theta_c: ``xi' = (theta_c - xi)/T_f`` and
    ``theta_dot_c = (theta_c - xi)/T_f``, discretised exactly at the control period. It needs no
    accelerations (beta_dot would) and starts without a kick because xi(0) = theta_c(0).
    """

    def __init__(self, path: Path, gains: Gains, v_s: float, chi0: float, dt: float) -> None:
        self.path, self.g, self.v_s, self.dt = path, gains, v_s, dt
        self.chi, self.chi_s = chi0, 0.0
        self._xi: float | None = None
        self._a = math.exp(-dt / gains.theta_dot_filter)

    def step(self, x, z, theta, u, w, u_hat_e, q_hat_e):
        """Commands for this period, then advance chi and chi_s by one period.

        ``u_hat_e = u_hat - u_o`` and ``q_hat_e = q_hat - q_o`` are the estimated inner-loop
        errors of (7), with u_o, q_o the governor's current output (the network's state). The
        baselines pass 0: with u_o = u_c the term makes (9) implicit in u_c, without solution.

        Returns
        -------
        tuple
            (u_c, q_c, x_d, z_d, x_e, z_e, theta_e, theta_d)
        """
        g = self.g
        if self._xi is None:  # start the derivative filter at theta_c: no kick
            self._xi = commands(self.path, g, self.v_s, self.chi, 0.0, x, z, theta, u, w,
                                u_hat_e, q_hat_e)[-1]  # fmt: skip
        u_c, q_c, xd, zd, x_e, z_e, theta_e, th_d, theta_c = commands(
            self.path, g, self.v_s, self.chi, self._xi, x, z, theta, u, w, u_hat_e, q_hat_e)
        self._xi = theta_c + (self._xi - theta_c) * self._a
        dchi, dchi_s = path_update(g, self.v_s, self.chi_s, x_e)
        self.chi += self.dt * dchi
        self.chi_s += self.dt * dchi_s
        return u_c, q_c, xd, zd, x_e, z_e, theta_e, th_d
