"""The 6-DOF closed loop: REMUS 100 following a 3-D path, four controllers.

One control period (dt, fixed) of :func:`simulate3d`::

    sense:    measured eta, nu (over ground); path point; track errors (P3), (G1)-(G3)
    control:  guidance (LOS 3-D or ALOS) -> [governor (22n)] -> law (17) or PI, per channel
    actuate:  the actuator's clip to the input bounds (4) (fins and propeller saturate)
    log:      one row
    advance:  ESO (13) per channel, filters, path update (G9), the plant (C1) by RK4 substeps

Controllers (``CONTROLLERS3D``), each seeing only measurements, the scenario's nominal masses
and bounds (never :attr:`Scenario3D.plant`):

* ``proposed``: LOS 3-D (G4)-(G9) with the estimated inner-loop errors, the governor as the
  3-channel problem (22n) solved by :func:`solvers.nchannel.solve_exact_n` over the box of each
  channel (21): the speed bounds (20) cut by what law (17) can reach within the input bounds
  (4), and the ellipse ``(m_u u^2 + m_q q^2 + m_r r^2)/2 <= E_max``; then (17) per channel;
* ``eso``: LOS 3-D and (17) on the commands, no governor;
* ``pi``: LOS 3-D and a PI per channel;
* ``alos``: ALOS (G10) and (17).

The governor's infeasibility policy is the 2-D one (:mod:`study.control.governor`): a channel
whose speed and actuator boxes miss keeps the actuator box (``relaxed_velocity``); a box that
misses the ellipse gives its point nearest the origin (``relaxed_energy``).

Choices where the paper (a vertical-plane design at 0.2 m/s) is silent:

* the controllers measure eta and the body velocity over ground (a DVL's), nu = nu_r +
  (R^T V_c, 0); the ESO per channel sees the measured u, q, r and the applied input;
* the flow angles alpha = atan2(w, u), beta_c = atan2(v, u) enter (G2)-(G3) through a
  first-order low-pass (time constant ``gains.flow_filter``), its rate in (G4)-(G5): with the
  raw alpha in theta_c (the 2-D loop's way) REMUS's heave-pitch coupling at 1.5 m/s makes the
  pitch loop unstable, a 5 s oscillation growing from round-off on a straight path;
* the input bounds (4) at the measured surge speed: surge force in [tau_u_min, tau_u_max],
  pitch and yaw moments within ``fin_gain max(|u|, speed_floor)^2``; every controller's
  demand is clipped to them at the actuator, and the log keeps the demand (``tau_*``) and
  what was applied (``tau_*_applied``): "kept" is about the demand;
* the disturbance forces act on the surge, pitch and yaw channels (body frame) beside the
  current; the Gauss-Markov part is drawn from ``seed``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from solvers.nchannel import ProblemN, solve_exact_n
from solvers.problem import Status
from study.control.governor import GovernorStatus
from study.control.guidance import wrap
from study.control.guidance3d import (
    AlosState,
    Commands3D,
    LosGains3D,
    Measured6,
    alos_commands,
    alos_s_dot,
    alos_update,
    geometry3d,
    los3d_commands,
    path_update3d,
)
from study.control.laws import eso_law, pi_law
from study.control.observer import eso_channel_params, eso_update
from study.errors import StudyError
from study.model.scenario3d import Scenario3D
from study.sim.plant6 import plant_params, plant_period

__all__ = ["CONTROLLERS3D", "LOG3D_COLUMNS", "Run3D", "Summary3D", "simulate3d", "summarise3d"]

CONTROLLERS3D = ("proposed", "eso", "pi", "alos")
DIVERGED_SPEED = 20.0  # m/s: past this the run has diverged (REMUS cruises at 1.5)

LOG3D_COLUMNS = (
    "t x y z phi theta psi u v w p q r s x_e y_e z_e theta_c psi_c "
    "u_c q_c r_c u_o q_o r_o tau_u tau_q tau_r tau_u_applied tau_q_applied tau_r_applied "
    "tau_u_min tau_u_max tau_q_max tau_r_max energy_o sigma_u_hat sigma_q_hat sigma_r_hat "
    "governor_status"
).split()
_C = {name: i for i, name in enumerate(LOG3D_COLUMNS)}

# relative slack of "kept": the bounds are floats computed the same way on both sides
_KEPT_RTOL = 1e-9


@dataclass(frozen=True, slots=True)
class Summary3D:
    """One run's figures."""

    final_error: float  # m, ||(x_e, y_e, z_e)|| at the last period
    time_to_band: float  # s, from which the error stays inside the band to the end (NaN: never)
    max_error_after_band: float  # m
    inputs_kept: float  # share of periods whose demanded inputs lie inside the bounds (4)
    energy_kept: float  # share whose reference (governed u_o, q_o, r_o; commands without a
    # governor) lies inside the ellipse
    energy_active: float  # share of periods whose reference lies on the ellipse (to 1e-6)
    relaxed_steps: int  # governor periods with a relaxed policy
    diverged: bool


