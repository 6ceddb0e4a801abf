"""The closed loop: compiled for the built-in controllers, in Python for everything else.

:func:`simulate` runs a scenario with a controller and returns a :class:`Run`. With a built-in
controller (``proposed``, ``eso``, ``pi``) and a compiled governor solver (``exact``, ``pnn``,
``pnn-paper``) the whole loop runs compiled (:func:`study.sim.loop.run_compiled`). Any other
solver (cvxpy, Clarabel, QOCO, a registered one), the MPC, a user's controller, vehicle or path
runs the Python loop, which calls the same step kernels one by one with the Python part in
between. Both give the same log (a test holds them to 1e-9).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from solvers import Problem, Status, make_solver
from study.control.controllers import (
    Controller,
    ControlOutput,
    Measurement,
    OraclePlant,
    controller_setup,
)
from study.control.governor import GovernorStatus, bounds_params, governor_params
from study.control.guidance import (
    Commands,
    GuidanceCommand,
    GuidanceInput,
    GuidanceLaw,
    guidance_params,
    wrap,
)
from study.control.observer import eso_channel_params
from study.errors import StudyError
from study.model.disturbance import disturbance_sequence
from study.model.kinematics import kinetics, rk4_step
from study.model.link import link_losses, quantise
from study.model.path import PathProtocol, path_params
from study.model.scenario import Scenario
from study.model.vehicle import VehicleProtocol, hydrodynamics, vehicle_params
from study.registry import CONTROLLERS, GUIDANCE, PATHS, VEHICLES
from study.sim import guard
from study.sim import loop as lp
from study.sim.guard import UserCodeError, guarded_make, plugin_of
from study.sim.run import Run

__all__ = [
    "LOG_COLUMNS",
    "NotAController",
    "Resolved",
    "Run",
    "loop_params",
    "resolve_controller",
    "simulate",
]

LOG_COLUMNS = (*lp.LOG_COLUMNS, "governor_status")
# a real-time controller's phases (ControlOutput.prep_time_s, ...), after the status columns
PHASE_COLUMNS = ("mpc_prep_time_s", "mpc_feedback_time_s", "mpc_qp_time_s")
# the governor solvers with compiled kernels (the rest run in Python)
COMPILED_SOLVERS = ("exact", "pnn", "pnn-paper")
_CHUNK = 2000  # compiled steps between progress reports


def loop_params(sc: Scenario, solver: str) -> lp.LoopParams:
    """The kernels' record of a scenario (the hidden vehicle included: for the plant only)."""
    g, v, sim = sc.gains, sc.vehicle, sc.simulation
    m_u, m_q = v.nominal_m_u, v.nominal_m_q  # all the controllers know of the plant
    return lp.LoopParams(
        vehicle_params(v),
        path_params(sc.path),
        guidance_params(g, sc.path, sim.dt),
        eso_channel_params(g.k1_u, g.k2_u, m_u, sim.dt),
        eso_channel_params(g.k1_q, g.k2_q, m_q, sim.dt),
        bounds_params(sc.bounds),
        governor_params(sc.governor, g, m_u, m_q, sim.dt, solver),
        g.kp_u,
        g.ki_u,
        g.kp_q,
        g.ki_q,
        m_u,
        m_q,
        sim.dt,
        sim.substeps,
        sc.n_steps,
        lp.link_params(_quant_steps(sc), sc.link.delay, sc.link.on_sensor_loss == "predict"),
    )


def _quant_steps(sc: Scenario) -> tuple[float, ...]:
    """The six steps in the packet's order (x, z, theta, u, w, q:
    :data:`study.model.scenario.SIGNALS`)."""
    return sc.link.quant


