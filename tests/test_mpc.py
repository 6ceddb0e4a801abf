"""The MPC: its prediction model by hand, one problem for every back-end, the real-time
iteration against the converged IPOPT, its constraints in a short run, paths and starts no
scenario file uses, and its failure modes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from study.cli import main
from study.control.controllers import Measurement, controller_setup
from study.control.mpc import (
    ACADOS_NU,
    NG,
    NU,
    NX,
    MpcController,
    acados_installed,
    check_mpc_available,
    nearest_path_parameter,
)
from study.errors import StudyError
from study.model.path import path_params, path_point
from study.model.scenario import ScenarioError, load_scenario
from study.sim.simulate import PHASE_COLUMNS, simulate

casadi = pytest.importorskip("casadi")

PAPER = load_scenario("paper")
NOJIT = {"mpc.jit": False}


def _measurement(**kw) -> Measurement:
    """The paper's initial state as a controller sees it (estimates zero, as the ESO starts)."""
    base = dict.fromkeys((f.name for f in dataclasses.fields(Measurement)), 0.0)
    base.update(t=0.0, dt=0.01, x=-10.0, z=0.0, theta=0.0, u=0.0, w=0.0, q=0.1, chi=-10.0)
    base.update(m_u=PAPER.vehicle.nominal_m_u, m_q=PAPER.vehicle.nominal_m_q)
    base.update(tau_u_min=PAPER.bounds.tau_u_min, tau_u_max=PAPER.bounds.tau_u_max)
    base.update(kw)
    return Measurement(**base)


def _controller(solver: str, **over) -> MpcController:
    c = MpcController()
    c.reset(controller_setup(PAPER.with_overrides({"mpc.solver": solver, **NOJIT, **over})))
    return c


def test_prediction_model_is_the_esos_model_by_hand():
    c = _controller("rti")
    X = casadi.DM([1.0, -2.0, 0.3, 0.25, 0.04, -0.05, 7.0])
    U = casadi.DM([10.0, -0.5, 0.2])
    d = np.asarray(casadi.evalf(c._model(casadi, X, U, 0.7, -0.3))).ravel()
    m_u, m_q = PAPER.vehicle.nominal_m_u, PAPER.vehicle.nominal_m_q
    th, u, w = 0.3, 0.25, 0.04
    # (1), and (12): u' = sigma_hat_u + tau_u / m_u, q' likewise, w held, chi' = v
    expect = [
        u * math.cos(th) + w * math.sin(th),
        -u * math.sin(th) + w * math.cos(th),
        -0.05,
        0.7 + 10.0 / m_u,
        0.0,
        -0.3 - 0.5 / m_q,
        0.2,
    ]
    np.testing.assert_allclose(d, expect, rtol=1e-14, atol=1e-15)  # the same arithmetic


def _oracle():
    from study.control.controllers import OraclePlant
    from study.control.mpc import MpcOracle
    from study.model.vehicle import hydrodynamics, rhs, vehicle_params

    vp = vehicle_params(PAPER.vehicle)
    c = MpcOracle()
    c.attach_plant(
        OraclePlant(
            vp.m_u, vp.m_w, vp.m_q, lambda th, u, w, q: hydrodynamics.py_func(vp, th, u, w, q)
        )
    )
    c.reset(controller_setup(PAPER.with_overrides(NOJIT)))
    return c, vp, rhs, hydrodynamics


def test_the_oracle_predicts_with_the_hidden_plant():
    c, vp, rhs, _ = _oracle()
    s = (1.0, -2.0, 0.3, 0.25, 0.04, -0.05)
    d = np.asarray(
        casadi.evalf(c._model(casadi, casadi.DM([*s, 7.0]), casadi.DM([10.0, -0.5, 0.2]), 0, 0))
    ).ravel()
    # the simulator's own right-hand side, without disturbance
    np.testing.assert_allclose(d[:6], rhs(vp, s, 10.0, -0.5, 0.0, 0.0, 0.0), rtol=1e-12)
    assert c.name == "mpc-oracle"


