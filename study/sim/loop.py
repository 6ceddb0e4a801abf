"""One control step as kernels, and the compiled closed loop built from them.

A step (Fig. 2 of the paper)::

    measure:  the sensor link: the plant sampled, quantised, delayed, maybe lost (study.model.link)
    sense:    path point, errors (5), the angles of (7)-(9), the derivative filter, bounds
    control:  guidance (9) -> governor (20)-(22) -> law (17)   (or a baseline, the MPC, ...)
    actuate:  the actuator's clip to (4) when the scenario saturates; the actuator link
    log:      one row, by named column
    advance:  ESO (13), the filter, the path update (7), the plant (1)-(2) by RK4 over the period

The controllers read the measured state in ``X[0:6]`` (what the sensor link delivered); the
plant's own state is in the ``TRUE_*`` slots, which only the plant, the link and the log read.
With a perfect link (the default) the two are equal.

Every function here is a numba kernel on :class:`LoopParams` and the loop state ``X`` (a float
array with named slots). :func:`run_compiled` strings them together for the built-in
controllers with a compiled governor solver; :mod:`study.sim.simulate`'s Python loop calls the very
same kernels one by one, with a Python solver or a user's controller in the control slot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, NamedTuple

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
    path_errors,
    path_update,
)
from study.control.laws import eso_law, pi_law, pi_law_clamped
from study.control.observer import EsoChannel, eso_update
from study.model.kinematics import kinetics
from study.model.link import quantise
from study.model.path import PathParams, PathPoint, path_point
from study.model.vehicle import VehicleParams, hydrodynamics, rk4
from study.sim.clock import monotonic

__all__ = [
    "LOG_COLUMNS",
    "STATE_SLOTS",
    "LinkParams",
    "L",
    "S",
    "CompiledController",
    "Control",
    "LoopParams",
    "Sensed",
    "run_compiled",
    "run_steps",
]

# m/s: a surge speed past this means the loop has diverged (the vehicle cruises at 0.2 m/s).
DIVERGED_SPEED = 50.0

# Controllers the compiled loop runs.
PROPOSED, ESO, PI = 0, 1, 2
STATUS_NONE = int(GovernorStatus.NONE)
_UNSOLVABLE = int(GovernorStatus.UNSOLVABLE)


# The loop state: slots of X.
class S(IntEnum):
    """The loop state ``X``: one float slot each (numba compiles the members as constants)."""

    X = 0
    Z = 1
    THETA = 2
    U = 3
    W = 4
    Q = 5
    CHI = 6
    CHI_S = 7
    XI = 8
    U_HAT = 9
    SIGMA_U_HAT = 10
    Q_HAT = 11
    SIGMA_Q_HAT = 12
    INT_U = 13
    INT_Q = 14
    U_O = 15
    Q_O = 16
    WARM_U = 17
    WARM_Q = 18
    WARM_Y = 19
    WARM_VALID = 20
    XI_READY = 21
    # the plant's state (the measured one, what the controllers read, is in slots 0-5)
    TRUE_X = 22
    TRUE_Z = 23
    TRUE_THETA = 24
    TRUE_U = 25
    TRUE_W = 26
    TRUE_Q = 27
    # the input the actuator applies when a command is lost (the last one it received)
    HELD_TAU_U = 28
    HELD_TAU_Q = 29


STATE_SLOTS = tuple(m.name.lower() for m in S)
# after the named slots: the sensor's last delay + 1 packets (6 values each), a ring buffer
BUFFER = len(S)


def state_width(delay: int) -> int:
    """Length of the loop state ``X`` for a sensor delay of ``delay`` periods."""
    return BUFFER + 6 * (delay + 1)


# The log: one row per control period, columns by name.
class L(IntEnum):
    """The log: one float column each, one row per control period."""

    T = 0
    X = 1
    Z = 2
    THETA = 3
    U = 4
    W = 5
    Q = 6
    CHI = 7
    X_D = 8
    Z_D = 9
    X_E = 10
    Z_E = 11
    THETA_E = 12
    THETA_D = 13
    THETA_C = 14
    U_C = 15
    Q_C = 16
    U_O = 17
    Q_O = 18
    TAU_U = 19
    TAU_Q = 20
    TAU_U_CMD = 21
    TAU_Q_CMD = 22
    TAU_U_MIN = 23
    TAU_U_MAX = 24
    TAU_Q_MIN = 25
    TAU_Q_MAX = 26
    Q_LOWER = 27
    Q_UPPER = 28
    SIGMA_U = 29
    SIGMA_Q = 30
    SIGMA_U_HAT = 31
    SIGMA_Q_HAT = 32
    U_HAT = 33
    Q_HAT = 34
    D_U = 35
    D_W = 36
    D_Q = 37
    STATUS_CODE = 38
    GOVERNOR_GAP = 39
    GOVERNOR_ITERATIONS = 40
    GOVERNOR_Y = 41
    GOVERNOR_ENERGY_ACTIVE = 42
    SLACK = 43
    SENSOR_LOST = 44
    ACTUATOR_LOST = 45
    CONTROL_TIME_S = 46  # last: tests compare logs without it (wall-clock time)


LOG_COLUMNS = tuple(m.name.lower() for m in L)
# The captured governor instance: the fields of problem (22) in the batch order.
CAPTURE_WIDTH = 15


class LinkParams(NamedTuple):
    """The links of :class:`study.model.scenario.Link` the kernels apply."""

    q_x: float  # quantisation steps of the measured signals (0: exact)
    q_z: float
    q_theta: float
    q_u: float
    q_w: float
    q_q: float
    delay: int  # sensor-to-controller delay, periods
    predict: bool  # on a lost measurement: predict it (True) or hold the last one


def link_params(quant: tuple[float, ...], delay: int, predict: bool = False) -> LinkParams:
    """:class:`LinkParams` from the six quantisation steps (x, z, theta, u, w, q), the delay
    and what a lost measurement becomes."""
    return LinkParams(*(float(q) for q in quant), int(delay), bool(predict))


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
    link: LinkParams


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
def measure(P: LoopParams, X: np.ndarray, k: int, lost: bool) -> None:
    """The sensor link: sample and quantise the plant into the buffer, and deliver the packet
    sent ``delay`` periods ago unless it is lost. Then ``X[0:6]`` keeps the last one, or, with
    ``predict``, the controller moves it one period on: the kinematics (1) from the last
    measured state, u and q from the ESO's estimates (13), w held."""
    lk = P.link
    width = lk.delay + 1
    slot = BUFFER + (k % width) * 6
    X[slot] = quantise(X[S.TRUE_X], lk.q_x)
    X[slot + 1] = quantise(X[S.TRUE_Z], lk.q_z)
    X[slot + 2] = quantise(X[S.TRUE_THETA], lk.q_theta)
    X[slot + 3] = quantise(X[S.TRUE_U], lk.q_u)
    X[slot + 4] = quantise(X[S.TRUE_W], lk.q_w)
    X[slot + 5] = quantise(X[S.TRUE_Q], lk.q_q)
    if not lost:
        sent = BUFFER + ((k + 1) % width) * 6  # the slot of period k - delay
        for j in range(6):
            X[j] = X[sent + j]
    elif lk.predict and k > 0:
        # (1) alone: kinetics with unit masses and no forces returns (1) in its first three
        rate = kinetics((X[0], X[1], X[2], X[3], X[4], X[5]), 0.0, 0.0, 0.0, 1.0, 1.0, 1.0,
                        0.0, 0.0, 0.0, 0.0, 0.0)  # fmt: skip
        X[0] += P.dt * rate[0]
        X[1] += P.dt * rate[1]
        X[2] += P.dt * rate[2]
        X[3], X[5] = X[S.U_HAT], X[S.Q_HAT]