def initial_state(sc: Scenario) -> np.ndarray:
    """The loop state at t = 0: the paper's initial vehicle, ESO at (v(0), 0), path at chi0.

    The first measurement (and every packet "sent" before t = 0, for a delayed link) is the
    quantised initial state; the actuator holds zero input until its first command."""
    X = np.zeros(lp.state_width(sc.link.delay))
    i0 = sc.initial
    true = (i0.x, i0.z, i0.theta, i0.u, i0.w, i0.q)
    X[lp.S.TRUE_X : lp.S.TRUE_Q + 1] = true
    measured = [quantise(v, q) for v, q in zip(true, _quant_steps(sc), strict=True)]
    X[: lp.S.CHI] = measured
    X[lp.BUFFER :] = np.tile(measured, sc.link.delay + 1)
    X[lp.S.CHI] = sc.path.chi0
    X[lp.S.U_HAT], X[lp.S.Q_HAT] = i0.u, i0.q
    X[lp.S.U_O], X[lp.S.Q_O] = i0.u, i0.q
    return X


def _labels(log: np.ndarray, status_names: dict[int, str]) -> np.ndarray:
    codes = log[:, lp.L.STATUS_CODE]
    labels = np.full(len(codes), "", dtype=object)
    for code, name in status_names.items():
        labels[codes == code] = name
    return labels


_GOVERNOR_NAMES = {int(s): s.label for s in GovernorStatus}


class NotAController(StudyError, TypeError):
    """A controller object without ``reset(setup)`` and ``step(measurement)``."""


class _PythonGovernor:
    """The proposed controller with a solver that runs in Python (cvxpy, Clarabel, user)."""

    def __init__(self, solver: str, solve_timeout: float | str = "default") -> None:
        from solvers.registry import solver_plugin

        self.name = solver
        self.solver = make_solver(solver, solve_timeout=solve_timeout)
        self.plugin = solver_plugin(solver)
        self.solve = self.solver.solve
        if self.plugin is not None:  # a plug-in's solve under the per-call limit too
            self.solve = guard._timed(self.solve, f"solver {solver!r} solve()", self.plugin)
        self.warm: tuple | None = None

    def control(
        self,
        P: lp.LoopParams,
        X: np.ndarray,
        s: lp.Sensed,
        capture: np.ndarray,
        cmd: Commands | None = None,
    ) -> lp.Control:
        if cmd is None:
            cmd = lp.governor_commands(P, X, s)
        cmd, box, d = lp.governor_pose_with(P, X, s, cmd)
        fields = np.empty(lp.CAPTURE_WIDTH)
        lp.capture_fields(P, X, cmd, box, fields)
        if capture.shape[0]:
            capture[:] = fields
        r0 = r1 = y = math.nan
        it, converged = 0, True
        if lp.governor_needs_solver(box, d):
            sol = self.solve(Problem.two_channel(*fields.tolist()), self.warm)
            if sol.raw_status == "timeout":  # past its limit once, it would stall every period
                raise UserCodeError(
                    f"governor solver {self.name!r} solve()",
                    "exceeded its time limit for one solve; the run is stopped "
                    "(--solve-timeout sets the limit)",
                    self.plugin,
                )
            it = sol.iterations
            if sol.status in (Status.OPTIMAL, Status.INACCURATE, Status.MAX_ITERATIONS):
                r0, r1, y = float(sol.rho[0]), float(sol.rho[1]), float(sol.y)
                converged = sol.status is not Status.MAX_ITERATIONS
                self.warm = (sol.rho, sol.y)
        return lp.governor_apply(P, X, cmd, box, d, r0, r1, y, it, converged)


def _sensed_fields(P: lp.LoopParams, X: np.ndarray, s: lp.Sensed, k: int) -> dict[str, float]:
    """What both a controller's Measurement and a guidance law's input hold: time, the measured
    states, the path point and the errors (5)."""
    x, z, theta, u, w, q = X[: lp.S.CHI].tolist()
    return {
        "t": k * P.dt,
        "dt": P.dt,
        "x": x,
        "z": z,
        "theta": theta,
        "u": u,
        "w": w,
        "q": q,
        "chi": float(X[lp.S.CHI]),
        "x_d": s.pp.x_d,
        "z_d": s.pp.z_d,
        "theta_d": s.pp.theta_d,
        "x_e": s.geo.x_e,
        "z_e": s.geo.z_e,
        "beta": s.geo.beta,
    }


