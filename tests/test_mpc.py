"""The MPC: its prediction model by hand, its constraints in a short run, its failure modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from study.cli import main
from study.control.controllers import controller_setup
from study.control.mpc import MpcController
from study.model.scenario import load_scenario
from study.sim.simulate import simulate

casadi = pytest.importorskip("casadi")

PAPER = load_scenario("paper")


def test_prediction_model_is_the_esos_model_by_hand():
    c = MpcController()
    c.reset(controller_setup(PAPER.with_overrides({"mpc.jit": False})))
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


def test_the_oracle_predicts_with_the_hidden_plant():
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
    c.reset(controller_setup(PAPER.with_overrides({"mpc.jit": False})))
    s = (1.0, -2.0, 0.3, 0.25, 0.04, -0.05)
    d = np.asarray(
        casadi.evalf(c._model(casadi, casadi.DM([*s, 7.0]), casadi.DM([10.0, -0.5, 0.2]), 0, 0))
    ).ravel()
    # the simulator's own right-hand side, without disturbance
    np.testing.assert_allclose(d[:6], rhs(vp, s, 10.0, -0.5, 0.0, 0.0, 0.0), rtol=1e-12)
    assert c.name == "mpc-oracle"


@pytest.fixture(scope="module")
def short_run():
    return simulate(PAPER.with_overrides({"simulation.duration": 3.0}), "mpc")


def test_mpc_keeps_the_input_bounds_and_logs_every_period(short_run):
    log = short_run.log
    n = len(log)
    assert n == 301 and short_run.controller == "mpc"
    # inputs (4): tau_u in its box, tau_q within +-tau_q_gain (s^2 + s) at the measured speed;
    # the applied input is the command (the MPC is clipped to the first stage's exact bound)
    assert (log.tau_u <= log.tau_u_max + 1e-12).all() and (log.tau_u >= log.tau_u_min - 1e-12).all()
    assert (log.tau_q <= log.tau_q_max + 1e-12).all() and (log.tau_q >= log.tau_q_min - 1e-12).all()
    np.testing.assert_array_equal(log.tau_q, log.tau_q_cmd)
    st = short_run.columns["mpc_status"]
    assert set(st) <= {"solved", "not_converged", "failed"}
    assert (st != "failed").mean() >= 0.99
    assert np.isfinite(log.control_time_s.iloc[:-1]).all()


def test_the_slacks_take_up_a_start_outside_the_velocity_bounds(short_run):
    # q(0) = 0.1 rad/s lies above the bound (20) at the start: the velocity constraints are
    # infeasible for the first predicted states, the slacks carry it and are logged
    log = short_run.log
    assert PAPER.initial.q > log.q_upper.iloc[0]
    assert log.slack.iloc[0] > 1e-4
    # later the bounds hold without help: an interior-point iterate keeps the slacks about
    # the barrier parameter off zero (seen 1.5e-6 rad/s), four orders below the start's
    assert log.slack.iloc[-1] < 1e-5


def test_acados_is_refused_in_one_line_before_any_work(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", "--scenario", "paper", "--controller", "mpc", "--mpc-solver", "acados"]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "acados" in err and len(err.splitlines()) == 1 and not out.exists()
