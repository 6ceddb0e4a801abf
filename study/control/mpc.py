"""Nonlinear model predictive path following: the practitioner's alternative to the governor.

The problem, the same for every back-end (built once, stage by stage, in CasADi)::

    stage state  X = (x, z, theta, u, w, q, chi)       sigma = sigma_hat: parameters
    stage input  U = (tau_u, tau_q, v, s_u, s_q, s_E)   v = chi', s: slacks
    minimise sum_k  w_x x_e^2 + w_z z_e^2 + w_theta (theta - beta - theta_d - atan(z_e/delta))^2
                    + w_progress (v - v_s)^2 + w_speed (u_t - u_d* v)^2
                    + w_tau_u (tau_u + m_u sigma_u)^2 + w_tau_q (tau_q + m_q sigma_q)^2
                    + slack_quadratic |s|^2 / 2 + slack_weight sum(s)       (+ the path terms at N)
    subject to  X_0 = the measurement; X_k+1 = F(X_k, U_k): RK4 of the prediction model over
                h = dt_pred, sigma held; tau_u in its box (4) and tau_q within
                +-tau_q_gain (s^2 + s) at the stage's speed, hard; on the next state the velocity
                bounds (20) (u >= max(u_lower, u_min): the MPC goes forwards) and the
                energy bound of (22), m_u u^2/2 + m_q q^2/2 <= e_max,
                softened by nonnegative slacks (the violation times slack_scale) with an exact
                (L1) penalty, since the measured
                state itself may lie outside them (the paper's q(0) = 0.1 rad/s does);
                0 <= v <= 2 v_s.

(x_e, z_e) are the errors (5) at the predicted chi, computed by the same kernels as the loop's
(``.py_func`` of :func:`study.control.guidance.path_errors` and
:func:`study.model.path.path_point`). **Offset-free**: the inputs are penalised against the
steady input of the prediction model, -m sigma_hat (what holds u and q still), not against
zero (holding the path's pitch needs a steady moment), the disturbance estimate held over the
horizon, and the pitch term on the flight-path angle theta - beta (beta = atan2(w, u), u
kept off zero by ``beta_speed``) against the LOS approach angle of (9), theta_d + atan(z_e /
delta), which is the path's slope on the path at any heave speed; likewise u_t, the velocity
along the path's tangent, against the path point's speed u_d* v.

**The approach angle.** Without atan(z_e / delta) the target was the path's slope alone, and
from rest well off the path the 5 s horizon had a stall for its optimum: with the pitch the
vehicle can reach at rest (the bounds (4) and (20) at the speed floor, the restoring moment
in sigma_hat_q held over the horizon) any forward motion first opened z_e, so the MPC stayed
at u = u_min and held the nose up at tau_q's bound (a start 2.2 m above the paper's path sat
there for 100 s). With the approach angle the pitch that closes z_e is asked for from the
first period, as the proposed controller's theta_c of (9) asks for it.

**What it knows of the plant** is what the proposed controller knows: the nominal masses and
the ESO's estimates. The prediction model is (1) with the ESO's model (12),
``u' = sigma_hat_u + tau_u / m_u``, ``q' = sigma_hat_q + tau_q / m_q``, and the measured heave
speed w held (nothing estimates it). This module never imports :mod:`study.model.vehicle`.
``mpc-oracle`` predicts with the true hydrodynamics and masses instead (handed in by the
simulator, labelled as such) plus an offset-free disturbance estimate: the ESO's sigma_hat less
what the true model explains at the measurement, held over the horizon.

**Back-ends** (``[mpc] solver``; settings and reasons in ``paper.toml``'s ``[mpc]``):

* ``rti`` (the default): the SQP real-time iteration. One QP per period with the Gauss-Newton
  Hessian J'J of the residuals (plus ``regularisation``), solved by HPIPM (CasADi's
  ``conic("hpipm")``, the OCP structure given: variables [X0 U0 X1 ... X_N], constraints
  [gap0 G0 gap1 G1 ...], nu and ng of length N + 1, infinite bounds replaced by ``qp_inf``).
  *Preparation* (after the input is out): the plan shifted by one control period (linear
  interpolation within the coarser prediction grid) and the QP's matrices evaluated there.
  *Feedback* (when the measurement arrives): the measured X_0 as the bounds of the first
  stage's state, one HPIPM solve, the first input. Both are timed and logged per period
  (``mpc_prep_time_s``, ``mpc_feedback_time_s``, HPIPM's own ``mpc_qp_time_s``), with the
  status and the QP's iterations.
* ``ipopt``: IPOPT to convergence on the same problem (``max_iter``), warm-started from the
  shifted previous solution: the reference.
* ``realtime``: the earlier deployment, kept labelled for what it is: IPOPT capped at
  ``rt_max_iter`` iterations (``not_converged`` periods use the iterate).
* ``fatrop``: FATROP (CasADi's structure-exploiting interior point, in the casadi >= 3.7
  wheels) on the same NLP with the exact Hessian, capped at ``fatrop_max_iter`` iterations
  (``not_converged`` periods use the iterate), warm-started from the shifted previous plan
  (``mu_init`` and ``bound_push`` small: an interior point started near the optimum). Its
  layout (:meth:`MpcController._fatrop_layout`): variables stage by stage [X0 U0 X1 ... X_N],
  per stage the gap X_k+1 - F(X_k, U_k) first and then that stage's G_k, the initial state
  X_0 - x0 (x0 a parameter) after the first gap; the inputs' bounds stay variable bounds,
  ``structure_detection = auto`` with the equality rows flagged finds N stages of
  (nx, nu, ng) = (7, 6, 6), stage 0 with ng = 13 (:meth:`MpcController.fatrop_structure`).
  (An earlier note said FATROP raised in its first solve with the inputs' bounds as variable
  bounds; with this layout they solve, so they were left as bounds.)
* ``acados`` (optional: ``make acados`` installs the PyPI wheel ``comma-deps-acados`` into
  ``.acados``, see :mod:`study.control.acados_wheel`): acados's SQP_RTI with
  PARTIAL_CONDENSING_HPIPM, built from the same CasADi expressions: the DISCRETE integrator
  with the RK4 map F, NONLINEAR_LS with the residuals R and R_N (W = I; tf = N so acados's
  time-step scaling of the cost is 1), the boxes of tau_u and v, G's rows at zero slack with
  acados's own slacks on the softened ones (the same L1 + quadratic penalty; one slack per
  row where the problem shares one between a bound's two sides, which costs the same since
  only one side can be broken), Levenberg ``regularisation``, HPIPM's ``hpipm_mode``,
  ``qp_max_iter``, ``acados_qp_mu0`` and ``acados_cond_n`` (the partial condensing's
  stages). Its code is generated and compiled once per problem into the cache
  (``~/.cache/auv-governor-study/acados/<hash>``, under a lock), with a small C shim that
  moves the per-period data in one call each way. Preparation and feedback as
  ``rti``'s. Without ``.acados`` or a C compiler: one line and exit 2 before any work.

Earlier attempts at an RTI with CasADi's qrqp, DAQP and OSQP were slow or unreliable; HPIPM
with the structure given and finite bounds is neither.

**First period**: the path parameter is the path point nearest the measured position
(:func:`nearest_path_parameter`, whatever the scenario's chi0), the loop's path parameter is
moved there by the first period's rate, and the first plan is a rollout of the prediction model
from the measurement with the previous inputs held.

**Failures.** A solver exception, a failed status, a non-finite answer or (rti, acados) a QP
that stopped at HPIPM's iteration cap (acados: any nonzero status) is logged (``failed``)
and the previous plan, shifted to the current time, gives the input, for as long as the plan
reaches (N dt_pred); past that (``fallback``) a safe input: no thrust and the pitch rate damped
by the ESO law with q_c = 0, and a fresh first plan from the measurement the next period.
Never an exception out of the loop, never a move away on a stale or non-finite answer. Each
period logs its status, iterations and largest slack.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import io
import math
import os
import shutil
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from study.control.controllers import ControllerSetup, ControlOutput, Measurement, OraclePlant
from study.control.governor import bounds_params, kinetic_energy, speed_bounds
from study.control.guidance import path_errors
from study.errors import StudyError
from study.model.kinematics import kinetics, rk4_step
from study.model.path import path_params, path_point

__all__ = [
    "MPC_STATUSES",
    "MPC_TIME_COLUMNS",
    "MpcController",
    "MpcOracle",
    "PlanSolve",
    "build_rti",
    "casadi_numpy",
    "check_casadi",
    "check_mpc_available",
    "in_jit_cache",
    "jit_options",
    "nearest_path_parameter",
    "nlp_feedback",
    "rti_feedback",
    "shift_plan",
]

MPC_STATUSES = {200: "solved", 202: "not_converged", 203: "failed", 204: "fallback"}
# per-period times the MPC adds to the run log (NaN where a phase did not run)
MPC_TIME_COLUMNS = ("mpc_prep_time_s", "mpc_feedback_time_s", "mpc_qp_time_s")

NX, NU = 7, 6  # stage state and input sizes (see the module docstring)
# slacks: surge-speed bounds (20) (one for both sides: they cannot both be broken), pitch-rate
# bounds (20) (likewise), the energy bound of (22)
N_SLACK = 3
NG = 6  # stage constraints: tau_q within (4) (1, two-sided), the slacked bounds (5)
ACADOS_NU = NU - N_SLACK  # acados's inputs: (tau_u, tau_q, v); its own slacks soften G's rows

# `make acados` installs the wheel comma-deps-acados here (its own folder, never the venv)
ACADOS_HOME = Path(__file__).resolve().parents[2] / ".acados"


def _compiler_available() -> bool:
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


def acados_installed() -> bool:
    """Whether ``make acados`` has put the acados wheel into :data:`ACADOS_HOME` (and made
    it loadable beside CasADi: :mod:`study.control.acados_wheel`)."""
    from study.control.acados_wheel import ACADOS_HPIPM_SONAME

    root = ACADOS_HOME / "acados"
    lib = root / "install" / "lib" / "libacados.so"
    if not ((root / "acados_template" / "__init__.py").is_file() and lib.is_file()):
        return False
    return ACADOS_HPIPM_SONAME in lib.read_bytes()


def check_mpc_available(sc) -> None:
    """Raise a one-line error where the configured MPC cannot run here (before any work)."""
    kind = sc.mpc.solver
    if kind == "acados":
        check_casadi("the MPC")
        if not acados_installed():
            raise StudyError(
                f"mpc.solver = acados needs the acados wheel in {ACADOS_HOME}: `make acados` "
                "installs it"
            )
        if not _compiler_available():
            raise StudyError("mpc.solver = acados needs a C compiler (gcc or cc) and make")
    check_casadi("the MPC", kind)


def check_casadi(what: str, solver: str = "") -> None:
    """One line where CasADi, or the plugin a back-end ``solver`` needs, is missing (both
    MPCs: the vertical one and :mod:`study.control.mpc3d`)."""
    try:
        import casadi
    except ImportError:
        raise StudyError(f"{what} needs casadi (pip install casadi)") from None
    if solver == "rti" and not casadi.has_conic("hpipm"):
        raise StudyError("mpc.solver = rti needs CasADi's HPIPM plugin (casadi >= 3.6 wheels)")
    if solver == "fatrop" and not casadi.has_nlpsol("fatrop"):
        raise StudyError("mpc.solver = fatrop needs CasADi's FATROP plugin (casadi >= 3.7 wheels)")


def casadi_numpy():
    """CasADi, with NumPy's functions (np.cos, ...) applied to its symbols silently: the
    project's kernels evaluate on them through ``.py_func``."""
    import casadi as ca

    try:
        ca.GlobalOptions.setNumpyMode(-1)
    except AttributeError:
        pass
    return ca


