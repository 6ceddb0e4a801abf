"""LOS guidance with backstepping: errors (5), the error rate of (6), commands (9), path update.

Pure numba kernels of measurements, estimates and the previous governor output; no plant model.

``theta_dot_c`` (needed by ``q_c`` of (9)) comes from its parts,
``d/dt theta_c = Delta z_e' / (Delta^2 + z_e^2) + theta_d'(chi) chi' + beta'``: the first two
from measured states through (6), the last from a first-order filtered derivative of
``beta = atan2(w, u)`` (``gains.theta_dot_mode = "analytic"``, the default; beta' needs the heave
acceleration, which nothing measures). ``"dirty"`` is the earlier choice, a filtered derivative
of theta_c itself, kept as a variant: it passes every fast move of beta through the filter's
high-frequency gain 1/T into q_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numba
import numpy as np

from study.model.path import PathPoint
from study.model.scenario import Gains, PathSpec

__all__ = [
    "Commands",
    "Geometry",
    "GuidanceCommand",
    "GuidanceInput",
    "GuidanceLaw",
    "GuidanceParams",
    "commands",
    "filter_step",
    "geometry",
    "guidance_params",
    "path_errors",
    "path_update",
    "wrap",
    "zeta_over_theta_e",
]


class GuidanceParams(NamedTuple):
    k_x: float
    k_theta: float
    delta: float  # look-ahead distance Delta (m)
    k_chi: float
    mu: float
    v_s: float  # path-update speed
    dt: float  # control period
    dirty: bool  # theta_dot_c as a filtered derivative of theta_c (else from its parts)
    filter_T: float  # time constant T of the derivative filter in use
    filter_a: float  # exp(-dt / T)


def guidance_params(g: Gains, path: PathSpec, dt: float) -> GuidanceParams:
    dirty = g.theta_dot_mode == "dirty"
    T = g.theta_dot_filter if dirty else g.beta_filter
    return GuidanceParams(
        g.k_x, g.k_theta, g.delta, g.k_chi, g.mu, path.speed, dt, dirty, T, math.exp(-dt / T)
    )


class Geometry(NamedTuple):
    """What the measured states and the path point give before any command (5)-(8)."""

    x_e: float
    z_e: float
    e_theta: float  # theta - theta_d
    beta: float  # atan2(w, u), (7)
    U: float
    w_bar: float  # after (8)
    theta_c: float  # (9): arctan(z_e / Delta) + theta_d + beta
    theta_c_dot_static: float  # the measured parts of d/dt theta_c (all but beta')


class Commands(NamedTuple):
    u_c: float
    q_c: float
    theta_e: float  # theta - theta_c, (7)
    theta_dot_c: float


@numba.njit(cache=True)
def wrap(angle: float) -> float:
    """The angle in (-pi, pi]: pitch is not unwrapped when a vehicle loops."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


@numba.njit(cache=True)
def path_errors(x: float, z: float, xd: float, zd: float, th_d: float) -> tuple[float, float]:
    """(x_e, z_e) of (5): the position error rotated into the path frame (z down).

    NumPy math, so ``path_errors.py_func`` also evaluates on CasADi symbols (the MPC's cost).
    """
    c, s = np.cos(th_d), np.sin(th_d)
    return c * (x - xd) - s * (z - zd), s * (x - xd) + c * (z - zd)


@numba.njit(cache=True)
def zeta_over_theta_e(a: float, theta_e: float) -> float:
    """zeta / theta_e of (9) without the division.

    zeta = sin(a) - sin(a + theta_e) with a = theta_c - theta_d - beta equals
    -2 cos(a + theta_e/2) sin(theta_e/2), so
    zeta / theta_e = -cos(a + theta_e/2) sinc(theta_e/2), bounded by 1 in magnitude.
    """
    h = 0.5 * theta_e
    sinc = math.sin(h) / h if abs(h) > 1e-8 else 1.0 - h * h / 6.0
    return -math.cos(a + h) * sinc


