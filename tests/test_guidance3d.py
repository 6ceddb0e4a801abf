"""3-D paths (P1)-(P3) and the LOS 3-D / ALOS guidance (G1)-(G10) against hand derivations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from study.control.guidance import GuidanceParams, commands, geometry
from study.control.guidance3d import (
    AlosState,
    LosGains3D,
    Measured6,
    alos_update,
    error_rates,
    geometry3d,
    los3d_commands,
    path_update3d,
)
from study.model.path import LINE, PathParams, path_point
from study.model.path3d import (
    Helix,
    PathError,
    WaypointPath,
    path3d_from_table,
    path_rotation,
    track_errors,
)

# Round-off of a handful of trigonometric evaluations of O(1) numbers.
ROUND = 1e-12


def _m(**kw) -> Measured6:
    base = dict(x=0.0, y=0.0, z=0.0, phi=0.0, theta=0.0, psi=0.0)
    base.update(u=0.0, v=0.0, w=0.0, p=0.0, q=0.0, r=0.0)
    base.update(kw)
    return Measured6(**base)


def test_helix_point_by_hand():
    # R = 5, pitch 2 pi R: upsilon_p = -45 deg; a quarter turn from a0 = 0 clockwise is (0, 5)
    h = Helix(radius=5.0, pitch=2 * math.pi * 5.0, z0=1.0)
    L = math.sqrt(2.0) * 2 * math.pi * 5.0
    assert h.turn_length == pytest.approx(L, rel=ROUND)
    pt = h.point(L / 4)
    assert (pt.x_d, pt.y_d, pt.z_d) == pytest.approx(
        (0.0, 5.0, 1.0 + 2 * math.pi * 5 / 4), abs=ROUND
    )
    assert (pt.t_x, pt.t_y, pt.t_z) == pytest.approx(
        (-math.sqrt(0.5), 0.0, math.sqrt(0.5)), abs=ROUND
    )
    assert pt.chi_p == pytest.approx(math.pi, abs=ROUND)  # heading south
    assert pt.upsilon_p == pytest.approx(-math.pi / 4, abs=ROUND)  # descending
    assert pt.dchi_p == pytest.approx(2 * math.pi / L, rel=ROUND)
    assert pt.dupsilon_p == pytest.approx(0.0, abs=ROUND)
    # 1 m outward (east) of a clockwise turn is to port: y_e = -1
    assert track_errors(pt, 0.0, 6.0, pt.z_d) == pytest.approx((0.0, -1.0, 0.0), abs=ROUND)
    # 1 m below: along the descending tangent by sin 45 deg, below the path by cos 45 deg
    e = track_errors(pt, 0.0, 5.0, pt.z_d + 1.0)
    assert e == pytest.approx((math.sqrt(0.5), 0.0, math.sqrt(0.5)), abs=ROUND)


def test_track_errors_are_the_rotation_of_p3():
    rng = np.random.default_rng(3)
    h = Helix(radius=12.0, pitch=4.0, x_c=1.0, y_c=-2.0, a0=0.4, turn=-1)
    for _ in range(20):
        pt = h.point(rng.uniform(-50, 50))
        p = rng.normal(size=3) * 5
        R = path_rotation(pt.chi_p, pt.upsilon_p)
        want = R.T @ (p - [pt.x_d, pt.y_d, pt.z_d])
        assert track_errors(pt, *p) == pytest.approx(tuple(want), abs=ROUND)
        assert R[:, 0] == pytest.approx([pt.t_x, pt.t_y, pt.t_z], abs=ROUND)


@pytest.mark.parametrize(
    "path",
    [
        Helix(radius=8.0, pitch=3.0, turn=-1),
        WaypointPath(((0, 0, 0), (30, 0, 5), (30, 30, 5), (0, 40, 0)), turn_radius=6.0),
    ],
    ids=["helix", "waypoints"],
)
def test_angle_derivatives_match_finite_differences(path):
    # central differences of chi_p, upsilon_p in s: error h^2 ~ 1e-8 times the third derivative
    h = 1e-4
    length = getattr(path, "length", 60.0)
    for s in np.linspace(0.5, length - 0.5, 41):
        a, b, c = path.point(s - h), path.point(s + h), path.point(s)
        if any(abs(pc.s0 - s) < 2 * h for pc in getattr(path, "pieces", ())):
            continue  # a join: the curvature jumps there
        dchi = math.remainder(b.chi_p - a.chi_p, 2 * math.pi) / (2 * h)
        assert c.dchi_p == pytest.approx(dchi, abs=1e-6)
        assert c.dupsilon_p == pytest.approx((b.upsilon_p - a.upsilon_p) / (2 * h), abs=1e-6)
        # and the point moves along the unit tangent
        dp = np.array([b.x_d - a.x_d, b.y_d - a.y_d, b.z_d - a.z_d]) / (2 * h)
        assert dp == pytest.approx([c.t_x, c.t_y, c.t_z], abs=1e-6)


def test_waypoint_path_is_continuous_and_straight_on_its_legs():
    wp = WaypointPath(((0, 0, 5), (80, 0, 5), (80, 30, 10), (0, 30, 10)), turn_radius=12.0)
    pt = wp.point(10.0)
    assert (pt.x_d, pt.y_d, pt.z_d, pt.chi_p, pt.upsilon_p) == pytest.approx((10, 0, 5, 0, 0))
    for s0 in wp.starts[1:]:  # position and tangent continuous at every join
        a, b = wp.point(s0 - 1e-9), wp.point(s0 + 1e-9)
        assert (a.x_d, a.y_d, a.z_d) == pytest.approx((b.x_d, b.y_d, b.z_d), abs=1e-7)
        assert (a.t_x, a.t_y, a.t_z) == pytest.approx((b.t_x, b.t_y, b.t_z), abs=1e-7)
    # the transit leg descends 5 m over 30 m: upsilon_p = -atan(5/30), heading east
    mid = wp.point(wp.starts[2] + 1.0)
    assert mid.chi_p == pytest.approx(math.pi / 2, abs=ROUND)
    assert mid.upsilon_p == pytest.approx(-math.atan2(5, 30), abs=ROUND)
    # arcs: 90 deg corners in the horizontal plane, each takes R of both legs and adds R pi/2
    sharp = WaypointPath(wp.waypoints)
    assert sharp.length == pytest.approx(80 + math.hypot(30, 5) + 80, rel=ROUND)
    assert wp.length < sharp.length


def test_path_tables_are_validated_in_one_line():
    with pytest.raises(PathError, match="turn_radius 50.0 m needs"):
        WaypointPath(((0, 0, 0), (10, 0, 0), (10, 10, 0)), turn_radius=50.0)
    with pytest.raises(PathError, match="unknown key path.radiu "):
        path3d_from_table({"kind": "helix", "radiu ": 3.0})
    with pytest.raises(PathError, match="helix.radius must be > 0"):
        Helix(radius=0.0, pitch=1.0)
    with pytest.raises(PathError, match="coincide"):
        WaypointPath(((0, 0, 0), (0, 0, 0)))


def test_error_rates_g1_match_finite_differences():
    # (G1) against d/dt of (P3) along a straight vehicle motion and a moving helix point
    rng = np.random.default_rng(7)
    path = Helix(radius=9.0, pitch=6.0, turn=-1, a0=1.0)
    for _ in range(10):
        p0, pdot = rng.normal(size=3) * 3, rng.normal(size=3)
        s0, s_dot = rng.uniform(0, 40), rng.uniform(0.2, 2.0)

        def e(t, p0=p0, pdot=pdot, s0=s0, s_dot=s_dot):
            return np.array(track_errors(path.point(s0 + s_dot * t), *(p0 + pdot * t)))

        h = 1e-5
        fd = (e(h) - e(-h)) / (2 * h)
        got = error_rates(path.point(s0), tuple(e(0.0)), tuple(pdot), s_dot)
        assert got == pytest.approx(tuple(fd), abs=1e-7)  # central difference ~ h^2


GAINS = LosGains3D(
    k_x=0.3, k_theta=0.4, k_psi=0.5, delta_v=2.0, delta_h=2.0, k_s=10.0, mu=0.5, cruise=1.0
)


def test_straight_line_commands_in_closed_form():
    # a northbound horizontal line; the vehicle Delta_h to starboard, on the path's heading, at
    # the path point (x_e = 0), moving north at u = 1 = U_d
    line = WaypointPath(((0, 0, 0), (100, 0, 0)))
    pt = line.point(10.0)
    m = _m(x=10.0, y=2.0, u=1.0)
    geo = geometry3d(GAINS, pt, 1.0, m)
    assert (geo.x_e, geo.y_e, geo.z_e) == pytest.approx((0.0, 2.0, 0.0), abs=ROUND)
    assert (geo.x_e_dot, geo.y_e_dot, geo.z_e_dot) == pytest.approx((0.0, 0.0, 0.0), abs=ROUND)
    c = los3d_commands(GAINS, pt, geo, m, 0.0, 0.0)
    assert c.psi_c == pytest.approx(-math.pi / 4, abs=ROUND)  # chi_p - atan(y_e / Delta_h)
    assert c.psi_e == pytest.approx(math.pi / 4, abs=ROUND)
    # (G5): -k_psi pi/4 + y_e U_h zeta/psi_e, zeta/psi_e = (sin(-pi/4) - sin 0)/(pi/4)
    assert c.r_c == pytest.approx(-0.5 * math.pi / 4 - 2.0 * 2 * math.sqrt(2) / math.pi, abs=ROUND)
    assert c.u_c == pytest.approx(1.0, abs=ROUND)  # x_e = 0, t . p_dot = u
    assert (c.theta_c, c.q_c) == pytest.approx((0.0, 0.0), abs=ROUND)
    # 1 m below and 1 m behind the path point, pitched 0.1 rad up, q and r measured: (G4)
    m = _m(x=9.0, z=1.0, theta=0.1, u=1.0, q=0.05)
    geo = geometry3d(GAINS, pt, 1.0, m)
    th_c = math.atan(0.5)
    z_dot = -math.sin(0.1)  # -u sin(theta - upsilon_p)
    th_c_dot = 2.0 * z_dot / (4.0 + 1.0)
    c = los3d_commands(GAINS, pt, geo, m, 0.0, 0.0)
    th_e = 0.1 - th_c
    zeta = (math.sin(th_c) - math.sin(th_c + th_e)) / th_e
    assert c.q_c == pytest.approx(-0.4 * th_e + th_c_dot - 1.0 * 1.0 * zeta, abs=ROUND)
    assert c.u_c == pytest.approx(0.3 + 1.0 + (1.0 - math.cos(0.1)), abs=ROUND)  # (G8)


@pytest.mark.parametrize("seed", range(5))
def test_vertical_plane_restriction_is_the_2d_guidance(seed):
    # a straight descending line in the x-z plane: the 2-D line z_d = depth + slope chi with
    # x_d = chi is the 3-D segment through (0, 0, depth) along (1, 0, slope), s = u_d* chi
    rng = np.random.default_rng(seed)
    depth, slope = rng.uniform(0, 10), rng.uniform(-0.5, 0.5)
    ud = math.sqrt(1 + slope * slope)
    k_x, k_th, delta, k_chi, mu, v_s = 0.3, 0.4, 2.0, 10.0, 0.5, 0.2
    gp = GuidanceParams(k_x, k_th, delta, k_chi, mu, v_s, 0.01, False, 1.0, math.exp(-0.01))
    pp2 = PathParams(LINE, np.zeros(1), depth, slope, 0.0, 1.0)
    line = WaypointPath(((0.0, 0.0, depth), (100.0, 0.0, depth + 100.0 * slope)))
    g3 = LosGains3D(k_x, k_th, 0.7, delta, 3.0, k_chi, mu * ud, v_s * ud)
    for _ in range(20):
        chi, chi_s = rng.uniform(-5, 50), rng.normal() * 0.05
        x, z = chi + rng.normal() * 3, depth + slope * chi + rng.normal() * 3
        theta, u, w, q = rng.normal() * 0.3, rng.uniform(0.1, 2), rng.normal() * 0.2, rng.normal()
        rate, uh, qh = rng.normal() * 0.1, rng.normal() * 0.1, rng.normal() * 0.1
        chi_dot = v_s - chi_s
        pp = path_point(pp2, chi)
        geo2 = geometry(gp, pp, chi_dot, x, z, theta, u, w)
        c2 = commands(gp, pp, geo2, theta, rate, uh, qh)
        pt = line.point(chi * ud)
        m = _m(x=x, z=z, theta=theta, u=u, w=w, q=q)
        geo3 = geometry3d(g3, pt, chi_dot * ud, m)
        c3 = los3d_commands(g3, pt, geo3, m, rate, 0.0, uh, qh, 0.0)
        assert (geo3.x_e, geo3.z_e) == pytest.approx((geo2.x_e, geo2.z_e), abs=1e-11)
        assert c3.theta_c == pytest.approx(geo2.theta_c, abs=ROUND)
        assert c3.theta_e == pytest.approx(c2.theta_e, abs=ROUND)
        assert c3.u_c == pytest.approx(c2.u_c, abs=1e-11)
        assert c3.q_c == pytest.approx(c2.q_c, abs=1e-11)
        assert (geo3.y_e, c3.psi_c, c3.r_c) == pytest.approx((0.0, 0.0, 0.0), abs=ROUND)
        # the path update (G9) is (7) in arc length: s = u_d* chi, s_s = u_d* chi_s
        s1, ss1 = path_update3d(g3, chi * ud, chi_s * ud, geo3.x_e, 0.01)
        from study.control.guidance import path_update

        chi1, chis1 = path_update(gp, chi, chi_s, geo2.x_e)
        assert (s1, ss1) == pytest.approx((chi1 * ud, chis1 * ud), abs=1e-11)


def test_alos_adaptation_one_step_and_projection():
    g = LosGains3D(0.3, 0.4, 0.5, 5.0, 4.0, 1.0, 0.5, 1.5, gamma_v=0.01, gamma_h=0.02, M_theta=0.1)
    line = WaypointPath(((0, 0, 0), (100, 0, 0)))
    pt = line.point(10.0)
    m = _m(x=10.0, y=3.0, z=-2.0, u=1.5)
    st = AlosState(10.0, 0.05, -0.02)
    geo = geometry3d(g, pt, 0.0, m, st.alpha_hat, st.beta_hat)
    nxt = alos_update(g, st, geo, 0.1)
    # (G10) by hand: alpha' = gamma_v Delta_v / sqrt(Delta_v^2 + z_e^2) z_e
    assert nxt.alpha_hat == pytest.approx(0.05 + 0.1 * 0.01 * 5 / math.sqrt(29) * -2.0, abs=ROUND)
    assert nxt.beta_hat == pytest.approx(-0.02 + 0.1 * 0.02 * 4 / 5 * 3.0, abs=ROUND)
    assert nxt.s == pytest.approx(10.0 + 0.1 * 1.5, abs=ROUND)  # t . p_dot + k_s x_e, x_e = 0
    # beyond the bound and pushed further out: no adaptation
    st = AlosState(10.0, -0.2, 0.3)
    geo = geometry3d(g, pt, 0.0, m, st.alpha_hat, st.beta_hat)
    nxt = alos_update(g, st, geo, 0.1)
    assert (nxt.alpha_hat, nxt.beta_hat) == (-0.2, 0.3)


def test_rate_commands_invert_the_euler_angle_kinematics():
    # (G6)-(G7): at the (q, r) that make theta' = theta_dot*, psi' = psi_dot* through S1, the
    # commands return that (q, r) (a fixed point, since each uses the other measured rate)
    from study.control.guidance3d import _rate_commands

    rng = np.random.default_rng(5)
    for _ in range(20):
        phi, theta = rng.uniform(-0.5, 0.5), rng.uniform(-0.6, 0.6)
        th_dot, ps_dot = rng.normal(size=2) * 0.2
        T = np.array(
            [
                [math.cos(phi), -math.sin(phi)],
                [math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)],
            ]
        )
        q, r = np.linalg.solve(T, [th_dot, ps_dot])
        got = _rate_commands(_m(phi=phi, theta=theta, q=q, r=r), th_dot, ps_dot, 0.0, 0.0)
        assert got == pytest.approx((q, r), abs=ROUND)