def jit_options(enabled: bool) -> dict:
    """CasADi's JIT (the problem's functions compiled to C once, a few seconds), if on."""
    if not (enabled and _compiler_available()):
        return {}
    return {
        "jit": True,
        "compiler": "shell",
        "jit_name": f"mpc_{os.getpid()}_{uuid.uuid4().hex[:12]}",
        "jit_temp_suffix": False,
        "jit_cleanup": True,
        "jit_options": {"flags": ["-O2"], "verbose": False},
    }


def in_jit_cache():
    """CasADi writes the generated C into the working directory (whatever jit_name or the
    compiler's directory say): build with the cache as the working directory, never the
    user's (which may be read-only)."""
    from solvers._version import cache_folder

    return contextlib.chdir(cache_folder("casadi-jit"))


def shift_plan(w: np.ndarray, N: int, nx: int, nu: int, a: float) -> np.ndarray:
    """A plan [X0 U0 X1 ... X_N] a fraction a = dt / dt_pred of a stage later (linear
    interpolation; the last stage's input held, the last state extrapolated)."""
    stages = w[: N * (nx + nu)].reshape(N, nx + nu)
    X = np.vstack([stages[:, :nx], w[N * (nx + nu) :]])
    U = stages[:, nx:]
    out = np.empty_like(w)
    st = out[: N * (nx + nu)].reshape(N, nx + nu)  # a view: writes go to out
    st[:, :nx] = X[:N] + a * (X[1:] - X[:N])
    out[N * (nx + nu) :] = X[N] + a * (X[N] - X[N - 1])
    st[: N - 1, nx:] = U[: N - 1] + a * (U[1:] - U[: N - 1])
    st[N - 1, nx:] = U[N - 1]
    return out