def _measurement(
    P: lp.LoopParams, X: np.ndarray, s: lp.Sensed, k: int, cmd: Commands | None = None
) -> Measurement:
    """What a controller sees: ``cmd`` are a registered guidance law's commands (its pitch
    reference then in ``s.geo.theta_c``), else the LOS (9) without the inner-loop errors."""
    if cmd is None:
        cmd = lp.baseline_commands(P, X, s)
    b = P.bounds
    return Measurement(
        **_sensed_fields(P, X, s, k),
        u_c=cmd.u_c,
        q_c=cmd.q_c,
        theta_c=s.geo.theta_c,
        theta_e=cmd.theta_e,
        u_hat=float(X[lp.S.U_HAT]),
        q_hat=float(X[lp.S.Q_HAT]),
        sigma_u_hat=float(X[lp.S.SIGMA_U_HAT]),
        sigma_q_hat=float(X[lp.S.SIGMA_Q_HAT]),
        u_lower=b.u_lower,
        u_upper=b.u_upper,
        q_lower=s.sb.q_lower,
        q_upper=s.sb.q_upper,
        tau_u_min=b.tau_u_min,
        tau_u_max=b.tau_u_max,
        tau_q_min=s.sb.tau_q_min,
        tau_q_max=s.sb.tau_q_max,
        m_u=P.m_u,
        m_q=P.m_q,
    )


class _UserControl:
    """A :class:`Controller` in the control slot: Measurement in, Control out."""

    def __init__(self, controller: Controller, status_names: dict[int, str]) -> None:
        self.c = controller
        self.names = status_names
        self._codes = {v: k for k, v in status_names.items()}
        self.chi_rate = math.nan
        self.phases = (math.nan, math.nan, math.nan)

    def _call(self) -> str:
        label = getattr(self.c, "name", None) or type(self.c).__name__
        if plugin_of(self.c) is None:
            return f"controller {label!r} ({type(self.c).__name__}) step()"
        return f"controller {self.c._guard_label!r} step()"

    def control(
        self, P: lp.LoopParams, X: np.ndarray, s: lp.Sensed, k: int, cmd: Commands | None = None
    ) -> lp.Control:
        m = _measurement(P, X, s, k, cmd)
        out = self.c.step(m)
        if not isinstance(out, ControlOutput):
            try:
                tau_u, tau_q = out
                out = ControlOutput(float(tau_u), float(tau_q))
            except (TypeError, ValueError):
                raise UserCodeError(
                    self._call(),
                    f"returned {out!r:.80} ({type(out).__name__}); expected a "
                    "study.ControlOutput (tau_u, tau_q, ...) or a pair of numbers (tau_u, tau_q)",
                    plugin_of(self.c),
                ) from None
        try:
            finite = math.isfinite(out.tau_u) and math.isfinite(out.tau_q)
        except TypeError:
            finite = False
        if not finite:  # a NaN torque would be integrated into a NaN state, far from its cause
            raise UserCodeError(
                self._call(),
                f"returned the torques ({out.tau_u!r:.40}, {out.tau_q!r:.40}); expected two "
                "finite numbers",
                plugin_of(self.c),
            )
        self.chi_rate = out.chi_rate
        self.phases = (out.prep_time_s, out.feedback_time_s, out.qp_time_s)
        code = self._codes.get(out.status)
        if code is None:
            code = 100 + len(self.names)
            self.names[code], self._codes[out.status] = out.status, code
        u_c = m.u_c if math.isnan(out.u_c) else out.u_c
        q_c = m.q_c if math.isnan(out.q_c) else out.q_c
        u_o = u_c if math.isnan(out.u_o) else out.u_o
        q_o = q_c if math.isnan(out.q_o) else out.q_o
        return lp.Control(
            tau_u=float(out.tau_u),
            tau_q=float(out.tau_q),
            u_c=u_c,
            q_c=q_c,
            u_o=u_o,
            q_o=q_o,
            theta_e=m.theta_e,
            status=code,
            gap=math.nan,
            iterations=out.iterations,
            y=math.nan,
            energy_active=False,
            slack=float(out.slack),
        )