@dataclass(frozen=True, slots=True)
class Run3D:
    """A 3-D closed-loop run: its log (one row a period, :data:`LOG3D_COLUMNS`) and summary."""

    scenario: str
    controller: str
    seed: int
    log: pd.DataFrame
    summary: Summary3D
    wall_time_s: float


def _gains(sc: Scenario3D, alos: bool) -> LosGains3D:
    g = sc.gains
    return LosGains3D(
        g.k_x,
        g.k_theta,
        g.k_psi,
        g.delta_v,
        g.delta_h,
        g.alos_k_s if alos else g.k_s,
        g.mu,
        g.cruise,
        g.gamma_v,
        g.gamma_h,
        g.M_theta,
        g.c_v,
        g.c_h,
    )


def _disturbance(sc: Scenario3D, n: int, dt: float, seed: int) -> np.ndarray:
    """Body forces (X, M, N) per period: constant + step + first-order Gauss-Markov."""
    d = sc.disturbance
    t = np.arange(n) * dt
    out = np.empty((n, 3))
    out[:] = [d.force_u, d.force_q, d.force_r]
    on = (t >= d.step_start) & (t < d.step_end)
    out[on] += [d.step_u, d.step_q, d.step_r]
    sig = np.array([d.sigma_u, d.sigma_q, d.sigma_r])
    if sig.any():
        rng = np.random.default_rng(seed)
        a = math.exp(-dt / d.tau_gm)
        noise = rng.standard_normal((n, 3)) * sig * math.sqrt(1.0 - a * a)
        x = rng.standard_normal(3) * sig  # stationary start
        for k in range(n):
            out[k] += x
            x = a * x + noise[k]
    return out


def _rot_t(eta: np.ndarray) -> np.ndarray:
    """R_zyx(phi, theta, psi)^T: NED to body."""
    cf, sf, ct, st = math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4])
    cp, sp = math.cos(eta[5]), math.sin(eta[5])
    R = np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )
    return R.T


class _Filter:
    """A first-order filtered derivative at the control period (the 2-D ``filter_step``)."""

    def __init__(self, T: float, dt: float) -> None:
        self.T, self.a, self.xi = T, math.exp(-dt / T), math.nan

    def rate(self, value: float) -> tuple[float, float]:
        xi = value if math.isnan(self.xi) else self.xi
        diff = wrap(value - xi)
        return diff / self.T, xi + diff * (1.0 - self.a)


