"""The 6-DOF REMUS 100 plant (:mod:`study.model.vehicle6`) as a numba kernel, with a current.

:func:`study.model.vehicle6.dynamics6` written out with cross products (S2, S4, S5), so one
control period of RK4 substeps costs microseconds; ``tests/test_loop3d.py`` holds it to
``dynamics6`` at random states. An ocean current V_c, constant and irrotational in NED, enters
through the relative velocity nu_r = nu - (R^T V_c, 0): with C_RB in its
linear-velocity-independent form (S4) the equations of motion hold in nu_r with the
hydrodynamic terms of nu_r (Fossen 2021, Ch. 10, irrotational constant currents), and the
kinematics carry the current::

    eta_dot = J(eta) nu_r + (V_c, 0, 0, 0)
    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau                                 (C1)
"""

from __future__ import annotations

import math

import numba
import numpy as np

from study.model.vehicle6 import Remus6Params, mass_matrix

__all__ = ["plant_params", "plant_period", "plant_rates", "plant_rates_into"]

# slots of the parameter vector
_M, _W, _B, _XG, _YG, _ZG, _XB, _YB, _ZB, _IXX, _IYY, _IZZ = range(12)
(_XUD, _YVD, _YRD, _ZWD, _ZQD, _KPD, _MWD, _MQD, _NVD, _NRD) = range(12, 22)
(_XUU, _YVV, _YRR, _ZWW, _ZQQ, _MWW, _MQQ, _NVV, _NRR, _KPP) = range(22, 32)
(_YUV, _ZUW, _MUW, _NUV, _YUR, _ZUQ, _MUQ, _NUR) = range(32, 40)
_MINV = 40  # 36 entries of M^-1 by rows
_NPARAM = _MINV + 36

_NAMES = (
    "m W B x_G y_G z_G x_B y_B z_B I_xx I_yy I_zz "
    "X_udot Y_vdot Y_rdot Z_wdot Z_qdot K_pdot M_wdot M_qdot N_vdot N_rdot "
    "X_uu Y_vv Y_rr Z_ww Z_qq M_ww M_qq N_vv N_rr K_pp "
    "Y_uv Z_uw M_uw_lift N_uv_lift Y_ur_fin Z_uq_fin M_uq_fin N_ur_fin"
).split()


def plant_params(p: Remus6Params) -> np.ndarray:
    """The kernel's parameter vector: the fields it uses, then M^-1 (S3) by rows."""
    out = np.empty(_NPARAM)
    out[:_MINV] = [getattr(p, n) for n in _NAMES]
    out[_MINV:] = np.linalg.inv(mass_matrix(p)).ravel()
    return out