@numba.njit(cache=True)
def deliver(X: np.ndarray, tau_u: float, tau_q: float, lost: bool) -> tuple[float, float]:
    """The actuator link: the input the plant gets; a lost command leaves the last one."""
    if lost:
        return X[S.HELD_TAU_U], X[S.HELD_TAU_Q]
    X[S.HELD_TAU_U], X[S.HELD_TAU_Q] = tau_u, tau_q
    return tau_u, tau_q


@numba.njit(cache=True)
def sense(P: LoopParams, X: np.ndarray) -> Sensed:
    """Path point, geometry, derivative filter estimate and bounds at the current state."""
    return sense_at(P, X, path_point(P.path, X[S.CHI]))


@numba.njit(cache=True)
def sense_at(P: LoopParams, X: np.ndarray, pp: PathPoint) -> Sensed:
    """:func:`sense` for a path point given from outside (a user's path). Reads ``X`` only."""
    chi_dot = P.guidance.v_s - X[S.CHI_S]
    geo = geometry(P.guidance, pp, chi_dot, X[S.X], X[S.Z], X[S.THETA], X[S.U], X[S.W])
    value = geo.theta_c if P.guidance.dirty else geo.beta
    # the filter starts at the signal (no kick); advance_controller stores its state
    xi = value if X[S.XI_READY] == 0.0 else X[S.XI]
    rate, xi_next = filter_step(P.guidance, xi, value)
    return Sensed(
        pp=pp,
        geo=geo,
        rate=rate,
        xi_next=xi_next,
        sb=speed_bounds(P.bounds, X[S.U]),
        chi_dot=chi_dot,
    )