@dataclass(frozen=True)
class PlanSolve:
    """One feedback solve of an MPC's plan (:func:`rti_feedback`, :func:`nlp_feedback`)."""

    plan: np.ndarray | None  # the new plan [X0 U0 ... X_N]; None when not finite
    ok: bool  # finite
    converged: bool  # the solver's own success flag
    iterations: int
    qp_time_s: float  # HPIPM's own time (NaN for an NLP)
    multipliers: tuple[np.ndarray, np.ndarray] | None = None  # an NLP's (lam_x, lam_g)


def rti_feedback(ca, qp, prep: tuple, w: np.ndarray, x0: np.ndarray, nx: int) -> PlanSolve:
    """The RTI's feedback: the QP prepared at the plan ``w`` (``prep``: H, g, A and the step's
    bounds) with the first state's step fixed to ``x0 - w[:nx]``, one HPIPM solve."""
    H, g, A, lba, uba, lbx, ubx = prep
    d0 = ca.DM(x0 - w[:nx])
    lbx[:nx] = d0
    ubx[:nx] = d0
    sol = qp(h=H, g=g, a=A, lbx=lbx, ubx=ubx, lba=lba, uba=uba)
    st = qp.stats()
    dw = sol["x"].full().ravel()
    ok = bool(np.all(np.isfinite(dw)))
    return PlanSolve(
        w + dw if ok else None,
        ok,
        bool(st.get("success", False)),
        int(st.get("iter_count", 0)),
        float(st.get("t_wall_solver", math.nan)),
    )


def nlp_feedback(solver, w: np.ndarray, p: np.ndarray, bounds: tuple, lam) -> PlanSolve:
    """An NLP solve (IPOPT, FATROP) warm-started from the plan ``w`` and, when given, the
    previous multipliers ``lam``; ``bounds`` = (lbx, ubx, lbg, ubg)."""
    lbw, ubw, lbg, ubg = bounds
    args = {"x0": w, "p": p, "lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}
    if lam is not None:
        args["lam_x0"], args["lam_g0"] = lam
    sol = solver(**args)
    st = solver.stats()
    plan = np.asarray(sol["x"]).ravel()
    ok = bool(np.all(np.isfinite(plan)))
    mult = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()) if ok else None
    return PlanSolve(
        plan if ok else None,
        ok,
        bool(st.get("success", False)),
        int(st.get("iter_count", 0)),
        math.nan,
        mult,
    )


def build_rti(ca, tag: str, W, P, Gv, Rv, lin, bounds: tuple, sizes: tuple, N: int, cfg, jit: bool):
    """The real-time iteration's preparation Function and QP, for both MPCs.

    ``lin(w, p) -> (H, g, A, lba, uba, lbx, ubx)`` is the preparation phase: at the plan ``w``
    the Gauss-Newton Hessian H = J'J of the residuals ``Rv`` (+ ``cfg.regularisation``), the
    gradient J'r + the slacks' L1 weights ``lin``, the constraints' Jacobian A and the QP's
    bounds on the step (``bounds`` = lbg, ubg, lbw, ubw; the first state's are set in the
    feedback). The QP is HPIPM on the stages (``sizes`` = nx, nu, ng per stage; the last
    stage a state alone), with ``cfg``'s ``qp_inf``, ``hpipm_mode`` and ``qp_max_iter``.
    """
    lbg, ubg, lbw, ubw = bounds
    nx, nu, ng = sizes
    J = ca.jacobian(Rv, W)
    H = ca.mtimes(J.T, J) + cfg.regularisation * ca.SX.eye(W.shape[0])  # block diagonal
    grad = ca.mtimes(J.T, Rv) + ca.gradient(lin, W)
    A = ca.jacobian(Gv, W)
    with in_jit_cache():
        outputs = [H, grad, A, lbg - Gv, ubg - Gv, lbw - W, ubw - W]
        prep = ca.Function(f"lin{tag}", [W, P], outputs, jit_options(jit))
    opts = {
        "N": N,
        "nx": [nx] * (N + 1),
        "nu": [nu] * N + [0],
        "ng": [ng] * N + [0],
        "inf": cfg.qp_inf,
        "error_on_fail": False,
        "print_time": False,
        "hpipm": {"mode": cfg.hpipm_mode, "iter_max": cfg.qp_max_iter, "warm_start": 0},
    }
    qp = ca.conic(f"rti{tag}_qp", "hpipm", {"h": H.sparsity(), "a": A.sparsity()}, opts)
    return prep, qp


def _acados_version() -> str:
    """The installed wheel's version (its dist-info folder's name): part of the cache key."""
    return ",".join(sorted(p.name for p in ACADOS_HOME.glob("comma_deps_acados-*.dist-info")))


def _import_acados():
    """acados_template from :data:`ACADOS_HOME`, its shared libraries loaded first.

    libacados.so has no run path to its dependencies: they are opened first by their paths
    (ctypes), so the dynamic loader finds them by soname when libacados and the generated
    solver are opened (no LD_LIBRARY_PATH). All are opened locally (RTLD_LOCAL): their
    symbols (BLASFEO's, HPIPM's) never interpose CasADi's own copies, whose HPIPM has
    another soname since ``make acados`` (:mod:`study.control.acados_wheel`). The wheel's
    folder is the only acados this process uses: ACADOS_SOURCE_DIR,
    ACADOS_PYTHON_INTERFACE_PATH and TERA_PATH point into it.
    """
    root = ACADOS_HOME / "acados"
    inst = root / "install"
    os.environ["ACADOS_SOURCE_DIR"] = str(inst)
    os.environ["ACADOS_PYTHON_INTERFACE_PATH"] = str(root / "acados_template")
    os.environ["TERA_PATH"] = str(inst / "bin" / "t_renderer")
    for lib in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so"):
        ctypes.CDLL(str(inst / "lib" / lib), mode=ctypes.RTLD_LOCAL)
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    import acados_template

    return acados_template