@dataclass(frozen=True)
class Resolved:
    """A controller as the loop runs it: a compiled kernel or a Python object."""

    label: str
    compiled: lp.CompiledController | None
    obj: Controller | None
    status_column: str | None

    @property
    def uses_governor(self) -> bool:
        return self.compiled is not None and self.compiled.uses_governor


def resolve_controller(
    controller: str | Controller | lp.CompiledController,
    sc: Scenario,
    vehicle: VehicleProtocol | None = None,
) -> Resolved:
    """A registered name or a controller object, ready for the loop.

    A controller that declares ``needs_plant = True`` (the MPC oracle) is handed the plant it
    predicts with through ``attach_plant(plant)``: the simulator's hidden one, or the user's
    ``vehicle``, which must then offer ``symbolic_hydrodynamics`` (CasADi-evaluable).

    Raises
    ------
    study.registry.UnknownName
        For a name no registry entry has.
    NotAController
        For an object that is no controller (a ``TypeError`` too).
    """
    if isinstance(controller, str):
        obj = guarded_make(CONTROLLERS, "controller", CONTROLLERS.check(controller))
        label = controller
    else:
        obj = controller
        label = getattr(controller, "name", type(controller).__name__)
    plugin = plugin_of(obj)
    if plugin is not None and isinstance(obj._guard_obj, lp.CompiledController):
        obj = obj._guard_obj  # a compiled kernel runs in the loop (in the worker process)
    if isinstance(obj, lp.CompiledController):
        return Resolved(label, obj, None, obj.status_column)
    if not (hasattr(obj, "step") and hasattr(obj, "reset")):
        missing = " and ".join(m for m in ("reset", "step") if not hasattr(obj, m))
        head = f"plugin {plugin!r}: " if plugin else ""
        kind = type(obj._guard_obj if plugin else obj).__name__
        raise NotAController(
            f"{head}controller {label!r} ({kind}) has no {missing}(): a controller is a "
            "CompiledController or has reset(setup) and step(measurement)"
        )
    if getattr(obj, "needs_plant", False):
        obj.attach_plant(_plant_for_oracle(sc, vehicle, label))
    return Resolved(label, None, obj, getattr(obj, "status_column", "controller_status"))


def _plant_for_oracle(sc: Scenario, vehicle: VehicleProtocol | None, label: str):
    """The plant an oracle controller predicts with: (masses, hydrodynamics on CasADi)."""
    if vehicle is None:
        vp = vehicle_params(sc.vehicle)

        def hydro(th, u, w, q):
            return hydrodynamics.py_func(vp, th, u, w, q)

        return OraclePlant(vp.m_u, vp.m_w, vp.m_q, hydro)
    if not hasattr(vehicle, "symbolic_hydrodynamics"):
        raise StudyError(
            f"{label} predicts with the plant, and the vehicle {type(vehicle).__name__} has no "
            "symbolic_hydrodynamics(theta, u, w, q) that evaluates on CasADi symbols"
        )
    return OraclePlant(vehicle.m_u, vehicle.m_w, vehicle.m_q, vehicle.symbolic_hydrodynamics)


