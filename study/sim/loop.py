"""One control step as kernels, and the compiled closed loop built from them.

A step (Fig. 2 of the paper)::

    sense:    path point, errors (5), the angles of (7)-(9), the derivative filter, bounds
    control:  guidance (9) -> governor (20)-(22) -> law (17)   (or a baseline, the MPC, ...)
    actuate:  the actuator's clip to (4) when the scenario saturates
    log:      one row, by named column
    advance:  ESO (13), the filter, the path update (7), the plant (1)-(2) by RK4 over the period

Every function here is a numba kernel on :class:`LoopParams` and the loop state ``X`` (a float
array with named slots). :func:`run_compiled` strings them together for the built-in
controllers with a compiled governor solver; :mod:`study.sim.simulate`'s Python loop calls the very
same kernels one by one, with a Python solver or a user's controller in the control slot.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from solvers import packed as pk
from study.control.governor import (
    BoundsParams,
    Box,
    GovernorOut,
    GovernorParams,
    GovernorStatus,
    SpeedBounds,
    admissible_box,
    finish,
    pose,
    solve_compiled,
    speed_bounds,
)
from study.control.guidance import (
    Commands,
    Geometry,
    GuidanceParams,
    commands,
    filter_step,
    geometry,
    path_update,
)
from study.control.laws import eso_law, pi_law
from study.control.observer import EsoChannel, eso_update
from study.model.path import PathParams, PathPoint, path_point
from study.model.vehicle import VehicleParams, hydrodynamics, rk4
from study.sim.clock import monotonic

__all__ = ["LOG_COLUMNS", "STATE_SLOTS", "Control", "LoopParams", "Sensed", "run_compiled"]

# m/s: a surge speed past this means the loop has diverged (the vehicle cruises at 0.2 m/s).
DIVERGED_SPEED = 50.0

# Controllers the compiled loop runs.
PROPOSED, ESO, PI = 0, 1, 2
STATUS_NONE = int(GovernorStatus.NONE)
_UNSOLVABLE = int(GovernorStatus.UNSOLVABLE)

# The loop state: slots of X.
STATE_SLOTS = (
    "x",
    "z",
    "theta",
    "u",
    "w",
    "q",
    "chi",
    "chi_s",
    "xi",
    "u_hat",
    "sigma_u_hat",
    "q_hat",
    "sigma_q_hat",
    "int_u",
    "int_q",
    "u_o",
    "q_o",
    "warm_u",
    "warm_q",
    "warm_y",
    "warm_valid",
    "xi_ready",
)
(
    S_X,
    S_Z,
    S_TH,
    S_U,
    S_W,
    S_Q,
    S_CHI,
    S_CHI_S,
    S_XI,
    S_UHAT,
    S_SIGU,
    S_QHAT,
    S_SIGQ,
    S_IU,
    S_IQ,
    S_UO,
    S_QO,
    S_WARM,
    _S_WARM_Q,
    _S_WARM_Y,
    _S_WARM_V,
    S_XI_READY,
) = range(len(STATE_SLOTS))

# The log: one row per control period, columns by name.
LOG_COLUMNS = (
    "t",
    "x",
    "z",
    "theta",
    "u",
    "w",
    "q",
    "chi",
    "x_d",
    "z_d",
    "x_e",
    "z_e",
    "theta_e",
    "theta_d",
    "theta_c",
    "u_c",
    "q_c",
    "u_o",
    "q_o",
    "tau_u",
    "tau_q",
    "tau_u_cmd",
    "tau_q_cmd",
    "tau_u_min",
    "tau_u_max",
    "tau_q_min",
    "tau_q_max",
    "q_lower",
    "q_upper",
    "sigma_u",
    "sigma_q",
    "sigma_u_hat",
    "sigma_q_hat",
    "u_hat",
    "q_hat",
    "d_u",
    "d_w",
    "d_q",
    "status_code",
    "governor_gap",
    "governor_iterations",
    "governor_y",
    "governor_energy_active",
    "slack",
    "control_time_s",
)
(
    L_T,
    L_X,
    L_Z,
    L_TH,
    L_U,
    L_W,
    L_Q,
    L_CHI,
    L_XD,
    L_ZD,
    L_XE,
    L_ZE,
    L_THE,
    L_THD,
    L_THC,
    L_UC,
    L_QC,
    L_UO,
    L_QO,
    L_TU,
    L_TQ,
    L_TUC,
    L_TQC,
    L_TUMIN,
    L_TUMAX,
    L_TQMIN,
    L_TQMAX,
    L_QLO,
    L_QHI,
    L_SIGU,
    L_SIGQ,
    L_SIGUH,
    L_SIGQH,
    L_UHAT,
    L_QHAT,
    L_DU,
    L_DW,
    L_DQ,
    L_STATUS,
    L_GAP,
    L_ITS,
    L_Y,
    L_EACT,
    L_SLACK,
    L_CTIME,
) = range(len(LOG_COLUMNS))
# The captured governor instance: the fields of problem (22) in the batch order.
CAPTURE_WIDTH = 15


class LoopParams(NamedTuple):
    """Everything a run's kernels read: plant, path, gains, bounds, governor, periods."""

    vehicle: VehicleParams  # the hidden plant: read by advance() and the log's true sigma only
    path: PathParams
    guidance: GuidanceParams
    eso_u: EsoChannel
    eso_q: EsoChannel
    bounds: BoundsParams
    governor: GovernorParams
    kp_u: float
    ki_u: float
    kp_q: float
    ki_q: float
    m_u: float  # nominal masses
    m_q: float
    dt: float
    substeps: int
    n_steps: int


