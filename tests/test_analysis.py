"""python-control analyses against closed forms and hand computations."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

from study.cli import main
from study.experiments import analysis as an
from study.model.scenario import load_scenario
from study.sim.simulate import simulate

PAPER = load_scenario("paper")


def test_eso_transfer_is_the_double_pole_closed_form():
    e = an.eso_channel(20.0, 100.0)
    w = np.logspace(-1, 3, 25)
    ours = np.squeeze(ct.frequency_response(e["sigma_ss"], w).complex)
    closed = 100.0 / (1j * w + 10.0) ** 2  # omega_o^2 / (s + omega_o)^2
    np.testing.assert_allclose(ours, closed, rtol=1e-12)
    np.testing.assert_allclose(np.sort(e["poles"].real), [-10.0, -10.0], atol=1e-6)
    # half-power (-3.0103 dB): |G|^2 = 1/2 gives w = 10 sqrt(sqrt 2 - 1); -3 dB: 10^-0.3 instead
    assert e["eso_bandwidth"] == pytest.approx(10 * math.sqrt(math.sqrt(2) - 1), rel=1e-6)
    assert e["eso_bandwidth_3db"] == pytest.approx(10 * math.sqrt(10**0.15 - 1), rel=1e-6)
    # v -> v_hat = (20 s + 100)/(s + 10)^2
    speed = np.squeeze(ct.frequency_response(e["speed_tf"], w).complex)
    np.testing.assert_allclose(speed, (20j * w + 100) / (1j * w + 10) ** 2, rtol=1e-10)
    # step of w^2/(s+w)^2 is 1 - (1 + w t) e^{-w t}; the 10-90 % rise time solves
    # (1 + x) e^-x = 0.9 and 0.1 (x = 0.5318, 3.8897), so t_r = 3.3579/w; step_info samples the
    # response, hence 5e-3
    assert e["rise_time"] == pytest.approx((3.8897 - 0.5318) / 10, abs=5e-3)


def test_guideline_verdicts_on_the_paper_gains():
    u = an.guideline(PAPER.gains.k1_u, PAPER.gains.k2_u, PAPER.gains.k_u)
    q = an.guideline(PAPER.gains.k1_q, PAPER.gains.k2_q, PAPER.gains.k_q)
    assert (u["omega_o"], u["guideline_low"], u["guideline_high"]) == (10.0, 1.0, 2.0)
    assert u["within_guideline"] is True  # k_u = 2 on the edge
    assert q["within_guideline"] is False  # k_q = 4 outside [1, 2]
    assert u["rho"] == 18.0 and q["rho"] == 16.0 and q["rho_positive"]


def test_lyapunov_solution():
    ly = an.lyapunov(20.0, 100.0, 20.0, 100.0, eps_lyap=1.0)
    A, P = ly["A"], ly["P"]
    np.testing.assert_allclose(A.T @ P + P @ A, -np.eye(4), atol=1e-10)
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    assert ly["lambda_min"] > 0
    # P scales with eps, so the bounds (which use sqrt(lmax/lmin) ||PB|| / eps) do not
    ly3 = an.lyapunov(20.0, 100.0, 20.0, 100.0, eps_lyap=3.0)
    np.testing.assert_allclose(ly3["P"], 3.0 * P, rtol=1e-10)
    args = (0.1, (2.0, 4.0), (18.0, 16.0), 1.0, 0.1, 0.1, 0.5)
    b1, b3 = an.theorem1_bounds(ly, *args), an.theorem1_bounds(ly3, *args)
    for k in b1:
        assert b1[k] == pytest.approx(b3[k], rel=1e-9)


def test_theorem1_bounds_by_hand():
    ly = {"lambda_min": 1.0, "lambda_max": 4.0, "PB_norm": 0.5, "eps_lyap": 1.0}
    b = an.theorem1_bounds(
        ly,
        lam_min_K=0.5,
        k_c=(1.0, 2.0),
        k_rho=(3.0, 1.0),
        sigma_star=0.2,
        lo_star=0.1,
        lb_star=0.3,
        theta_bar=0.5,
    )
    # c = sqrt(4/1) = 2; E1 = 2*2*0.5*0.2/(0.5*1*0.25) + 0.1/(0.5*0.5) = 3.2 + 0.4
    assert b["E1"] == pytest.approx(3.6, rel=1e-14)
    # E2 = 2*2*0.5*0.2/(1*0.5)
    assert b["E2"] == pytest.approx(0.8, rel=1e-14)
    # E3 = 2 (3/1 + 0.5) 2*0.5*0.2/(1*0.25) + 0.3/(1*0.5) = 5.6 + 0.6
    assert b["E3"] == pytest.approx(6.2, rel=1e-14)


def test_theorem1_bounds_decrease_in_theta_bar_to_the_limit_one():
    ly = an.lyapunov(20.0, 100.0, 20.0, 100.0)
    args = (0.1, (2.0, 4.0), (18.0, 16.0), 0.2, 0.01, 0.03)
    rows = [an.theorem1_bounds(ly, *args, tb) for tb in an.THETA_BARS]
    for k in ("E1", "E2", "E3"):
        vals = [r[k] for r in rows]
        assert all(a > b for a, b in zip(vals, vals[1:], strict=False)), k
    # the admissible range is 0 < theta_bar < 1 (Lemmas 1-3); 1 is accepted as the limit
    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(ValueError, match="theta_bar"):
            an.theorem1_bounds(ly, *args, bad)


def _c11(dt: float) -> dict:
    sc = load_scenario("paper", {"simulation.dt": dt, "simulation.duration": 40.0})
    return an.theorem1_check(sc, simulate(sc, "proposed").log)


def test_c11_figure_does_not_depend_on_the_control_period():
    """sigma* and the smallest margin of C11 at dt = 0.005, 0.01, 0.02 within 10 %.

    The hard step made sigma* a difference quotient across a jump, 1/dt: a factor 2 per
    halving, 4 across these periods. With the raised-cosine ramp the figure is a property of
    the continuous-time loop; what remains is the zero-order holds' first-order error (the
    cross-check's order 1): the ESO's error peaks during the offset ramp, and a hold of dt
    against its time constant 1/omega_o = 0.1 s moves the peak by a few per cent (5.5 %
    from 0.005 to 0.02 s when this test was written). 10 % passes that O(dt) drift with a
    margin of about 2 and fails any 1/dt or 1/sqrt(dt) scaling (a factor 4 or 2).
    The 40 s run holds the claim's whole interval: from the onset at 20 s past the offset
    at 30 s, where every bound's input and error peaks on the paper scenario.
    """
    checks = {dt: _c11(dt) for dt in (0.005, 0.01, 0.02)}
    for th in checks.values():
        assert th["after_s"] == 20.0 and th["theta_bar"] == 1.0
        assert all(th["observed"][k] <= th["bounds"][k] for k in th["bounds"])
        assert 20.0 < th["observed_at_s"][th["smallest_margin_of"]] < 31.0
    for figure in (
        lambda th: min(th["margin"].values()),
        lambda th: th["sigma_star"],
    ):
        vals = [figure(th) for th in checks.values()]
        assert max(vals) <= 1.10 * min(vals), vals
    # the reported bound is the table's theta_bar = 1 row, and the table's others are larger
    th = checks[0.01]
    last = th["by_theta_bar"][-1]
    assert last["theta_bar"] == 1.0
    assert last["bound_E2"] == th["bounds"]["E2"] < th["by_theta_bar"][0]["bound_E2"]


def test_bandwidths_increase_from_outer_to_inner():
    bw = an.bandwidth_table(PAPER)
    ratios = bw["ratio_to_previous"].dropna()
    assert (ratios >= 1.0 - 1e-12).all()
    assert bw["bandwidth_rad_s"].iloc[-1] == pytest.approx(1e4)  # 1/epsilon


def test_cross_check_deviation_is_first_order_in_dt():
    cc, order = an.cross_check(PAPER, periods=(0.02, 0.01, 0.005), duration=10.0)
    # zero-order hold of the ESO and the law: an O(dt) method, seen order 1.04
    assert 0.8 <= order <= 1.2
    dev = cc["max_position_dev_m"].to_numpy()
    assert (np.diff(dev) < 0).all()
    assert dev[1] < 0.01  # m, at the default period 0.01 s


def test_analyse_command_json_keys(tmp_path, capsys):
    js = tmp_path / "an.json"
    assert (
        main(
            [
                "analyse",
                "--scenario",
                "paper",
                "--quick",
                "--json",
                str(js),
                "--figures",
                str(tmp_path / "fig"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "## Bandwidths, outer to inner loop" in out
    rec = json.loads(js.read_text())
    for ch in ("u", "q"):
        for key in (
            "omega_o",
            "eso_bandwidth",
            "gain",
            "guideline_low",
            "guideline_high",
            "within_guideline",
        ):
            assert key in rec["channels"][ch]
    assert rec["channels"]["q"]["within_guideline"] is False
    assert len(rec["P_eigenvalues"]) == 4
    # the simulated errors stay under Theorem 1's bounds after the transient
    th = rec["theorem1"]
    for k in ("E1", "E2", "E3"):
        assert th["observed"][k] < th["bounds"][k]
    assert rec["theorem1_bound_E1"] == th["bounds"]["E1"]
    for name in ("eso_bode.png", "poles.png", "eso_step.png", "gain_sweep.png"):
        assert (tmp_path / "fig" / name).stat().st_size > 1000


def test_vehicle_at_cruise_against_the_simulators_own_jacobian():
    from study.model.vehicle import rhs, vehicle_params

    rec = an.vehicle_at_cruise(PAPER)
    u0 = rec["path_speed_mps"]
    vp = vehicle_params(PAPER.vehicle)
    # central differences of the simulator's right-hand side in (w, q, theta) at cruise. The
    # w|w| and q|q| terms difference to exactly h (their derivative at 0 is 0), so Richardson
    # 2 J(h/2) - J(h) removes them; what is left is O(h^2) = 1e-10 and rounding ~1e-11/h
    base = [0.0, 0.0, 0.0, u0, 0.0, 0.0]

    def jac(h):
        J = np.zeros((3, 3))
        for j, k in enumerate((4, 5, 2)):  # w, q, theta
            lo, hi = list(base), list(base)
            lo[k] -= h
            hi[k] += h
            d = np.array(rhs(vp, tuple(hi), 0, 0, 0, 0, 0)) - np.array(
                rhs(vp, tuple(lo), 0, 0, 0, 0, 0)
            )
            J[:, j] = d[[4, 5, 2]] / (2 * h)
        return J

    J = 2 * jac(5e-6) - jac(1e-5)
    fd = np.sort_complex(np.linalg.eigvals(J))
    ours = np.sort_complex(np.array(rec["pitch_eigenvalues"]))
    np.testing.assert_allclose(ours, fd, rtol=1e-6, atol=1e-9)
    osc = fd[np.abs(fd.imag) > 0][0]
    assert rec["pitch_period_s"] == pytest.approx(2 * math.pi / abs(osc.imag), rel=1e-6)
    assert rec["pitch_damping_ratio"] == pytest.approx(-osc.real / abs(osc), rel=1e-6)
    assert rec["restoring_moment_Nm"] == 1.5  # B_G W of paper.toml (Prestero's REMUS, N m)
    # a bottom-heavy vehicle with positive restoring is stable at cruise; with the restoring
    # arm removed it is not held upright
    weak = an.vehicle_at_cruise(PAPER.with_overrides({"vehicle.BG_W": 0.0}))
    assert rec["pitch_stable"] and not weak["pitch_stable"]


def test_analyse_a_run_that_ends_before_the_window_says_theorem1_was_not_checked(tmp_path, capsys):
    """The interval of Theorem 1 starts at the window's onset (20 s): a 15 s run has none, and
    the analysis says why instead of failing (it ended in exit 2 after the work)."""
    js = tmp_path / "an.json"
    argv = ["analyse", "--scenario", "paper", "--quick", "--set", "simulation.duration=15"]
    assert main([*argv, "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "Theorem 1's bounds: not checked" in out and "after 20.0 s" in out
    rec = json.loads(js.read_text())
    assert "theorem1" not in rec and "fewer than two samples" in rec["theorem1_skipped"]