def simulate(
    sc: Scenario,
    controller: str | Controller = "proposed",
    *,
    solver: str | None = None,
    seed: int | None = None,
    loop: str = "auto",
    capture: bool = False,
    vehicle: VehicleProtocol | None = None,
    path: PathProtocol | None = None,
    progress: Callable[[int, int], None] | None = None,
    solve_timeout: float | str = "default",
    call_timeout: float | None = None,
) -> Run:
    """Run one closed loop.

    Parameters
    ----------
    sc : Scenario
        Plant, path, gains, bounds, governor, run length.
    controller : str or Controller
        ``"proposed"`` (governor + law (17)), ``"eso"`` (law (17) with u_o = u_c), ``"pi"``,
        ``"mpc"``, ``"mpc-oracle"``, or a user's object
        (:class:`study.control.controllers.Controller`).
    solver : str, optional
        The governor's solver (default ``[governor] solver``); any registry name.
    seed : int, optional
        Overrides ``[disturbance] seed``.
    loop : {"auto", "compiled", "python"}
        ``auto`` compiles whenever it can.
    capture : bool
        Record every governor instance (proposed controller).
    vehicle, path : optional
        A user's plant (:class:`study.model.vehicle.VehicleProtocol`) or path
        (:class:`study.model.path.PathProtocol`); both run the Python loop.
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)``.
    solve_timeout : float or "default"
        Wall-clock limit of one governor solve in the Python loop
        (:func:`solvers.make_solver`); a solve past it stops the run with a
        :class:`~study.errors.StudyError`.
    call_timeout : float, optional
        Seconds one call into a plug-in's controller, guidance law, path, vehicle or solver
        may take (default :func:`study.sim.guard.call_timeout`): a run that involves a
        plug-in's entry runs in a worker process that is stopped at the limit
        (:mod:`study.sim.guard`).

    Returns
    -------
    Run
        The log per period, the loop that ran, the solver, the wall time, where it diverged.

    Raises
    ------
    ValueError
        For an unknown controller name or loop mode, or ``loop="compiled"`` where it cannot be.
    study.sim.guard.UserCodeError
        For a user's call that raised, returned the wrong thing or ran past its limit; its
        ``partial`` is the run up to that period.
    """
    if seed is not None:
        sc = sc.replace("disturbance", seed=int(seed))
    if loop not in ("auto", "compiled", "python"):
        raise ValueError(f"loop must be auto, compiled or python, got {loop!r}")
    if isinstance(controller, str) and vehicle is None and path is None and not guard.in_worker():
        plugins = _plugins(sc, controller, solver or sc.governor.solver)
        if plugins:  # a plug-in's code: in a worker process, under the per-call limit
            kwargs = {"solver": solver, "loop": loop, "capture": capture}
            kwargs["solve_timeout"] = solve_timeout
            return guard.run_guarded(
                "study.sim.simulate:simulate",
                (sc, controller),
                kwargs,
                plugins,
                limit=call_timeout,
                progress=progress,
            )
    vehicle = vehicle if vehicle is not None else scenario_vehicle(sc)
    path = path if path is not None else scenario_path(sc)
    guidance = scenario_guidance(sc)
    solver_name = solver or sc.governor.solver
    rc = resolve_controller(controller, sc, vehicle)
    kernel = rc.compiled
    compiled_ok = (
        kernel is not None
        and vehicle is None
        and path is None
        and guidance is None
        and (not kernel.uses_governor or solver_name in COMPILED_SOLVERS)
    )
    if guidance is not None and kernel is not None and kernel.code < 0:
        raise StudyError(
            f"controller {rc.label!r} is a compiled kernel on the built-in guidance; the "
            f"scenario's guidance {sc.gains.guidance!r} runs in Python: use one or the other"
        )
    if loop == "compiled" and not compiled_ok:
        raise ValueError(
            "this run cannot be compiled: a Python solver, controller, vehicle, "
            "path or guidance law needs the Python loop"
        )
    use_compiled = compiled_ok and loop != "python"
    P = loop_params(sc, solver_name if rc.uses_governor else "exact")
    n = sc.n_steps
    dist = exogenous(sc, n)
    X = initial_state(sc)
    log = np.full((n, len(lp.LOG_COLUMNS)), np.nan)
    cap = np.full((n if capture and rc.uses_governor else 0, lp.CAPTURE_WIDTH), np.nan)
    phases = np.full((n, len(PHASE_COLUMNS)), np.nan)
    names = dict(_GOVERNOR_NAMES)
    if kernel is not None and kernel.status_names:
        names.update(kernel.status_names)
    t0 = time.perf_counter()
    failed = None
    if use_compiled:
        k, diverged = 0, False
        while k < n and not diverged:
            k1 = min(n, k + _CHUNK)
            if kernel.code >= 0:  # a built-in: the cached loop
                k, diverged = lp.run_compiled(P, kernel.code, X, dist, log, cap, k, k1)
            else:
                k, diverged = lp.run_steps(P, kernel.kernel, X, dist, log, cap, k, k1)
            if progress is not None:
                progress(k, n)
        done = k
    else:
        try:
            done, diverged = _run_python(
                sc,
                P,
                rc,
                solver_name,
                X,
                dist,
                log,
                cap,
                names,
                vehicle,
                path,
                guidance,
                progress,
                solve_timeout,
                phases,
            )
        except UserCodeError as exc:  # the periods before the failing call are kept
            failed, done, diverged = exc, exc.step or 0, False
            log, phases = log[:done], phases[:done]
            cap = cap[:done] if cap.shape[0] else cap
            n = done
    wall = time.perf_counter() - t0
    diverged_at = done * sc.simulation.dt if diverged else None
    status = _labels(log, names)
    # the log's words: the governor's status (``none`` without one), a controller's own
    labels = {"governor_status": status if rc.uses_governor else np.full(n, "none", object)}
    if rc.status_column is not None and not rc.uses_governor:
        labels[rc.status_column] = status  # mpc_status, or a controller's own labels
    extras = {}
    if np.isfinite(phases).any():  # a real-time controller's phase times
        extras = {c: phases[:, j] for j, c in enumerate(PHASE_COLUMNS)}
    run = Run(
        family="vertical",
        scenario=sc,
        controller=rc.label,
        seed=sc.disturbance.seed,
        loop="compiled" if use_compiled else "python",
        raw=log,
        names=lp.LOG_COLUMNS,
        solver=solver_name if rc.uses_governor else None,
        diverged_at_s=diverged_at,
        wall_s=wall,
        labels=labels,
        extras=extras,
        status_column=rc.status_column,
        capture=cap if cap.shape[0] else None,
    )
    if failed is not None:
        failed.partial = run
        raise failed
    return run