class Sensed(NamedTuple):
    """What the sensing step gives every controller."""

    pp: PathPoint
    geo: Geometry
    rate: float  # the derivative filter's estimate (beta' or theta_c')
    xi_next: float
    sb: SpeedBounds
    chi_dot: float


class Control(NamedTuple):
    """One controller's output for a period, with what the log records of it."""

    tau_u: float  # commanded inputs (before the actuator's clip)
    tau_q: float
    u_c: float
    q_c: float
    u_o: float
    q_o: float
    theta_e: float
    status: int  # GovernorStatus, an MPC status, or NONE
    gap: float
    iterations: int
    y: float
    energy_active: bool
    slack: float


@numba.njit(cache=True)
def sense(P: LoopParams, X: np.ndarray) -> Sensed:
    """Path point, geometry, derivative filter estimate and bounds at the current state."""
    return sense_at(P, X, path_point(P.path, X[S_CHI]))


@numba.njit(cache=True)
def sense_at(P: LoopParams, X: np.ndarray, pp: PathPoint) -> Sensed:
    """:func:`sense` for a path point given from outside (a user's path)."""
    chi_dot = P.guidance.v_s - X[S_CHI_S]
    geo = geometry(P.guidance, pp, chi_dot, X[S_X], X[S_Z], X[S_TH], X[S_U], X[S_W])
    value = geo.theta_c if P.guidance.dirty else geo.beta
    if X[S_XI_READY] == 0.0:  # start the filter at the signal: no kick
        X[S_XI] = value
        X[S_XI_READY] = 1.0
    rate, xi_next = filter_step(P.guidance, X[S_XI], value)
    return Sensed(pp, geo, rate, xi_next, speed_bounds(P.bounds, X[S_U]), chi_dot)


@numba.njit(cache=True)
def baseline_commands(P: LoopParams, X: np.ndarray, s: Sensed) -> Commands:
    """(9) without the estimated inner-loop errors: what the baselines (and users) get."""
    return commands(P.guidance, s.pp, s.geo, X[S_TH], s.rate, 0.0, 0.0)


