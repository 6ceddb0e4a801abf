"""Nonlinear model predictive path following: the practitioner's alternative to the governor.

The problem, solved every control period by multiple shooting in CasADi::

    states   X = (x, z, theta, u, w, q, chi)      chi: the path parameter, an extra state
    inputs   U = (tau_u, tau_q, v)                v = chi': a virtual input
    minimise sum_k  w_x x_e^2 + w_z z_e^2 + w_theta (theta - theta_d)^2 + w_progress (v - v_s)^2
                    + w_tau_u tau_u^2 + w_tau_q tau_q^2
                    + w_dtau_u ((tau_u,k - tau_u,k-1)/h)^2 + w_dtau_q (...)^2
                    + slack_weight * sum(slacks)
    subject to  X_0 = the measurement; X_k+1 = RK4 of the prediction model over h = dt_pred;
                the input bounds (4), tau_q within +-tau_q_gain (s^2 + s) at the predicted
                speed, hard; the velocity bounds (20) on X_1..X_N, softened by nonnegative
                slacks with an exact (L1) penalty, since the measured state itself may lie
                outside them (the paper's q(0) = 0.1 rad/s does); 0 <= v <= 2 v_s.

(x_e, z_e) are the errors (5) at the predicted chi, computed by the same kernels as the loop's
(``.py_func`` of :func:`study.control.guidance.path_errors` and
:func:`study.model.path.path_point`).

**What it knows of the plant** is what the proposed controller knows: the nominal masses and
the ESO's estimates. The prediction model is (1) with the ESO's model (12),
``u' = sigma_hat_u + tau_u / m_u``, ``q' = sigma_hat_q + tau_q / m_q``, sigma_hat held over the
horizon (offset-free MPC), and the measured heave speed w held (nothing estimates it). This
module never imports :mod:`study.model.vehicle`. ``mpc-oracle`` predicts with the true hydrodynamics
and masses instead (handed in by the simulator, labelled as such), the external disturbance
still unknown: what MPC could do with a perfect model.

**Solvers.** ``ipopt``: IPOPT to convergence (``[mpc] horizon`` x ``dt_pred``), warm-started
from the previous solution: the reference. ``realtime``: what a practitioner would deploy on
this machine: the same horizon length on a coarser grid (``rt_horizon`` x ``rt_dt_pred``),
IPOPT warm-started with an iteration cap (``rt_max_iter``), the problem's functions compiled
to C by CasADi's JIT where a C compiler exists. A real-time iteration (one Gauss-Newton QP per
period) was built and measured first; the QP solvers CasADi ships did not make it both fast and
reliable on this problem (qrqp: p50 0.7 ms but 27 % failed QPs and a p99 of 306 ms; DAQP and
OSQP: 30 to 150 ms; FATROP's structure detection rejected the formulation), so it is not
offered. ``acados`` (SQP-RTI with HPIPM, the field's reference for speed) is not offered
either: its Python interface cannot be installed from the registries by the project's own
files.

**Failures.** A solver exception, a failed status or a non-finite answer is a logged status
(``failed``) and the previous plan shifted by one period gives the input: never an exception
out of the loop. Each period logs its status and its largest slack.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import uuid

import numpy as np

from study.control.controllers import ControllerSetup, ControlOutput, Measurement, OraclePlant
from study.control.governor import bounds_params, speed_bounds
from study.control.guidance import path_errors
from study.errors import StudyError
from study.model.kinematics import kinetics, rk4_step
from study.model.path import path_params, path_point

__all__ = [
    "MPC_STATUSES",
    "MpcController",
    "MpcOracle",
    "check_mpc_available",
]

MPC_STATUSES = {200: "solved", 202: "not_converged", 203: "failed"}
_CODES = {v: k for k, v in MPC_STATUSES.items()}


def _compiler_available() -> bool:
    import shutil

    return shutil.which("gcc") is not None or shutil.which("cc") is not None


def check_mpc_available(sc) -> None:
    """Raise a one-line error where the configured MPC cannot run here (before any work)."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        raise StudyError("the MPC needs casadi (pip install casadi)") from None
    if sc.mpc.solver == "acados":
        raise StudyError(
            "mpc.solver = acados: the acados Python interface is not installed "
            "here (it cannot be installed from PyPI by this project's files); "
            "use ipopt or realtime"
        )