def _plugins(sc: Scenario, controller: str, solver: str) -> list[str]:
    """The plug-in modules whose entries a run names (none: it runs in-process)."""
    from solvers.registry import solver_plugin

    found = [
        CONTROLLERS.plugin(controller),
        GUIDANCE.plugin(sc.gains.guidance),
        PATHS.plugin(sc.path.kind),
        VEHICLES.plugin(sc.vehicle.model),
        solver_plugin(solver) if "solvers.registry" in sys.modules else None,
    ]
    return list(dict.fromkeys(p for p in found if p is not None))


def exogenous(sc: Scenario, n: int) -> np.ndarray:
    """``(n, 5)`` per period: the disturbance (d_u, d_w, d_q) and the links' loss flags
    (measurement lost, command lost), all seeded by the scenario."""
    dist = disturbance_sequence(sc.disturbance, n, sc.simulation.dt)
    return np.hstack((dist, link_losses(sc.link, n, sc.disturbance.seed)))


def scenario_vehicle(sc: Scenario) -> VehicleProtocol | None:
    """The scenario's registered plant (``[vehicle] model``); None for the compiled built-in."""
    model = sc.vehicle.model
    return None if VEHICLES.builtin(model) else guarded_make(VEHICLES, "vehicle", model, sc)


def scenario_guidance(sc: Scenario) -> GuidanceLaw | None:
    """The scenario's registered guidance law (``[gains] guidance``); None for the LOS (9)."""
    name = sc.gains.guidance
    return None if GUIDANCE.builtin(name) else guarded_make(GUIDANCE, "guidance law", name, sc)


