"""The 6-DOF REMUS 100 (study.model.vehicle6) against independent references.

(a) the vertical-plane restriction against the study's own kinetics (1)-(2); (b) conservation
of kinetic energy without dissipation, as an RK4 convergence order; (c) fin step responses
against a second implementation written here from Fossen's matrix equations, integrated by
SciPy's DOP853, plus the response signs; and Prestero's printed added-mass cross terms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from study.model.scenario import load_scenario
from study.model.vehicle import rhs, vehicle_params
from study.model.vehicle6 import (
    FinCommand,
    Remus6,
    Remus6Params,
    coriolis_added_mass,
    dynamics6,
    kinematics6,
    mass_matrix,
    paper_inputs,
    planar_compatible,
    rk4_step6,
    vertical_plane_vehicle,
)
from study.registry import VEHICLES, VEHICLES6

P = Remus6Params()
RNG_SEED = 20260423


def _planar_states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x, z = rng.uniform(-50, 50), rng.uniform(0, 30)
        th = rng.uniform(-0.6, 0.6)
        u, w, q = rng.uniform(0.2, 2.5), rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 0.5)
        tau_u, tau_q = rng.uniform(-5, 10), rng.uniform(-3, 3)
        yield (x, z, th, u, w, q), tau_u, tau_q


def _six(s, tau_u, tau_q):
    x, z, th, u, w, q = s
    return (
        np.array([x, 0.0, z, 0.0, th, 0.0]),
        np.array([u, 0.0, w, 0.0, q, 0.0]),
        paper_inputs(tau_u, tau_q),
    )


# ---------------------------------------------------------------------------------------------
# (a) the vertical plane
# ---------------------------------------------------------------------------------------------


def test_vertical_plane_matches_the_study_kinetics_to_round_off():
    """planar_compatible parameters: the 6-DOF derivatives are the study's rhs of (1)-(2).

    The scale of each component is the sum of the magnitudes of its terms over the mass, so
    the bound is a few units of round-off of that sum (1e-12 relative).
    """
    p = planar_compatible(P)
    v = vertical_plane_vehicle(p)
    vp = vehicle_params(v)
    worst = 0.0
    for s, tau_u, tau_q in _planar_states(500, RNG_SEED):
        eta, nu, tau = _six(s, tau_u, tau_q)
        eta_dot, nu_dot = dynamics6(eta, nu, tau, p)
        ref = np.array(rhs(vp, s, tau_u, tau_q, 0.0, 0.0, 0.0))
        got = np.array([eta_dot[0], eta_dot[2], eta_dot[4], nu_dot[0], nu_dot[2], nu_dot[4]])
        x, z, th, u, w, q = s
        scale = np.array(
            [
                abs(u) + abs(w),
                abs(u) + abs(w),
                abs(q),
                (v.m_w * abs(w * q) + abs(v.X_uu) * u * u + abs(v.W_minus_B) + abs(tau_u)) / v.m_u,
                (abs(v.Z_uq * u * q) + abs(v.Z_ww) * w * w + abs(v.Z_uw * u * w) + abs(v.W_minus_B))
                / v.m_w,
                (
                    abs(v.M_uw * u * w)
                    + abs(v.M_uq * u * q)
                    + abs(v.M_qq) * q * q
                    + abs(v.BG_W)
                    + abs(tau_q)
                )
                / v.m_q,
            ]
        )
        rel = np.abs(got - ref) / scale
        worst = max(worst, float(rel.max()))
        # the plane is invariant: no sway, roll or yaw acceleration, no y, phi, psi rate
        assert eta_dot[1] == eta_dot[3] == eta_dot[5] == 0.0
        assert nu_dot[1] == nu_dot[3] == nu_dot[5] == 0.0
    assert worst < 1e-12, worst


def test_full_remus_in_the_plane_differs_by_the_derived_terms_only():
    """Prestero's full parameters: M's coupling and the in-plane terms that (2) lacks.

    With f_u, f_w, f_q the study's hydrodynamics of the mapped Vehicle, the 6-DOF rows read
    (hand derivation from S2-S7, v = p = r = phi = psi = 0, x_G = x_B = 0)::

        m_u u' + m z_G q'             = f_u + tau_u + Z_qdot q^2
        m_w w' - Z_qdot q'            = f_w + m z_G q^2 + Z_qq q abs(q)
        m_q q' + m z_G u' - M_wdot w' = f_q + tau_q - m z_G w q + M_ww w abs(w)
    """
    p = P
    v = vertical_plane_vehicle(p)
    vp = vehicle_params(v)
    mzg = p.m * p.z_G
    worst = 0.0
    for s, tau_u, tau_q in _planar_states(300, RNG_SEED + 1):
        eta, nu, tau = _six(s, tau_u, tau_q)
        _, nd = dynamics6(eta, nu, tau, p)
        x, z, th, u, w, q = s
        # the study's accelerations times its masses are its forces f + tau
        fu, fw, fq = np.array(rhs(vp, s, tau_u, tau_q, 0.0, 0.0, 0.0))[3:] * [v.m_u, v.m_w, v.m_q]
        lhs = np.array(
            [
                v.m_u * nd[0] + mzg * nd[4],
                v.m_w * nd[2] - p.Z_qdot * nd[4],
                v.m_q * nd[4] + mzg * nd[0] - p.M_wdot * nd[2],
            ]
        )
        rhs_ = np.array(
            [
                fu + p.Z_qdot * q * q,
                fw + mzg * q * q + p.Z_qq * q * abs(q),
                fq - mzg * w * q + p.M_ww * w * abs(w),
            ]
        )
        scale = np.abs(lhs).sum() + np.abs(rhs_).sum() + 1.0
        worst = max(worst, float(np.abs(lhs - rhs_).max() / scale))
        assert nd[1] == nd[3] == nd[5] == 0.0
    assert worst < 1e-12, worst


def test_the_mapping_gives_the_study_scenarios_remus_numbers():
    """Prestero's split coefficients recombine to the combined ones the scenario quotes."""
    v = vertical_plane_vehicle(P)
    paper = load_scenario("paper").vehicle
    restoring = load_scenario("remus-restoring").vehicle
    # the scenario prints 3 significant digits: half a unit of the last one
    for name, half in (("m_u", 0.05), ("m_w", 0.05), ("m_q", 0.005), ("X_uu", 0.005)):
        assert abs(getattr(v, name) - getattr(paper, name)) <= half, name
    for name, half in (("Z_ww", 0.5), ("Z_uw", 0.05), ("Z_uq", 0.05), ("M_uw", 0.05)):
        assert abs(getattr(v, name) - getattr(paper, name)) <= half, name
    assert abs(v.M_uq - paper.M_uq) <= 0.05
    assert abs(v.BG_W - restoring.BG_W) <= 0.005
    assert v.W_minus_B == paper.W_minus_B == 0.0