@numba.njit(cache=True)
def governor_pose(P: LoopParams, X: np.ndarray, s: Sensed) -> tuple[Commands, Box, np.ndarray]:
    """Guidance (9) with u_hat_e = u_hat - u_o, the box (21) and the packed problem (22)."""
    cmd = commands(
        P.guidance, s.pp, s.geo, X[S_TH], s.rate, X[S_UHAT] - X[S_UO], X[S_QHAT] - X[S_QO]
    )
    u, q = X[S_U], X[S_Q]
    box = admissible_box(P.governor, P.bounds, s.sb, u, q, X[S_SIGU], X[S_SIGQ])
    return cmd, box, pose(P.governor, box, u, q, cmd.u_c, cmd.q_c)


@numba.njit(cache=True)
def governor_needs_solver(box: Box, d: np.ndarray) -> bool:
    """False when the policy decides the period without a solve (policies 2 and 3)."""
    return box.status != _UNSOLVABLE and not pk.infeasible(d)


@numba.njit(cache=True)
def governor_apply(
    P: LoopParams,
    X: np.ndarray,
    cmd: Commands,
    box: Box,
    d: np.ndarray,
    r0: float,
    r1: float,
    y: float,
    iterations: int,
    converged: bool,
) -> Control:
    """The checked answer, the network's state for the next period, and law (17)."""
    u, q = X[S_U], X[S_Q]
    out: GovernorOut = finish(d, box, u, q, r0, r1, y, iterations, converged)
    if math.isfinite(r0) and math.isfinite(r1) and math.isfinite(y):
        X[S_WARM], X[S_WARM + 1], X[S_WARM + 2], X[S_WARM + 3] = r0, r1, y, 1.0
    else:
        X[S_WARM + 3] = 0.0  # no state to carry: the network restarts cold
    X[S_UO], X[S_QO] = out.u_o, out.q_o
    gp: GovernorParams = P.governor
    tau_u = eso_law(P.m_u, gp.k_u, u, out.u_o, X[S_SIGU])  # (17)
    tau_q = eso_law(P.m_q, gp.k_q, q, out.q_o, X[S_SIGQ])
    return Control(
        tau_u,
        tau_q,
        cmd.u_c,
        cmd.q_c,
        out.u_o,
        out.q_o,
        cmd.theta_e,
        out.status,
        out.gap,
        out.iterations,
        out.y,
        out.energy_active,
        0.0,
    )


@numba.njit(cache=True)
def control_proposed(P: LoopParams, X: np.ndarray, s: Sensed, capture: np.ndarray) -> Control:
    """The proposed controller with the compiled solver: pose, solve, apply."""
    cmd, box, d = governor_pose(P, X, s)
    if capture.shape[0] == CAPTURE_WIDTH:
        capture_fields(P, X, cmd, box, capture)
    r0, r1, y, it, conv = math.nan, math.nan, math.nan, 0, True
    if governor_needs_solver(box, d):
        r0, r1, y, it, conv = solve_compiled(P.governor, d, X[S_WARM : S_WARM + 4])
    return governor_apply(P, X, cmd, box, d, r0, r1, y, it, conv)


@numba.njit(cache=True)
def capture_fields(P: LoopParams, X: np.ndarray, cmd: Commands, box: Box, out: np.ndarray) -> None:
    """The problem (22) posed this period, in the field order of the batch contract."""
    gp = P.governor
    out[0], out[1], out[2], out[3] = gp.lam1_u, gp.lam2_u, gp.lam1_q, gp.lam2_q
    out[4], out[5], out[6], out[7] = cmd.u_c, X[S_U], cmd.q_c, X[S_Q]
    out[8], out[9], out[10], out[11] = box.lo_u, box.hi_u, box.lo_q, box.hi_q
    out[12], out[13], out[14] = gp.m_u, gp.m_q, gp.e_max


@numba.njit(cache=True)
def _baseline_control(cmd, tau_u: float, tau_q: float) -> Control:
    """A baseline's period: no governor, so u_o = u_c and q_o = q_c are logged."""
    return Control(
        tau_u,
        tau_q,
        cmd.u_c,
        cmd.q_c,
        cmd.u_c,
        cmd.q_c,
        cmd.theta_e,
        STATUS_NONE,
        math.nan,
        0,
        math.nan,
        False,
        0.0,
    )