def scenario_path(sc: Scenario) -> PathProtocol | None:
    """The scenario's registered path (``[path] kind``); None for the compiled built-ins."""
    kind = sc.path.kind
    return None if PATHS.builtin(kind) else guarded_make(PATHS, "path", kind, sc.path)


class _Guided:
    """A registered guidance law in the loop: its commands as the kernels' ``Commands``."""

    def __init__(self, law: GuidanceLaw, P: lp.LoopParams, X: np.ndarray, sc: Scenario) -> None:
        self.law, self.P, self.X = law, P, X
        self.chi_rate = self.theta_c = math.nan
        law.reset(controller_setup(sc))

    def _commands(self, s: lp.Sensed, k: int, u_hat_e: float, q_hat_e: float) -> Commands:
        X, P = self.X, self.P
        theta = float(X[lp.S.THETA])
        g = GuidanceInput(
            **_sensed_fields(P, X, s, k),
            dtheta_d=s.pp.dtheta_d,
            u_d_star=s.pp.u_d_star,
            v_s=P.guidance.v_s,
            u_hat_e=u_hat_e,
            q_hat_e=q_hat_e,
        )
        out = self.law.commands(g)
        if not isinstance(out, GuidanceCommand):
            plugin = plugin_of(self.law)
            label = self.law._guard_label if plugin else type(self.law).__name__
            raise UserCodeError(
                f"guidance law {label!r} commands()",
                f"returned {out!r:.80} ({type(out).__name__}); expected a "
                "study.control.guidance.GuidanceCommand(u_c, q_c, theta_c, ...)",
                plugin,
            )
        self.chi_rate = float(out.chi_rate)
        self.theta_c = float(out.theta_c)
        theta_e = wrap(theta - self.theta_c)  # (7)
        return Commands(float(out.u_c), float(out.q_c), theta_e, float(out.theta_dot_c))

    def sensed(self, s: lp.Sensed) -> lp.Sensed:
        """``s`` with the law's own pitch reference in place of the LOS angle."""
        return s._replace(geo=s.geo._replace(theta_c=self.theta_c))

    def baseline(self, s: lp.Sensed, k: int) -> Commands:
        """The law's commands without the governor's estimated inner-loop errors."""
        return self._commands(s, k, 0.0, 0.0)

    def governor(self, s: lp.Sensed, k: int) -> Commands:
        """The law's commands with u_hat_e = u_hat - u_o, q_hat_e = q_hat - q_o (7)."""
        X = self.X
        u_e = float(X[lp.S.U_HAT] - X[lp.S.U_O])
        return self._commands(s, k, u_e, float(X[lp.S.Q_HAT] - X[lp.S.Q_O]))


