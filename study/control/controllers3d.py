"""The four 3-D controllers of :mod:`study.sim.loop3d`, built from what a controller may know.

A :class:`Controller3D` is made from the scenario's gains, bounds, governor settings and
nominal masses (:func:`make_controller3d`), never from its plant, and sees a
:class:`~study.control.guidance3d.Measured6` each period. :meth:`Controller3D.step` gives the
period's :class:`ControlStep3D` (the demanded inputs, commands, governed speeds, bounds and the
governor's status); :meth:`Controller3D.advance` then moves the ESO (13) per channel, the flow
filters and the path parameter on with the inputs the actuators applied.

* ``proposed``: LOS 3-D with the estimated inner-loop errors, the governor as the 3-channel
  problem (22n) (:func:`solvers.nchannel.solve_exact_n`) over the box (21) of each channel,
  then (17) per channel;
* ``eso``: LOS 3-D and (17) on the commands;
* ``pi``: LOS 3-D and a PI per channel;
* ``alos``: ALOS (G10) and (17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solvers.nchannel import ProblemN, solve_exact_n
from solvers.problem import Status
from study.control.governor import GovernorStatus
from study.control.guidance import wrap
from study.control.guidance3d import (
    AlosState,
    Commands3D,
    Geometry3D,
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
from study.model.scenario3d import Bounds3D, Gains3D, Governor3D, Nominal3D

__all__ = ["CONTROLLERS3D", "ControlStep3D", "Controller3D", "make_controller3d"]

CONTROLLERS3D = ("proposed", "eso", "pi", "alos")


@dataclass(frozen=True, slots=True)
class ControlStep3D:
    """One period's control: channels in the order (surge u, pitch q, yaw r)."""

    s: float  # the path parameter used
    geometry: Geometry3D
    commands: Commands3D
    reference: np.ndarray  # what the law tracks: the governed (u_o, q_o, r_o), else the commands
    tau: np.ndarray  # the demanded inputs (N, N m, N m), before the actuators' clip
    tau_lo: np.ndarray  # the input bounds (4) at the measured speed
    tau_hi: np.ndarray
    sigma_hat: np.ndarray  # the ESO's estimates used
    status: int  # GovernorStatus (NONE without a governor)


class _Filter:
    """A first-order low-pass with its rate, exact at the control period (the 2-D filter)."""

    def __init__(self, T: float, dt: float) -> None:
        self.T, self.a, self.xi = T, math.exp(-dt / T), math.nan

    def value_rate(self, value: float) -> tuple[float, float, float]:
        """(filtered value, its rate, next state); the first call starts at the signal."""
        xi = value if math.isnan(self.xi) else self.xi
        diff = wrap(value - xi)
        return xi, diff / self.T, xi + diff * (1.0 - self.a)


def los_gains3d(g: Gains3D, alos: bool) -> LosGains3D:
    """The guidance's gains from a scenario's ``[gains]`` (ALOS uses its own k_s)."""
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