def test_the_oracle_keeps_an_offset_free_disturbance_estimate():
    # a sigma_hat that is exactly what the true model explains gives a zero disturbance
    # estimate; 0.1 m/s^2 more of it is a disturbance of 0.1 m/s^2 (the ESO's units)
    c, vp, _, hydro = _oracle()
    th, u, w, q = 0.2, 0.21, 0.01, -0.02
    c.u_prev = np.array([1.5, -0.4])
    fu, _, fq = hydro.py_func(vp, th, u, w, q)
    m = _measurement(theta=th, u=u, w=w, q=q)
    su = (fu + 1.5) / vp.m_u - 1.5 / m.m_u  # the ESO's sigma_u: u' - tau/m_nominal
    sq = (fq - 0.4) / vp.m_q + 0.4 / m.m_q
    got = c._sigma(dataclasses.replace(m, sigma_u_hat=su + 0.1, sigma_q_hat=sq - 0.05))
    np.testing.assert_allclose(got, (0.1, -0.05), atol=1e-12)


def test_the_pitch_residual_is_the_flight_path_angle_against_the_los_approach_angle():
    # by hand: theta - atan2(w, sqrt(u^2 + beta_speed^2)) against theta_d + atan(z_e / delta)
    # of (9), z_e from (5) at the stage's chi, times sqrt(2 w_theta)
    c = _controller("rti")
    m = PAPER.mpc
    x, z, th, u, w, chi = -7.0, -1.0, 0.2, 0.05, -0.01, -8.0
    pt = path_point.py_func(path_params(PAPER.path), chi)
    z_e = math.sin(pt.theta_d) * (x - pt.x_d) + math.cos(pt.theta_d) * (z - pt.z_d)
    beta = math.atan2(w, math.sqrt(u * u + m.beta_speed**2))
    expect = math.sqrt(2 * m.w_theta) * (th - beta - pt.theta_d - math.atan(z_e / m.delta))
    X = [x, z, th, u, w, 0.0, chi]
    r = np.asarray(c.R(X, np.zeros(NU), np.zeros(2))).ravel()
    rn = np.asarray(c.RN(X)).ravel()
    assert abs(z_e) > 1.0  # far enough off the path that the approach angle matters
    np.testing.assert_allclose([r[2], rn[2]], expect, rtol=1e-13)  # the same arithmetic


def test_rti_leaves_rest_well_above_the_path():
    # A start at rest 2.2 m above the paper's path, nose up of the path's -0.41 rad: before the
    # approach angle in the pitch target the MPC stalled here (u < 0.002 m/s for 100 s, the
    # nose held up at tau_q's bound, |z_e| growing from 2.19 to 2.8 m). With it, after 40 s
    # the vehicle was 4.3 m further along and |z_e| 0.1 m; the thresholds (1 m, half the
    # initial |z_e|) lie far from both.
    over = {
        "initial.x": -8.053541,
        "initial.z": -1.423681,
        "initial.theta": -0.149506,
        "disturbance.seed": 844359,
        "simulation.duration": 40.0,
    }
    log = simulate(PAPER.with_overrides({**over, **NOJIT}), "mpc").log
    assert log.x.iloc[-1] - log.x.iloc[0] > 1.0
    assert abs(log.z_e.iloc[-1]) < 0.5 * abs(log.z_e.iloc[0])
    assert log.u.min() > -0.02  # forwards (the MPC's bound u >= 0, less a coarse prediction)
    assert (log.mpc_status == "solved").mean() > 0.99


def test_the_rti_qp_has_the_stage_structure_hpipm_is_given():
    c = _controller("rti")
    N = PAPER.mpc.horizon
    assert c.qp_structure == {
        "N": N,
        "nx": [NX] * (N + 1),
        "nu": [NU] * N + [0],
        "ng": [NG] * N + [0],
    }
    H, g, A, *_ = c.lin(c._rollout(np.zeros(NX), np.zeros(2)), np.zeros(2))
    A = np.asarray(casadi.DM(A))
    H = np.asarray(casadi.DM(H))
    nz = NX + NU
    row = 0
    for k in range(N):
        # gap_k: (A_k B_k) on stage k, -I on X_k+1, nothing else
        gap = A[row : row + NX]
        np.testing.assert_array_equal(gap[:, (k + 1) * nz : (k + 1) * nz + NX], -np.eye(NX))
        outside = np.delete(gap, np.r_[k * nz : (k + 1) * nz + NX], axis=1)
        assert not outside.any()
        row += NX
        # G_k: stage k only
        con = A[row : row + NG]
        assert not np.delete(con, np.r_[k * nz : (k + 1) * nz], axis=1).any()
        row += NG
    assert row == A.shape[0]
    # the Gauss-Newton Hessian is block diagonal by stage (no coupling HPIPM cannot take)
    for k in range(N):
        blk = np.r_[k * nz : (k + 1) * nz]
        assert not np.delete(H[blk], blk, axis=1).any()
    np.testing.assert_allclose(H, H.T, atol=0)


