"""The closed loop's parts against hand derivations, closed forms and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from study.control.governor import (
    GovernorStatus,
    admissible_box,
    bounds_params,
    finish,
    governor_params,
    pose,
    solve_compiled,
    speed_bounds,
)
from study.control.guidance import (
    commands,
    filter_step,
    geometry,
    guidance_params,
    path_errors,
    zeta_over_theta_e,
)
from study.control.laws import eso_law, pi_law
from study.control.observer import eso_channel_params, eso_update
from study.model.disturbance import disturbance_sequence, sudden_change_envelope
from study.model.path import DesiredPath
from study.model.scenario import PathSpec, load_scenario
from study.model.vehicle import hydrodynamics, rk4, vehicle_params

PAPER = load_scenario("paper")


# -- paths -----------------------------------------------------------------------------------
@pytest.mark.parametrize("chi", [-10.0, 0.0, 30.0, 55.5, 100.0])
def test_paper_parabola_theta_d_closed_form(chi):
    pt = DesiredPath(PAPER.path).point(chi)
    # z_d = -chi^2/180 + chi/3 + 4, so theta_d = arctan(-z_d') = arctan(chi/90 - 1/3)
    # (the paper's path, study/reproduction_notes.md)
    assert pt.z_d == pytest.approx(-chi * chi / 180 + chi / 3 + 4, rel=1e-14, abs=1e-14)
    assert pt.theta_d == pytest.approx(math.atan(chi / 90 - 1 / 3), abs=1e-14)
    # d theta_d/d chi = (1/90) / (1 + (chi/90 - 1/3)^2)
    assert pt.dtheta_d == pytest.approx((1 / 90) / (1 + (chi / 90 - 1 / 3) ** 2), rel=1e-12)
    assert pt.u_d_star == pytest.approx(math.hypot(1, chi / 90 - 1 / 3), rel=1e-14)


@pytest.mark.parametrize(
    "spec",
    [
        PathSpec("line", depth=3.0, slope=0.2),
        PathSpec("sine", depth=5, amplitude=1.5, wavelength=40.0),
    ],
)
def test_path_derivatives_match_finite_differences(spec):
    p = DesiredPath(spec)
    for chi in (-3.0, 0.0, 7.5, 21.0):
        h = 1e-5  # central differences: error O(h^2) ~ 1e-10 times the third derivative
        fd = (p.point(chi + h).theta_d - p.point(chi - h).theta_d) / (2 * h)
        assert p.point(chi).dtheta_d == pytest.approx(fd, abs=1e-8)
        slope = (p.point(chi + h).z_d - p.point(chi - h).z_d) / (2 * h)
        assert p.point(chi).theta_d == pytest.approx(math.atan(-slope), abs=1e-8)


# -- guidance --------------------------------------------------------------------------------
def test_path_errors_by_hand():
    # theta_d = 0: x_e, z_e are the plain differences
    assert path_errors(3.0, 2.0, 1.0, 1.5, 0.0) == pytest.approx((2.0, 0.5))
    # theta_d = pi/2 (the tangent (cos, -sin) points up): x_e = -(z - z_d), z_e = x - x_d
    assert path_errors(3.0, 2.0, 1.0, 1.5, math.pi / 2) == pytest.approx((-0.5, 2.0))


@pytest.mark.parametrize("a", [-1.0, 0.0, 0.3, 2.0])
@pytest.mark.parametrize("theta_e", [-0.7, -1e-3, 1e-9, 0.25, 1.5])
def test_zeta_over_theta_e_matches_its_definition(a, theta_e):
    direct = (math.sin(a) - math.sin(a + theta_e)) / theta_e
    assert zeta_over_theta_e(a, theta_e) == pytest.approx(direct, rel=1e-6, abs=1e-9)
    assert zeta_over_theta_e(a, 0.0) == pytest.approx(-math.cos(a), abs=1e-15)  # the limit


STATE = (-8.0, 0.9, 0.1, 0.18, 0.02, 0.03)  # x, z, theta, u, w, q
CHI, CHI_S = -8.5, 0.04


def _errors_along(dt: float, chi_dot: float):
    """(x_e, z_e, theta_c) after moving dt along the kinematics (1) and the path parameter."""
    x, z, th, u, w, _ = STATE
    xs = x + dt * (u * math.cos(th) + w * math.sin(th))  # (1)
    zs = z + dt * (-u * math.sin(th) + w * math.cos(th))
    gp = guidance_params(PAPER.gains, PAPER.path, 0.01)
    pt = DesiredPath(PAPER.path).point(CHI + dt * chi_dot)
    geo = geometry(gp, pt, chi_dot, xs, zs, th, u, w)
    return geo.x_e, geo.z_e, geo.theta_c - geo.beta


def test_measured_part_of_theta_c_rate_matches_finite_differences():
    # theta_dot_c = d/dt arctan(z_e/Delta) + theta_d' chi' + beta'; with w and u held (beta'
    # = 0) the measured part of geometry() must equal the derivative of theta_c - beta along
    # (1) and chi' = v_s - chi_s. This checks the +theta_d' x_e sign of (6) that differentiating
    # (5) gives (the paper prints the opposite).
    gp = guidance_params(PAPER.gains, PAPER.path, 0.01)
    chi_dot = gp.v_s - CHI_S
    geo = geometry(gp, DesiredPath(PAPER.path).point(CHI), chi_dot, *STATE[:5])
    h = 1e-6
    fd = (_errors_along(h, chi_dot)[2] - _errors_along(-h, chi_dot)[2]) / (2 * h)
    assert geo.theta_c_dot_static == pytest.approx(fd, abs=1e-8)  # central difference ~ h^2


def test_error_dynamics_10_reproduced_by_the_laws():
    # With exact estimates and the unfiltered update chi_s = -mu x_e, the commands (9) turn the
    # kinematics (6) into (10). Check xdot_e and zdot_e of (10) against a central difference of
    # (5) along (1). Differentiating (5) gives -theta_d_dot z_e in xdot_e and +theta_d_dot x_e
    # in zdot_e, the opposite signs of the printed (6) and (10); the pair cancels in
    # V = |E_1|^2/2 either way and (9) does not use it.
    g = PAPER.gains
    gp = guidance_params(g, PAPER.path, 0.01)
    x, z, th, u, w, q = STATE
    pt = DesiredPath(PAPER.path).point(CHI)
    x_e, z_e = path_errors(x, z, pt.x_d, pt.z_d, pt.theta_d)
    chi_dot = gp.v_s + g.mu * x_e  # chi_s = -mu x_e
    geo = geometry(gp, pt, chi_dot, x, z, th, u, w)
    u_o = 0.2
    cmd = commands(gp, pt, geo, th, 0.0, u - u_o, 0.0)
    h = 1e-6
    (xp, zp, _), (xm, zm, _) = _errors_along(h, chi_dot), _errors_along(-h, chi_dot)
    xdot, zdot = (xp - xm) / (2 * h), (zp - zm) / (2 * h)
    th_d_dot = pt.dtheta_d * chi_dot
    expect_x = -g.k_x * x_e + (u_o - cmd.u_c) - th_d_dot * z_e - g.mu * pt.u_d_star * x_e
    beta, U = math.atan2(w, u), math.hypot(u, w)
    theta_c = math.atan(z_e / g.delta) + pt.theta_d + beta
    zeta = math.sin(theta_c - pt.theta_d - beta) - math.sin(th - pt.theta_d - beta)
    k_z = U / math.hypot(g.delta, z_e)
    expect_z = -k_z * z_e + th_d_dot * x_e + U * zeta  # (10)
    assert xdot == pytest.approx(expect_x, abs=1e-8)  # central difference error ~ h^2
    assert zdot == pytest.approx(expect_z, abs=1e-8)


def test_derivative_filter_on_a_ramp_by_hand():
    # a ramp v_k = s k dt, held over each period: e_k = v_k - xi_k obeys e_k+1 = s dt + a e_k
    # (a = exp(-dt/T)), so the estimate e/T tends to s (dt/T) / (1 - a) (= 1.005 s here: the
    # zero-order hold's half-period lag)
    gp = guidance_params(PAPER.gains, PAPER.path, 0.01)
    xi, s = 0.0, 0.05
    for k in range(3000):  # 30 s = 30 time constants: the transient is e^-30 of the start
        rate, xi = filter_step(gp, xi, s * k * gp.dt)
    assert rate == pytest.approx(s * (gp.dt / gp.filter_T) / (1 - gp.filter_a), rel=1e-9)
    # across +-pi the difference is wrapped: no spike
    rate, _ = filter_step(gp, math.pi - 0.01, -math.pi + 0.01)
    assert abs(rate) == pytest.approx(0.02 / gp.filter_T, rel=1e-9)


# -- observer --------------------------------------------------------------------------------
def test_eso_converges_at_the_rate_of_its_double_pole():
    # sigma constant, tau = 0: v = v0 + sigma t. With k1 = 2 w, k2 = w^2 the estimation error is
    # sigma_tilde(t) = -sigma (1 + w t) exp(-w t) (hand solution of the error ODE, double pole -w).
    w_o, sigma, dt = 10.0, 0.3, 1e-4
    p = eso_channel_params(2 * w_o, w_o**2, mass=5.0, dt=dt)
    v_hat, s_hat = 0.0, 0.0
    for k in range(1, 5001):
        v_hat, s_hat = eso_update(p, v_hat, s_hat, sigma * (k - 1) * dt, 0.0)
        t = k * dt
        if k % 1000 == 0:
            expect = sigma - sigma * (1 + w_o * t) * math.exp(-w_o * t)
            # ZOH of a ramp measurement: an O(k1 sigma dt) lag, 6e-4 here
            assert s_hat == pytest.approx(expect, abs=1e-3)


# -- laws ------------------------------------------------------------------------------------
def test_law_17_and_pi_by_hand():
    # m (-k (v - v_o) - sigma_hat) = 2 (-3 (0.5 - 0.2) - 0.1) = -2.0
    assert eso_law(2.0, 3.0, 0.5, 0.2, 0.1) == pytest.approx(-2.0, rel=1e-15)
    tau, integral = pi_law(4.0, 2.0, 0.1, 0.0, 1.0, 0.5)
    assert (tau, integral) == pytest.approx((-4 * 0.5 - 2 * 0.05, 0.05))
    tau, integral = pi_law(4.0, 2.0, 0.1, integral, 1.0, 0.5)
    assert tau == pytest.approx(-4 * 0.5 - 2 * 0.10)


# -- the governor ----------------------------------------------------------------------------
GP = governor_params(
    PAPER.governor, PAPER.gains, PAPER.vehicle.nominal_m_u, PAPER.vehicle.nominal_m_q, 0.01, "exact"
)
BP = bounds_params(PAPER.bounds)


def _govern(u, q, su, sq, u_c, q_c, gp=GP, bp=BP, warm=None):
    sb = speed_bounds(bp, u)
    box = admissible_box(gp, bp, sb, u, q, su, sq)
    d = pose(gp, box, u, q, u_c, q_c)
    r0, r1, y, it, conv = solve_compiled(gp, d, np.zeros(4) if warm is None else warm)
    return sb, box, finish(d, box, u, q, r0, r1, y, it, conv)


def test_governor_keeps_law_17_inside_the_input_bounds():
    # Property of (21): any rho in the box gives tau of (17) inside the bounds (4).
    rng = np.random.default_rng(5)
    m_u, m_q, g = GP.m_u, GP.m_q, PAPER.gains
    checked = 0
    for _ in range(500):
        u, q = rng.uniform(-0.05, 0.3), rng.uniform(-0.1, 0.1)
        su, sq = rng.normal(0, 0.1, 2)
        sb, box, out = _govern(u, q, su, sq, rng.normal(0.2, 0.3), rng.normal(0, 0.2))
        tau_u, tau_q = eso_law(m_u, g.k_u, u, out.u_o, su), eso_law(m_q, g.k_q, q, out.q_o, sq)
        if out.status != GovernorStatus.UNSOLVABLE:
            assert BP.tau_u_min - 1e-9 <= tau_u <= BP.tau_u_max + 1e-9
            assert sb.tau_q_min - 1e-9 <= tau_q <= sb.tau_q_max + 1e-9
            checked += 1
        if out.status == GovernorStatus.OPTIMAL:
            assert BP.u_lower - 1e-12 <= out.u_o <= BP.u_upper + 1e-12  # (20)
            assert sb.q_lower - 1e-12 <= out.q_o <= sb.q_upper + 1e-12
    assert checked > 400


def test_policy_relaxed_velocity_when_the_boxes_do_not_meet():
    # q = 0.2 rad/s far above q_upper(0.1 m/s) = 0.046, sigma_hat_q = 0: the actuator box
    # around q (+-tau_q_max / (m_q k_q) = 0.0139) lies above (20): the velocity box is dropped
    sb, box, out = _govern(0.1, 0.2, 0.0, 0.0, 0.1, 0.0)
    assert out.status == GovernorStatus.RELAXED_VELOCITY
    assert out.q_o == pytest.approx(0.2 - sb.tau_q_max / (GP.m_q * GP.k_q), rel=1e-12)


def test_policy_relaxed_energy_takes_the_least_energy_point():
    # e_max below what the actuator box allows at u = 0.24: the point nearest the origin
    gp = GP._replace(e_max=0.1)
    sb, box, out = _govern(0.24, 0.0, 0.0, 0.0, 0.3, 0.0, gp=gp)
    assert out.status == GovernorStatus.RELAXED_ENERGY
    assert out.u_o == pytest.approx(box.lo_u) and out.q_o == pytest.approx(0.0)


def test_policy_unsolvable_holds_the_speeds():
    # the bounds as printed at u < 0: tau_q_max < tau_q_min, an empty actuator box
    bp = BP._replace(as_printed=True, speed_floor=0.0)
    sb, box, out = _govern(-0.05, 0.01, 0.0, 0.0, 0.1, 0.0, bp=bp)
    assert sb.tau_q_min > sb.tau_q_max
    assert out.status == GovernorStatus.UNSOLVABLE
    assert (out.u_o, out.q_o) == (-0.05, 0.01)


def test_policy_budget_and_fallback():
    gp = GP._replace(solver=1, budget=1, warm=False)  # the PNN with one Euler step a period
    sb, box, out = _govern(0.1, 0.0, 0.0, 0.0, 0.5, 0.0, gp=gp)
    assert out.status == GovernorStatus.BUDGET
    assert box.lo_u <= out.u_o <= box.hi_u  # projected on the box
    # a non-finite answer is replaced by the oracle's
    d = pose(GP, box, 0.1, 0.0, 0.5, 0.0)
    fb = finish(d, box, 0.1, 0.0, math.nan, math.nan, math.nan, 0, True)
    exact = finish(d, box, 0.1, 0.0, *solve_compiled(GP, d, np.zeros(4))[:4], True)
    assert fb.status == GovernorStatus.FALLBACK_EXACT
    assert (fb.u_o, fb.q_o) == (exact.u_o, exact.q_o)


def test_speed_bounds_as_printed_and_floored():
    # floored at 0.1 m/s: 4.2 (0.01 + 0.1) = 0.462 N m at rest
    assert speed_bounds(BP, 0.0).tau_q_max == pytest.approx(0.462)
    printed = BP._replace(as_printed=True, speed_floor=0.0)
    assert speed_bounds(printed, 0.0).tau_q_max == 0.0
    # u = -0.05: 4.2 (0.0025 - 0.05) < 0, so tau_q_min > tau_q_max (an empty interval)
    sb = speed_bounds(printed, -0.05)
    assert sb.tau_q_min > sb.tau_q_max


# -- vehicle and disturbances ----------------------------------------------------------------
def test_kinetics_conserve_energy_without_damping():
    # With drag, lift and restoring set to zero, the heave u q term the rigid-body Coriolis m_u
    # and M_uw = m_w - m_u (the Munk moment), the kinetic energy (m_u u^2 + m_w w^2 + m_q q^2)/2
    # is a first integral of (2).
    v = vehicle_params(PAPER.vehicle)._replace(
        X_uu=0.0,
        Z_ww=0.0,
        Z_uw=0.0,
        M_qq=0.0,
        M_uq=0.0,
        BG_W=0.0,
        Z_uq=PAPER.vehicle.m_u,
        M_uw=PAPER.vehicle.m_w - PAPER.vehicle.m_u,
    )
    s = (0.0, 0.0, 0.0, 0.3, 0.05, 0.08)

    def energy(s):
        return 0.5 * (v.m_u * s[3] ** 2 + v.m_w * s[4] ** 2 + v.m_q * s[5] ** 2)

    e0 = energy(s)
    for _ in range(2000):
        s = rk4(v, s, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert energy(s) == pytest.approx(e0, rel=1e-8)  # RK4 drift over 20 s, dt = 0.01


def test_hydrodynamics_at_rest_is_the_restoring_moment():
    f = hydrodynamics(vehicle_params(PAPER.vehicle), 0.3, 0.0, 0.0, 0.0)
    assert f == pytest.approx((0.0, 0.0, -PAPER.vehicle.BG_W * math.sin(0.3)))


def test_disturbance_statistics_do_not_depend_on_dt():
    import dataclasses

    d = dataclasses.replace(PAPER.disturbance, step_u=0.0, step_w=0.0, step_q=0.0)
    rates = []
    for dt in (0.02, 0.005):
        seq = disturbance_sequence(d, int(4000 / dt), dt)
        # 4000 s is 400 correlation times: the sample std is within about 10 % of sigma
        np.testing.assert_allclose(seq.std(axis=0), [d.sigma_u, d.sigma_w, d.sigma_q], rtol=0.15)
        rates.append(np.abs(np.diff(seq[:, 0])).max() / dt)
    # band-limited: the largest rate does not grow as dt shrinks fourfold (a first-order
    # Gauss-Markov process's would, by about sqrt(4) = 2: its rate is white noise)
    assert rates[1] < 1.3 * rates[0]


def test_sudden_change_ramp_is_the_raised_cosine():
    import dataclasses

    # the paper's window 20-30 s with a 0.5 s ramp, at instants with known cosines
    r = 0.5
    c = math.sqrt(2.0) / 2.0  # cos(pi/4)
    cases = {
        19.9: 0.0,
        20.0: 0.0,  # (1 - cos 0)/2
        20.125: (1 - c) / 2,  # a quarter into the onset
        20.25: 0.5,
        20.375: (1 + c) / 2,
        20.5: 1.0,  # the plateau, exactly
        25.0: 1.0,
        29.5: 1.0,
        29.75: 0.5,  # the offset mirrors the onset
        29.875: (1 - c) / 2,
        30.0: 0.0,  # the window is [20, 30): zero at its end
        31.0: 0.0,
    }
    env = sudden_change_envelope(np.array(list(cases)), 20.0, 30.0, r)
    np.testing.assert_allclose(env, list(cases.values()), rtol=0, atol=1e-15)
    assert env[5] == env[6] == env[7] == 1.0
    # in a sequence (no random part): the steps times the envelope at t_k = k dt, held
    dt = 0.005
    quiet = dataclasses.replace(PAPER.disturbance, sigma_u=0.0, sigma_w=0.0, sigma_q=0.0)
    seq = disturbance_sequence(quiet, int(40 / dt) + 1, dt)
    for t_k, want in cases.items():
        k = round(t_k / dt)
        assert seq[k, 0] == pytest.approx(quiet.step_u * want, abs=1e-12)
        assert seq[k, 1] == 0.0  # step_w = 0
        assert seq[k, 2] == pytest.approx(quiet.step_q * want, abs=1e-12)
    # C1 with the stated peak rate pi/(2 r) x size: finite, and independent of dt
    rate = np.abs(np.diff(seq[:, 2])).max() / dt
    assert rate == pytest.approx(math.pi / (2 * r) * quiet.step_q, rel=1e-3)
    assert rate <= math.pi / (2 * r) * quiet.step_q


def test_step_ramp_zero_is_the_earlier_hard_step_exactly():
    import dataclasses

    d = dataclasses.replace(PAPER.disturbance, step_ramp=0.0)
    dt = 0.01
    n = int(40 / dt) + 1
    seq = disturbance_sequence(d, n, dt)
    # the earlier code: the random part, then the constant added in [step_start, step_end)
    old = disturbance_sequence(dataclasses.replace(d, step_u=0.0, step_w=0.0, step_q=0.0), n, dt)
    t = np.arange(n) * dt
    window = (t >= d.step_start) & (t < d.step_end)
    old[window] += (d.step_u, d.step_w, d.step_q)
    np.testing.assert_array_equal(seq, old)
    assert np.array_equal(sudden_change_envelope(t, 20.0, 30.0, 0.0), window.astype(float))


def test_same_seed_same_disturbance_other_seed_other():
    d = PAPER.disturbance
    a, b = disturbance_sequence(d, 500, 0.01), disturbance_sequence(d, 500, 0.01)
    np.testing.assert_array_equal(a, b)
    import dataclasses

    c = disturbance_sequence(dataclasses.replace(d, seed=d.seed + 1), 500, 0.01)
    assert np.abs(a - c).max() > 1e-3