@numba.njit(cache=True)
def baseline_commands(P: LoopParams, X: np.ndarray, s: Sensed) -> Commands:
    """(9) without the estimated inner-loop errors: what the baselines (and users) get."""
    return commands(P.guidance, s.pp, s.geo, X[S.THETA], s.rate, 0.0, 0.0)


@numba.njit(cache=True)
def governor_commands(P: LoopParams, X: np.ndarray, s: Sensed) -> Commands:
    """Guidance (9) with the estimated inner-loop errors u_hat_e = u_hat - u_o (7)."""
    return commands(
        P.guidance, s.pp, s.geo, X[S.THETA], s.rate, X[S.U_HAT] - X[S.U_O], X[S.Q_HAT] - X[S.Q_O]
    )


@numba.njit(cache=True)
def governor_pose_with(
    P: LoopParams, X: np.ndarray, s: Sensed, cmd: Commands
) -> tuple[Commands, Box, np.ndarray]:
    """The box (21) and the packed problem (22) for commands ``cmd`` (any guidance law's)."""
    u, q = X[S.U], X[S.Q]
    box = admissible_box(P.governor, P.bounds, s.sb, u, q, X[S.SIGMA_U_HAT], X[S.SIGMA_Q_HAT])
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
    u, q = X[S.U], X[S.Q]
    out: GovernorOut = finish(d, box, u, q, r0, r1, y, iterations, converged)
    if math.isfinite(r0) and math.isfinite(r1) and math.isfinite(y):
        X[S.WARM_U], X[S.WARM_Q], X[S.WARM_Y], X[S.WARM_VALID] = r0, r1, y, 1.0
    else:
        X[S.WARM_VALID] = 0.0  # no state to carry: the network restarts cold
    X[S.U_O], X[S.Q_O] = out.u_o, out.q_o
    gp: GovernorParams = P.governor
    tau_u = eso_law(P.m_u, gp.k_u, u, out.u_o, X[S.SIGMA_U_HAT])  # (17)
    tau_q = eso_law(P.m_q, gp.k_q, q, out.q_o, X[S.SIGMA_Q_HAT])
    return Control(
        tau_u=tau_u,
        tau_q=tau_q,
        u_c=cmd.u_c,
        q_c=cmd.q_c,
        u_o=out.u_o,
        q_o=out.q_o,
        theta_e=cmd.theta_e,
        status=out.status,
        gap=out.gap,
        iterations=out.iterations,
        y=out.y,
        energy_active=out.energy_active,
        slack=0.0,
    )


@numba.njit(cache=True)
def control_proposed(P: LoopParams, X: np.ndarray, s: Sensed, capture: np.ndarray) -> Control:
    """The proposed controller with the compiled solver: pose, solve, apply."""
    return control_proposed_with(P, X, s, governor_commands(P, X, s), capture)


@numba.njit(cache=True)
def control_proposed_with(
    P: LoopParams, X: np.ndarray, s: Sensed, cmd: Commands, capture: np.ndarray
) -> Control:
    """:func:`control_proposed` on commands ``cmd`` (a registered guidance law's)."""
    cmd, box, d = governor_pose_with(P, X, s, cmd)
    if capture.shape[0] == CAPTURE_WIDTH:
        capture_fields(P, X, cmd, box, capture)
    r0, r1, y, it, conv = math.nan, math.nan, math.nan, 0, True
    if governor_needs_solver(box, d):
        r0, r1, y, it, conv = solve_compiled(P.governor, d, X[S.WARM_U : S.WARM_VALID + 1])
    return governor_apply(P, X, cmd, box, d, r0, r1, y, it, conv)