@numba.njit(cache=True)
def geometry(
    gp: GuidanceParams,
    pp: PathPoint,
    chi_dot: float,
    x: float,
    z: float,
    theta: float,
    u: float,
    w: float,
) -> Geometry:
    """Errors (5), the angles of (7)-(9) and the measured parts of theta_c's rate."""
    x_e, z_e = path_errors(x, z, pp.x_d, pp.z_d, pp.theta_d)
    e_th = wrap(theta - pp.theta_d)
    beta = math.atan2(w, u)  # (7); atan2(0, 0) = 0 at rest
    U = math.hypot(u, w)
    w_bar = 2.0 * u * math.sin(0.5 * e_th) ** 2 - w * math.sin(e_th)  # after (8)
    theta_c = math.atan(z_e / gp.delta) + pp.theta_d + beta  # (9), look-ahead Delta
    th_d_dot = pp.dtheta_d * chi_dot
    # (6), with the signs of the theta_d' terms as differentiating (5) gives them
    z_e_dot = -u * math.sin(e_th) + w * math.cos(e_th) + th_d_dot * x_e
    static = gp.delta * z_e_dot / (gp.delta * gp.delta + z_e * z_e) + th_d_dot
    return Geometry(x_e, z_e, e_th, beta, U, w_bar, theta_c, static)


@numba.njit(cache=True)
def filter_step(gp: GuidanceParams, xi: float, value: float) -> tuple[float, float]:
    """A first-order filtered derivative, discretised exactly at the control period.

    ``xi' = (v - xi) / T`` and the derivative estimate ``(v - xi) / T``; the difference is
    wrapped, so an angle crossing +-pi gives no spike. Returns ``(estimate, xi_next)``.
    """
    diff = wrap(value - xi)
    return diff / gp.filter_T, xi + diff * (1.0 - gp.filter_a)


@numba.njit(cache=True)
def commands(
    gp: GuidanceParams,
    pp: PathPoint,
    geo: Geometry,
    theta: float,
    rate: float,
    u_hat_e: float,
    q_hat_e: float,
) -> Commands:
    """The LOS commands (9).

    ``rate`` is the filter's estimate: beta' (analytic mode) or theta_c' (dirty mode).
    ``u_hat_e = u_hat - u_o`` and ``q_hat_e = q_hat - q_o`` are the estimated inner-loop errors
    of (7); the baselines pass 0 (with u_o = u_c the terms make (9) implicit in u_c).
    """
    theta_dot_c = rate if gp.dirty else geo.theta_c_dot_static + rate
    theta_e = wrap(theta - geo.theta_c)  # (7)
    a = geo.theta_c - pp.theta_d - geo.beta
    u_c = -gp.k_x * geo.x_e + pp.u_d_star * gp.v_s + geo.w_bar - u_hat_e  # (9)
    q_c = (
        -gp.k_theta * theta_e
        + theta_dot_c
        - geo.z_e * geo.U * zeta_over_theta_e(a, theta_e)
        - q_hat_e
    )  # (9)
    return Commands(u_c, q_c, theta_e, theta_dot_c)


@numba.njit(cache=True)
def path_update(gp: GuidanceParams, chi: float, chi_s: float, x_e: float) -> tuple[float, float]:
    """One period of chi' = v_s - chi_s (7) and the filtered chi_s' = -k_chi (chi_s + mu x_e)."""
    return chi + gp.dt * (gp.v_s - chi_s), chi_s - gp.dt * gp.k_chi * (chi_s + gp.mu * x_e)


@dataclass(frozen=True, slots=True)
class GuidanceInput:
    """What a guidance law may use in one period (SI units, z down, angles in rad).

    The path point and the errors (5) are the built-in geometry's; ``u_hat_e``, ``q_hat_e``
    are the governor's estimated inner-loop errors of (7) (zero for the baselines).
    """

    t: float
    dt: float
    x: float
    z: float
    theta: float
    u: float
    w: float
    q: float
    chi: float
    x_d: float
    z_d: float
    theta_d: float
    dtheta_d: float
    u_d_star: float
    x_e: float
    z_e: float
    beta: float
    v_s: float
    u_hat_e: float
    q_hat_e: float


@dataclass(frozen=True, slots=True)
class GuidanceCommand:
    """A guidance law's answer: the speed and pitch-rate commands and its pitch reference.

    ``chi_rate`` NaN keeps the path update (7); a number moves chi at that rate instead.
    """

    u_c: float
    q_c: float
    theta_c: float
    theta_dot_c: float = math.nan
    chi_rate: float = math.nan


@runtime_checkable
class GuidanceLaw(Protocol):
    """A guidance law the loop runs in place of the LOS (9) (registry ``guidance``).

    ``reset(setup)`` is called once with the controller's set-up (no hidden plant);
    ``commands(g)`` maps a :class:`GuidanceInput` to a :class:`GuidanceCommand` each period.
    Selected by the scenario's ``[gains] guidance``; it runs in the Python loop.
    """

    def reset(self, setup) -> None: ...

    def commands(self, g: GuidanceInput) -> GuidanceCommand: ...