def test_the_converged_ipopt_optimum_is_a_fixed_point_of_the_real_time_iteration():
    # A real-time iteration is one Gauss-Newton SQP step on the same NLP that IPOPT solves to
    # tol 1e-8 (an independent solver): started at IPOPT's optimum, the QP's step must vanish
    # (a KKT point is a fixed point of SQP with any positive definite Hessian). 1e-5 on the
    # step allows for both solvers' tolerances scaled by the problem's weights.
    m = _measurement(u=0.15, theta=-0.2, q=0.02, sigma_u_hat=0.01, sigma_q_hat=-0.02)
    ref = _controller("ipopt")
    assert ref.step(m).status == "solved"
    c = _controller("rti")
    c.step(m)
    w_ref = ref.last_plan
    x0 = w_ref[:NX]
    np.testing.assert_array_equal(x0[:6], [m.x, m.z, m.theta, m.u, m.w, m.q])
    sig = np.array([m.sigma_u_hat, m.sigma_q_hat])
    c.w = w_ref.copy()
    c.prep = c.lin(c.w, sig)
    w, ok, conv = c._solve_rti(x0)
    assert ok and conv
    iu = c.iu[0]
    np.testing.assert_allclose(w[iu : iu + 3], w_ref[iu : iu + 3], atol=1e-5)
    np.testing.assert_allclose(w, w_ref, atol=1e-4)


def test_the_path_parameter_starts_at_the_nearest_path_point():
    # the path point nearest (x, z) by a closed-form check: the error vector is normal to
    # the path there (x_d = chi, so the tangent is (1, z_d'))
    pp = path_params(PAPER.path)
    chi = nearest_path_parameter(PAPER.path, -15.0, 0.5, around=-10.0)
    pt = path_point.py_func(pp, chi)
    dz = -math.tan(pt.theta_d)  # theta_d = arctan(-z_d')
    assert abs((-15.0 - pt.x_d) + (0.5 - pt.z_d) * dz) < 1e-6


@pytest.fixture(scope="module")
def short_run():
    # interpreted (NOJIT): a 3 s run gains nothing from 2 s or more of C compilation
    return simulate(PAPER.with_overrides({"simulation.duration": 3.0, **NOJIT}), "mpc")


def test_rti_keeps_the_input_bounds_and_logs_every_period(short_run):
    log = short_run.log
    n = len(log)
    assert n == 301 and short_run.controller == "mpc"
    # inputs (4): tau_u in its box, tau_q within +-tau_q_gain (s^2 + s) at the measured speed;
    # the applied input is the command (the MPC is clipped to the first stage's exact bound)
    assert (log.tau_u <= log.tau_u_max + 1e-12).all() and (log.tau_u >= log.tau_u_min - 1e-12).all()
    assert (log.tau_q <= log.tau_q_max + 1e-12).all() and (log.tau_q >= log.tau_q_min - 1e-12).all()
    np.testing.assert_array_equal(log.tau_q, log.tau_q_cmd)
    st = short_run.columns["mpc_status"]
    assert set(st) <= {"solved", "not_converged", "failed", "fallback"}
    assert (st == "solved").mean() >= 0.99
    # every period's phases: preparation and feedback apart, HPIPM's own time inside feedback
    for c in PHASE_COLUMNS:
        assert np.isfinite(log[c]).all()
    assert (log.mpc_qp_time_s <= log.mpc_feedback_time_s).all()
    assert (log.governor_iterations >= 1).all()


def test_the_slacks_take_up_a_start_outside_the_velocity_bounds(short_run):
    # q(0) = 0.1 rad/s lies above the bound (20) at the start: the velocity constraints are
    # infeasible for the first predicted states, the slacks carry it and are logged
    log = short_run.log
    assert PAPER.initial.q > log.q_upper.iloc[0]
    assert log.slack.iloc[0] > 1e-4
    # once the bounds can hold the exact penalty keeps the slacks at zero (an interior point
    # stops about its tolerance off zero)
    assert log.slack.iloc[-1] < 1e-6