class Controller3D:
    """One of :data:`CONTROLLERS3D` with its state (ESO, filters, path parameter, PI, ALOS)."""

    def __init__(
        self,
        name: str,
        gains: Gains3D,
        bounds: Bounds3D,
        governor: Governor3D,
        nominal: Nominal3D,
        dt: float,
        path,
        s0: float,
        m0: Measured6,
    ) -> None:
        if name not in CONTROLLERS3D:
            raise StudyError(f"unknown 3-D controller {name!r}; one of {', '.join(CONTROLLERS3D)}")
        self.name, self.dt, self.path, self.bounds = name, dt, path, bounds
        self.alos = name == "alos"
        self.g = los_gains3d(gains, self.alos)
        self.masses = np.array([nominal.m_u, nominal.m_q, nominal.m_r])
        self.ks = np.array([gains.k_u, gains.k_q, gains.k_r])
        bw = (gains.eso_u, gains.eso_q, gains.eso_r)
        self.eso = [
            eso_channel_params(2.0 * w, w * w, float(m), dt)
            for w, m in zip(bw, self.masses, strict=True)
        ]
        self.kp = (gains.kp_u, gains.kp_q, gains.kp_r)
        self.ki = (gains.ki_u, gains.ki_q, gains.ki_r)
        gv = governor
        self.lam1 = np.array([gv.lam1_u, gv.lam1_q, gv.lam1_r])
        self.lam2 = np.array([gv.lam2_u, gv.lam2_q, gv.lam2_r])
        self.e_max = gv.e_max
        self.v_lo = np.array([bounds.u_lower, -bounds.q_max, -bounds.r_max])
        self.v_hi = np.array([bounds.u_upper, bounds.q_max, bounds.r_max])
        self.s, self.s_s = s0, 0.0
        self.alos_state = AlosState(s0)
        self.v_hat = np.array([m0.u, m0.q, m0.r])
        self.sig_hat = np.zeros(3)
        self.v_o = self.v_hat.copy()
        self.integral = np.zeros(3)
        self.f_alpha = _Filter(gains.flow_filter, dt)
        self.f_beta = _Filter(gains.flow_filter, dt)
        self._pending: tuple = ()

    def _guidance(self, m: Measured6) -> tuple[float, Geometry3D, Commands3D]:
        g = self.g
        if self.alos:
            st = self.alos_state
            pt = self.path.point(st.s)
            geo0 = geometry3d(g, pt, 0.0, m, st.alpha_hat, st.beta_hat)
            geo = geometry3d(g, pt, alos_s_dot(g, geo0), m, st.alpha_hat, st.beta_hat)
            return st.s, geo, alos_commands(g, st, geo, m)
        pt = self.path.point(self.s)
        # the flow angles through the low-pass: its value in (G2)-(G3), its rate in (G4)-(G5)
        alpha, ra, a_next = self.f_alpha.value_rate(math.atan2(m.w, m.u))
        beta, rb, b_next = self.f_beta.value_rate(math.atan2(m.v, m.u))
        self._pending = (a_next, b_next)
        geo = geometry3d(g, pt, g.cruise - self.s_s, m, alpha, beta)
        est = self.v_hat - self.v_o if self.name == "proposed" else np.zeros(3)
        return self.s, geo, los3d_commands(g, pt, geo, m, ra, rb, *(float(e) for e in est))

    def step(self, m: Measured6) -> ControlStep3D:
        """The period's control from the measurement (the state moves in :meth:`advance`)."""
        s, geo, cmd = self._guidance(m)
        c = np.array([cmd.u_c, cmd.q_c, cmd.r_c])
        v = np.array([m.u, m.q, m.r])
        b = self.bounds
        sp = max(abs(m.u), b.speed_floor)
        fin = b.fin_gain * sp * sp  # (4) at the measured speed
        tau_lo = np.array([b.tau_u_min, -fin, -fin])
        tau_hi = np.array([b.tau_u_max, fin, fin])
        ms, ks, sig = self.masses, self.ks, self.sig_hat.copy()
        status = int(GovernorStatus.NONE)
        if self.name == "proposed":
            a_lo = v + sig / ks + tau_lo / (ms * ks)  # (21)
            a_hi = v + sig / ks + tau_hi / (ms * ks)
            lo, hi = np.maximum(self.v_lo, a_lo), np.minimum(self.v_hi, a_hi)
            status = int(GovernorStatus.OPTIMAL)
            empty = lo > hi
            if empty.any():  # policy 1: the actuator box alone
                lo, hi = np.where(empty, a_lo, lo), np.where(empty, a_hi, hi)
                status = int(GovernorStatus.RELAXED_VELOCITY)
            sol = solve_exact_n(ProblemN(self.lam1, self.lam2, c, v, lo, hi, ms, self.e_max))
            if sol.status is Status.INFEASIBLE:  # policy 2: the least-energy admissible point
                ref = np.clip(0.0, lo, hi)
                status = int(GovernorStatus.RELAXED_ENERGY)
            else:
                ref = sol.rho  # (22n)
            tau = np.array([eso_law(ms[i], ks[i], v[i], ref[i], sig[i]) for i in range(3)])  # (17)
            self.v_o = ref.copy()
        elif self.name == "pi":
            tau = np.empty(3)
            for i in range(3):
                tau[i], self.integral[i] = pi_law(
                    self.kp[i], self.ki[i], self.dt, self.integral[i], v[i], c[i]
                )
            ref = c
        else:  # eso, alos: (17) on the commands
            tau = np.array([eso_law(ms[i], ks[i], v[i], c[i], sig[i]) for i in range(3)])
            ref = c
        self._last = (v, geo)
        return ControlStep3D(s, geo, cmd, ref, tau, tau_lo, tau_hi, sig, status)

    def advance(self, applied: np.ndarray) -> None:
        """ESO (13) per channel with the applied inputs, the filters, the path update (G9)."""
        v, geo = self._last
        for i in range(3):
            self.v_hat[i], self.sig_hat[i] = eso_update(
                self.eso[i], self.v_hat[i], self.sig_hat[i], v[i], applied[i]
            )
        if self.alos:
            self.alos_state = alos_update(self.g, self.alos_state, geo, self.dt)
        else:
            self.f_alpha.xi, self.f_beta.xi = self._pending
            self.s, self.s_s = path_update3d(self.g, self.s, self.s_s, geo.x_e, self.dt)


def make_controller3d(
    name: str,
    gains: Gains3D,
    bounds: Bounds3D,
    governor: Governor3D,
    nominal: Nominal3D,
    dt: float,
    path,
    m0: Measured6,
    s0: float = math.nan,
) -> Controller3D:
    """A controller for ``path`` from its first measurement; ``s0`` NaN: the nearest point."""
    s = s0 if math.isfinite(s0) else path.nearest_s(m0.x, m0.y, m0.z)
    return Controller3D(name, gains, bounds, governor, nominal, dt, path, s, m0)