# Prestero's added-mass cross terms (Tables C.6, C.8) as (force index, velocity indices, value,
# half a unit of the last printed digit); u v w p q r = 0 1 2 3 4 5.
PRESTERO_CROSS = [
    ("X_wq", 0, (2, 4), -35.5, 0.05),
    ("X_qq", 0, (4, 4), -1.93, 0.005),
    ("X_vr", 0, (1, 5), 35.5, 0.05),
    ("X_rr", 0, (5, 5), -1.93, 0.005),
    ("Y_ur,a", 1, (0, 5), -0.930, 0.0005),
    ("Y_wp", 1, (2, 3), 35.5, 0.05),
    ("Y_pq", 1, (3, 4), 1.93, 0.005),
    ("Z_uq,a", 2, (0, 4), 0.930, 0.0005),
    ("Z_vp", 2, (1, 3), -35.5, 0.05),
    ("Z_rp", 2, (5, 3), 1.93, 0.005),
    ("M_uq,a", 4, (0, 4), 1.93, 0.005),
    ("M_uw,a", 4, (0, 2), 34.6, 0.05),
    ("M_vp", 4, (1, 3), -1.93, 0.005),
    ("N_uv,a", 5, (0, 1), -34.6, 0.05),
    ("N_ur,a", 5, (0, 5), 1.93, 0.005),
    ("N_wp", 5, (2, 3), -1.93, 0.005),
    # Prestero prints 4.86 and -4.86; Fossen's formula gives K_pdot - N_rdot = 4.81: a 1 %
    # difference of his (the only two that do not round to his value), allowed here and
    # stated in the module
    ("M_rp", 4, (5, 3), 4.86, 0.06),
    ("N_pq", 5, (3, 4), -4.86, 0.06),
]