@numba.njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def plant_rates_into(
    P: np.ndarray,
    eta: np.ndarray,
    nu: np.ndarray,
    tau: np.ndarray,
    vc: np.ndarray,
    deta: np.ndarray,
    dnu: np.ndarray,
    rhs: np.ndarray,
) -> None:
    """(C1) into ``deta``, ``dnu`` (``rhs``: scratch of 6), allocating nothing; ``nu`` is nu_r,
    ``vc`` the NED current (north, east, down)."""
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    ph, th, ps = eta[3], eta[4], eta[5]
    cf, sf, ct, st = math.cos(ph), math.sin(ph), math.cos(th), math.sin(th)
    cp, sp = math.cos(ps), math.sin(ps)
    deta[0] = cp * ct * u + (-sp * cf + cp * st * sf) * v + (sp * sf + cp * cf * st) * w + vc[0]
    deta[1] = sp * ct * u + (cp * cf + sf * st * sp) * v + (-cp * sf + st * sp * cf) * w + vc[1]
    deta[2] = -st * u + ct * sf * v + ct * cf * w + vc[2]
    deta[3] = p + (sf * q + cf * r) * st / ct
    deta[4] = cf * q - sf * r
    deta[5] = (sf * q + cf * r) / ct
    m = P[_M]
    xg, yg, zg = P[_XG], P[_YG], P[_ZG]
    # C_RB nu (S4): [m w x v1 - m w x (r_G x w), m r_G x (w x v1) + w x (I w)]
    wv = _cross(p, q, r, u, v, w)
    gw = _cross(xg, yg, zg, p, q, r)
    wgw = _cross(p, q, r, gw[0], gw[1], gw[2])
    gwv = _cross(xg, yg, zg, wv[0], wv[1], wv[2])
    iw = _cross(p, q, r, P[_IXX] * p, P[_IYY] * q, P[_IZZ] * r)
    # C_A nu (S5): [-a1 x w, -a1 x v1 - a2 x w]
    a1 = (-P[_XUD] * u, -P[_YVD] * v - P[_YRD] * r, -P[_ZWD] * w - P[_ZQD] * q)
    a2 = (-P[_KPD] * p, -P[_MWD] * w - P[_MQD] * q, -P[_NVD] * v - P[_NRD] * r)
    t1 = _cross(a1[0], a1[1], a1[2], p, q, r)
    t2 = _cross(a1[0], a1[1], a1[2], u, v, w)
    t3 = _cross(a2[0], a2[1], a2[2], p, q, r)
    for i in range(3):  # rhs = tau - C nu first
        rhs[i] = tau[i] - (m * (wv[i] - wgw[i]) - t1[i])
        rhs[3 + i] = tau[3 + i] - ((m * gwv[i] + iw[i]) - (t2[i] + t3[i]))
    # -D nu (S6)
    rhs[0] += P[_XUU] * u * abs(u)
    rhs[1] += P[_YVV] * v * abs(v) + P[_YRR] * r * abs(r) + P[_YUV] * u * v + P[_YUR] * u * r
    rhs[2] += P[_ZWW] * w * abs(w) + P[_ZQQ] * q * abs(q) + P[_ZUW] * u * w + P[_ZUQ] * u * q
    rhs[3] += P[_KPP] * p * abs(p)
    rhs[4] += P[_MWW] * w * abs(w) + P[_MQQ] * q * abs(q) + P[_MUW] * u * w + P[_MUQ] * u * q
    rhs[5] += P[_NVV] * v * abs(v) + P[_NRR] * r * abs(r) + P[_NUV] * u * v + P[_NUR] * u * r
    # g(eta) (S7)
    W, B = P[_W], P[_B]
    wb = W - B
    gx = xg * W - P[_XB] * B
    gy = yg * W - P[_YB] * B
    gz = zg * W - P[_ZB] * B
    rhs[0] -= wb * st
    rhs[1] -= -wb * ct * sf
    rhs[2] -= -wb * ct * cf
    rhs[3] -= -gy * ct * cf + gz * ct * sf
    rhs[4] -= gz * st + gx * ct * cf
    rhs[5] -= -gx * ct * sf - gy * st
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += P[_MINV + 6 * i + j] * rhs[j]  # (S2)
        dnu[i] = acc


@numba.njit(cache=True)
def plant_rates(P: np.ndarray, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, vc: np.ndarray):
    """(eta_dot, nu_r_dot) of (C1) in new arrays (:func:`plant_rates_into`)."""
    deta, dnu = np.empty(6), np.empty(6)
    plant_rates_into(P, eta, nu, tau, vc, deta, dnu, np.empty(6))
    return deta, dnu


@numba.njit(cache=True)
def plant_period(
    P: np.ndarray,
    eta: np.ndarray,
    nu: np.ndarray,
    tau: np.ndarray,
    vc: np.ndarray,
    h: float,
    n: int,
):
    """``n`` classical RK4 steps of length h of (C1), tau and the current held.

    The stages in one scratch array (a single allocation besides the two results)."""
    e, v = eta.copy(), nu.copy()
    w = np.empty(66)
    ke, kv = w[0:24], w[24:48]  # the four stages' rates, 6 each
    se, sv, rhs = w[48:54], w[54:60], w[60:66]  # a stage's state, the scratch
    half = 0.5 * h
    sixth = h / 6.0
    for _ in range(n):
        plant_rates_into(P, e, v, tau, vc, ke[0:6], kv[0:6], rhs)
        for st in range(1, 4):
            f = half if st < 3 else h
            for i in range(6):
                se[i] = e[i] + f * ke[6 * (st - 1) + i]
                sv[i] = v[i] + f * kv[6 * (st - 1) + i]
            plant_rates_into(
                P, se, sv, tau, vc, ke[6 * st : 6 * st + 6], kv[6 * st : 6 * st + 6], rhs
            )
        for i in range(6):
            e[i] = e[i] + sixth * (ke[i] + 2.0 * ke[6 + i] + 2.0 * ke[12 + i] + ke[18 + i])
            v[i] = v[i] + sixth * (kv[i] + 2.0 * kv[6 + i] + 2.0 * kv[12 + i] + kv[18 + i])
    return e, v
