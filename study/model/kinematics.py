"""Kinematics (1) and kinetics (2) of the vertical-plane AUV given the hydrodynamic forces.

No hidden numbers live here: the forces and masses come from the caller (the simulator's hidden
plant in :mod:`study.model.vehicle`, a user's vehicle, or the MPC's prediction model, which may
import this module but never :mod:`study.model.vehicle`).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["kinetics", "rk4_step"]


@numba.njit(cache=True)
def kinetics(
    s: tuple,
    f_u: float,
    f_w: float,
    f_q: float,
    m_u: float,
    m_w: float,
    m_q: float,
    tau_u: float,
    tau_q: float,
    d_u: float,
    d_w: float,
    d_q: float,
) -> tuple[float, float, float, float, float, float]:
    """Kinematics (1) and kinetics (2) given the hydrodynamic forces: ``d/dt (x, z, theta,
    u, w, q)``. A user's vehicle supplies its own forces and masses to the same equations, and
    ``kinetics.py_func`` evaluates them on CasADi symbols (the MPC's prediction model)."""
    th, u, w, q = s[2], s[3], s[4], s[5]
    c, sn = np.cos(th), np.sin(th)
    return (
        u * c + w * sn,  # (1)
        -u * sn + w * c,  # (1)
        q,  # (1)
        (f_u + tau_u + d_u) / m_u,  # (2)
        (f_w + d_w) / m_w,  # (2)
        (f_q + tau_q + d_q) / m_q,  # (2)
    )


def rk4_step(f, s, h: float):
    """One classical Runge-Kutta step ``s -> s + h/6 (k1 + 2 k2 + 2 k3 + k4)`` of ``ds/dt = f(s)``.

    The one RK4 of the project for states that support arithmetic (NumPy arrays, CasADi
    symbols): a user's vehicle in the Python loop and the MPC's prediction model use it.
    :func:`study.model.vehicle.rk4` is the same formula, in the same order of operations,
    compiled for the hidden plant's tuples (a test holds the two equal bit for bit).
    """
    k1 = f(s)
    k2 = f(s + 0.5 * h * k1)
    k3 = f(s + 0.5 * h * k2)
    k4 = f(s + h * k3)
    return s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