def _cubic_far_start():
    """A cubic depth profile no scenario uses, the vehicle 5 m behind chi0 and 2 m above."""
    over = {"path.coefficients": [4.0, 0.2, 0.004, -0.0002], "simulation.duration": 90.0}
    sc = PAPER.with_overrides(over)
    pt = path_point.py_func(path_params(sc.path), sc.path.chi0 - 5.0)
    return sc.with_overrides({"initial.x": sc.path.chi0 - 5.0, "initial.z": pt.z_d - 2.0})


def _line_other_start():
    """A descending line no scenario uses, started 1.7 m above it and moving, nose up."""
    over = {
        "path.kind": "line",
        "path.depth": 6.0,
        "path.slope": -0.1,
        "path.chi0": 0.0,
        "initial.x": 3.0,
        "initial.z": 4.0,
        "initial.theta": 0.2,
        "initial.u": 0.1,
        "initial.q": 0.0,
        "simulation.duration": 90.0,
    }
    return load_scenario("paper", over)


@pytest.mark.parametrize("make", [_cubic_far_start, _line_other_start], ids=["cubic", "line"])
def test_rti_reaches_paths_and_starts_it_has_not_seen(make):
    sc = make()
    # interpreted: as fast as compiled over 90 s (8.6 s against 9.6 s), without its compilation
    log = simulate(sc.with_overrides(NOJIT), "mpc").log
    e = np.hypot(log.x_e, log.z_e)
    assert e.iloc[0] > 1.5  # it starts well off the path
    # ends near the path: within 5 cm for the last 10 s (the band of the paper scenario's
    # tracking is 1-2 cm; these starts are 2 m off and the run is 90 s: the cubic's error
    # stays under 5 cm from 62 s on, the line's from 75 s, in 120 s runs)
    assert e.iloc[-1000:].max() < 0.05
    # never moves away: the surge speed stays at or above the MPC's forward bound, less the
    # plant's own overshoot of a prediction 0.5 s coarse
    assert log.u.min() > -0.02
    assert (log.tau_u <= log.tau_u_max + 1e-12).all() and (log.tau_u >= log.tau_u_min - 1e-12).all()
    assert (log.tau_q <= log.tau_q_max + 1e-12).all() and (log.tau_q >= log.tau_q_min - 1e-12).all()
    assert (log.mpc_status == "solved").mean() > 0.99


def test_a_failing_qp_falls_back_to_the_shifted_plan_then_a_safe_input(monkeypatch):
    calls = {"n": 0}
    orig = MpcController._solve_rti

    def flaky(self, x0):
        calls["n"] += 1
        if calls["n"] > 50:
            raise RuntimeError("the QP solver failed")
        return orig(self, x0)

    monkeypatch.setattr(MpcController, "_solve_rti", flaky)
    sc = PAPER.with_overrides({"simulation.duration": 6.0, **NOJIT})  # too short for the JIT
    log = simulate(sc, "mpc").log
    st = log.mpc_status.to_numpy()
    plan = int(sc.mpc.horizon * sc.mpc.dt_pred / sc.simulation.dt)  # periods the plan reaches
    assert (st[:50] == "solved").all()
    assert (st[50 : 50 + plan] == "failed").all()
    assert (st[50 + plan :] == "fallback").all()
    # the shifted plan's inputs continue the last solved plan (no jump beyond what the plan
    # itself does in one period) and keep the bounds; the safe input has no thrust
    assert abs(log.tau_u.iloc[50] - log.tau_u.iloc[49]) < 0.1
    assert (log.tau_u.iloc[50 + plan :] == 0.0).all()
    assert (log.tau_q <= log.tau_q_max + 1e-12).all() and (log.tau_q >= log.tau_q_min - 1e-12).all()
    assert np.isfinite(log[["x", "z", "u", "q"]].to_numpy()).all()


def test_an_unknown_mpc_solver_is_one_line_naming_it():
    with pytest.raises(ScenarioError, match=r"mpc\.solver must be one of rti, ipopt"):
        load_scenario("paper", {"mpc.solver": "nope"})


def test_without_the_acados_wheel_acados_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    # an empty folder where `make acados` would put the wheel: one line naming the command,
    # exit 2, no output folder
    monkeypatch.setattr("study.control.mpc.ACADOS_HOME", tmp_path / "no-acados")
    out = tmp_path / "run"
    args = ["simulate", "--scenario", "paper", "--controller", "mpc", "--mpc-solver", "acados"]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "make acados" in err and len(err.splitlines()) == 1 and not out.exists()