class MpcController:
    """The MPC as a :class:`study.control.controllers.Controller` (Python loop)."""

    status_column = "mpc_status"
    # what the command line calls before any work: a one-line refusal where it cannot run
    check_available = staticmethod(check_mpc_available)

    def __init__(self, truth: OraclePlant | None = None) -> None:
        self.truth = truth
        self.name = "mpc-oracle" if truth is not None else "mpc"
        self.status_names = dict(MPC_STATUSES)
        self.chi_rate = math.nan

    # -- set-up -----------------------------------------------------------------------
    def reset(self, setup: ControllerSetup) -> None:
        check_mpc_available(setup)
        import casadi as ca

        try:
            ca.GlobalOptions.setNumpyMode(-1)  # numpy functions on casadi values, silently
        except AttributeError:
            pass
        self.setup = setup
        m = setup.mpc
        if m.solver == "realtime":
            self.N, self.h = m.rt_horizon, m.rt_dt_pred
        else:
            self.N, self.h = m.horizon, m.dt_pred
        self.v_s = setup.path.speed
        self.solver_kind = m.solver
        self.chi = setup.path.chi0
        self.u_prev = np.zeros(2)
        self._build(ca)
        self.warm = None

    def _model(self, ca, X, U, sig_u, sig_q):
        """d/dt X for the prediction model (nominal, or the oracle's true one)."""
        x, z, th, u, w, q, chi = (X[i] for i in range(7))
        tau_u, tau_q, v = U[0], U[1], U[2]
        s = (x, z, th, u, w, q)
        if self.truth is None:
            # the ESO's model (12): sigma_hat holds everything but tau/m; w held
            f_u = self.setup.m_u * sig_u
            f_q = self.setup.m_q * sig_q
            d = kinetics.py_func(
                s, f_u, 0.0, f_q, self.setup.m_u, 1.0, self.setup.m_q, tau_u, tau_q, 0.0, 0.0, 0.0
            )
            dw = 0.0
        else:
            t = self.truth
            fu, fw, fq = t.hydrodynamics(th, u, w, q)
            d = kinetics.py_func(s, fu, fw, fq, t.m_u, t.m_w, t.m_q, tau_u, tau_q, 0.0, 0.0, 0.0)
            dw = d[4]
        return ca.vertcat(d[0], d[1], d[2], d[3], dw, d[5], v)

    def _build(self, ca) -> None:
        su = self.setup
        m = su.mpc
        N, h = self.N, self.h
        pp = path_params(su.path)
        bp = bounds_params(su.bounds)
        P = ca.SX.sym("P", 6 + 1 + 2 + 2)  # x0 (6), chi0, sigma_hat (2), previous tau (2)
        Xs = [ca.SX.sym(f"X{k}", 7) for k in range(N + 1)]
        Us = [ca.SX.sym(f"U{k}", 3) for k in range(N)]
        Ss = [ca.SX.sym(f"S{k}", 4) for k in range(N)]
        sig_u, sig_q = P[7], P[8]

        def f(X, U):
            return self._model(ca, X, U, sig_u, sig_q)

        g, lbg, ubg = [], [], []
        res = []  # weighted residuals: the cost is 1/2 |res|^2 + slack_weight * sum(slacks)
        g.append(Xs[0] - ca.vertcat(P[0:6], P[6]))
        lbg += [0.0] * 7
        ubg += [0.0] * 7
        prev = ca.vertcat(P[9], P[10])
        for k in range(N):
            X, U = Xs[k], Us[k]
            g.append(Xs[k + 1] - rk4_step(lambda x, U=U: f(x, U), X, h))
            lbg += [0.0] * 7
            ubg += [0.0] * 7
            # input bounds (4): tau_q within the bound at this stage's speed (hard)
            sb = speed_bounds.py_func(bp, X[3])
            g.append(U[1] - sb.tau_q_max)
            g.append(U[1] - sb.tau_q_min)
            lbg += [-ca.inf, 0.0]
            ubg += [0.0, ca.inf]
            # velocity bounds (20) on the next state, softened by the slacks
            Xn = Xs[k + 1]
            sbn = speed_bounds.py_func(bp, Xn[3])
            S = Ss[k]
            g += [
                Xn[3] - bp.u_upper - S[0],
                bp.u_lower - Xn[3] - S[1],
                Xn[5] - sbn.q_upper - S[2],
                sbn.q_lower - Xn[5] - S[3],
            ]
            lbg += [-ca.inf] * 4
            ubg += [0.0] * 4
            pt = path_point.py_func(pp, X[6])
            x_e, z_e = path_errors.py_func(X[0], X[1], pt.x_d, pt.z_d, pt.theta_d)
            du = (U[0:2] - prev) / h
            res += [
                math.sqrt(2 * m.w_x) * x_e,
                math.sqrt(2 * m.w_z) * z_e,
                math.sqrt(2 * m.w_theta) * (X[2] - pt.theta_d),
                math.sqrt(2 * m.w_progress) * (U[2] - self.v_s),
                math.sqrt(2 * m.w_tau_u) * U[0],
                math.sqrt(2 * m.w_tau_q) * U[1],
                math.sqrt(2 * m.w_dtau_u) * du[0],
                math.sqrt(2 * m.w_dtau_q) * du[1],
            ]
            prev = U[0:2]
        XN = Xs[N]
        pt = path_point.py_func(pp, XN[6])
        x_e, z_e = path_errors.py_func(XN[0], XN[1], pt.x_d, pt.z_d, pt.theta_d)
        res += [
            math.sqrt(2 * m.w_x) * x_e,
            math.sqrt(2 * m.w_z) * z_e,
            math.sqrt(2 * m.w_theta) * (XN[2] - pt.theta_d),
        ]
        # the slacks carry the exact (L1) penalty and, for a well-conditioned QP, a unit
        # quadratic one (which does not change where they are zero)
        Sv = ca.vertcat(*Ss)
        r = ca.vertcat(*res, Sv)
        slack_sum = ca.sum1(Sv)
        cost = 0.5 * ca.dot(r, r) + m.slack_weight * slack_sum
        w = ca.vertcat(*Xs, *Us, *Ss)
        self.nx = 7 * (N + 1)
        self.nu = 3 * N
        lbw = [-ca.inf] * self.nx
        ubw = [ca.inf] * self.nx
        for _ in range(N):
            lbw += [bp.tau_u_min, -ca.inf, 0.0]
            ubw += [bp.tau_u_max, ca.inf, 2.0 * self.v_s]
        lbw += [0.0] * (4 * N)
        ubw += [ca.inf] * (4 * N)
        self.lbw, self.ubw = np.array(lbw), np.array(ubw)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        nlp = {"x": w, "f": cost, "g": ca.vertcat(*g), "p": P}
        ipopt = {
            "print_level": 0,
            "tol": 1e-8,
            "acceptable_tol": 1e-6,
            "warm_start_init_point": "yes",
            "sb": "yes",
            "max_iter": m.max_iter if self.solver_kind == "ipopt" else m.rt_max_iter,
        }
        opts = {"print_time": False, "ipopt": ipopt}
        if self.solver_kind == "realtime" and m.jit and _compiler_available():
            # the problem's functions compiled to C once (a few seconds): about 20 % faster
            from solvers._version import cache_folder

            folder = cache_folder("casadi-jit")
            # CasADi writes the generated C into the working directory (whatever jit_name or
            # the compiler's directory say): build it with the cache as the working directory,
            # never the user's (which may be read-only); a name unique per build
            opts.update(
                {
                    "jit": True,
                    "compiler": "shell",
                    "jit_name": f"mpc_{os.getpid()}_{uuid.uuid4().hex[:12]}",
                    "jit_temp_suffix": False,
                    "jit_cleanup": True,
                    "jit_options": {"flags": ["-O2"], "verbose": False},
                }
            )
            with contextlib.chdir(folder):
                self.solver = ca.nlpsol("mpc", "ipopt", nlp, opts)
        else:
            self.solver = ca.nlpsol("mpc", "ipopt", nlp, opts)
        self.n_w = w.shape[0]

    # -- one period -----------------------------------------------------------------------
    def _initial_guess(self, x0: np.ndarray) -> np.ndarray:
        """Hold the state, apply no input, move the path parameter at v_s."""
        N = self.N
        xs = np.tile(np.append(x0, self.chi), (N + 1, 1))
        xs[:, 6] = self.chi + self.h * self.v_s * np.arange(N + 1)
        us = np.tile([0.0, 0.0, self.v_s], (N, 1))
        return np.concatenate([xs.ravel(), us.ravel(), np.zeros(4 * N)])

    def step(self, meas: Measurement) -> ControlOutput:
        x0 = np.array([meas.x, meas.z, meas.theta, meas.u, meas.w, meas.q])
        p = np.concatenate([x0, [self.chi, meas.sigma_u_hat, meas.sigma_q_hat], self.u_prev])
        if self.warm is None:
            w0, lam_x, lam_g = self._initial_guess(x0), None, None
        else:
            w0, lam_x, lam_g = self.warm
        args = {
            "x0": w0,
            "p": p,
            "lbx": self.lbw,
            "ubx": self.ubw,
            "lbg": self.lbg,
            "ubg": self.ubg,
        }
        if lam_x is not None:
            args["lam_x0"], args["lam_g0"] = lam_x, lam_g
        t0 = time.perf_counter()
        stats, sol = {}, None
        try:
            sol = self.solver(**args)
            stats = self.solver.stats()
            w = np.asarray(sol["x"]).ravel()
            ok = bool(np.all(np.isfinite(w)))
        except Exception:  # noqa: BLE001 - a failed solve is a logged status
            w, ok = None, False
        self.last_time_s = time.perf_counter() - t0
        iters = int(stats.get("iter_count", 0)) if stats else 0
        if not ok:
            status = "failed"
        elif stats.get("success"):
            status = "solved"
        else:  # the iteration cap (realtime) or IPOPT's own limit: the iterate is used
            status = "not_converged"
        if status == "failed":
            if self.warm is None:
                w = self._initial_guess(x0)
            else:  # the previous plan, one period on: its first input again
                w = self.warm[0]
        else:
            self.warm = (w, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        U0 = w[self.nx : self.nx + 3]
        slacks = w[self.nx + self.nu :]
        tau_u = float(np.clip(U0[0], self.lbw[self.nx], self.ubw[self.nx]))
        sb = speed_bounds.py_func(bounds_params(self.setup.bounds), meas.u)
        # the first stage's bound is exact at the measured speed; a QP answer a hair outside it
        # is clipped (the clip is logged in tau_*_cmd being equal to tau_*)
        tau_q = float(np.clip(U0[1], sb.tau_q_min, sb.tau_q_max))
        v = float(np.clip(U0[2], 0.0, 2.0 * self.v_s))
        self.u_prev = np.array([tau_u, tau_q])
        self.chi_rate = v
        self.chi += meas.dt * v
        return ControlOutput(
            tau_u,
            tau_q,
            status=status,
            slack=float(slacks.max(initial=0.0)),
            chi_rate=v,
            iterations=iters,
        )


class MpcOracle(MpcController):
    """The MPC predicting with the plant itself: the simulator attaches it (``needs_plant``)."""

    needs_plant = True

    def __init__(self) -> None:
        super().__init__(truth=None)
        self.name = "mpc-oracle"

    def attach_plant(self, plant: OraclePlant) -> None:
        """The plant to predict with: masses and hydrodynamics evaluable on CasADi symbols."""
        self.truth = plant