def simulate3d(sc: Scenario3D, controller: str, seed: int = 0) -> Run3D:
    """Run ``controller`` (one of :data:`CONTROLLERS3D`) on scenario ``sc``.

    ``seed`` draws the Gauss-Markov disturbance. A run whose speed passes
    :data:`DIVERGED_SPEED` or stops being finite ends there (``summary.diverged``).
    """
    if controller not in CONTROLLERS3D:
        raise StudyError(
            f"unknown 3-D controller {controller!r}; one of {', '.join(CONTROLLERS3D)}"
        )
    wall0 = time.perf_counter()
    sim, b, gv, nom = sc.simulation, sc.bounds, sc.governor, sc.nominal
    dt, n = sim.dt, int(round(sim.duration / sim.dt))
    alos = controller == "alos"
    g = _gains(sc, alos)
    P = plant_params(sc.plant)  # the hidden plant: only the integrator sees it
    dist = _disturbance(sc, n, dt, seed)
    i0 = sc.initial
    eta = np.array([i0.x, i0.y, i0.z, i0.phi, i0.theta, i0.psi])
    nu_g = np.array([i0.u, i0.v, i0.w, i0.p, i0.q, i0.r])  # over ground
    cur = sc.current
    vc = np.array([cur.north, cur.east, cur.down])
    vc_step = np.array([cur.step_north, cur.step_east, cur.step_down])
    stepped = False
    nu = nu_g.copy()
    nu[:3] -= _rot_t(eta) @ vc  # relative to the water
    s = i0.s0 if math.isfinite(i0.s0) else sc.path.nearest_s(i0.x, i0.y, i0.z)
    s_s = 0.0
    alos_st = AlosState(s)
    masses = np.array([nom.m_u, nom.m_q, nom.m_r])
    ks = np.array([sc.gains.k_u, sc.gains.k_q, sc.gains.k_r])
    eso = [
        eso_channel_params(2.0 * w, w * w, float(m), dt)
        for w, m in zip((sc.gains.eso_u, sc.gains.eso_q, sc.gains.eso_r), masses, strict=True)
    ]
    kp = (sc.gains.kp_u, sc.gains.kp_q, sc.gains.kp_r)
    ki = (sc.gains.ki_u, sc.gains.ki_q, sc.gains.ki_r)
    lam1 = np.array([gv.lam1_u, gv.lam1_q, gv.lam1_r])
    lam2 = np.array([gv.lam2_u, gv.lam2_q, gv.lam2_r])
    v_lo = np.array([b.u_lower, -b.q_max, -b.r_max])
    v_hi = np.array([b.u_upper, b.q_max, b.r_max])
    v_hat = np.array([nu_g[0], nu_g[4], nu_g[5]])
    sig_hat = np.zeros(3)
    v_o = v_hat.copy()
    integ = np.zeros(3)
    f_alpha, f_beta = _Filter(sc.gains.flow_filter, dt), _Filter(sc.gains.flow_filter, dt)
    log = np.full((n, len(LOG3D_COLUMNS)), np.nan)
    diverged = False
    k_end = n
    for k in range(n):
        t = k * dt
        if not stepped and t >= cur.step_time:
            stepped = True
            vc = vc + vc_step
            nu[:3] -= _rot_t(eta) @ vc_step  # the ground velocity is continuous
        nu_g = nu.copy()
        nu_g[:3] += _rot_t(eta) @ vc
        m = Measured6(*(float(c) for c in eta), *(float(c) for c in nu_g))
        v = np.array([m.u, m.q, m.r])
        # --- guidance
        if alos:
            pt = sc.path.point(alos_st.s)
            geo0 = geometry3d(g, pt, 0.0, m, alos_st.alpha_hat, alos_st.beta_hat)
            s_dot = alos_s_dot(g, geo0)
            geo = geometry3d(g, pt, s_dot, m, alos_st.alpha_hat, alos_st.beta_hat)
            cmd: Commands3D = alos_commands(g, alos_st, geo, m)
            s = alos_st.s
        else:
            pt = sc.path.point(s)
            # the flow angles through the filter: its state in (G2)-(G3), its rate in (G4)-(G5)
            ra, a_next = f_alpha.rate(math.atan2(m.w, m.u))
            rb, b_next = f_beta.rate(math.atan2(m.v, m.u))
            alpha_f = math.atan2(m.w, m.u) if math.isnan(f_alpha.xi) else f_alpha.xi
            beta_f = math.atan2(m.v, m.u) if math.isnan(f_beta.xi) else f_beta.xi
            geo = geometry3d(g, pt, g.cruise - s_s, m, alpha_f, beta_f)
            est = v_hat - v_o if controller == "proposed" else np.zeros(3)
            cmd = los3d_commands(g, pt, geo, m, ra, rb, *(float(e) for e in est))
        c = np.array([cmd.u_c, cmd.q_c, cmd.r_c])
        # --- input bounds (4) at the measured speed
        sp = max(abs(m.u), b.speed_floor)
        fin = b.fin_gain * sp * sp
        tau_lo = np.array([b.tau_u_min, -fin, -fin])
        tau_hi = np.array([b.tau_u_max, fin, fin])
        status = int(GovernorStatus.NONE)
        # --- control
        if controller == "proposed":
            a_lo = v + sig_hat / ks + tau_lo / (masses * ks)  # (21)
            a_hi = v + sig_hat / ks + tau_hi / (masses * ks)
            lo, hi = np.maximum(v_lo, a_lo), np.minimum(v_hi, a_hi)
            status = int(GovernorStatus.OPTIMAL)
            empty = lo > hi
            if empty.any():
                lo, hi = np.where(empty, a_lo, lo), np.where(empty, a_hi, hi)
                status = int(GovernorStatus.RELAXED_VELOCITY)
            sol = solve_exact_n(ProblemN(lam1, lam2, c, v, lo, hi, masses, gv.e_max))  # (22n)
            if sol.status is Status.INFEASIBLE:
                rho = np.clip(0.0, lo, hi)
                status = int(GovernorStatus.RELAXED_ENERGY)
            else:
                rho = sol.rho
            tau = np.array([eso_law(masses[i], ks[i], v[i], rho[i], sig_hat[i]) for i in range(3)])
            v_o = rho.copy()
            ref = rho
        elif controller == "pi":
            tau = np.empty(3)
            for i in range(3):
                tau[i], integ[i] = pi_law(kp[i], ki[i], dt, integ[i], v[i], c[i])
            ref = c
        else:  # eso, alos: (17) on the commands
            tau = np.array([eso_law(masses[i], ks[i], v[i], c[i], sig_hat[i]) for i in range(3)])
            ref = c
        applied = np.clip(tau, tau_lo, tau_hi)  # the actuators saturate
        row = log[k]
        row[:13] = (t, *eta, *nu_g)
        row[_C["s"]] = s
        row[_C["x_e"] : _C["z_e"] + 1] = (geo.x_e, geo.y_e, geo.z_e)
        row[_C["theta_c"]], row[_C["psi_c"]] = cmd.theta_c, cmd.psi_c
        row[_C["u_c"] : _C["r_c"] + 1] = c
        row[_C["u_o"] : _C["r_o"] + 1] = ref
        row[_C["tau_u"] : _C["tau_r"] + 1] = tau
        row[_C["tau_u_applied"] : _C["tau_r_applied"] + 1] = applied
        row[_C["tau_u_min"]], row[_C["tau_u_max"]] = tau_lo[0], tau_hi[0]
        row[_C["tau_q_max"]], row[_C["tau_r_max"]] = fin, fin
        row[_C["energy_o"]] = 0.5 * float(masses @ (ref * ref))
        row[_C["sigma_u_hat"] : _C["sigma_r_hat"] + 1] = sig_hat
        row[_C["governor_status"]] = status
        # --- advance the controller
        for i in range(3):
            v_hat[i], sig_hat[i] = eso_update(eso[i], v_hat[i], sig_hat[i], v[i], applied[i])
        if alos:
            alos_st = alos_update(g, alos_st, geo, dt)
        else:
            f_alpha.xi, f_beta.xi = a_next, b_next
            s, s_s = path_update3d(g, s, s_s, geo.x_e, dt)
        # --- the plant
        tau6 = np.array(
            [
                applied[0] + dist[k, 0],
                0.0,
                0.0,
                0.0,
                applied[1] + dist[k, 1],
                applied[2] + dist[k, 2],
            ]
        )
        eta, nu = plant_period(P, eta, nu, tau6, vc, dt / sim.substeps, sim.substeps)
        if not (np.isfinite(eta).all() and np.isfinite(nu).all()) or abs(nu[0]) > DIVERGED_SPEED:
            diverged, k_end = True, k + 1
            break
    frame = pd.DataFrame(log[:k_end], columns=list(LOG3D_COLUMNS))
    frame["governor_status"] = frame["governor_status"].astype(int)
    summary = summarise3d(frame, sc, diverged)
    return Run3D(sc.name, controller, int(seed), frame, summary, time.perf_counter() - wall0)