@numba.njit(cache=True)
def capture_fields(P: LoopParams, X: np.ndarray, cmd: Commands, box: Box, out: np.ndarray) -> None:
    """The problem (22) posed this period, in the field order of the batch contract."""
    gp = P.governor
    out[0], out[1], out[2], out[3] = gp.lam1_u, gp.lam2_u, gp.lam1_q, gp.lam2_q
    out[4], out[5], out[6], out[7] = cmd.u_c, X[S.U], cmd.q_c, X[S.Q]
    out[8], out[9], out[10], out[11] = box.lo_u, box.hi_u, box.lo_q, box.hi_q
    out[12], out[13], out[14] = gp.m_u, gp.m_q, gp.e_max


@numba.njit(cache=True)
def _baseline_control(cmd, tau_u: float, tau_q: float) -> Control:
    """A baseline's period: no governor, so u_o = u_c and q_o = q_c are logged."""
    return Control(
        tau_u=tau_u,
        tau_q=tau_q,
        u_c=cmd.u_c,
        q_c=cmd.q_c,
        u_o=cmd.u_c,
        q_o=cmd.q_c,
        theta_e=cmd.theta_e,
        status=STATUS_NONE,
        gap=math.nan,
        iterations=0,
        y=math.nan,
        energy_active=False,
        slack=0.0,
    )


@numba.njit(cache=True)
def control_eso(P: LoopParams, X: np.ndarray, s: Sensed, capture: np.ndarray) -> Control:
    """The ESO-based baseline: law (17) with u_o = u_c, q_o = q_c."""
    return eso_from_commands(P, X, s, baseline_commands(P, X, s))


@numba.njit(cache=True)
def eso_from_commands(P: LoopParams, X: np.ndarray, s: Sensed, cmd: Commands) -> Control:
    """Law (17) on commands ``cmd`` (the LOS of (9), or a registered guidance law's)."""
    gp = P.governor
    tau_u = eso_law(P.m_u, gp.k_u, X[S.U], cmd.u_c, X[S.SIGMA_U_HAT])
    tau_q = eso_law(P.m_q, gp.k_q, X[S.Q], cmd.q_c, X[S.SIGMA_Q_HAT])
    return _baseline_control(cmd, tau_u, tau_q)


@numba.njit(cache=True)
def control_pi(P: LoopParams, X: np.ndarray, s: Sensed, capture: np.ndarray) -> Control:
    """The PI baseline of Sec. IV on the commands (9)."""
    return pi_from_commands(P, X, s, baseline_commands(P, X, s))


