"""The closed loop: zero-order hold at the control period, the plant by RK4, a preallocated log.

One control step (Fig. 2): measurement -> guidance (5)-(9) -> governor (20)-(22) -> law (17) or
a baseline -> ESO (13) update -> plant (1)-(2) over one period with tau and the disturbance held.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from study import vehicle
from study.disturbance import disturbance_sequence
from study.governor import Governor, speed_bounds
from study.guidance import Guidance
from study.laws import PI, eso_law
from study.observer import ESO
from study.path import Path
from study.scenario import Scenario

__all__ = ["CONTROLLERS", "LOG_COLUMNS", "simulate"]

CONTROLLERS = ("proposed", "eso", "pi")

# m/s: a surge speed past this means the loop has diverged (the vehicle cruises at 0.2 m/s).
_DIVERGED_SPEED = 50.0

LOG_COLUMNS = (
    "t", "x", "z", "theta", "u", "w", "q", "chi", "x_d", "z_d", "x_e", "z_e", "theta_e",
    "theta_d", "u_c", "q_c", "u_o", "q_o", "tau_u", "tau_q", "tau_u_min", "tau_u_max",
    "tau_q_min", "tau_q_max", "q_lower", "q_upper", "sigma_u", "sigma_q", "sigma_u_hat",
    "sigma_q_hat", "u_hat", "q_hat", "governor_gap", "governor_iterations", "governor_time_s",
)  # fmt: skip


def _rk4(v, s, dt, tau_u, tau_q, d):
    k1 = vehicle.rhs(v, s, tau_u, tau_q, *d)
    s2 = tuple(si + 0.5 * dt * ki for si, ki in zip(s, k1, strict=True))
    k2 = vehicle.rhs(v, s2, tau_u, tau_q, *d)
    s3 = tuple(si + 0.5 * dt * ki for si, ki in zip(s, k2, strict=True))
    k3 = vehicle.rhs(v, s3, tau_u, tau_q, *d)
    s4 = tuple(si + dt * ki for si, ki in zip(s, k3, strict=True))
    k4 = vehicle.rhs(v, s4, tau_u, tau_q, *d)
    return tuple(si + dt / 6.0 * (a + 2 * b + 2 * c + e)
                 for si, a, b, c, e in zip(s, k1, k2, k3, k4, strict=True))  # fmt: skip


def simulate(sc: Scenario, controller: str = "proposed", solver: str | None = None,
             seed: int | None = None, progress: Callable[[range], range] | None = None,
             capture: list | None = None) -> pd.DataFrame:  # fmt: skip
    """Run one closed loop and return its log (columns :data:`LOG_COLUMNS` + governor_status).

    With ``capture`` (a list), the proposed controller appends every governor instance it
    solves: (Problem, in-loop rho or None, status, iterations, solver time in s).

    Parameters
    ----------
    sc : Scenario
        The scenario (plant, path, gains, bounds, governor, run length).
    controller : {"proposed", "eso", "pi"}
        The governor with law (17); law (17) with u_o = u_c; the PI baseline.
    solver : str, optional
        Overrides ``[governor] solver``.
    seed : int, optional
        Overrides ``[disturbance] seed``.

    Raises
    ------
    ValueError
        For an unknown controller.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; one of {', '.join(CONTROLLERS)}")
    sim, g, b, veh = sc.simulation, sc.gains, sc.bounds, sc.vehicle
    dt = sim.dt
    n = int(round(sim.duration / dt)) + 1
    dist = sc.disturbance if seed is None else sc.replace("disturbance", seed=seed).disturbance
    d_seq = disturbance_sequence(dist, n, dt)
    path = Path(sc.path)
    guide = Guidance(path, g, sc.path.speed, sc.path.chi0, dt)
    m_u, m_q = veh.nominal_m_u, veh.nominal_m_q  # all the controllers know of the plant
    eso_u = ESO(g.k1_u, g.k2_u, m_u, dt, sc.initial.u)
    eso_q = ESO(g.k1_q, g.k2_q, m_q, dt, sc.initial.q)
    gov = Governor(sc.governor, g, b, m_u, m_q, dt, solver) if controller == "proposed" else None
    if gov is not None:
        gov.capture = capture
    pi_u, pi_q = PI(g.kp_u, g.ki_u, dt), PI(g.kp_q, g.ki_q, dt)
    log = np.full((n, len(LOG_COLUMNS)), np.nan)
    status = np.empty(n, dtype=object)
    i0 = sc.initial
    s = (i0.x, i0.z, i0.theta, i0.u, i0.w, i0.q)
    u_o, q_o = i0.u, i0.q
    h = dt / sim.substeps
    diverged = None
    steps = progress(range(n)) if progress is not None else range(n)
    for k in steps:
        t = k * dt
        x, z, th, u, w, q = s
        chi = guide.chi
        if gov is not None:
            ue_hat, qe_hat = eso_u.v_hat - u_o, eso_q.v_hat - q_o
        else:
            ue_hat = qe_hat = 0.0
        u_c, q_c, xd, zd, x_e, z_e, th_e, th_d = guide.step(x, z, th, u, w, ue_hat, qe_hat)
        q_lo, q_hi, tq_min, tq_max = speed_bounds(b, u)
        su, sq = eso_u.sigma_hat, eso_q.sigma_hat
        gap, its, st, gov_time = math.nan, 0, controller, math.nan
        if gov is not None:
            gov.last_time_s = math.nan
            u_o, q_o, st, gap, its = gov(u, q, su, sq, u_c, q_c, tq_min, tq_max, q_lo, q_hi)
            gov_time = gov.last_time_s
            tau_u, tau_q = eso_law(m_u, g.k_u, u, u_o, su), eso_law(m_q, g.k_q, q, q_o, sq)
        elif controller == "eso":
            u_o, q_o = u_c, q_c
            tau_u, tau_q = eso_law(m_u, g.k_u, u, u_c, su), eso_law(m_q, g.k_q, q, q_c, sq)
        else:
            u_o, q_o = u_c, q_c
            tau_u, tau_q = pi_u(u, u_c), pi_q(q, q_c)
        if b.saturate:
            tau_u = min(max(tau_u, b.tau_u_min), b.tau_u_max)
            tau_q = min(max(tau_q, tq_min), tq_max)
        d = (float(d_seq[k, 0]), float(d_seq[k, 1]), float(d_seq[k, 2]))
        f_u, _, f_q = vehicle.hydrodynamics(veh, th, u, w, q)  # for the log only
        log[k] = (t, x, z, th, u, w, q, chi, xd, zd, x_e, z_e, th_e, th_d, u_c, q_c, u_o, q_o,
                  tau_u, tau_q, b.tau_u_min, b.tau_u_max, tq_min, tq_max, q_lo, q_hi,
                  (f_u + d[0]) / veh.m_u, (f_q + d[2]) / veh.m_q, su, sq, eso_u.v_hat,
                  eso_q.v_hat, gap, its, gov_time)  # fmt: skip
        status[k] = st
        eso_u.update(u, tau_u)
        eso_q.update(q, tau_q)
        for _ in range(sim.substeps):
            s = _rk4(veh, s, h, tau_u, tau_q, d)
        if not all(map(math.isfinite, s)) or abs(s[3]) > _DIVERGED_SPEED:
            diverged = t + dt  # the rest of the log stays NaN
            break
    frame = pd.DataFrame(log, columns=list(LOG_COLUMNS))
    frame.attrs["diverged_at_s"] = diverged
    frame["governor_status"] = status
    return frame