def summarise3d(log: pd.DataFrame, sc: Scenario3D, diverged: bool = False) -> Summary3D:
    """The figures of a run's log (:class:`Summary3D`)."""
    err = np.sqrt(log["x_e"] ** 2 + log["y_e"] ** 2 + log["z_e"] ** 2).to_numpy()
    t = log["t"].to_numpy()
    out = err > sc.simulation.band
    if diverged or out[-1]:
        t_band, max_after = math.nan, math.nan
    else:
        last_out = np.flatnonzero(out)
        k = int(last_out[-1]) + 1 if last_out.size else 0
        t_band, max_after = float(t[k]), float(err[k:].max())
    tol = _KEPT_RTOL * np.maximum(1.0, log["tau_u_max"].to_numpy())
    kept = (
        (log["tau_u"] >= log["tau_u_min"] - tol)
        & (log["tau_u"] <= log["tau_u_max"] + tol)
        & (log["tau_q"].abs() <= log["tau_q_max"] * (1 + _KEPT_RTOL))
        & (log["tau_r"].abs() <= log["tau_r_max"] * (1 + _KEPT_RTOL))
    )
    energy = log["energy_o"] <= sc.governor.e_max * (1 + _KEPT_RTOL)
    active = log["energy_o"] >= sc.governor.e_max * (1 - 1e-6)
    st = log["governor_status"]
    relaxed = int(
        ((st == GovernorStatus.RELAXED_VELOCITY) | (st == GovernorStatus.RELAXED_ENERGY)).sum()
    )
    return Summary3D(
        float(err[-1]),
        t_band,
        max_after,
        float(kept.mean()),
        float(energy.mean()),
        float(active.mean()),
        relaxed,
        bool(diverged),
    )