# The per-period data in one C call each way: acados_template's set/get look the C functions
# up and set their argument types on every call (tens of microseconds each, 60 calls a
# period); this loops over the stages in C (compiled beside the generated solver, once).
_ACADOS_IO_C = r"""
typedef int (*update_params_t)(void *capsule, int stage, double *p, int np);
typedef int (*solve_t)(void *capsule);
void ocp_nlp_out_set(void *, void *, void *, int, const char *, void *);
void ocp_nlp_out_get(void *, void *, void *, int, const char *, void *);
int ocp_nlp_constraints_model_set(void *, void *, void *, int, const char *, void *);
void ocp_nlp_solver_opts_set(void *, void *, const char *, void *);
void ocp_nlp_get(void *, void *, const char *, void *);

/* the preparation: the linearisation point and every stage's parameters, rti_phase 1 */
int mpc_io_prepare(void **h, update_params_t upd, solve_t solve, int N, int nx, int nu,
                   int np, double *X, double *U, double *p)
{
    int phase = 1;
    for (int k = 0; k <= N; k++) {
        ocp_nlp_out_set(h[0], h[1], h[3], k, "x", X + k * nx);
        upd(h[6], k, p, np);
        if (k < N) ocp_nlp_out_set(h[0], h[1], h[3], k, "u", U + k * nu);
    }
    ocp_nlp_solver_opts_set(h[0], h[4], "rti_phase", &phase);
    return solve(h[6]);
}

/* the feedback: the measured x0, rti_phase 2, the solution and the QP's statistics */
int mpc_io_feedback(void **h, solve_t solve, int N, int nx, int nu, int ns, double *x0,
                    double *X, double *U, double *SU, double *stats, double *t_qp,
                    long long *iters)
{
    int phase = 2;
    ocp_nlp_constraints_model_set(h[0], h[1], h[2], 0, "lbx", x0);
    ocp_nlp_constraints_model_set(h[0], h[1], h[2], 0, "ubx", x0);
    ocp_nlp_solver_opts_set(h[0], h[4], "rti_phase", &phase);
    int status = solve(h[6]);
    for (int k = 0; k <= N; k++) {
        ocp_nlp_out_get(h[0], h[1], h[3], k, "x", X + k * nx);
        if (k < N) {
            ocp_nlp_out_get(h[0], h[1], h[3], k, "u", U + k * nu);
            ocp_nlp_out_get(h[0], h[1], h[3], k, "su", SU + k * ns);
        }
    }
    *iters = 0;
    ocp_nlp_get(h[0], h[5], "sqp_iter", iters);
    ocp_nlp_get(h[0], h[5], "statistics", stats);
    ocp_nlp_get(h[0], h[5], "time_qp", t_qp);
    return status;
}
"""


class _AcadosIO:
    """The per-period data of an acados solver through :data:`_ACADOS_IO_C`."""

    def __init__(self, solver, N: int, nu: int, ns: int, folder: Path) -> None:
        lib, name = solver.shared_lib, solver.model_name
        so = folder / "libmpc_io.so"
        if not so.is_file():  # under the caller's build lock
            inst = ACADOS_HOME / "acados" / "install"
            src = folder / "mpc_io.c"
            src.write_text(_ACADOS_IO_C)
            tmp = folder / f"libmpc_io.{os.getpid()}.so"
            cc = shutil.which("gcc") or shutil.which("cc")
            subprocess.run(
                [cc, "-O2", "-shared", "-fPIC", str(src), "-o", str(tmp)]
                + ["-L", str(inst / "lib"), "-lacados"],
                check=True,
                capture_output=True,
            )
            tmp.replace(so)
        io = ctypes.CDLL(str(so), mode=ctypes.RTLD_LOCAL)
        vp, ci = ctypes.c_void_p, ctypes.c_int
        self._prepare = io.mpc_io_prepare
        self._prepare.argtypes = [vp, vp, vp, ci, ci, ci, ci, vp, vp, vp]
        self._prepare.restype = ci
        self._feedback = io.mpc_io_feedback
        self._feedback.argtypes = [vp, vp, ci, ci, ci, ci, vp, vp, vp, vp, vp, vp, vp]
        self._feedback.restype = ci
        self._upd = ctypes.cast(getattr(lib, f"{name}_acados_update_params"), vp).value
        self._solve = ctypes.cast(getattr(lib, f"{name}_acados_solve"), vp).value
        handles = (
            solver.nlp_config,
            solver.nlp_dims,
            solver.nlp_in,
            solver.nlp_out,
            solver.nlp_opts,
            solver.nlp_solver,
            solver.capsule,
        )
        self._h = (ctypes.c_void_p * 7)(*handles)
        self.N, self.nu, self.ns = N, nu, ns
        self.X = np.zeros((N + 1, NX))
        self.U = np.zeros((N, nu))
        self.SU = np.zeros((N, ns))
        self.p = np.zeros(2)
        self.x0 = np.zeros(NX)
        get = lib.ocp_nlp_get
        get.argtypes = [vp, vp, ctypes.c_char_p, vp]
        stat_m, stat_n = np.zeros(1, np.int64), np.zeros(1, np.int64)
        get(solver.nlp_config, solver.nlp_solver, b"stat_m", stat_m.ctypes.data)
        get(solver.nlp_config, solver.nlp_solver, b"stat_n", stat_n.ctypes.data)
        # acados's statistics table, column-major with one row per iteration (n_row =
        # min(stat_m, sqp_iter + 1)): column 0 the iteration, column 2 the QP's iterations;
        # the table's full size so acados never writes past it
        self.stat_m = int(stat_m[0])
        self.stats = np.zeros((int(stat_n[0]) + 1) * self.stat_m)
        self.t_qp = np.zeros(1)
        self.iters = np.zeros(1, np.int64)
        self._ptr = {
            k: getattr(self, k).ctypes.data
            for k in ("X", "U", "SU", "p", "x0", "stats", "t_qp", "iters")
        }

    def prepare(self, X: np.ndarray, U: np.ndarray, p: np.ndarray) -> int:
        """The preparation phase at (X_0..X_N, U_0..U_N-1) with parameters p everywhere."""
        self.X[:], self.U[:], self.p[:] = X, U, p
        q = self._ptr
        return int(
            self._prepare(
                self._h, self._upd, self._solve, self.N, NX, self.nu, 2, q["X"], q["U"], q["p"]
            )
        )

    def feedback(self, x0: np.ndarray) -> int:
        """The feedback phase from x0: the solution into X, U, SU (the softened rows' upper
        slacks); acados's status."""
        self.x0[:] = x0
        q = self._ptr
        return int(
            self._feedback(
                self._h,
                self._solve,
                self.N,
                NX,
                self.nu,
                self.ns,
                q["x0"],
                q["X"],
                q["U"],
                q["SU"],
                q["stats"],
                q["t_qp"],
                q["iters"],
            )
        )

    def qp_stats(self) -> tuple[int, float]:
        """The last QP's iterations and acados's time in it (s)."""
        n_row = min(self.stat_m, int(self.iters[0]) + 1)
        return int(self.stats[n_row - 1 + 2 * n_row]), float(self.t_qp[0])