# -- fatrop and acados: the same problem, other solvers ------------------------------------


def test_fatrop_detects_the_stage_structure_of_the_layout():
    # what FATROP itself detected from the layout (its stats), against the layout by hand:
    # N stages of 7 states, 6 inputs and the 6 rows of G, stage 0 with the initial state's 7
    # equality rows too, the terminal stage states only. A reordering of variables or
    # constraints changes it (or FATROP refuses the layout).
    c = _controller("fatrop")
    assert c.step(_measurement()).status in ("solved", "not_converged")
    N = PAPER.mpc.horizon
    assert c.fatrop_structure() == {
        "N": N,
        "nx": [NX] * (N + 1),
        "nu": [NU] * N + [0],
        "ng": [NX + NG] + [NG] * (N - 1) + [0],
    }


def _ipopt_plan(m):
    ref = _controller("ipopt")
    assert ref.step(m).status == "solved"
    return ref.last_plan


def test_fatrop_converged_is_ipopts_optimum():
    # FATROP uncapped at IPOPT's tolerance on the same NLP (an independent interior point):
    # the same optimum; 1e-6 allows for both solvers' 1e-8 tolerances scaled by the weights
    m = _measurement(u=0.15, theta=-0.2, q=0.02, sigma_u_hat=0.01, sigma_q_hat=-0.02)
    w_ref = _ipopt_plan(m)
    c = _controller("fatrop", **{"mpc.fatrop_max_iter": 200, "mpc.fatrop_tol": 1e-9})
    assert c.step(m).status == "solved"
    np.testing.assert_allclose(c.last_plan, w_ref, atol=1e-6)


def test_fatrop_at_its_cap_uses_its_iterate():
    # two iterations from the first plan cannot converge: not_converged, the iterate used
    c = _controller("fatrop", **{"mpc.fatrop_max_iter": 2})
    out = c.step(_measurement())
    assert out.status == "not_converged" and c.last_plan is not None
    assert out.iterations <= 3  # FATROP counts its initial iterate as well


needs_acados = pytest.mark.skipif(
    not acados_installed(), reason="acados is not installed here (`make acados` installs it)"
)


@needs_acados
def test_the_ipopt_optimum_is_a_fixed_point_of_acados_rti():
    # as for rti: acados's Gauss-Newton RTI step from IPOPT's optimum (an independent
    # solver on this module's NLP) must vanish, its soft constraints included (q above the
    # bound (20) at the start: slacks active). 1e-4 as for rti.
    m = _measurement(u=0.15, theta=-0.2, q=0.02, sigma_u_hat=0.01, sigma_q_hat=-0.02)
    w_ref = _ipopt_plan(m)
    c = _controller("acados")
    x0 = w_ref[:NX]
    sig = np.array([m.sigma_u_hat, m.sigma_q_hat])
    c.w = w_ref.copy()
    c._prepare(sig)
    w, ok, conv = c._solve_acados(x0)
    assert ok and conv
    iu = c.iu[0]
    np.testing.assert_allclose(w[iu : iu + 3], w_ref[iu : iu + 3], atol=1e-5)
    keep = np.ones(c.n_w, bool)
    for i in c.iu:  # acados's slacks are per row, the problem's shared: compared apart
        keep[i + ACADOS_NU : i + NU] = False
    # tau_q weighs least (Hessian 2 w_tau_q = 0.02 per (N m)^2): a QP stopped at its
    # tolerance leaves it the least determined, 1.1e-4 N m at the last stage with the
    # condensing to 2 stages (6e-5 without); 5e-4 N m on it, 1e-4 as for rti on the rest
    tau_q = np.zeros(c.n_w, bool)
    tau_q[[i + 1 for i in c.iu]] = True
    np.testing.assert_allclose(w[tau_q], w_ref[tau_q], atol=5e-4)
    rest = keep & ~tau_q
    np.testing.assert_allclose(w[rest], w_ref[rest], atol=1e-4)
    np.testing.assert_allclose(w[~keep], w_ref[~keep], atol=1e-4)


@needs_acados
def test_acados_is_refused_without_a_compiler(monkeypatch):
    monkeypatch.setattr("study.control.mpc._compiler_available", lambda: False)
    with pytest.raises(StudyError, match="C compiler"):
        check_mpc_available(PAPER.with_overrides({"mpc.solver": "acados"}))