def _run_python(
    sc: Scenario,
    P: lp.LoopParams,
    rc: Resolved,
    solver: str,
    X: np.ndarray,
    dist: np.ndarray,
    log: np.ndarray,
    cap: np.ndarray,
    names: dict,
    vehicle,
    path,
    guidance,
    progress,
    solve_timeout: float | str = "default",
    phases: np.ndarray | None = None,
) -> tuple[int, bool]:
    """The same steps as :func:`study.sim.loop.run_steps`, with Python in the control slot."""
    k = 0  # the period a user call fails in (its setup: 0)
    try:
        empty = np.empty(0)
        user = None
        guide = _Guided(guidance, P, X, sc) if guidance is not None else None

        def row(k):
            return cap[k] if cap.shape[0] else empty

        if rc.uses_governor and solver not in COMPILED_SOLVERS:
            gov = _PythonGovernor(solver, solve_timeout)

            def control(s, k):
                cmd = guide.governor(s, k) if guide is not None else None
                return gov.control(P, X, s, row(k), cmd)
        elif rc.compiled is not None and guide is not None:  # a built-in law on the user's guidance
            code = rc.compiled.code

            def control(s, k):
                if code == lp.PROPOSED:
                    return lp.control_proposed_with(P, X, s, guide.governor(s, k), row(k))
                law = lp.eso_from_commands if code == lp.ESO else lp.pi_from_commands
                return law(P, X, s, guide.baseline(s, k))
        elif rc.compiled is not None:
            kernel = rc.compiled.kernel

            def control(s, k):
                return kernel(P, X, s, row(k))
        else:
            obj = rc.obj
            if hasattr(obj, "status_names"):
                names.update(obj.status_names)
            user = _UserControl(obj, names)
            obj.reset(controller_setup(sc))

            def control(s, k):
                if guide is None:
                    return user.control(P, X, s, k)
                cmd = guide.baseline(s, k)
                return user.control(P, X, guide.sensed(s), k, cmd)

        n = P.n_steps
        v = P.vehicle
        report = max(1, n // 50)
        for k in range(n):
            lp.measure(P, X, k, dist[k, 3] != 0.0)
            pp = path.point(float(X[lp.S.CHI])) if path is not None else None
            s = lp.sense(P, X) if pp is None else lp.sense_at(P, X, pp)
            t0 = time.perf_counter()
            c = control(s, k)
            ctime = time.perf_counter() - t0
            if user is not None and phases is not None:
                phases[k] = user.phases
            if guide is not None:  # the log's theta_c is the law's own reference
                s = guide.sensed(s)
            tau_u, tau_q = lp.actuate(P, s, c.tau_u, c.tau_q)
            a_u, a_q = lp.deliver(X, tau_u, tau_q, dist[k, 4] != 0.0)
            chi_rate = user.chi_rate if user is not None else math.nan
            if guide is not None and not math.isnan(guide.chi_rate):
                chi_rate = guide.chi_rate  # the guidance law moves the path parameter itself
            true = X[lp.S.TRUE_X : lp.S.TRUE_Q + 1].tolist()
            if vehicle is None:
                f_u, _, f_q = hydrodynamics(v, *true[2:])
                masses = (v.m_u, v.m_q)
            else:
                f_u, _, f_q = vehicle.hydrodynamics(*true[2:])
                masses = (vehicle.m_u, vehicle.m_q)
            lp.write_log(
                P, log[k], k, X, s, c, a_u, a_q, tau_u, tau_q, dist[k], ctime, f_u, f_q, *masses
            )
            if vehicle is None:
                ok = lp.advance(P, X, s, tau_u, tau_q, a_u, a_q, dist[k], chi_rate)
            else:
                lp.advance_controller(P, X, s, tau_u, tau_q, chi_rate)
                ok = lp.set_plant_state(X, _rk4_user(vehicle, tuple(true), P, a_u, a_q, dist[k]))
            if progress is not None and (k % report == 0 or k == n - 1):
                progress(k + 1, n)
            if not ok:
                return k + 1, True
        return n, False
    except UserCodeError as exc:  # the periods before it are the partial run
        raise exc.at_step(k, k * P.dt) from None


def _rk4_user(
    vehicle: VehicleProtocol, s: tuple, P: lp.LoopParams, tau_u: float, tau_q: float, d: np.ndarray
) -> tuple:
    """RK4 over one period for a user's vehicle, through the same kinetics (1)-(2)."""
    d_u, d_w, d_q = float(d[0]), float(d[1]), float(d[2])

    def f(x: np.ndarray) -> np.ndarray:
        fu, fw, fq = vehicle.hydrodynamics(x[2], x[3], x[4], x[5])
        m_u, m_w, m_q = vehicle.m_u, vehicle.m_w, vehicle.m_q
        return np.array(kinetics(x, fu, fw, fq, m_u, m_w, m_q, tau_u, tau_q, d_u, d_w, d_q))

    h = P.dt / P.substeps
    x = np.array(s, dtype=float)
    for _ in range(P.substeps):
        x = rk4_step(f, x, h)
    return tuple(x.tolist())