@numba.njit(cache=True)
def pi_from_commands(P: LoopParams, X: np.ndarray, s: Sensed, cmd: Commands) -> Control:
    """The PI law on commands ``cmd``; its integrators live in ``X``. On saturating
    actuators (``bounds.saturate``) with conditional integration at (4) (anti-windup)."""
    b = P.bounds
    if b.saturate:
        tau_u, X[S.INT_U] = pi_law_clamped(
            P.kp_u, P.ki_u, P.dt, X[S.INT_U], X[S.U], cmd.u_c, b.tau_u_min, b.tau_u_max
        )
        tau_q, X[S.INT_Q] = pi_law_clamped(
            P.kp_q, P.ki_q, P.dt, X[S.INT_Q], X[S.Q], cmd.q_c, s.sb.tau_q_min, s.sb.tau_q_max
        )
    else:
        tau_u, X[S.INT_U] = pi_law(P.kp_u, P.ki_u, P.dt, X[S.INT_U], X[S.U], cmd.u_c)
        tau_q, X[S.INT_Q] = pi_law(P.kp_q, P.ki_q, P.dt, X[S.INT_Q], X[S.Q], cmd.q_c)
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
    sent_u: float,
    sent_q: float,
    d: np.ndarray,
    control_time: float,
    f_u: float,
    f_q: float,
    m_u: float,
    m_q: float,
) -> None:
    """One log row: ``tau`` the inputs the plant got, ``sent`` those the ESO was fed (they
    differ on a lost command). ``sigma_u``, ``sigma_q`` are (12) with the nominal masses: what
    the ESO estimates (``u' - sent_u / m_u_nominal``, from the plant's forces ``f`` and true
    masses ``m``), so the ESO's error is measured against its own target even when the nominal
    masses are wrong or a command was lost."""
    b = P.bounds
    row[L.T] = k * P.dt
    for j in range(6):
        row[L.X + j] = X[S.TRUE_X + j]  # the plant's state, not the measured one
    row[L.CHI] = X[S.CHI]
    row[L.X_D], row[L.Z_D], row[L.THETA_D] = s.pp.x_d, s.pp.z_d, s.pp.theta_d
    x_e, z_e = path_errors(X[S.TRUE_X], X[S.TRUE_Z], s.pp.x_d, s.pp.z_d, s.pp.theta_d)  # (5)
    row[L.X_E], row[L.Z_E], row[L.THETA_E], row[L.THETA_C] = x_e, z_e, c.theta_e, s.geo.theta_c
    sb = speed_bounds(b, X[S.TRUE_U])  # (4), (20) at the true speed: what the plant must keep
    row[L.U_C], row[L.Q_C], row[L.U_O], row[L.Q_O] = c.u_c, c.q_c, c.u_o, c.q_o
    row[L.TAU_U], row[L.TAU_Q], row[L.TAU_U_CMD], row[L.TAU_Q_CMD] = tau_u, tau_q, c.tau_u, c.tau_q
    row[L.TAU_U_MIN], row[L.TAU_U_MAX] = b.tau_u_min, b.tau_u_max
    row[L.TAU_Q_MIN], row[L.TAU_Q_MAX] = sb.tau_q_min, sb.tau_q_max
    row[L.Q_LOWER], row[L.Q_UPPER] = sb.q_lower, sb.q_upper
    row[L.SIGMA_U] = (f_u + d[0] + tau_u) / m_u - sent_u / P.m_u
    row[L.SIGMA_Q] = (f_q + d[2] + tau_q) / m_q - sent_q / P.m_q
    row[L.SIGMA_U_HAT], row[L.SIGMA_Q_HAT], row[L.U_HAT], row[L.Q_HAT] = (
        X[S.SIGMA_U_HAT],
        X[S.SIGMA_Q_HAT],
        X[S.U_HAT],
        X[S.Q_HAT],
    )
    row[L.D_U], row[L.D_W], row[L.D_Q] = d[0], d[1], d[2]
    row[L.STATUS_CODE], row[L.GOVERNOR_GAP], row[L.GOVERNOR_ITERATIONS] = (
        c.status,
        c.gap,
        c.iterations,
    )
    row[L.GOVERNOR_Y], row[L.GOVERNOR_ENERGY_ACTIVE], row[L.SLACK] = (
        c.y,
        1.0 if c.energy_active else 0.0,
        c.slack,
    )
    row[L.CONTROL_TIME_S] = control_time
    row[L.SENSOR_LOST], row[L.ACTUATOR_LOST] = d[3], d[4]


@numba.njit(cache=True)
def advance_controller(
    P: LoopParams, X: np.ndarray, s: Sensed, tau_u: float, tau_q: float, chi_rate: float
) -> None:
    """ESO (13), filter and path update (7) over one period.

    ``chi_rate`` NaN means the guidance's own path update; a controller that owns the path
    parameter (the MPC) passes its rate instead.
    """
    X[S.U_HAT], X[S.SIGMA_U_HAT] = eso_update(P.eso_u, X[S.U_HAT], X[S.SIGMA_U_HAT], X[S.U], tau_u)
    X[S.Q_HAT], X[S.SIGMA_Q_HAT] = eso_update(P.eso_q, X[S.Q_HAT], X[S.SIGMA_Q_HAT], X[S.Q], tau_q)
    X[S.XI] = s.xi_next
    X[S.XI_READY] = 1.0
    if math.isnan(chi_rate):
        X[S.CHI], X[S.CHI_S] = path_update(P.guidance, X[S.CHI], X[S.CHI_S], s.geo.x_e)
    else:
        X[S.CHI] += P.dt * chi_rate


@numba.njit(cache=True)
def set_plant_state(X: np.ndarray, st: tuple) -> bool:
    """Store the plant state; False when it is not finite or the surge speed has diverged."""
    ok = True
    for j in range(6):
        X[S.TRUE_X + j] = st[j]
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
    applied_u: float,
    applied_q: float,
    d: np.ndarray,
    chi_rate: float,
) -> bool:
    """:func:`advance_controller` on the sent input ``tau``, then the plant by RK4 over the
    period on the ``applied`` one (they differ when a command is lost); False if diverged."""
    advance_controller(P, X, s, tau_u, tau_q, chi_rate)
    st = (X[S.TRUE_X], X[S.TRUE_Z], X[S.TRUE_THETA], X[S.TRUE_U], X[S.TRUE_W], X[S.TRUE_Q])
    h = P.dt / P.substeps
    for _ in range(P.substeps):
        st = rk4(P.vehicle, st, h, applied_u, applied_q, d[0], d[1], d[2])
    return set_plant_state(X, st)


