"""The vertical-plane AUV: kinematics (1), kinetics (2), and the hidden hydrodynamics.

Only the simulator calls this module: the controllers see measurements and the nominal masses
(a test checks that no controller module imports it).

Hydrodynamics (a reconstruction after the REMUS 100 model of Prestero, 2001; the numbers and
their sources live in the scenario's ``[vehicle]`` table)::

    f_u = -m_w w q + X_uu u|u|                         - (W - B) sin(theta)
    f_w =  Z_uq u q + Z_ww w|w| + Z_uw u w             + (W - B) cos(theta)
    f_q =  M_uw u w + M_uq u q + M_qq q|q|             - BG_W sin(theta)

The surge term ``-m_w w q`` is the rigid-body and added-mass Coriolis force; ``Z_uq`` lumps the
heave Coriolis term with the added-mass and fin contributions, and ``M_uw`` is Prestero's
combined Munk and lift moment. The restoring moment depends on theta, which the paper's
notation f_q(t, u, w, q) leaves out; the ESO lumps it into sigma_q all the same.

Every function is a numba kernel on :class:`VehicleParams`, called by the compiled loop and by
the Python loop alike.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numba
import numpy as np

from study.model.kinematics import kinetics
from study.model.scenario import Vehicle

__all__ = [
    "ScenarioVehicle",
    "VehicleParams",
    "VehicleProtocol",
    "hydrodynamics",
    "kinetics",
    "rhs",
    "rk4",
    "vehicle_params",
]


class VehicleParams(NamedTuple):
    """The hidden plant's numbers for the kernels (SI units, see :class:`Vehicle`)."""

    m_u: float
    m_w: float
    m_q: float
    X_uu: float
    Z_ww: float
    Z_uw: float
    Z_uq: float
    M_qq: float
    M_uw: float
    M_uq: float
    BG_W: float
    W_minus_B: float


@runtime_checkable
class VehicleProtocol(Protocol):
    """A user's plant for the Python loop: masses and the hydrodynamic forces of (2).

    ``m_u``, ``m_w``, ``m_q`` include added mass; ``hydrodynamics(theta, u, w, q)`` returns
    ``(f_u, f_w, f_q)`` (N, N, N m). The loop integrates (1)-(2) (:func:`kinetics`) with it.
    """

    m_u: float
    m_w: float
    m_q: float

    def hydrodynamics(
        self, theta: float, u: float, w: float, q: float
    ) -> tuple[float, float, float]: ...


def vehicle_params(v: Vehicle) -> VehicleParams:
    """The kernel record of a scenario's vehicle (the nominal masses stay with the controller)."""
    return VehicleParams(
        v.m_u,
        v.m_w,
        v.m_q,
        v.X_uu,
        v.Z_ww,
        v.Z_uw,
        v.Z_uq,
        v.M_qq,
        v.M_uw,
        v.M_uq,
        v.BG_W,
        v.W_minus_B,
    )


@numba.njit(cache=True)
def hydrodynamics(
    v: VehicleParams, theta: float, u: float, w: float, q: float
) -> tuple[float, float, float]:
    """(f_u, f_w, f_q) of (2): damping, coupling, restoring terms (N, N, N m).

    NumPy math and no call to another kernel, so ``hydrodynamics.py_func`` also evaluates on
    CasADi symbols (the oracle MPC's prediction model).
    """
    s, c = np.sin(theta), np.cos(theta)
    f_u = -v.m_w * w * q + v.X_uu * u * np.abs(u) - v.W_minus_B * s
    f_w = v.Z_uq * u * q + v.Z_ww * w * np.abs(w) + v.Z_uw * u * w + v.W_minus_B * c
    f_q = v.M_uw * u * w + v.M_uq * u * q + v.M_qq * q * np.abs(q) - v.BG_W * s
    return f_u, f_w, f_q


@numba.njit(cache=True)
def rhs(
    v: VehicleParams, s: tuple, tau_u: float, tau_q: float, d_u: float, d_w: float, d_q: float
) -> tuple[float, float, float, float, float, float]:
    """Time derivative of the state ``s = (x, z, theta, u, w, q)`` under (1)-(2)."""
    f_u, f_w, f_q = hydrodynamics(v, s[2], s[3], s[4], s[5])
    return kinetics(s, f_u, f_w, f_q, v.m_u, v.m_w, v.m_q, tau_u, tau_q, d_u, d_w, d_q)


@numba.njit(cache=True)
def _axpy(s: tuple, h: float, k: tuple) -> tuple:
    return (
        s[0] + h * k[0],
        s[1] + h * k[1],
        s[2] + h * k[2],
        s[3] + h * k[3],
        s[4] + h * k[4],
        s[5] + h * k[5],
    )


@numba.njit(cache=True)
def rk4(
    v: VehicleParams,
    s: tuple,
    h: float,
    tau_u: float,
    tau_q: float,
    d_u: float,
    d_w: float,
    d_q: float,
) -> tuple:
    """One classical Runge-Kutta step of length h with the inputs and disturbance held."""
    k1 = rhs(v, s, tau_u, tau_q, d_u, d_w, d_q)
    k2 = rhs(v, _axpy(s, 0.5 * h, k1), tau_u, tau_q, d_u, d_w, d_q)
    k3 = rhs(v, _axpy(s, 0.5 * h, k2), tau_u, tau_q, d_u, d_w, d_q)
    k4 = rhs(v, _axpy(s, h, k3), tau_u, tau_q, d_u, d_w, d_q)
    w = h / 6.0
    return (
        s[0] + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
        s[1] + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
        s[2] + w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]),
        s[3] + w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]),
        s[4] + w * (k1[4] + 2 * k2[4] + 2 * k3[4] + k4[4]),
        s[5] + w * (k1[5] + 2 * k2[5] + 2 * k3[5] + k4[5]),
    )


class ScenarioVehicle:
    """The scenario's own plant as a :class:`VehicleProtocol` (registry name
    ``remus-vertical``): the compiled hydrodynamics evaluated from Python.

    The loop integrates this model compiled when ``[vehicle] model`` names it; the object is
    what Python callers (analyses, a user's wrapper) evaluate.
    """

    def __init__(self, sc) -> None:
        self.params = vehicle_params(sc.vehicle)
        self.m_u, self.m_w, self.m_q = self.params.m_u, self.params.m_w, self.params.m_q

    def hydrodynamics(self, theta: float, u: float, w: float, q: float) -> tuple:
        return hydrodynamics(self.params, theta, u, w, q)

    def pitch_jacobian(self, u0: float) -> np.ndarray:
        """d(w', q', theta')/d(w, q, theta) of (1)-(2) at u = u0, w = q = theta = 0.

        The quadratic damping terms have no linear part there; the restoring moment gives
        ``-BG_W / m_q`` and the neutral buoyancy term none.
        """
        v = self.params
        return np.array(
            [
                [v.Z_uw * u0 / v.m_w, v.Z_uq * u0 / v.m_w, 0.0],
                [v.M_uw * u0 / v.m_q, v.M_uq * u0 / v.m_q, -v.BG_W / v.m_q],
                [0.0, 1.0, 0.0],
            ]
        )

    def symbolic_hydrodynamics(self, theta, u, w, q) -> tuple:
        """The same forces on CasADi symbols (what an oracle controller predicts with)."""
        return hydrodynamics.py_func(self.params, theta, u, w, q)