def _added_mass_force(nu):
    return -coriolis_added_mass(P, nu) @ nu


@pytest.mark.parametrize(
    "name,row,idx,value,half", PRESTERO_CROSS, ids=[c[0] for c in PRESTERO_CROSS]
)
def test_added_mass_coriolis_gives_prestero_cross_terms(name, row, idx, value, half):
    """The coefficient of nu_i nu_j in -C_A(nu) nu, by polarisation, against Prestero's table."""
    i, j = idx
    e = np.eye(6)
    if i == j:
        coef = _added_mass_force(e[i])[row]
    else:
        coef = (_added_mass_force(e[i] + e[j]) - _added_mass_force(e[i]) - _added_mass_force(e[j]))[
            row
        ]
    assert abs(coef - value) <= half, (name, coef)


# ---------------------------------------------------------------------------------------------
# (b) energy
# ---------------------------------------------------------------------------------------------


def _conservative(p: Remus6Params) -> Remus6Params:
    """No damping, lift or restoring: every D coefficient 0, W = B and the CB at the CG (an
    off-axis CG, so that every block of C_RB is exercised)."""
    zero = {
        f.name: 0.0
        for f in dataclasses.fields(p)
        if f.name.startswith(("X_uu", "Y_vv", "Y_rr", "Z_ww", "Z_qq", "M_ww", "M_qq", "N_vv"))
        or f.name.startswith(("N_rr", "K_pp", "Y_uv", "Z_uw", "M_uw", "N_uv", "Y_ur", "Z_uq"))
        or f.name.startswith(("M_uq", "N_ur"))
    }
    r_g = {"x_G": 0.01, "y_G": 0.004, "z_G": 0.0196}
    return dataclasses.replace(
        p, **zero, **r_g, B=p.W, x_B=r_g["x_G"], y_B=r_g["y_G"], z_B=r_g["z_G"]
    )


NU0 = np.array([1.5, 0.3, -0.2, 1.0, 0.3, -0.4])  # m/s, rad/s: every block of C(nu) active


def _energy_drift(p, h, t_end, nu0):
    M = mass_matrix(p)
    eta, nu = np.zeros(6), nu0.copy()
    e0 = 0.5 * nu @ M @ nu
    for _ in range(int(round(t_end / h))):
        eta, nu = rk4_step6(eta, nu, np.zeros(6), p, h)
    return abs(0.5 * nu @ M @ nu - e0) / e0


def test_kinetic_energy_is_conserved_to_the_integrators_order():
    """The drift shrinks at least 2^4 = 16 times per halving of h (RK4's order).

    Measured: about 31 per halving (order 5): RK4's error in this quadratic invariant is one
    order above its state error, which the next test shows is order 4. The bound 12 allows
    the next order's share at the largest h; a C(nu) that is not skew-symmetric makes the drift
    O(1) in h (ratio near 1) and fails. Round-off (1e-16 of the energy per step) stays far
    below the drifts (1e-2 to 1e-5).
    """
    p = _conservative(P)
    drifts = [_energy_drift(p, h, 20.0, NU0) for h in (0.1, 0.05, 0.025)]
    ratios = [drifts[0] / drifts[1], drifts[1] / drifts[2]]
    assert drifts[2] > 1e-12, drifts  # above round-off, so the ratio measures the method
    for r in ratios:
        assert r > 12.0, (drifts, ratios)


def test_rk4_state_error_is_fourth_order():
    """The state's global error at t = 5 s against h/32 shrinks 16 times per halving (12-20:
    the reference's own error and the next order at the largest h; measured 18 and 17)."""
    p = _conservative(P)

    def run(h):
        eta, nu = np.zeros(6), NU0.copy()
        for _ in range(int(round(5.0 / h))):
            eta, nu = rk4_step6(eta, nu, np.zeros(6), p, h)
        return np.concatenate([eta, nu])

    ref = run(0.1 / 32)
    err = [np.abs(run(h) - ref).max() for h in (0.1, 0.05, 0.025)]
    for r in (err[0] / err[1], err[1] / err[2]):
        assert 12.0 < r < 20.0, err