# The closed loop against IPOPT to convergence: 40 s of the paper scenario (it reaches the
# band at about 29 s; IPOPT's 100 s cost about 150 s of wall time here, 40 s 30 to 60 s), the
# tail errors (RMS of x_e and z_e over the last 20 %, 32-40 s, after the band is entered)
# within 10 % of IPOPT's. At 40 s: 5.1 mm and 4.4 mm, FATROP within 0.04 % of them, 95.8 %
# of its periods solved.
TAIL = PAPER.with_overrides({"simulation.duration": 40.0})


@pytest.fixture(scope="module")
def ipopt_tail():
    return _tail(simulate(TAIL.with_overrides({"mpc.solver": "ipopt"}), "mpc"))


def _tail(run):
    from study.sim.metrics import summarise_run

    s = summarise_run(run)
    log = run.log
    # the input bounds (4), as the applied inputs met them
    assert (log.tau_u <= log.tau_u_max + 1e-12).all() and (log.tau_u >= log.tau_u_min - 1e-12).all()
    assert (log.tau_q <= log.tau_q_max + 1e-12).all() and (log.tau_q >= log.tau_q_min - 1e-12).all()
    assert max(s.input_violations.u.all.largest, s.input_violations.q.all.largest) <= 0.0
    return np.array([s.tracking.x_e.rms_last20, s.tracking.z_e.rms_last20]), log


@pytest.mark.slow
@pytest.mark.parametrize(
    "solver", ["fatrop", pytest.param("acados", marks=needs_acados)], ids=["fatrop", "acados"]
)
def test_the_closed_loop_tracks_as_ipopt_does(solver, ipopt_tail):
    ref, _ = ipopt_tail
    got, log = _tail(simulate(TAIL.with_overrides({"mpc.solver": solver}), "mpc"))
    assert ref.max() < 0.01  # on the path by then (the band is 2 cm)
    np.testing.assert_array_less(np.abs(got - ref), 0.1 * ref)
    st = log.mpc_status
    assert set(st) <= {"solved", "not_converged", "failed", "fallback"}
    assert (st == "fallback").sum() == 0 and (st == "solved").mean() > 0.95


def test_make_acados_prepares_the_wheel_in_its_own_folder(tmp_path):
    # a stand-in for the wheel's layout: the bundled casadi goes, HPIPM's soname is replaced
    # by one of the same length in both libraries (nothing else changes), twice is once
    from study.control.acados_wheel import ACADOS_HPIPM_SONAME, HPIPM_SONAME, prepare

    lib = tmp_path / "acados" / "install" / "lib"
    lib.mkdir(parents=True)
    (tmp_path / "casadi").mkdir()
    (tmp_path / "casadi" / "__init__.py").write_text("")
    body = {
        "libhpipm.so": b"\x7fELF..." + HPIPM_SONAME + b"libblasfeo.so\x00",
        "libacados.so": b"\x7fELF..." + b"libblasfeo.so\x00" + HPIPM_SONAME + b"tail",
    }
    for name, data in body.items():
        (lib / name).write_bytes(data)
    assert len(prepare(tmp_path)) == 3
    assert not (tmp_path / "casadi").exists()
    for name, data in body.items():
        got = (lib / name).read_bytes()
        assert got == data.replace(HPIPM_SONAME, ACADOS_HPIPM_SONAME) and len(got) == len(data)
    assert prepare(tmp_path) == []


def test_the_headline_picks_the_fastest_mpc_that_keeps_the_bounds_and_tracks():
    # by hand: acados is fastest but breaks a bound, realtime tracks 50 % worse; of the rest
    # fatrop is the faster; the governor's rows are never candidates
    import pandas as pd

    from study.experiments.headline import MPC_CONFIGS, fastest_mpc

    assert {"rti", "fatrop", "acados", "realtime"} <= set(MPC_CONFIGS)
    rows = [
        ("proposed", "pnn", 10.0, 0.0, 1e-3),
        ("mpc", "acados", 300.0, 1e-3, 1e-3),
        ("mpc", "realtime", 400.0, 0.0, 1.5e-3),
        ("mpc", "fatrop", 500.0, 0.0, 1.05e-3),
        ("mpc", "rti", 600.0, 0.0, 1e-3),
    ]
    table = pd.DataFrame(
        rows, columns=["controller", "which", "p50_us", "input_excess", "final_norm"]
    )
    assert fastest_mpc(table) == "fatrop"
    assert fastest_mpc(table[table.controller == "proposed"]) is None