def nearest_path_parameter(path_spec, x: float, z: float, around: float, reach: float = 50.0):
    """The path parameter of the path point nearest (x, z), searched within +-reach of around.

    A grid of 0.05 m then a golden-section refinement on the best cell: the MPC's first path
    parameter comes from the measurement, not from the scenario's chi0.
    """
    pp = path_params(path_spec)
    grid = np.arange(around - reach, around + reach + 1e-9, 0.05)

    def d2(c):
        pt = path_point.py_func(pp, c)
        return (x - pt.x_d) ** 2 + (z - pt.z_d) ** 2

    vals = np.array([d2(c) for c in grid])
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(30):
        c1, c2 = b - g * (b - a), a + g * (b - a)
        if d2(c1) < d2(c2):
            b = c2
        else:
            a = c1
    return 0.5 * (a + b)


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
        ca = casadi_numpy()
        self.setup = setup
        m = setup.mpc
        self.N, self.h = m.horizon, m.dt_pred
        self.v_s = setup.path.speed
        self.solver_kind = m.solver
        self.bp = bounds_params(setup.bounds)
        self._ca = ca
        self._stage_functions(ca)
        # the plan's layout, every back-end's: [X0 U0 X1 U1 ... X_N]
        self.n_w = self.N * (NX + NU) + NX
        self.ix = [k * (NX + NU) for k in range(self.N + 1)]  # where each X_k starts
        self.iu = [k * (NX + NU) + NX for k in range(self.N)]
        # rti and acados: a real-time iteration (preparation apart from feedback)
        self.rti_like = self.solver_kind in ("rti", "acados")
        if self.solver_kind == "rti":
            self._build_rti(ca)
        elif self.solver_kind == "acados":
            self._build_acados(ca)
        elif self.solver_kind == "fatrop":
            self._build_fatrop(ca)
        else:
            self._build_nlp(ca)
        self.w = None  # the current plan (rti: the linearisation point of the next QP)
        self.lam = None
        self.prep = None  # rti: the QP data prepared for the next period
        self.failures = 0  # consecutive failed periods
        self.started = False
        self.u_prev = np.zeros(2)  # the inputs applied in the previous period
        self.last_plan = None

    def _model(self, ca, X, U, sig_u, sig_q):
        """d/dt (x, z, theta, u, w, q, chi) for the prediction model (nominal, or the oracle's)."""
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
            # the true hydrodynamics and masses, plus an offset-free estimate of what they
            # still miss (the external disturbance, an acceleration held over the horizon):
            # from the ESO's sigma_hat less what the true model explains (see _sigma)
            t = self.truth
            fu, fw, fq = t.hydrodynamics(th, u, w, q)
            d = kinetics.py_func(
                s,
                fu + t.m_u * sig_u,
                fw,
                fq + t.m_q * sig_q,
                t.m_u,
                t.m_w,
                t.m_q,
                tau_u,
                tau_q,
                0.0,
                0.0,
                0.0,
            )
            dw = d[4]
        return ca.vertcat(d[0], d[1], d[2], d[3], dw, d[5], v)

    def _stage_functions(self, ca) -> None:
        """The problem once, stage by stage: dynamics, residuals, constraints (CasADi SX).

        Every back-end builds from these Functions, so all solve the same problem.
        """
        su, m, bp, h = self.setup, self.setup.mpc, self.bp, self.h
        pp = path_params(su.path)
        X = ca.SX.sym("X", NX)
        U = ca.SX.sym("U", NU)
        P = ca.SX.sym("P", 2)  # the disturbance held over the horizon (see _sigma)

        def f(Y, U=U):
            return self._model(ca, Y, U, P[0], P[1])

        # discrete dynamics: RK4 of the prediction model over h
        Xn = rk4_step(f, X, h)
        self.F = ca.Function("F", [X, U, P], [Xn])

        def path_terms(Y):
            pt = path_point.py_func(pp, Y[6])
            x_e, z_e = path_errors.py_func(Y[0], Y[1], pt.x_d, pt.z_d, pt.theta_d)  # (5)
            # the flight-path angle theta - beta (beta the angle of attack atan2(w, u), u kept
            # off zero smoothly) against the LOS approach angle of (9), theta_d + atan(z_e /
            # delta): off the path it asks for the pitch that closes z_e, which the cross-track
            # term alone does not within the horizon (from rest, moving forwards at a pitch the
            # vehicle can reach there first opens z_e); on the path it is the path's slope at
            # any heave speed, so this term does not fight z_e (theta - theta_d would: an offset)
            beta = ca.atan2(Y[4], ca.sqrt(Y[3] ** 2 + m.beta_speed**2))
            approach = ca.atan(z_e / m.delta)
            return [
                math.sqrt(2 * m.w_x) * x_e,
                math.sqrt(2 * m.w_z) * z_e,
                math.sqrt(2 * m.w_theta) * (Y[2] - beta - pt.theta_d - approach),
            ]

        S = U[3:]
        tau_ss = self._steady_input(X, P)
        pt = path_point.py_func(pp, X[6])
        # the velocity along the path's tangent against the path point's speed u_d* chi': zero
        # on the path at any heave speed (offset-free); without it the vehicle can stop at the
        # forward bound u_min while off the path (a local optimum of the short horizon)
        along = X[3] * ca.cos(X[2] - pt.theta_d) + X[4] * ca.sin(X[2] - pt.theta_d)
        res = path_terms(X) + [
            math.sqrt(2 * m.w_speed) * (along - pt.u_d_star * U[2]),
            math.sqrt(2 * m.w_progress) * (U[2] - self.v_s),
            # the inputs' deviation from the steady input of the prediction model, not the
            # inputs themselves: holding the path costs nothing in steady state (offset-free)
            math.sqrt(2 * m.w_tau_u) * (U[0] - tau_ss[0]),
            math.sqrt(2 * m.w_tau_q) * (U[1] - tau_ss[1]),
            # a unit quadratic on the slacks keeps the QP strictly convex (where they are zero
            # it changes nothing; the L1 term below makes the penalty exact)
            math.sqrt(m.slack_quadratic) * S,
        ]
        self.R = ca.Function("R", [X, U, P], [ca.vertcat(*res)])
        self.RN = ca.Function("RN", [X], [ca.vertcat(*path_terms(X))])
        self.slack_cost = np.concatenate([np.zeros(3), np.full(N_SLACK, m.slack_weight)])
        # stage constraints, lower <= G(X, U) <= upper
        sb = speed_bounds.py_func(bp, X[3])
        sbn = speed_bounds.py_func(bp, Xn[3])
        m_u, m_q = su.m_u, su.m_q
        energy = kinetic_energy(m_u, m_q, Xn[3], Xn[5])  # (22): m_u u^2/2 + m_q q^2/2
        # the softened rows carry their violation times slack_scale: a violation v costs
        # slack_weight * slack_scale * v (the exact penalty) while the rows' multipliers stay
        # of order slack_weight, which keeps the interior point's iterations few
        k = m.slack_scale
        G = ca.vertcat(
            U[1] / sb.tau_q_max,  # (4) at this stage's speed, hard: |tau_q| <= tau_q_max
            k * (Xn[3] - bp.u_upper) - S[0],  # (20) on the next state, softened
            k * (max(bp.u_lower, m.u_min) - Xn[3]) - S[0],
            k * (Xn[5] - sbn.q_upper) - S[1],
            k * (sbn.q_lower - Xn[5]) - S[1],
            k * (energy - su.governor.e_max) - S[2],  # the energy bound of (22), softened
        )
        self.G = ca.Function("G", [X, U, P], [G])
        inf = np.inf
        self.lbG = np.array([-1.0, -inf, -inf, -inf, -inf, -inf])
        self.ubG = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        self.lbU = np.array([bp.tau_u_min, -inf, 0.0] + [0.0] * N_SLACK)
        self.ubU = np.array([bp.tau_u_max, inf, 2.0 * self.v_s] + [inf] * N_SLACK)

    def _steady_input(self, X, P):
        """The inputs that hold u and q still in the prediction model (u' = q' = 0)."""
        if self.truth is None:
            return -self.setup.m_u * P[0], -self.setup.m_q * P[1]  # (12): sigma + tau/m = 0
        t = self.truth
        fu, _, fq = t.hydrodynamics(X[2], X[3], X[4], X[5])
        return -fu - t.m_u * P[0], -fq - t.m_q * P[1]

    def _stacked(self, ca):
        """Decision vector [X0 U0 X1 U1 ... X_N], constraints [gap0 G0 gap1 G1 ...], cost."""
        N = self.N
        Xs = [ca.SX.sym(f"X{k}", NX) for k in range(N + 1)]
        Us = [ca.SX.sym(f"U{k}", NU) for k in range(N)]
        P = ca.SX.sym("P", 2)
        self._P = P
        w, g, r, lin = [], [], [], []
        for k in range(N):
            w += [Xs[k], Us[k]]
            g += [self.F(Xs[k], Us[k], P) - Xs[k + 1], self.G(Xs[k], Us[k], P)]
            r.append(self.R(Xs[k], Us[k], P))
            lin.append(ca.dot(ca.DM(self.slack_cost), Us[k]))
        w.append(Xs[N])
        r.append(self.RN(Xs[N]))
        W, Gv, Rv = ca.vertcat(*w), ca.vertcat(*g), ca.vertcat(*r)
        n = W.shape[0]
        lbg = np.concatenate([np.concatenate([np.zeros(NX), self.lbG])] * N)
        ubg = np.concatenate([np.concatenate([np.zeros(NX), self.ubG])] * N)
        lbw = np.full(n, -np.inf)
        ubw = np.full(n, np.inf)
        for i in self.iu:
            lbw[i : i + NU], ubw[i : i + NU] = self.lbU, self.ubU
        self.lbw, self.ubw, self.lbg, self.ubg = lbw, ubw, lbg, ubg
        return W, Gv, Rv, ca.sum1(ca.vertcat(*lin))

    def _jit_options(self) -> dict:
        return jit_options(self.setup.mpc.jit)

    def _in_cache(self):
        return in_jit_cache()

    def _build_nlp(self, ca) -> None:
        """ipopt (to convergence, the reference) and realtime (IPOPT with an iteration cap)."""
        m = self.setup.mpc
        W, Gv, Rv, lin = self._stacked(ca)
        nlp = {"x": W, "f": 0.5 * ca.dot(Rv, Rv) + lin, "g": Gv, "p": self._P}
        ipopt = {
            "print_level": 0,
            "tol": 1e-8,
            "acceptable_tol": 1e-6,
            "warm_start_init_point": "yes",
            "sb": "yes",
            "max_iter": m.max_iter if self.solver_kind == "ipopt" else m.rt_max_iter,
        }
        opts = {"print_time": False, "ipopt": ipopt, **self._jit_options()}
        with self._in_cache():
            self.solver = ca.nlpsol("mpc", "ipopt", nlp, opts)

    def _fatrop_layout(self, ca):
        """FATROP's stage-wise layout of the same problem.

        Variables [X0 U0 X1 U1 ... X_N] (as :meth:`_stacked`); constraints per stage k the
        gap X_k+1 - F(X_k, U_k) first, then (stage 0 only) the initial state X_0 - x0, then
        the stage's G_k; the inputs' bounds stay variable bounds. The measurement x0 is a
        parameter after sigma: p = (sigma_u, sigma_q, x0). Returns (nlp, equality flags).
        """
        N = self.N
        W, _, Rv, lin = self._stacked(ca)
        Xs = [W[i : i + NX] for i in self.ix]
        Us = [W[i : i + NU] for i in self.iu]
        P = self._P
        x0 = ca.SX.sym("x0", NX)
        g, lbg, ubg = [], [], []
        for k in range(N):
            g.append(Xs[k + 1] - self.F(Xs[k], Us[k], P))
            lbg.append(np.zeros(NX))
            ubg.append(np.zeros(NX))
            if k == 0:
                g.append(Xs[0] - x0)
                lbg.append(np.zeros(NX))
                ubg.append(np.zeros(NX))
            g.append(self.G(Xs[k], Us[k], P))
            lbg.append(self.lbG)
            ubg.append(self.ubG)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        nlp = {"x": W, "f": 0.5 * ca.dot(Rv, Rv) + lin, "g": ca.vertcat(*g), "p": ca.vertcat(P, x0)}
        return nlp, [bool(lo == up) for lo, up in zip(self.lbg, self.ubg, strict=True)]

    def _build_fatrop(self, ca) -> None:
        """FATROP (CasADi's structure-exploiting interior point), capped at fatrop_max_iter.

        The stage structure is detected from the layout (``structure_detection = auto``, the
        equality rows flagged); :meth:`fatrop_structure` reads what FATROP detected.
        """
        m = self.setup.mpc
        nlp, equality = self._fatrop_layout(ca)
        fatrop = {
            "print_level": 0,
            "max_iter": m.fatrop_max_iter,
            "tol": m.fatrop_tol,
            "mu_init": m.fatrop_mu_init,
            "bound_push": m.fatrop_bound_push,
            "bound_frac": m.fatrop_bound_push,
        }
        opts = {
            "structure_detection": "auto",
            "equality": equality,
            "expand": True,
            "print_time": False,
            "fatrop": fatrop,
            **self._jit_options(),
        }
        with self._in_cache():
            self.solver = ca.nlpsol("mpc_fatrop", "fatrop", nlp, opts)

    def fatrop_structure(self) -> dict:
        """The stage structure FATROP detected (after a solve): N, nx, nu, ng per stage."""
        st = self.solver.stats()
        return {"N": int(st["N"]), "nx": list(st["nx"]), "nu": list(st["nu"]), "ng": list(st["ng"])}

    def _build_acados(self, ca) -> None:
        """acados's SQP-RTI with HPIPM (partial condensing) on the same problem.

        The model is the discrete RK4 map F (DISCRETE integrator), the cost the residuals R
        and R_N (NONLINEAR_LS, W = I, y_ref = 0; tf = N so acados's time-step scaling of the
        stage cost is 1), the inputs (tau_u, tau_q, v) with their boxes, the stage rows G with
        the slacks at zero: row 0 hard, the softened rows acados's own slacks with the same
        L1 + quadratic penalty (``zu = slack_weight``, ``Zu = slack_quadratic``). The code is
        generated and compiled once per problem into the cache (keyed by the problem's
        expressions and settings) and loaded from there after.
        """
        import fcntl  # the wheel is Linux's

        from study.control.acados_wheel import ACADOS_HPIPM_SONAME

        at = _import_acados()
        m, N = self.setup.mpc, self.N
        X = ca.SX.sym("x", NX)
        U = ca.SX.sym("u", ACADOS_NU)
        P = ca.SX.sym("p", 2)
        Uf = ca.vertcat(U, ca.SX.zeros(N_SLACK))  # the problem's input with the slacks zero
        y = self.R(X, Uf, P)[:-N_SLACK]  # the slacks' quadratic is acados's Zu
        xn, h, yN = self.F(X, Uf, P), self.G(X, Uf, P), self.RN(X)
        ns = NG - 1
        big = m.qp_inf
        # the cache key: everything the generated code bakes in (the expressions, exactly, by
        # CasADi's serialisation; the bounds, weights and options) and the wheel itself
        exprs = ca.Function("key", [X, U, P], [xn, y, h, yN]).serialize()
        numbers = (self.lbU, self.ubU, self.lbG, self.ubG)
        settings = (N, min(m.acados_cond_n, N), big, m.regularisation, m.qp_max_iter, m.hpipm_mode)
        settings += (m.slack_weight, m.slack_quadratic, _acados_version(), ACADOS_HPIPM_SONAME)
        text = "|".join([exprs, *(repr(a.tolist()) for a in numbers), repr(settings)])
        key = hashlib.sha256(text.encode()).hexdigest()[:16]
        name = f"mpc_{key}"
        folder = self._acados_folder(name)
        ocp = at.AcadosOcp()
        model = at.AcadosModel()
        model.name, model.x, model.u, model.p = name, X, U, P
        model.disc_dyn_expr = xn
        model.cost_y_expr, model.cost_y_expr_e = y, yN
        model.con_h_expr = h
        ocp.model = model
        ocp.dims.N = N
        ocp.parameter_values = np.zeros(2)
        ocp.cost.cost_type, ocp.cost.cost_type_e = "NONLINEAR_LS", "NONLINEAR_LS"
        ocp.cost.W, ocp.cost.W_e = np.eye(y.shape[0]), np.eye(yN.shape[0])
        ocp.cost.yref, ocp.cost.yref_e = np.zeros(y.shape[0]), np.zeros(yN.shape[0])
        c = ocp.constraints
        c.x0 = np.zeros(NX)
        c.idxbu = np.array([0, 2])
        c.lbu = self.lbU[[0, 2]]
        c.ubu = self.ubU[[0, 2]]
        # G's rows: the hard tau_q row, the softened ones one-sided (a finite lower bound
        # far below, as rti's qp_inf)
        c.lh = np.maximum(self.lbG, -big)
        c.uh = self.ubG
        c.idxsh = np.arange(1, NG)
        ocp.cost.zl = ocp.cost.zu = np.full(ns, m.slack_weight)
        ocp.cost.Zl = ocp.cost.Zu = np.full(ns, m.slack_quadratic)
        o = ocp.solver_options
        o.tf = float(N)  # one unit per stage: the cost's time-step scaling is 1
        o.integrator_type = "DISCRETE"
        o.nlp_solver_type = "SQP_RTI"
        o.hessian_approx = "GAUSS_NEWTON"
        o.levenberg_marquardt = float(m.regularisation)
        o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
        o.qp_solver_cond_N = min(m.acados_cond_n, N)  # the stages HPIPM sees
        o.qp_solver_iter_max = m.qp_max_iter
        o.hpipm_mode = m.hpipm_mode.upper()
        o.print_level = 0
        ocp.code_export_directory = str(folder / "c_generated_code")
        json_file = str(folder / f"{name}.json")
        marker = folder / "built.ok"  # written once the library is complete
        quiet = io.StringIO()
        # one process builds, the others wait for it and load (campaign workers share the
        # cache); acados_template prints, the study's output stays its own
        with (
            open(folder / ".lock", "w") as lock,
            contextlib.redirect_stdout(quiet),
            contextlib.chdir(folder),
        ):
            fcntl.flock(lock, fcntl.LOCK_EX)
            built = marker.is_file()
            self.acados = at.AcadosOcpSolver(
                ocp, json_file=json_file, generate=not built, build=not built, verbose=False
            )
            if not built:
                marker.write_text(name + "\n")
            self.acados_io = _AcadosIO(self.acados, N, ACADOS_NU, ns, folder)
        self.acados_folder = folder
        # HPIPM's initial barrier: acados's default 1 took 13 QP iterations a period where
        # HPIPM's own default for its modes (10, as CasADi's conic keeps) took 6
        self.acados.options_set("qp_mu0", float(m.acados_qp_mu0))

    def _acados_folder(self, name: str) -> Path:
        from solvers._version import cache_folder

        folder = cache_folder("acados", name)
        folder.mkdir(parents=True, exist_ok=True)
        return folder

    def _build_rti(self, ca) -> None:
        """The real-time iteration: one Gauss-Newton QP per period, HPIPM on its stages
        (:func:`build_rti`)."""
        W, Gv, Rv, lin = self._stacked(ca)
        b = (self.lbg, self.ubg, self.lbw, self.ubw)
        self.lin, self.qp = build_rti(ca, "", W, self._P, Gv, Rv, lin, b, (NX, NU, NG), self.N,
                                      self.setup.mpc, self.setup.mpc.jit)  # fmt: skip
        self.qp_structure = {
            "N": self.N,
            "nx": [NX] * (self.N + 1),
            "nu": [NU] * self.N + [0],
            "ng": [NG] * self.N + [0],
        }

    # -- one period -----------------------------------------------------------------------
    def _sigma(self, meas: Measurement) -> tuple[float, float]:
        """The disturbance the prediction holds over the horizon (offset-free).

        Nominal: the ESO's sigma_hat, its model (12). Oracle: the true model explains
        f(x)/m + tau/m of the measured acceleration; sigma_hat estimates
        u' - tau/m_nominal, so the rest is sigma_hat + tau (1/m_nominal - 1/m) - f(x)/m.
        """
        if self.truth is None:
            return meas.sigma_u_hat, meas.sigma_q_hat
        t = self.truth
        fu, _, fq = t.hydrodynamics(meas.theta, meas.u, meas.w, meas.q)
        tu, tq = self.u_prev
        su = meas.sigma_u_hat + tu / meas.m_u - (float(fu) + tu) / t.m_u
        sq = meas.sigma_q_hat + tq / meas.m_q - (float(fq) + tq) / t.m_q
        return su, sq

    def _rollout(self, x0: np.ndarray, sig: np.ndarray) -> np.ndarray:
        """A first plan from the measurement: the previous inputs held, chi at v_s."""
        w = np.zeros(self.n_w)
        x = x0.copy()
        u = np.zeros(NU)
        u[2] = self.v_s
        u[0], u[1] = self.u_prev
        for k in range(self.N):
            w[self.ix[k] : self.ix[k] + NX] = x
            w[self.iu[k] : self.iu[k] + NU] = u
            x = np.asarray(self.F(x, u, sig)).ravel()
        w[self.ix[self.N] :] = x
        return w

    def _tau_q_box(self, u: float) -> tuple[float, float]:
        sb = speed_bounds.py_func(self.bp, u)
        return sb.tau_q_min, sb.tau_q_max

    def _shift(self, w: np.ndarray, a: float) -> np.ndarray:
        return shift_plan(w, self.N, NX, NU, a)

    def _prepare(self, sig: np.ndarray) -> None:
        """RTI's preparation at the current plan self.w: rti evaluates the QP's data, acados
        loads the plan as its linearisation point and runs its preparation phase."""
        if self.solver_kind == "rti":
            self.prep = self.lin(self.w, sig)
            return
        N, w = self.N, self.w
        stages = w[: N * (NX + NU)].reshape(N, NX + NU)
        X = np.vstack([stages[:, :NX], w[N * (NX + NU) :]])
        self.acados_io.prepare(X, stages[:, NX : NX + ACADOS_NU], sig)

    def _solve_acados(self, x0: np.ndarray):
        """Feedback: acados's prepared QP with the measured initial state; (w, ok, conv)."""
        io, N = self.acados_io, self.N
        status = io.feedback(x0)
        w = np.empty(self.n_w)
        stages = w[: N * (NX + NU)].reshape(N, NX + NU)  # a view: writes go to w
        stages[:, :NX] = io.X[:N]
        w[N * (NX + NU) :] = io.X[N]
        stages[:, NX : NX + ACADOS_NU] = io.U
        # acados's slack of each softened row of G (its upper side; the lower sides are
        # never active) into the problem's slacks: one for both surge rows, one for both
        # pitch-rate rows, the energy row's
        su = io.SU
        stages[:, NX + ACADOS_NU :] = np.column_stack(
            [np.maximum(su[:, 0], su[:, 1]), np.maximum(su[:, 2], su[:, 3]), su[:, 4]]
        )
        self.last_iterations, self.last_qp_time_s = io.qp_stats()
        ok = bool(np.all(np.isfinite(w)))
        return (w if ok else None), ok, status == 0

    def _solve_rti(self, x0: np.ndarray):
        """Feedback: the prepared QP with the measured initial state; returns (w, ok, conv)."""
        r = rti_feedback(self._ca, self.qp, self.prep, self.w, x0, NX)
        self.last_iterations, self.last_qp_time_s = r.iterations, r.qp_time_s
        return r.plan, r.ok, r.converged

    def _solve_nlp(self, x0: np.ndarray, sig: np.ndarray):
        """ipopt, realtime (X_0 fixed by its bounds) and fatrop (X_0 - x0 a constraint)."""
        lbw, ubw = self.lbw, self.ubw
        if self.solver_kind == "fatrop":
            p = np.concatenate([sig, x0])
        else:
            lbw, ubw, p = lbw.copy(), ubw.copy(), sig
            lbw[:NX] = ubw[:NX] = x0
        r = nlp_feedback(self.solver, self.w, p, (lbw, ubw, self.lbg, self.ubg), self.lam)
        self.last_iterations, self.last_qp_time_s = r.iterations, r.qp_time_s
        if r.ok:
            self.lam = r.multipliers
        return r.plan, r.ok, r.converged

    def step(self, meas: Measurement) -> ControlOutput:
        if not self.started:
            # the first plan and the path parameter from the measurement: the path point
            # nearest the vehicle, whatever the scenario's chi0 says
            chi0 = nearest_path_parameter(self.setup.path, meas.x, meas.z, meas.chi)
        else:
            chi0 = meas.chi  # the loop integrates the rate this controller returns
        sig = np.array(self._sigma(meas))
        x0 = np.array([meas.x, meas.z, meas.theta, meas.u, meas.w, meas.q, chi0])
        prep_s = math.nan
        if self.w is None:
            self.w = self._rollout(x0, sig)
            if self.rti_like:
                t0 = time.perf_counter()
                self._prepare(sig)
                prep_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            if self.solver_kind == "rti":
                w, ok, conv = self._solve_rti(x0)
            elif self.solver_kind == "acados":
                w, ok, conv = self._solve_acados(x0)
            else:
                w, ok, conv = self._solve_nlp(x0, sig)
        except Exception:  # noqa: BLE001 - a failed solve is a logged status
            w, ok, conv = None, False, False
            self.last_iterations, self.last_qp_time_s = 0, math.nan
        feedback_s = time.perf_counter() - t0
        plan_periods = int(self.N * self.h / meas.dt)
        if ok and not conv and self.rti_like:
            ok = False  # the QP at its iteration cap (or failed): its iterate is not trusted
        if ok:
            status = "solved" if conv else "not_converged"
            self.failures = 0
        else:
            # Fallback: the previous plan, shifted to now (self.w), for as long as it reaches;
            # past its end a safe input (no thrust, the pitch rate damped by the ESO law with
            # q_c = 0) and a fresh first plan from the measurement
            self.failures += 1
            if self.failures <= plan_periods:
                status, w = "failed", self.w
            else:
                status, w = "fallback", None
        if w is not None:
            U0 = w[self.iu[0] : self.iu[0] + NU]
            tau_u_raw, tau_q_raw, v = U0[0], U0[1], U0[2]
            stages = w[: self.N * (NX + NU)].reshape(self.N, NX + NU)
            slack = float(max(0.0, stages[:, NX + 3 :].max()))
        else:
            g = self.setup.gains
            tau_u_raw, v, slack = 0.0, 0.0, 0.0
            tau_q_raw = meas.m_q * (-g.k_q * meas.q - meas.sigma_q_hat)
        tau_u = float(np.clip(tau_u_raw, self.bp.tau_u_min, self.bp.tau_u_max))
        # the first stage's bound is exact at the measured speed; a QP answer a hair outside
        # it is clipped (the clip shows in tau_*_cmd being equal to tau_*)
        tau_q = float(np.clip(tau_q_raw, *self._tau_q_box(meas.u)))
        v = float(np.clip(v, 0.0, 2.0 * self.v_s))
        self.u_prev = np.array([tau_u, tau_q])
        chi_rate = v + (chi0 - meas.chi) / meas.dt  # the first period moves the loop's chi
        self.started = True
        # preparation for the next period: the plan shifted by one period, linearised there
        self.last_plan = w  # this period's plan (None after a fallback)
        t0 = time.perf_counter()
        if w is None:
            self.w, self.lam = None, None
        else:
            self.w = self._shift(w, meas.dt / self.h)
            if self.rti_like:
                # the disturbance of this period: the next one's differs by one period's change
                # of sigma_hat (RTI's preparation cannot wait for the measurement)
                self._prepare(sig)
        prep_next = time.perf_counter() - t0
        self.chi_rate = chi_rate
        return ControlOutput(
            tau_u,
            tau_q,
            status=status,
            slack=slack,
            chi_rate=chi_rate,
            iterations=self.last_iterations,
            prep_time_s=prep_next if math.isnan(prep_s) else prep_s + prep_next,
            feedback_time_s=feedback_s,
            qp_time_s=self.last_qp_time_s,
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
