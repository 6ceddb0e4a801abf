"""The closed loop's parts against hand derivations and closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from study import vehicle
from study.governor import Governor, speed_bounds
from study.guidance import Guidance, path_errors, zeta_over_theta_e
from study.laws import PI, eso_law
from study.observer import ESO
from study.path import Path
from study.scenario import PathSpec, load_scenario
from study.simulate import _rk4

PAPER = load_scenario("paper")


# -- paths -----------------------------------------------------------------------------------
@pytest.mark.parametrize("chi", [-10.0, 0.0, 30.0, 55.5, 100.0])
def test_paper_parabola_theta_d_closed_form(chi):
    p = Path(PAPER.path)
    # z_d = -chi^2/180 + chi/3 + 4, so theta_d = arctan(-z_d') = arctan(chi/90 - 1/3) (NOTES.md)
    assert p.z(chi) == pytest.approx(-chi * chi / 180 + chi / 3 + 4, rel=1e-14, abs=1e-14)
    assert p.theta_d(chi) == pytest.approx(math.atan(chi / 90 - 1 / 3), abs=1e-14)
    # d theta_d/d chi = (1/90) / (1 + (chi/90 - 1/3)^2)
    assert p.dtheta_d(chi) == pytest.approx((1 / 90) / (1 + (chi / 90 - 1 / 3) ** 2), rel=1e-12)
    assert p.u_d_star(chi) == pytest.approx(math.hypot(1, chi / 90 - 1 / 3), rel=1e-14)


@pytest.mark.parametrize(
    "spec",
    [PathSpec("line", depth=3.0, slope=0.2), PathSpec("sine", depth=5, amplitude=1.5,
                                                      wavelength=40.0)],
)
def test_path_derivatives_match_finite_differences(spec):
    p = Path(spec)
    for chi in (-3.0, 0.0, 7.5, 21.0):
        h = 1e-5  # central differences: error O(h^2) ~ 1e-10 times the third derivative
        assert p.dz(chi) == pytest.approx((p.z(chi + h) - p.z(chi - h)) / (2 * h), abs=1e-8)
        fd = (p.theta_d(chi + h) - p.theta_d(chi - h)) / (2 * h)
        assert p.dtheta_d(chi) == pytest.approx(fd, abs=1e-8)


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


def test_error_dynamics_10_reproduced_by_the_laws():
    # With exact estimates (u_hat = u, q_hat = q) and the unfiltered update chi_s = -mu x_e, the
    # commands (9) turn the kinematics (6) into (10). Check xdot_e and zdot_e of (10) against a
    # central difference of the geometry (5) along the kinematics (1).
    # Differentiating (5) gives -theta_d_dot z_e in xdot_e and +theta_d_dot x_e in zdot_e, the
    # opposite signs of the printed (6) and (10); the pair cancels in V = |E_1|^2/2 either way
    # and (9) does not use it.
    g, p = PAPER.gains, Path(PAPER.path)
    x, z, th, u, w, q, chi = -8.0, 0.9, 0.1, 0.18, 0.02, 0.03, -8.5
    guide = Guidance(p, g, PAPER.path.speed, chi, 0.01)
    xd, zd = p.point(chi)
    th_d = p.theta_d(chi)
    x_e, z_e = path_errors(x, z, xd, zd, th_d)
    chi_dot = PAPER.path.speed + g.mu * x_e  # chi_s = -mu x_e
    u_o, q_o = 0.2, 0.05
    u_c, _, *_ = guide.step(x, z, th, u, w, u - u_o, q - q_o)
    h = 1e-6

    def errors_at(dt):
        xs = x + dt * (u * math.cos(th) + w * math.sin(th))  # (1)
        zs = z + dt * (-u * math.sin(th) + w * math.cos(th))
        c = chi + dt * chi_dot
        return path_errors(xs, zs, *p.point(c), p.theta_d(c))

    (xp, zp), (xm, zm) = errors_at(h), errors_at(-h)
    xdot, zdot = (xp - xm) / (2 * h), (zp - zm) / (2 * h)
    th_d_dot = p.dtheta_d(chi) * chi_dot
    l_u = u_o - u_c
    expect_x = -g.k_x * x_e + l_u - th_d_dot * z_e - g.mu * p.u_d_star(chi) * x_e  # (10)
    beta, U = math.atan2(w, u), math.hypot(u, w)
    theta_c = math.atan(z_e / g.delta) + th_d + beta
    zeta = math.sin(theta_c - th_d - beta) - math.sin(th - th_d - beta)
    k_z = U / math.hypot(g.delta, z_e)
    expect_z = -k_z * z_e + th_d_dot * x_e + U * zeta  # (10)
    assert xdot == pytest.approx(expect_x, abs=1e-8)  # central difference error ~ h^2
    assert zdot == pytest.approx(expect_z, abs=1e-8)


# -- observer --------------------------------------------------------------------------------
def test_eso_converges_at_the_rate_of_its_double_pole():
    # sigma constant, tau = 0: v = v0 + sigma t. With k1 = 2 w, k2 = w^2 the estimation error is
    # sigma_tilde(t) = -sigma (1 + w t) exp(-w t) (hand solution of the error ODE, double pole -w).
    w_o, sigma, dt = 10.0, 0.3, 1e-4
    eso = ESO(2 * w_o, w_o**2, mass=5.0, dt=dt, v0=0.0)
    for k in range(1, 5001):
        eso.update(sigma * (k - 1) * dt, 0.0)
        t = k * dt
        if k % 1000 == 0:
            expect = sigma - sigma * (1 + w_o * t) * math.exp(-w_o * t)
            # ZOH of a ramp measurement: an O(k1 sigma dt) lag, 6e-4 here
            assert eso.sigma_hat == pytest.approx(expect, abs=1e-3)


# -- laws ------------------------------------------------------------------------------------
def test_law_17_and_pi_by_hand():
    # m (-k (v - v_o) - sigma_hat) = 2 (-3 (0.5 - 0.2) - 0.1) = -2.0
    assert eso_law(2.0, 3.0, 0.5, 0.2, 0.1) == pytest.approx(-2.0, rel=1e-15)
    pi = PI(kp=4.0, ki=2.0, dt=0.1)
    assert pi(1.0, 0.5) == pytest.approx(-4 * 0.5 - 2 * 0.05)  # integral 0.05 after one step
    assert pi(1.0, 0.5) == pytest.approx(-4 * 0.5 - 2 * 0.10)


def test_governor_keeps_law_17_inside_the_input_bounds():
    # Property of (21): any u_o in the box gives tau of (17) inside [tau_min, tau_max].
    g, b = PAPER.gains, PAPER.bounds
    m_u, m_q = PAPER.vehicle.nominal_m_u, PAPER.vehicle.nominal_m_q
    gov = Governor(PAPER.governor, g, b, m_u, m_q, 0.01, solver="exact")
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(500):
        u, q = rng.uniform(-0.05, 0.3), rng.uniform(-0.1, 0.1)
        su, sq = rng.normal(0, 0.1, 2)
        u_c, q_c = rng.normal(0.2, 0.3), rng.normal(0, 0.2)
        q_lo, q_hi, tq_min, tq_max = speed_bounds(b, u)
        u_o, q_o, st, _, _ = gov(u, q, su, sq, u_c, q_c, tq_min, tq_max, q_lo, q_hi)
        tau_u, tau_q = eso_law(m_u, g.k_u, u, u_o, su), eso_law(m_q, g.k_q, q, q_o, sq)
        if st in ("optimal", "relaxed_velocity", "relaxed_energy"):
            assert b.tau_u_min - 1e-9 <= tau_u <= b.tau_u_max + 1e-9
            assert tq_min - 1e-9 <= tau_q <= tq_max + 1e-9
            checked += 1
        if st == "optimal":
            assert b.u_lower - 1e-12 <= u_o <= b.u_upper + 1e-12  # (20)
            assert q_lo - 1e-12 <= q_o <= q_hi + 1e-12
    assert checked > 400


def test_speed_bounds_as_printed_and_floored():
    b = PAPER.bounds
    # floored at 0.1 m/s: 4.2 (0.01 + 0.1) = 0.462 N m at rest
    assert speed_bounds(b, 0.0)[3] == pytest.approx(0.462)
    printed = dataclasses.replace(b, as_printed=True, speed_floor=0.0)
    assert speed_bounds(printed, 0.0)[3] == 0.0
    # u = -0.05: 4.2 (0.0025 - 0.05) < 0, so tau_q_min > tau_q_max (an empty interval)
    lo, hi = speed_bounds(printed, -0.05)[2:]
    assert lo > hi


# -- vehicle ---------------------------------------------------------------------------------
def test_kinetics_conserve_energy_without_damping():
    # With drag, lift and restoring set to zero and M_uw = m_w - m_u (the Munk moment), the
    # kinetic energy (m_u u^2 + m_w w^2 + m_q q^2)/2 is a first integral of (2).
    v = dataclasses.replace(PAPER.vehicle, X_uu=0.0, Z_ww=0.0, Z_uw=0.0, M_qq=0.0, M_uq=0.0,
                            BG_W=0.0, M_uw=PAPER.vehicle.m_w - PAPER.vehicle.m_u)
    s = (0.0, 0.0, 0.0, 0.3, 0.05, 0.08)

    def energy(s):
        return 0.5 * (v.m_u * s[3] ** 2 + v.m_w * s[4] ** 2 + v.m_q * s[5] ** 2)

    e0 = energy(s)
    for _ in range(2000):
        s = _rk4(v, s, 0.01, 0.0, 0.0, (0.0, 0.0, 0.0))
    assert energy(s) == pytest.approx(e0, rel=1e-8)  # RK4 drift over 20 s, dt = 0.01


def test_hydrodynamics_at_rest_is_the_restoring_moment():
    f = vehicle.hydrodynamics(PAPER.vehicle, 0.3, 0.0, 0.0, 0.0)
    assert f == pytest.approx((0.0, 0.0, -PAPER.vehicle.BG_W * math.sin(0.3)))