def test_energy_is_not_conserved_with_damping():
    """The check above can fail: with Prestero's damping the energy falls."""
    p = dataclasses.replace(P, B=P.W, z_G=0.0)
    assert _energy_drift(p, 0.05, 5.0, NU0) > 0.1


# ---------------------------------------------------------------------------------------------
# (c) fin step responses against a second implementation
# ---------------------------------------------------------------------------------------------


def _S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], float)


def _m2c(M, nu):
    """Fossen (2021, Theorem 3.2), the general formula (MSS m2c.m), for any symmetric M."""
    M = 0.5 * (M + M.T)
    a1 = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    a2 = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -_S(a1)
    C[3:, :3] = -_S(a1)
    C[3:, 3:] = -_S(a2)
    return C


def _reference_rhs(p: Remus6Params):
    """M nu' + C(nu) nu + D(nu) nu + g(eta) = tau, assembled independently of the module.

    M: Prestero's mass matrix as he writes it (his thesis' "Amat"); C_RB and C_A from the
    general formula of M_RB and M_A; D(nu) as a matrix; g from the rotated weight and buoyancy
    vectors (Fossen's gRvect); the Euler kinematics composed from elementary rotations.
    """
    m, xg, yg, zg = p.m, p.x_G, p.y_G, p.z_G
    MRB = np.array(
        [
            [m, 0, 0, 0, m * zg, -m * yg],
            [0, m, 0, -m * zg, 0, m * xg],
            [0, 0, m, m * yg, -m * xg, 0],
            [0, -m * zg, m * yg, p.I_xx, 0, 0],
            [m * zg, 0, -m * xg, 0, p.I_yy, 0],
            [-m * yg, m * xg, 0, 0, 0, p.I_zz],
        ]
    )
    MA = -np.array(
        [
            [p.X_udot, 0, 0, 0, 0, 0],
            [0, p.Y_vdot, 0, 0, 0, p.Y_rdot],
            [0, 0, p.Z_wdot, 0, p.Z_qdot, 0],
            [0, 0, 0, p.K_pdot, 0, 0],
            [0, 0, p.M_wdot, 0, p.M_qdot, 0],
            [0, p.N_vdot, 0, 0, 0, p.N_rdot],
        ]
    )
    Minv = np.linalg.inv(MRB + MA)
    r_g, r_b = np.array([xg, yg, zg]), np.array([p.x_B, p.y_B, p.z_B])

    def rot(axis, a):
        c, s = np.cos(a), np.sin(a)
        if axis == "x":
            return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        if axis == "y":
            return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    def D(nu):
        u, v, w, pp, q, r = nu
        out = np.zeros((6, 6))
        out[0, 0] = -p.X_uu * abs(u)
        out[1, 1] = -(p.Y_vv * abs(v) + p.Y_uv * u)
        out[1, 5] = -(p.Y_rr * abs(r) + p.Y_ur_fin * u)
        out[2, 2] = -(p.Z_ww * abs(w) + p.Z_uw * u)
        out[2, 4] = -(p.Z_qq * abs(q) + p.Z_uq_fin * u)
        out[3, 3] = -p.K_pp * abs(pp)
        out[4, 2] = -(p.M_ww * abs(w) + p.M_uw_lift * u)
        out[4, 4] = -(p.M_qq * abs(q) + p.M_uq_fin * u)
        out[5, 1] = -(p.N_vv * abs(v) + p.N_uv_lift * u)
        out[5, 5] = -(p.N_rr * abs(r) + p.N_ur_fin * u)
        return out

    def fins(nu, cmd):
        dr = min(max(cmd.delta_r, -p.delta_max), p.delta_max)
        ds = min(max(cmd.delta_s, -p.delta_max), p.delta_max)
        t = min(max(cmd.thrust, p.thrust_min), p.thrust_max)
        u2 = nu[0] ** 2
        return np.array(
            [t, p.Y_uudr * u2 * dr, p.Z_uuds * u2 * ds, p.K_prop / p.X_prop * t,
             p.M_uuds * u2 * ds, p.N_uudr * u2 * dr]
        )  # fmt: skip

    def f(_t, x, cmd):
        eta, nu = x[:6], x[6:]
        R = rot("z", eta[5]) @ rot("y", eta[4]) @ rot("x", eta[3])
        fg = R.T @ np.array([0, 0, p.W])
        fb = -R.T @ np.array([0, 0, p.B])
        g = -np.concatenate([fg + fb, np.cross(r_g, fg) + np.cross(r_b, fb)])
        C = _m2c(MRB, nu) + _m2c(MA, nu)
        nu_dot = Minv @ (fins(nu, cmd) - C @ nu - D(nu) @ nu - g)
        # Euler-angle rates: omega = e_x phi' + R_x^T e_y theta' + R_x^T R_y^T e_z psi'
        Rx, Ry = rot("x", eta[3]), rot("y", eta[4])
        E = np.column_stack([[1, 0, 0], Rx.T @ [0, 1, 0], Rx.T @ Ry.T @ [0, 0, 1]])
        return np.concatenate([R @ nu[:3], np.linalg.solve(E, nu[3:]), nu_dot])

    return f