@numba.njit(cache=True)
def control_eso(P: LoopParams, X: np.ndarray, s: Sensed) -> Control:
    """The ESO-based baseline: law (17) with u_o = u_c, q_o = q_c."""
    cmd = baseline_commands(P, X, s)
    gp = P.governor
    tau_u = eso_law(P.m_u, gp.k_u, X[S_U], cmd.u_c, X[S_SIGU])
    tau_q = eso_law(P.m_q, gp.k_q, X[S_Q], cmd.q_c, X[S_SIGQ])
    return _baseline_control(cmd, tau_u, tau_q)


@numba.njit(cache=True)
def control_pi(P: LoopParams, X: np.ndarray, s: Sensed) -> Control:
    """The PI baseline of Sec. IV on the commands (9)."""
    cmd = baseline_commands(P, X, s)
    tau_u, X[S_IU] = pi_law(P.kp_u, P.ki_u, P.dt, X[S_IU], X[S_U], cmd.u_c)
    tau_q, X[S_IQ] = pi_law(P.kp_q, P.ki_q, P.dt, X[S_IQ], X[S_Q], cmd.q_c)
    return _baseline_control(cmd, tau_u, tau_q)


@numba.njit(cache=True)
def actuate(P: LoopParams, s: Sensed, tau_u: float, tau_q: float) -> tuple[float, float]:
    """The inputs the plant receives: clipped to (4) when the actuators saturate."""
    b = P.bounds
    if b.saturate:
        return (
            min(max(tau_u, b.tau_u_min), b.tau_u_max),
            min(max(tau_q, s.sb.tau_q_min), s.sb.tau_q_max),
        )
    return tau_u, tau_q


@numba.njit(cache=True)
def write_log(
    P: LoopParams,
    row: np.ndarray,
    k: int,
    X: np.ndarray,
    s: Sensed,
    c: Control,
    tau_u: float,
    tau_q: float,
    d: np.ndarray,
    control_time: float,
    f_u: float,
    f_q: float,
    m_u: float,
    m_q: float,
) -> None:
    """One log row. ``sigma_u``, ``sigma_q`` are (12) with the nominal masses: what the ESO
    estimates (``u' - tau_u / m_u_nominal``, from the plant's forces ``f`` and true masses
    ``m``), so the ESO's error is measured against its own target even when the nominal
    masses are wrong."""
    b = P.bounds
    row[L_T] = k * P.dt
    for j in range(6):
        row[L_X + j] = X[j]
    row[L_CHI] = X[S_CHI]
    row[L_XD], row[L_ZD], row[L_THD] = s.pp.x_d, s.pp.z_d, s.pp.theta_d
    row[L_XE], row[L_ZE], row[L_THE], row[L_THC] = s.geo.x_e, s.geo.z_e, c.theta_e, s.geo.theta_c
    row[L_UC], row[L_QC], row[L_UO], row[L_QO] = c.u_c, c.q_c, c.u_o, c.q_o
    row[L_TU], row[L_TQ], row[L_TUC], row[L_TQC] = tau_u, tau_q, c.tau_u, c.tau_q
    row[L_TUMIN], row[L_TUMAX] = b.tau_u_min, b.tau_u_max
    row[L_TQMIN], row[L_TQMAX] = s.sb.tau_q_min, s.sb.tau_q_max
    row[L_QLO], row[L_QHI] = s.sb.q_lower, s.sb.q_upper
    row[L_SIGU] = (f_u + d[0] + tau_u) / m_u - tau_u / P.m_u
    row[L_SIGQ] = (f_q + d[2] + tau_q) / m_q - tau_q / P.m_q
    row[L_SIGUH], row[L_SIGQH], row[L_UHAT], row[L_QHAT] = (
        X[S_SIGU],
        X[S_SIGQ],
        X[S_UHAT],
        X[S_QHAT],
    )
    row[L_DU], row[L_DW], row[L_DQ] = d[0], d[1], d[2]
    row[L_STATUS], row[L_GAP], row[L_ITS] = c.status, c.gap, c.iterations
    row[L_Y], row[L_EACT], row[L_SLACK] = c.y, 1.0 if c.energy_active else 0.0, c.slack
    row[L_CTIME] = control_time


