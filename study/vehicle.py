"""The vertical-plane AUV: kinematics (1), kinetics (2), and the hidden hydrodynamics.

Only the simulator calls this module. Controllers see measurements and the nominal masses.

Hydrodynamics (a reconstruction after the REMUS 100 model of Prestero, 2001, MIT thesis; the
numbers live in the scenario's ``[vehicle]`` table, with their sources in the TOML comments)::

    f_u = -m_w w q + X_uu u|u|
    f_w =  m_u u q + Z_ww w|w| + Z_uw u w
    f_q =  M_uw u w + M_uq u q + M_qq q|q| - BG_W sin(theta)

The Coriolis terms ``-m_w w q`` and ``m_u u q`` come from the rigid-body and added-mass matrices.
``M_uw`` is Prestero's combined Munk and lift moment. The restoring moment depends on theta,
which the paper's notation f_q(t, u, w, q) leaves out; the ESO lumps it into sigma_q all the same.
"""

from __future__ import annotations

import math

from study.scenario import Vehicle

__all__ = ["hydrodynamics", "rhs"]


def hydrodynamics(v: Vehicle, theta: float, u: float, w: float, q: float):
    """(f_u, f_w, f_q) of (2): damping, coupling and restoring terms (N, N, N m)."""
    f_u = -v.m_w * w * q + v.X_uu * u * abs(u)
    f_w = v.m_u * u * q + v.Z_ww * w * abs(w) + v.Z_uw * u * w
    f_q = v.M_uw * u * w + v.M_uq * u * q + v.M_qq * q * abs(q) - v.BG_W * math.sin(theta)
    return f_u, f_w, f_q


def rhs(v: Vehicle, s, tau_u: float, tau_q: float, d_u: float, d_w: float, d_q: float):
    """Time derivative of the state ``s = (x, z, theta, u, w, q)`` under (1)-(2)."""
    _, _, th, u, w, q = s
    c, sn = math.cos(th), math.sin(th)
    f_u, f_w, f_q = hydrodynamics(v, th, u, w, q)
    return (
        u * c + w * sn,  # (1)
        -u * sn + w * c,  # (1)
        q,  # (1)
        (f_u + tau_u + d_u) / v.m_u,  # (2)
        (f_w + d_w) / v.m_w,  # (2)
        (f_q + tau_q + d_q) / v.m_q,  # (2)
    )