@numba.njit(cache=True)
def finish_step(
    P: LoopParams,
    X: np.ndarray,
    s: Sensed,
    c: Control,
    k: int,
    dist: np.ndarray,
    log: np.ndarray,
    ctime: float,
) -> bool:
    """After the control slot: actuate, log row ``k``, advance; False when the run diverged.

    ``dist[k]`` is (d_u, d_w, d_q, measurement lost, command lost)."""
    tau_u, tau_q = actuate(P, s, c.tau_u, c.tau_q)
    a_u, a_q = deliver(X, tau_u, tau_q, dist[k, 4] != 0.0)
    v = P.vehicle
    f_u, _, f_q = hydrodynamics(v, X[S.TRUE_THETA], X[S.TRUE_U], X[S.TRUE_W], X[S.TRUE_Q])
    write_log(P, log[k], k, X, s, c, a_u, a_q, tau_u, tau_q, dist[k], ctime, f_u, f_q, v.m_u, v.m_q)
    return advance(P, X, s, tau_u, tau_q, a_u, a_q, dist[k], math.nan)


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
    """Steps ``k0 .. k1-1`` of a built-in controller's loop, every kernel compiled and cached.

    ``capture`` is ``(n, 15)`` to record every governor instance, or ``(0, 15)``. Returns the
    next step and whether the run diverged (the rest of the log stays NaN).
    """
    empty = np.empty(0)
    for k in range(k0, k1):
        measure(P, X, k, dist[k, 3] != 0.0)
        s = sense(P, X)
        row = capture[k] if capture.shape[0] > 0 else empty
        t0 = monotonic()
        # the built-ins called by name: a kernel passed as an argument would not be cached
        if controller == PROPOSED:
            c = control_proposed(P, X, s, row)
        elif controller == ESO:
            c = control_eso(P, X, s, row)
        else:
            c = control_pi(P, X, s, row)
        ctime = monotonic() - t0
        if not finish_step(P, X, s, c, k, dist, log, ctime):
            return k + 1, True
    return k1, False


@numba.njit
def run_steps(
    P: LoopParams,
    control,
    X: np.ndarray,
    dist: np.ndarray,
    log: np.ndarray,
    capture: np.ndarray,
    k0: int,
    k1: int,
) -> tuple[int, bool]:
    """:func:`run_compiled` for a registered kernel ``control(P, X, s, capture_row)``.

    numba compiles it for each kernel on first use in a process (a function argument cannot be
    cached on disk); the steps are the same kernels.
    """
    empty = np.empty(0)
    for k in range(k0, k1):
        measure(P, X, k, dist[k, 3] != 0.0)
        s = sense(P, X)
        row = capture[k] if capture.shape[0] > 0 else empty
        t0 = monotonic()
        c = control(P, X, s, row)
        ctime = monotonic() - t0
        if not finish_step(P, X, s, c, k, dist, log, ctime):
            return k + 1, True
    return k1, False


@dataclass(frozen=True)
class CompiledController:
    """A controller whose period is a numba kernel: it runs in the compiled loop.

    ``kernel(P, X, s, capture) -> Control`` reads the loop state ``X`` (:class:`S`) and the
    sensed record, and may write its own slots (the PI integrators, the governor's warm start).
    ``uses_governor`` marks the proposed controller's family (the governor's solver applies and
    its status is the log's ``governor_status``); ``status_names`` labels a kernel's own status
    codes (the log's ``controller_status``). ``code`` is a built-in's slot in
    :func:`run_compiled`; a registered kernel keeps -1 and runs through :func:`run_steps`.
    """

    name: str
    kernel: Any
    uses_governor: bool = False
    status_names: Mapping[int, str] | None = None
    code: int = -1

    @property
    def status_column(self) -> str | None:
        if self.uses_governor:
            return "governor_status"
        return "controller_status" if self.status_names else None


def proposed_controller() -> CompiledController:
    """The proposed controller: governor (20)-(22) and law (17) (registry name ``proposed``)."""
    return CompiledController("proposed", control_proposed, uses_governor=True, code=PROPOSED)


def eso_controller() -> CompiledController:
    """The ESO-based baseline: law (17) on the commands (registry name ``eso``)."""
    return CompiledController("eso", control_eso, code=ESO)


def pi_controller() -> CompiledController:
    """The PI baseline of Sec. IV (registry name ``pi``)."""
    return CompiledController("pi", control_pi, code=PI)