TRIM_THRUST = -P.X_uu * 1.5**2  # N, holds u = 1.5 m/s level (Prestero's trim speed)


def _module_run(cmd, h, t_end, p=P):
    veh = Remus6(p)
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0.0])
    for _ in range(int(round(t_end / h))):
        eta, nu = veh.step_fins(eta, nu, cmd, h)
    return np.concatenate([eta, nu])


def _reference_run(cmd, t_end, p=P):
    x0 = np.concatenate([np.zeros(6), [1.5, 0, 0, 0, 0, 0.0]])
    sol = solve_ivp(
        _reference_rhs(p), (0.0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-12, args=(cmd,)
    )
    assert sol.success
    return sol.y[:, -1]


STEPS = {
    "rudder": FinCommand(delta_r=np.deg2rad(10.0), delta_s=0.0, thrust=TRIM_THRUST),
    "stern": FinCommand(delta_r=0.0, delta_s=np.deg2rad(5.0), thrust=TRIM_THRUST),
    "both": FinCommand(delta_r=np.deg2rad(-8.0), delta_s=np.deg2rad(-4.0), thrust=6.0),
}


def _reference_rk4(cmd, h, t_end, p=P):
    """The reference's equations under a classical RK4 written here (same h as the module)."""
    f = _reference_rhs(p)
    x = np.concatenate([np.zeros(6), [1.5, 0, 0, 0, 0, 0.0]])
    for _ in range(int(round(t_end / h))):
        k1 = f(0, x, cmd)
        k2 = f(0, x + 0.5 * h * k1, cmd)
        k3 = f(0, x + 0.5 * h * k2, cmd)
        k4 = f(0, x + h * k3, cmd)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("case", sorted(STEPS))
def test_fin_step_response_matches_the_reference_equations(case):
    """30 s of a step, both models under RK4 at h = 0.02 s: equal to round-off.

    Same integrator, same h: what differs is the assembly of M, C, D, g and J, so the
    difference is round-off (1e-16 relative per evaluation) amplified over 1500 steps; the
    bound 1e-11 (positions of order 10 m, so 1e-12 relative) leaves a factor 300 over the
    largest measured (3e-14, stern plane), and a 1 % change of one coefficient moves the
    states by more than 1e-3 (test_the_reference_tells_a_wrong_coefficient).
    """
    cmd, t_end, h = STEPS[case], 30.0, 0.02
    diff = np.abs(_module_run(cmd, h, t_end) - _reference_rk4(cmd, h, t_end))
    assert diff.max() < 1e-11, diff


@pytest.mark.parametrize("case", ["both", "rudder"])
def test_fin_step_response_matches_an_adaptive_integration(case):
    """The module's RK4 (h = 0.01 s) against the reference under DOP853 (tolerance 1e-12).

    The bound is RK4's global error estimated by Richardson from the h and 2h runs (1/15 of
    their difference), times 3, plus 1e-9 for DOP853's own error. Not the stern-plane case:
    there DOP853's step control converges slowly (its result moves by 4e-4 from tolerance
    1e-10 to 1e-12 and by 1e-6 from 1e-12 to 1e-13, while the module's RK4 converges at order
    4), so the equations are compared under RK4 above.
    """
    cmd, t_end, h = STEPS[case], 30.0, 0.01
    ref = _reference_run(cmd, t_end)
    a, b = _module_run(cmd, 2 * h, t_end), _module_run(cmd, h, t_end)
    richardson = np.abs(a - b) / 15.0
    assert np.all(np.abs(b - ref) <= 3.0 * richardson + 1e-9), (np.abs(b - ref), richardson)


def test_the_reference_tells_a_wrong_coefficient():
    """The comparison can fail: a 1 % change of one fin coefficient is seen."""
    cmd, t_end = STEPS["rudder"], 30.0
    ref = _reference_rk4(cmd, 0.02, t_end, dataclasses.replace(P, N_uudr=P.N_uudr * 1.01))
    got = _module_run(cmd, 0.02, t_end)
    assert np.abs(got - ref).max() > 1e-3


def test_fins_saturate_at_delta_max():
    big = FinCommand(delta_r=np.deg2rad(35.0), delta_s=np.deg2rad(-35.0), thrust=50.0)
    lim = FinCommand(delta_r=P.delta_max, delta_s=-P.delta_max, thrust=P.thrust_max)
    assert np.array_equal(_module_run(big, 0.05, 5.0), _module_run(lim, 0.05, 5.0))


def _history(cmd, h, t_end):
    veh = Remus6(P)
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0.0])
    out = []
    for _ in range(int(round(t_end / h))):
        eta, nu = veh.step_fins(eta, nu, cmd, h)
        out.append(np.concatenate([eta, nu]))
    return np.array(out)


