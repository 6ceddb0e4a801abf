"""python-control analyses of the designed loops (Sec. III-D) and a simulator cross-check.

* the ESO (13)-(15) per channel as state-space systems: poles, sigma -> sigma_hat and
  v -> v_hat transfer functions, bandwidths, step response;
* the loops from outer to inner: kinematic (11) linearised at cruise, estimated-error (18),
  ESO, and the PNN's time constant;
* the gain guideline k in [omega_o/10, omega_o/5] and rho = k_1 - k > 0;
* Lemmas 1-3 and Theorem 1: P of A'P + PA = -eps I, the ISS gains and ultimate bounds, held
  against a simulation;
* the loop as an interconnected ``control.nlsys`` (:func:`study.sim.interconnect.build_loop`)
  integrated by ``control.input_output_response`` at tight tolerances, against the fixed-step
  simulator;
* the vehicle at cruise: the linearised open-loop pitch dynamics at the path speed, and the
  pitch moment the path needs, against the pitch bound (is the scenario physically possible?);
* the effective kinetic gains: with no constraint active the governor settles at
  ``q_o - q = (lam1/lam2) (X_q - q_hat)`` (X_q the rest of (9)), so law (17) acts with
  ``k lam1/lam2``; the bandwidths and the guideline are reported for the effective gains.

The Lyapunov constant is called ``eps_lyap`` here: the paper's epsilon of Sec. III-B is not the
PNN's epsilon. The bounds do not depend on it (P scales with it).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pandas as pd

from study.control.observer import eso_matrices
from study.errors import StudyError
from study.model.path import DesiredPath
from study.model.scenario import Scenario
from study.model.vehicle import ScenarioVehicle
from study.sim.metrics import error_norm

__all__ = [
    "HALF_POWER_DB",
    "THETA_BARS",
    "bandwidth_table",
    "cross_check",
    "effective_gains",
    "eso_channel",
    "gain_sweep",
    "guideline",
    "lyapunov",
    "theorem1_bounds",
    "theorem1_check",
    "vehicle_at_cruise",
]

# The half-power point, -20 log10(sqrt 2) = -3.0103 dB; python-control's default is -3 dB.
HALF_POWER_DB = -20.0 * math.log10(math.sqrt(2.0))


def _clean_tf(sys) -> ct.TransferFunction:
    """The transfer function of ``sys`` with round-off coefficients (below 1e-12 of the
    largest) set to zero, so that no spurious s^2 term of size 1e-15 appears."""
    g = ct.tf(sys)
    num, den = np.asarray(g.num[0][0], float), np.asarray(g.den[0][0], float)
    num = np.where(np.abs(num) < 1e-12 * np.abs(num).max(), 0.0, num)
    return ct.tf(np.trim_zeros(num, "f"), den)


def eso_channel(k1: float, k2: float) -> dict:
    """One ESO channel: poles, transfer functions, bandwidths and step response.

    With the plant v' = sigma + tau/m and (13), sigma_hat = k2/(s^2 + k1 s + k2) sigma and
    v_hat = (k1 s + k2)/(s^2 + k1 s + k2) v. For k1 = 2 w, k2 = w^2 the first is w^2/(s + w)^2.
    """
    A, B = eso_matrices(k1, k2)
    # In the coordinates (v_hat - v, sigma_hat) with the plant v' = sigma + tau/m, tau cancels and
    # the input is sigma: (v_hat - v)' = -k1 (v_hat - v) + sigma_hat - sigma. Same A as (15).
    sigma_ss = ct.ss(A, [[-1.0], [0.0]], [[0.0, 1.0]], [[0.0]])
    # v -> v_hat with sigma = tau = 0: the observer's own input column for v
    speed_ss = ct.ss(A, B[:, :1], [[1.0, 0.0]], [[0.0]])
    g_sigma, g_speed = _clean_tf(sigma_ss), _clean_tf(speed_ss)
    info = ct.step_info(sigma_ss)
    return {
        "poles": np.linalg.eigvals(A),
        "sigma_ss": sigma_ss,
        "sigma_tf": g_sigma,
        "speed_tf": g_speed,
        "omega_o": k1 / 2.0,
        "eso_bandwidth": float(ct.bandwidth(sigma_ss, dbdrop=HALF_POWER_DB)),
        "eso_bandwidth_3db": float(ct.bandwidth(sigma_ss)),
        "speed_bandwidth": float(ct.bandwidth(speed_ss, dbdrop=HALF_POWER_DB)),
        "rise_time": float(info["RiseTime"]),
        "settling_time": float(info["SettlingTime"]),
        "overshoot": float(info["Overshoot"]),
    }


def guideline(k1: float, k2: float, k: float) -> dict:
    """The gain guideline of Sec. III-D for one channel.

    omega_o = k1/2 (and k2 should be omega_o^2); k within [omega_o/10, omega_o/5]; rho = k1 - k.
    """
    w = k1 / 2.0
    return {
        "omega_o": w,
        "k2_matches": math.isclose(k2, w * w, rel_tol=1e-12),
        "gain": k,
        "guideline_low": w / 10.0,
        "guideline_high": w / 5.0,
        "within_guideline": bool(w / 10.0 - 1e-12 <= k <= w / 5.0 + 1e-12),
        "rho": k1 - k,
        "rho_positive": k1 - k > 0.0,
    }


def path_speed(sc: Scenario) -> float:
    """The speed the path update asks for at chi0: ``u_d*(chi0) v_s`` (m/s)."""
    return sc.path.speed * DesiredPath(sc.path).point(sc.path.chi0).u_d_star


def cruise_rates(sc: Scenario, U: float | None = None) -> dict:
    """Rates (1/s) of the kinematic loop (11) linearised at cruise on the path (z_e = 0).

    x_e: k_x + mu u_d*; z_e: k_z = U / Delta; theta_e: k_theta.
    """
    g = sc.gains
    u_d = DesiredPath(sc.path).point(sc.path.chi0).u_d_star
    U = path_speed(sc) if U is None else U
    return {"x_e": g.k_x + g.mu * u_d, "z_e": U / g.delta, "theta_e": g.k_theta}


def effective_gains(sc: Scenario) -> dict[str, float]:
    """The kinetic gains law (17) acts with under the governor when no constraint binds.

    From (22) with no constraint active, ``q_o = (lam1 q_c + lam2 q)/(lam1 + lam2)``; with
    ``q_c = X_q - (q_hat - q_o)`` from (9) its fixed point is
    ``q_o - q = (lam1/lam2)(X_q - q_hat)``, where the ESO-based law has ``q_c - q = X_q - q``.
    So k acts as ``k lam1/lam2`` (q_hat = q; infinite for lam2 = 0).
    """
    gv, g = sc.governor, sc.gains
    out = {}
    for ch, k in (("u", g.k_u), ("q", g.k_q)):
        l1, l2 = getattr(gv, f"lam1_{ch}"), getattr(gv, f"lam2_{ch}")
        out[ch] = k * l1 / l2 if l2 > 0 else math.inf
    return out


def bandwidth_table(sc: Scenario) -> pd.DataFrame:
    """Bandwidths (rad/s) from the outer loop to the inner, with the ratio to the next outer.

    The kinetic loops appear with their effective gains (:func:`effective_gains`), the gain the
    proposed controller acts with; the ESO-based law acts with the nominal ones.
    """
    g = sc.gains
    kin = cruise_rates(sc)
    eff = effective_gains(sc)
    eu, eq = eso_channel(g.k1_u, g.k2_u), eso_channel(g.k1_q, g.k2_q)
    rows = [
        ("kinematic z_e (k_z = U/Delta)", kin["z_e"]),
        ("kinematic theta_e (k_theta)", kin["theta_e"]),
        ("kinematic x_e (k_x + mu u_d*)", kin["x_e"]),
        (f"kinetic surge (18), k_u lam1/lam2 (nominal {g.k_u:g})", eff["u"]),
        (f"kinetic pitch (18), k_q lam1/lam2 (nominal {g.k_q:g})", eff["q"]),
        ("ESO surge, sigma -> sigma_hat (-3.01 dB)", eu["eso_bandwidth"]),
        ("ESO pitch, sigma -> sigma_hat (-3.01 dB)", eq["eso_bandwidth"]),
        ("PNN, 1/epsilon", 1.0 / sc.governor.epsilon),
    ]
    df = pd.DataFrame(rows, columns=["loop", "bandwidth_rad_s"])
    df["ratio_to_previous"] = df["bandwidth_rad_s"] / df["bandwidth_rad_s"].shift(1)
    return df


def vehicle_at_cruise(sc: Scenario) -> dict:
    """The hidden plant at the path speed: pitch stability, and can it hold the path?

    The open-loop pitch dynamics linearised at ``u = u_d* v_s``, ``w = q = theta = 0`` (states
    w, q, theta; the quadratic damping has no linear part) give the oscillatory pair's period
    and damping ratio. ``path_moment_max_Nm`` is the largest ``|tau_q|`` that holds the path's
    pitch with no disturbance: along chi from chi0 over the run, at theta = theta_d,
    q = theta_d' v_s, q' = theta_d'' v_s^2 (by differences), and w from the heave equilibrium.
    ``window_moment_max_Nm`` is the same in the sudden-change window with the pitch step to
    cancel as well. The scenario is physically possible when both moments are inside
    tau_q_max at the path speed and the pitch dynamics are stable.
    """
    from scipy.optimize import brentq

    from study.control.governor import bounds_params, speed_bounds
    from study.sim.simulate import scenario_vehicle

    v = sc.vehicle
    plant = scenario_vehicle(sc)
    if plant is None:
        plant = ScenarioVehicle(sc)
    elif not hasattr(plant, "pitch_jacobian"):
        raise StudyError(
            f"vehicle_at_cruise needs pitch_jacobian(u0) of the vehicle {v.model!r} "
            "(d(w', q', theta')/d(w, q, theta) at cruise); it has none"
        )
    u0 = path_speed(sc)
    A = plant.pitch_jacobian(u0)
    ev = np.linalg.eigvals(A)
    osc = [e for e in ev if abs(e.imag) > 1e-12]
    if osc:
        e = osc[0]
        wn = abs(e)
        zeta, period = -e.real / wn, 2 * math.pi / abs(e.imag)
    else:
        zeta, period = math.nan, math.inf
    path = DesiredPath(sc.path)
    vs = sc.path.speed
    chis = np.linspace(sc.path.chi0, sc.path.chi0 + vs * sc.simulation.duration, 400)
    h = 1e-3
    moments = []  # signed: the tau_q that holds the path at chi
    for chi in chis:
        pt = path.point(chi)
        th = pt.theta_d
        q = pt.dtheta_d * vs
        qdot = (path.point(chi + h).dtheta_d - path.point(chi - h).dtheta_d) / (2 * h) * vs * vs
        u = pt.u_d_star * vs

        def heave(w, th=th, q=q, u=u):
            return plant.hydrodynamics(th, u, w, q)[1]  # f_w of (2): heave equilibrium

        w = brentq(heave, -1.0, 1.0) if heave(-1.0) * heave(1.0) < 0 else 0.0
        f_q = plant.hydrodynamics(th, u, w, q)[2]
        moments.append(plant.m_q * qdot - f_q)
    signed = np.array(moments)
    moments = np.abs(signed)
    # In the sudden-change window the input must also cancel the pitch step (m_q q' = f_q +
    # tau_q + d_q, (2)): tau_q = needed - step_q where the vehicle is on the path then.
    d = sc.disturbance
    t_chi = (chis - sc.path.chi0) / vs if vs else np.zeros_like(chis)
    in_win = (t_chi >= d.step_start) & (t_chi < d.step_end)
    win = np.abs(signed[in_win] - d.step_q) if in_win.any() else np.zeros(0)
    win_max = float(win.max()) if win.size else 0.0
    tau_max = float(speed_bounds.py_func(bounds_params(sc.bounds), u0).tau_q_max)
    stable = bool(np.all(ev.real < 0))
    return {
        "label": v.label,
        "path_speed_mps": u0,
        "restoring_moment_Nm": v.BG_W,
        "pitch_eigenvalues": [complex(e) for e in ev],
        "pitch_stable": stable,
        "pitch_period_s": period,
        "pitch_damping_ratio": zeta,
        "path_moment_max_Nm": float(moments.max()),
        "path_moment_at_chi_Nm": float(chis[int(np.argmax(moments))]),
        "tau_q_max_at_cruise_Nm": tau_max,
        "moment_share_of_bound": float(moments.max() / tau_max),
        "window_moment_max_Nm": win_max,
        "window_moment_share_of_bound": win_max / tau_max,
        "physically_possible": bool(stable and max(moments.max(), win_max) < tau_max),
    }


def lyapunov(k1_u: float, k2_u: float, k1_q: float, k2_q: float, eps_lyap: float = 1.0) -> dict:
    """P of A'P + PA = -eps I for A of (15), and what Lemma 2 needs from it.

    ``control.lyap(A, Q)`` solves A X + X A' + Q = 0, so P = lyap(A', eps I).
    """
    A = np.zeros((4, 4))
    A[:2, :2], _ = eso_matrices(k1_u, k2_u)
    A[2:, 2:], _ = eso_matrices(k1_q, k2_q)
    B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # (15)
    P = ct.lyap(A.T, eps_lyap * np.eye(4))
    ev = np.linalg.eigvalsh(0.5 * (P + P.T))
    return {
        "A": A,
        "B": B,
        "P": P,
        "eps_lyap": eps_lyap,
        "P_eigenvalues": ev,
        "lambda_min": float(ev[0]),
        "lambda_max": float(ev[-1]),
        "PB_norm": float(np.linalg.norm(P @ B, 2)),
        "residual": float(np.abs(A.T @ P + P @ A + eps_lyap * np.eye(4)).max()),
    }


# theta_bar values of the table of bounds against theta_bar; 1 is the limit (not admissible)
THETA_BARS = (0.25, 0.5, 0.75, 0.9, 0.99, 1.0)


def theorem1_bounds(
    ly: dict,
    lam_min_K: float,
    k_c: tuple[float, float],
    k_rho: tuple[float, float],
    sigma_star: float,
    lo_star: float,
    lb_star: float,
    theta_bar: float,
) -> dict:
    """Ultimate bounds of Theorem 1 (and the E_2 bound of Lemma 2) for given input sizes.

    E_1 <= 2 c ||PB|| s*/(l_K eps tb^2) + l_o*/(l_K tb),
    E_2 <= 2 c ||PB|| s*/(eps tb),
    E_3 <= 2 (max K_rho / min K_c + tb) c ||PB|| s*/(eps tb^2) + l_b*/(min K_c tb),
    with c = sqrt(lambda_max(P)/lambda_min(P)).

    The gains are Lemma 1's gamma^{l_o}(s) = s/(l_K tb) of subsystem (11), Lemma 2's
    gamma^sigma(s) = 2 c ||PB|| s/(eps tb) of the ESO error (14) with A, B of (15), and
    Lemma 3's gamma^{E_2}(s) = max K_rho s/(min K_c tb), gamma^{l_b}(s) = s/(min K_c tb) of
    (19), composed as in the proof of Theorem 1 (with ||E_3|| <= ||E_3_hat|| + ||E_2||).
    Each bound is a/tb^2 + b/tb with a, b >= 0: decreasing in tb. The lemmas need
    0 < tb < 1 (their V' <= -(1 - tb) ...); ``theta_bar = 1`` gives the limit tb -> 1, the
    infimum over that range.

    Raises
    ------
    ValueError
        For ``theta_bar`` outside (0, 1].
    """
    if not 0.0 < theta_bar <= 1.0:
        raise ValueError(f"theta_bar = {theta_bar} must be in (0, 1) (or 1, the limit)")
    c = math.sqrt(ly["lambda_max"] / ly["lambda_min"])
    pb, eps, tb = ly["PB_norm"], ly["eps_lyap"], theta_bar
    kc_min, kr_max = min(k_c), max(k_rho)
    return {
        "E1": 2 * c * pb * sigma_star / (lam_min_K * eps * tb**2) + lo_star / (lam_min_K * tb),
        "E2": 2 * c * pb * sigma_star / (eps * tb),
        "E3": 2 * (kr_max / kc_min + tb) * c * pb * sigma_star / (eps * tb**2)
        + lb_star / (kc_min * tb),
    }


def theorem1_check(
    sc: Scenario,
    log: pd.DataFrame,
    after: float | None = None,
    theta_bars: tuple[float, ...] = THETA_BARS,
) -> dict:
    """Estimate sigma*, l_o*, l_b* from a proposed-controller log and compare the bounds.

    Everything comes from one interval, ``t >= after`` (default: the onset of the sudden
    changes, ``disturbance.step_start``): the inputs' sizes, sigma* = max ||(d sigma_u/dt,
    d sigma_q/dt)|| (the input of (14): finite differences of the true sigma of (12)),
    l_o* = max ||(u_o - u_c, q_o - q_c)|| and l_b* = max ||(d u_o/dt, d q_o/dt)|| (the inputs
    of (11) and (19)), and the observed max ||E_1||, ||E_2||, ||E_3||. The rates are
    differences of the interval's own samples (one-sided at its first one), so nothing
    before it leaks in. The interval holds the sudden changes with their onset and offset, the
    causes of the errors it measures (an interval starting after the offset would hold the
    errors' tails but not their cause), and starts when the initial catch-up transient is
    down to its tail (on the paper scenario ||e|| has entered the 0.05 band before 20 s); that tail,
    the KL terms alpha_i of Lemmas 1-3, is not covered by the bounds, and an error that peaks
    at the interval's first sample (``observed_at_s``) is that tail.
    lambda_min(K) at cruise (k_z = U/Delta is the smallest rate).

    theta_bar is not a free choice: each bound decreases in theta_bar (see
    :func:`theorem1_bounds`), and since the ultimate bound holds for every admissible
    0 < theta_bar < 1, it holds for their infimum, the limit theta_bar -> 1. ``bounds`` and
    ``margin`` are that limit; ``by_theta_bar`` gives the bounds and margins at
    ``theta_bars`` (the paper leaves theta_bar open; the earlier check used 0.5).
    """
    g = sc.gains
    after = sc.disturbance.step_start if after is None else after
    t = log["t"].to_numpy()
    dt = t[1] - t[0]
    m = t >= after
    if m.sum() < 2:
        raise ValueError(f"theorem1_check: fewer than two samples after {after} s")

    def rate(col):
        return np.gradient(log[col].to_numpy()[m], dt)

    sigma_star = float(np.hypot(rate("sigma_u"), rate("sigma_q")).max())
    lo_star = float(np.hypot((log.u_o - log.u_c)[m], (log.q_o - log.q_c)[m]).max())
    lb_star = float(np.hypot(rate("u_o"), rate("q_o")).max())
    ly = lyapunov(g.k1_u, g.k2_u, g.k1_q, g.k2_q)
    lam_K = min(cruise_rates(sc).values())
    # Theorem 1 for the proposed controller: the kinetic gains it acts with (effective_gains)
    eff = effective_gains(sc)
    k_c = (min(eff["u"], 1e300), min(eff["q"], 1e300))
    k_rho = (g.k1_u - k_c[0], g.k1_q - k_c[1])

    def bounds(tb):
        return theorem1_bounds(ly, lam_K, k_c, k_rho, sigma_star, lo_star, lb_star, tb)

    e1 = error_norm(log.x_e, log.z_e, log.theta_e)[m]  # E_1 of Theorem 1 is Fig. 7's ||e||
    e2 = np.sqrt(  # E_2 of (14)
        (log.u_hat - log.u) ** 2
        + (log.sigma_u_hat - log.sigma_u) ** 2
        + (log.q_hat - log.q) ** 2
        + (log.sigma_q_hat - log.sigma_q) ** 2
    )[m]
    e3 = np.hypot(log.u - log.u_o, log.q - log.q_o)[m]  # E_3 of (19)
    errors = {"E1": np.asarray(e1), "E2": np.asarray(e2), "E3": np.asarray(e3)}
    observed = {k: float(e.max()) for k, e in errors.items()}
    observed_at = {k: float(t[m][np.argmax(e)]) for k, e in errors.items()}  # when it peaks
    b = bounds(1.0)
    table = []
    for tb in theta_bars:
        bt = bounds(tb)
        table.append(
            {"theta_bar": tb}
            | {f"bound_{k}": v for k, v in bt.items()}
            | {f"margin_{k}": v / observed[k] for k, v in bt.items()}
        )
    margin = {k: b[k] / observed[k] for k in b}
    return {
        "theta_bar": 1.0,
        "theta_bar_rule": "infimum over 0 < theta_bar < 1: the limit theta_bar -> 1",
        "after_s": after,
        "first_sample_s": float(t[m][0]),
        "until_s": float(t[-1]),
        "sigma_star": sigma_star,
        "lo_star": lo_star,
        "lb_star": lb_star,
        "lambda_min_K": lam_K,
        "bounds": b,
        "observed": observed,
        "observed_at_s": observed_at,
        "margin": margin,
        "smallest_margin_of": min(margin, key=margin.get),
        "by_theta_bar": table,
    }


# -- the simulator cross-check ---------------------------------------------------------------
def cross_check(
    sc: Scenario, periods=(0.04, 0.02, 0.01, 0.005), duration: float = 20.0, rtol: float = 1e-9
) -> tuple[pd.DataFrame, float]:
    """Largest deviation of the fixed-step simulator from python-control's, per period.

    The ESO-based law on ``sc`` without disturbances and unsaturated, over ``duration``
    seconds; the reference
    is :func:`study.sim.interconnect.build_loop` integrated by ``control.input_output_response``
    (RK45 at ``rtol``). Returns the table and the fitted order (the slope of log(deviation)
    against log(period)).
    """
    from study.sim.interconnect import build_loop, loop_initial_state
    from study.sim.simulate import simulate

    quiet = {
        "disturbance.sigma_u": 0.0,
        "disturbance.sigma_w": 0.0,
        "disturbance.sigma_q": 0.0,
        "disturbance.step_u": 0.0,
        "disturbance.step_w": 0.0,
        "disturbance.step_q": 0.0,
        # the python-control interconnect applies the inputs as commanded: the simulator is
        # checked against it unsaturated (a clip is an event, not an O(dt) deviation)
        "bounds.saturate": False,
    }
    sc = sc.with_overrides(quiet)
    loop = build_loop(sc, "eso")
    t_ref = np.linspace(0.0, duration, int(round(duration / 0.04)) + 1)
    ref = ct.input_output_response(
        loop,
        t_ref,
        0,
        loop_initial_state(sc),
        solve_ivp_method="RK45",
        solve_ivp_kwargs={"rtol": rtol, "atol": rtol * 1e-2},
    )
    y_ref = np.asarray(ref.outputs)[:6]  # (6, n)
    rows = []
    for dt in periods:
        run = simulate(
            sc.with_overrides({"simulation.duration": duration, "simulation.dt": dt}), "eso"
        )
        stride = int(round(0.04 / dt))
        ours = run.log[["x", "z", "theta", "u", "w", "q"]].to_numpy()[::stride].T
        dev = np.abs(ours - y_ref)
        rows.append(
            {
                "dt": dt,
                "max_position_dev_m": float(dev[:2].max()),
                "max_theta_dev_rad": float(dev[2].max()),
                "max_speed_dev": float(dev[3:].max()),
            }
        )
    df = pd.DataFrame(rows)
    order = float(np.polyfit(np.log(df.dt), np.log(df.max_position_dev_m), 1)[0])
    return df, order


def gain_sweep(
    sc: Scenario, k_q_values=(0.5, 1.0, 2.0, 4.0, 8.0), duration: float = 60.0
) -> pd.DataFrame:
    """The proposed loop for pitch gains from inside to outside the guideline [1, 2]."""
    from study.sim.metrics import summarise_run
    from study.sim.simulate import simulate

    rows = []
    ratio = sc.governor.lam1_q / sc.governor.lam2_q if sc.governor.lam2_q > 0 else math.inf
    w = sc.gains.k1_q / 2
    for k in k_q_values:
        run = simulate(
            sc.with_overrides(
                {
                    "gains.k_q": k,
                    "gains.kp_q": sc.vehicle.nominal_m_q * k,
                    "simulation.duration": duration,
                }
            ),
            "proposed",
        )
        s = summarise_run(run)
        log = run.log
        rows.append(
            {
                "k_q": k,
                "effective_k_q": k * ratio,
                "within_guideline": bool(w / 10 <= k * ratio <= w / 5),
                "iae_z_e": s.tracking.z_e.iae,
                "iae_theta_e": s.tracking.theta_e.iae,
                "final_norm": s.tracking.final_norm,
                "eso_rel_error_q": s.eso.q.relative,
                "rms_tau_q": float(np.sqrt(np.mean(log.tau_q**2))),
                "tau_q_rms_above_1hz": s.actuator.q.rms_above_1hz,
                "rms_q_tracking": float(np.sqrt(np.mean((log.q - log.q_o) ** 2))),
            }
        )
    return pd.DataFrame(rows)