@numba.njit(cache=True)
def advance_controller(
    P: LoopParams, X: np.ndarray, s: Sensed, tau_u: float, tau_q: float, chi_rate: float
) -> None:
    """ESO (13), filter and path update (7) over one period.

    ``chi_rate`` NaN means the guidance's own path update; a controller that owns the path
    parameter (the MPC) passes its rate instead.
    """
    X[S_UHAT], X[S_SIGU] = eso_update(P.eso_u, X[S_UHAT], X[S_SIGU], X[S_U], tau_u)
    X[S_QHAT], X[S_SIGQ] = eso_update(P.eso_q, X[S_QHAT], X[S_SIGQ], X[S_Q], tau_q)
    X[S_XI] = s.xi_next
    if math.isnan(chi_rate):
        X[S_CHI], X[S_CHI_S] = path_update(P.guidance, X[S_CHI], X[S_CHI_S], s.geo.x_e)
    else:
        X[S_CHI] += P.dt * chi_rate


@numba.njit(cache=True)
def set_plant_state(X: np.ndarray, st: tuple) -> bool:
    """Store the plant state; False when it is not finite or the surge speed has diverged."""
    ok = True
    for j in range(6):
        X[j] = st[j]
        if not math.isfinite(st[j]):
            ok = False
    return ok and abs(st[3]) <= DIVERGED_SPEED


@numba.njit(cache=True)
def advance(
    P: LoopParams,
    X: np.ndarray,
    s: Sensed,
    tau_u: float,
    tau_q: float,
    d: np.ndarray,
    chi_rate: float,
) -> bool:
    """:func:`advance_controller`, then the plant by RK4 over the period; False if diverged."""
    advance_controller(P, X, s, tau_u, tau_q, chi_rate)
    st = (X[0], X[1], X[2], X[3], X[4], X[5])
    h = P.dt / P.substeps
    for _ in range(P.substeps):
        st = rk4(P.vehicle, st, h, tau_u, tau_q, d[0], d[1], d[2])
    return set_plant_state(X, st)


@numba.njit(cache=True)
def run_compiled(
    P: LoopParams,
    controller: int,
    X: np.ndarray,
    dist: np.ndarray,
    log: np.ndarray,
    capture: np.ndarray,
    k0: int,
    k1: int,
) -> tuple[int, bool]:
    """Steps ``k0 .. k1-1`` of a built-in controller's loop, every kernel compiled.

    ``capture`` is ``(n, 15)`` to record every governor instance, or ``(0, 15)``. Returns the
    next step and whether the run diverged (the rest of the log stays NaN).
    """
    empty = np.empty(0)
    for k in range(k0, k1):
        s = sense(P, X)
        t0 = monotonic()
        if controller == PROPOSED:
            c = control_proposed(P, X, s, capture[k] if capture.shape[0] > 0 else empty)
        elif controller == ESO:
            c = control_eso(P, X, s)
        else:
            c = control_pi(P, X, s)
        ctime = monotonic() - t0
        tau_u, tau_q = actuate(P, s, c.tau_u, c.tau_q)
        v = P.vehicle
        f_u, _, f_q = hydrodynamics(v, X[S_TH], X[S_U], X[S_W], X[S_Q])
        write_log(P, log[k], k, X, s, c, tau_u, tau_q, dist[k], ctime, f_u, f_q, v.m_u, v.m_q)
        if not advance(P, X, s, tau_u, tau_q, dist[k], math.nan):
            return k + 1, True
    return k1, False