def test_turn_and_pitch_signs():
    """Prestero's convention: a positive rudder turns the nose to port (r < 0), a positive stern
    plane pitches it down (theta < 0) and the vehicle dives.

    With Prestero's coefficients the linearised heave-pitch dynamics at 1.5 m/s are unstable
    (the Munk moment wins: eigenvalues 0.46 +- 0.16i of the mapped vertical-plane model) and
    the quadratic damping bounds a limit cycle, so the pitch is not steady and the signs are
    those of the means over the last 60 s of 120; the turning rate is steady to 2 %.
    """
    h = 0.05
    turn = _history(STEPS["rudder"], h, 120.0)[-1200:]
    r = turn[:, 11]
    assert r.mean() < -0.05  # rad/s
    assert np.abs(r - r.mean()).max() < 0.02 * abs(r.mean())
    port = _history(
        dataclasses.replace(STEPS["rudder"], delta_r=-STEPS["rudder"].delta_r), h, 120.0
    )
    assert port[-1200:, 11].mean() > 0.05  # the mirror turn
    dive = _history(STEPS["stern"], h, 120.0)
    assert dive[-1200:, 4].mean() < -0.05  # rad
    assert dive[-1, 2] > 10.0  # m, deeper (z down)


def test_registry_exposes_the_6dof_vehicle_beside_the_vertical_one():
    assert "remus100-6dof" in VEHICLES6 and "remus100-6dof" not in VEHICLES
    veh = VEHICLES6.make("remus100-6dof")
    eta_dot, nu_dot = veh.derivatives(np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0.0]), np.zeros(6))
    assert np.allclose(eta_dot, kinematics6(np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0.0])))
    assert nu_dot[0] < 0  # drag decelerates


@pytest.mark.parametrize(
    "change,word",
    [({"m": 0.0}, "m"), ({"B": float("nan")}, "B"), ({"Z_qdot": -2.0}, "symmetric"),
     ({"thrust_min": 20.0}, "thrust_min")],
)  # fmt: skip
def test_bad_parameters_are_refused_in_one_line(change, word):
    with pytest.raises(ValueError, match=word) as err:
        dataclasses.replace(P, **change)
    assert "\n" not in str(err.value)
