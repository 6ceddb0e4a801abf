"""The 6-DOF closed loop: REMUS 100 following a 3-D path, four controllers.

One control period (dt, fixed) of :func:`simulate3d`::

    sense:    measured eta, nu (over ground); path point; track errors (P3), (G1)-(G3)
    control:  guidance (LOS 3-D or ALOS) -> [governor (22n)] -> law (17) or PI, per channel
    actuate:  the actuator's clip to the input bounds (4) (fins and propeller saturate)
    log:      one row
    advance:  ESO (13) per channel, filters, path update (G9), the plant (C1) by RK4 substeps

The controllers (``CONTROLLERS3D``: ``proposed``, ``eso``, ``pi``, ``alos``) are
:class:`~study.control.controllers3d.Controller3D` objects built from the scenario's gains,
bounds, governor settings and nominal masses only, never :attr:`Scenario3D.plant`, which only
the integrator (:mod:`study.sim.plant6`) sees.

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

from study.control.controllers3d import CONTROLLERS3D, make_controller3d
from study.control.governor import GovernorStatus
from study.control.guidance3d import Measured6
from study.errors import StudyError
from study.model.scenario3d import Scenario3D
from study.sim.plant6 import plant_params, plant_period

__all__ = ["CONTROLLERS3D", "LOG3D_COLUMNS", "Run3D", "Summary3D", "simulate3d", "summarise3d"]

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
    sim = sc.simulation
    dt, n = sim.dt, int(round(sim.duration / sim.dt))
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
    ctl = make_controller3d(
        controller,
        sc.gains,
        sc.bounds,
        sc.governor,
        sc.nominal,
        dt,
        sc.path,
        Measured6(*(float(c) for c in eta), *(float(c) for c in nu_g)),
        i0.s0,
    )  # what a controller may know: no sc.plant
    masses = ctl.masses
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
        st = ctl.step(Measured6(*(float(c) for c in eta), *(float(c) for c in nu_g)))
        applied = np.clip(st.tau, st.tau_lo, st.tau_hi)  # the actuators saturate
        geo, cmd, ref = st.geometry, st.commands, st.reference
        row = log[k]
        row[:13] = (t, *eta, *nu_g)
        row[_C["s"]] = st.s
        row[_C["x_e"] : _C["z_e"] + 1] = (geo.x_e, geo.y_e, geo.z_e)
        row[_C["theta_c"]], row[_C["psi_c"]] = cmd.theta_c, cmd.psi_c
        row[_C["u_c"] : _C["r_c"] + 1] = (cmd.u_c, cmd.q_c, cmd.r_c)
        row[_C["u_o"] : _C["r_o"] + 1] = ref
        row[_C["tau_u"] : _C["tau_r"] + 1] = st.tau
        row[_C["tau_u_applied"] : _C["tau_r_applied"] + 1] = applied
        row[_C["tau_u_min"]], row[_C["tau_u_max"]] = st.tau_lo[0], st.tau_hi[0]
        row[_C["tau_q_max"]], row[_C["tau_r_max"]] = st.tau_hi[1], st.tau_hi[2]
        row[_C["energy_o"]] = 0.5 * float(masses @ (ref * ref))
        row[_C["sigma_u_hat"] : _C["sigma_r_hat"] + 1] = st.sigma_hat
        row[_C["governor_status"]] = st.status
        ctl.advance(applied)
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
