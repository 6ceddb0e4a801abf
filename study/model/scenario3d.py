"""3-D scenarios: validated frozen tables loaded from TOML (``study/scenarios3d/*.toml``).

:func:`load_scenario3d` reads a file (or a shipped name) and raises
:class:`~study.model.scenario.ScenarioError` with every bad key or value in one line.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from study.model.path3d import Helix, PathError, WaypointPath, path3d_from_table
from study.model.scenario import MAX_DELAY, ScenarioError
from study.model.vehicle6 import Remus6Params
from study.registry import did_you_mean

__all__ = [
    "Bounds3D",
    "Current",
    "Disturbance3D",
    "Gains3D",
    "Governor3D",
    "Initial3D",
    "LOSS_MODELS3D",
    "Link3D",
    "MPC3D_SOLVERS",
    "Mpc3D",
    "Nominal3D",
    "Scenario3D",
    "Simulation3D",
    "apply_overrides3d",
    "dump_toml3d",
    "load_scenario3d",
    "read_scenario3d",
    "scenario3d_from_dict",
    "scenario3d_key",
    "scenario3d_names",
]

SHIPPED = Path(__file__).resolve().parents[1] / "scenarios3d"


def _f(rule: str = "", default: Any = dataclasses.MISSING) -> Any:
    return field(default=default, metadata={"rule": rule})


@dataclass(frozen=True, slots=True)
class Initial3D:
    """The start: NED position (m), Euler angles (rad), body velocities (m/s, rad/s)."""

    x: float = _f()
    y: float = _f()
    z: float = _f()
    phi: float = _f(default=0.0)
    theta: float = _f(default=0.0)
    psi: float = _f(default=0.0)
    u: float = _f(default=0.0)
    v: float = _f(default=0.0)
    w: float = _f(default=0.0)
    p: float = _f(default=0.0)
    q: float = _f(default=0.0)
    r: float = _f(default=0.0)
    s0: float = _f(default=math.nan)  # NaN: the path point nearest the start


@dataclass(frozen=True, slots=True)
class Current:
    """NED current (m/s), constant, plus a step change at ``step_time``."""

    north: float = _f(default=0.0)
    east: float = _f(default=0.0)
    down: float = _f(default=0.0)
    step_time: float = _f(">=0", math.inf)
    step_north: float = _f(default=0.0)
    step_east: float = _f(default=0.0)
    step_down: float = _f(default=0.0)


@dataclass(frozen=True, slots=True)
class Disturbance3D:
    """Body forces on the surge, pitch and yaw channels (N, N m): constant, a step, noise."""

    force_u: float = _f(default=0.0)
    force_q: float = _f(default=0.0)
    force_r: float = _f(default=0.0)
    step_start: float = _f(">=0", math.inf)
    step_end: float = _f(">=0", math.inf)
    step_u: float = _f(default=0.0)
    step_q: float = _f(default=0.0)
    step_r: float = _f(default=0.0)
    sigma_u: float = _f(">=0", 0.0)  # first-order Gauss-Markov, seeded by simulate3d's seed
    sigma_q: float = _f(">=0", 0.0)
    sigma_r: float = _f(">=0", 0.0)
    tau_gm: float = _f(">0", 10.0)


@dataclass(frozen=True, slots=True)
class Bounds3D:
    """Input bounds (4) and speed bounds (20) per channel."""

    tau_u_min: float = _f()
    tau_u_max: float = _f()
    fin_gain: float = _f(">0")  # |tau_q|, |tau_r| <= fin_gain max(|u|, speed_floor)^2
    speed_floor: float = _f(">0")
    u_lower: float = _f()
    u_upper: float = _f()
    q_max: float = _f(">0")
    r_max: float = _f(">0")


@dataclass(frozen=True, slots=True)
class Gains3D:
    """Guidance (G2)-(G10), law (17), ESO (13) and PI gains."""

    k_x: float = _f(">0")
    k_theta: float = _f(">0")
    k_psi: float = _f(">0")
    delta_v: float = _f(">0")
    delta_h: float = _f(">0")
    k_s: float = _f(">0")
    mu: float = _f(">=0")
    cruise: float = _f(">0")
    flow_filter: float = _f(">0")  # s, the alpha' and beta_c' filters
    k_u: float = _f(">0")
    k_q: float = _f(">0")
    k_r: float = _f(">0")
    eso_u: float = _f(">0")  # rad/s, observer bandwidth: k1 = 2 w, k2 = w^2
    eso_q: float = _f(">0")
    eso_r: float = _f(">0")
    kp_u: float = _f(">=0")
    ki_u: float = _f(">=0")
    kp_q: float = _f(">=0")
    ki_q: float = _f(">=0")
    kp_r: float = _f(">=0")
    ki_r: float = _f(">=0")
    gamma_v: float = _f(">=0")
    gamma_h: float = _f(">=0")
    M_theta: float = _f(">0")
    alos_k_s: float = _f(">0")
    c_v: float = _f(">0", 1.0)  # 1/m^2, the error weights of (G4)-(G5)
    c_h: float = _f(">0", 1.0)


@dataclass(frozen=True, slots=True)
class Governor3D:
    """Weights of (22n) per channel (u, q, r) and the energy bound."""

    lam1_u: float = _f(">=0")
    lam2_u: float = _f(">=0")
    lam1_q: float = _f(">=0")
    lam2_q: float = _f(">=0")
    lam1_r: float = _f(">=0")
    lam2_r: float = _f(">=0")
    e_max: float = _f(">0")


@dataclass(frozen=True, slots=True)
class Nominal3D:
    """What the controllers know of the plant: the diagonal masses."""

    m_u: float = _f(">0")
    m_q: float = _f(">0")
    m_r: float = _f(">0")


LOSS_MODELS3D = ("bernoulli", "gilbert-elliott")


@dataclass(frozen=True, slots=True)
class Link3D:
    """The sensor and actuator links (:mod:`study.model.link`; a perfect link by default).

    Each period the sensor samples the plant (eta and the body velocity over ground), rounds
    each signal to a multiple of its step (0: exact) and sends one packet, which reaches the
    controller ``delay`` periods later unless it is lost (the controller then holds the last
    measurement it received, or with ``on_sensor_loss = "predict"`` moves it one period on);
    the command reaches the actuator in the same period unless it is lost (the actuator then
    holds the last command it received, zero before the first). No
    acknowledgements: the ESO is fed the command sent. Losses are Bernoulli or
    Gilbert-Elliott bursts drawn from ``numpy.random.default_rng((run seed, seed, link))``.
    """

    seed: int = _f(">=0", 0)  # with the run's seed, the loss draws
    quant_position: float = _f(">=0", 0.0)  # m, x, y, z
    quant_angle: float = _f(">=0", 0.0)  # rad, phi, theta, psi
    quant_velocity: float = _f(">=0", 0.0)  # m/s, u, v, w
    quant_rate: float = _f(">=0", 0.0)  # rad/s, p, q, r
    delay: int = _f(">=0", 0)  # periods, sensor to controller
    sensor_loss: float = _f("[0,1)", 0.0)  # long-run share of measurements lost
    actuator_loss: float = _f("[0,1)", 0.0)  # long-run share of commands lost
    loss_model: str = _f("choice", "bernoulli")  # one of LOSS_MODELS3D
    burst: float = _f(">=1", 1.0)  # periods, gilbert-elliott: the mean loss-burst length
    # on a lost measurement: hold the last one, or predict it one period on by (S1) with the
    # ESO's u, q, r (study.sim.loop3d.measure3d)
    on_sensor_loss: str = _f("choice", "hold")


MPC3D_SOLVERS = ("rti", "ipopt")


@dataclass(frozen=True, slots=True)
class Mpc3D:
    """The 3-D MPC (:mod:`study.control.mpc3d`): horizon, weights, back-end settings.

    The paper has no MPC; the defaults are the shipped scenarios' values, whose reasons are
    in their ``[mpc]`` tables (``study/scenarios3d/helix-3d.toml``).
    """

    horizon: int = _f(">0", 10)  # stages
    dt_pred: float = _f(">0", 1.0)  # s, the prediction's step
    w_x: float = _f(">=0", 1.0)  # 1/m^2, along-track error (P3)
    w_y: float = _f(">=0", 3.0)  # 1/m^2, cross-track
    w_z: float = _f(">=0", 3.0)  # 1/m^2, vertical-track
    w_theta: float = _f(">=0", 30.0)  # 1/rad^2, pitch against the approach angle (G2)
    w_psi: float = _f(">=0", 30.0)  # 1/rad^2, heading against the approach angle (G3)
    w_speed: float = _f(">=0", 10.0)  # s^2/m^2, the speed along the path against s'
    w_progress: float = _f(">=0", 10.0)  # s^2/m^2, s' against the cruise speed
    w_tau_u: float = _f(">=0", 0.01)  # 1/N^2, against the steady input -m sigma_hat
    w_tau_q: float = _f(">=0", 0.01)  # 1/(N m)^2
    w_tau_r: float = _f(">=0", 0.01)  # 1/(N m)^2
    beta_speed: float = _f(">0", 0.02)  # m/s, the flow angles' smoothing at rest
    slack_weight: float = _f(">0", 100.0)  # the exact (L1) penalty of the softened rows
    slack_quadratic: float = _f(">0", 1.0)
    slack_scale: float = _f(">0", 100.0)
    regularisation: float = _f(">=0", 1e-6)  # rti: Levenberg term of the Gauss-Newton Hessian
    qp_max_iter: int = _f(">0", 50)  # rti: HPIPM's iteration cap
    qp_inf: float = _f(">0", 1e3)  # rti: the finite stand-in for free bounds
    hpipm_mode: str = _f("choice", "speed_abs")  # rti: HPIPM's preset
    max_iter: int = _f(">0", 100)  # ipopt: IPOPT's cap
    solver: str = _f("choice", "rti")  # one of MPC3D_SOLVERS
    jit: bool = _f("bool", True)  # compile the problem's functions to C where a compiler exists


_CHOICES = {
    "mpc.solver": MPC3D_SOLVERS,
    "mpc.hpipm_mode": ("speed_abs", "speed", "balance", "robust"),
    "link.loss_model": LOSS_MODELS3D,
    "link.on_sensor_loss": ("hold", "predict"),
}


@dataclass(frozen=True, slots=True)
class Simulation3D:
    duration: float = _f(">0")
    dt: float = _f(">0")
    substeps: int = _f(">0")
    band: float = _f(">0")  # m, ||(x_e, y_e, z_e)|| band for "converged"


@dataclass(frozen=True, slots=True)
class Scenario3D:
    """A validated 3-D scenario; ``plant`` is the hidden vehicle (controllers never see it)."""

    name: str
    path: Helix | WaypointPath
    initial: Initial3D
    current: Current
    disturbance: Disturbance3D
    bounds: Bounds3D
    gains: Gains3D
    governor: Governor3D
    nominal: Nominal3D
    simulation: Simulation3D
    plant: Remus6Params
    link: Link3D = Link3D()
    mpc: Mpc3D = Mpc3D()


_TABLES = {
    "initial": Initial3D,
    "current": Current,
    "disturbance": Disturbance3D,
    "bounds": Bounds3D,
    "gains": Gains3D,
    "governor": Governor3D,
    "nominal": Nominal3D,
    "simulation": Simulation3D,
    "link": Link3D,
    "mpc": Mpc3D,
}
_ALL = ("path", "plant", *_TABLES)


def _check_rule(rule: str, v: float) -> bool:
    return {"": True, ">0": v > 0, ">=0": v >= 0, "[0,1)": 0 <= v < 1, ">=1": v >= 1}[rule]


_RULE_WORDS = {">0": "> 0", ">=0": ">= 0", "[0,1)": "a probability in [0, 1)", ">=1": ">= 1"}


def _table(name: str, cls: type, data: Any, errors: list[str]) -> Any:
    if not isinstance(data, dict):
        errors.append(f"[{name}] must be a table")
        return None
    known = {f.name: f for f in fields(cls)}
    n0 = len(errors)
    kw: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            errors.append(f"unknown key {name}.{key}{did_you_mean(key, list(known))}")
            continue
        f = known[key]
        if f.metadata.get("rule") in ("loss_model", "choice"):
            choices = _CHOICES[f"{name}.{key}"]
            if value not in choices:
                errors.append(f"{name}.{key} must be one of {', '.join(choices)}, got {value!r}")
            else:
                kw[key] = value
            continue
        if f.metadata.get("rule") == "bool":
            if not isinstance(value, bool):
                errors.append(f"{name}.{key} must be true or false, got {value!r}")
            else:
                kw[key] = value
            continue
        want_int = f.type == "int"
        if isinstance(value, bool) or not isinstance(value, int | float):
            errors.append(f"{name}.{key} must be a number, got {value!r}")
            continue
        if want_int and not isinstance(value, int):
            errors.append(f"{name}.{key} must be an integer, got {value!r}")
            continue
        v = value if want_int else float(value)
        if math.isnan(v) or (math.isinf(v) and f.metadata.get("rule") != ">=0"):
            errors.append(f"{name}.{key} must be finite, got {value!r}")
            continue
        rule = f.metadata.get("rule", "")
        if not _check_rule(rule, v):
            errors.append(f"{name}.{key} must be {_RULE_WORDS[rule]}, got {value!r}")
            continue
        kw[key] = v
    for f in fields(cls):
        if f.name not in data and f.default is dataclasses.MISSING:
            errors.append(f"missing key {name}.{f.name}")
    if len(errors) > n0:
        return None
    try:
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        errors.append(f"[{name}]: {exc}")
        return None


def _cross_checks(sc: dict[str, Any], errors: list[str]) -> None:
    b, g, gov = sc.get("bounds"), sc.get("gains"), sc.get("governor")
    if b is not None:
        if b.tau_u_min >= b.tau_u_max:
            errors.append(
                f"bounds.tau_u_min {b.tau_u_min} must be < bounds.tau_u_max {b.tau_u_max}"
            )
        if b.u_lower >= b.u_upper:
            errors.append(f"bounds.u_lower {b.u_lower} must be < bounds.u_upper {b.u_upper}")
        if g is not None and not b.u_lower <= g.cruise <= b.u_upper:
            errors.append(f"gains.cruise {g.cruise} must lie in [bounds.u_lower, bounds.u_upper]")
    if gov is not None:
        for ch in "uqr":
            if getattr(gov, f"lam1_{ch}") + getattr(gov, f"lam2_{ch}") <= 0:
                errors.append(f"governor.lam1_{ch} + governor.lam2_{ch} must be > 0")
    d = sc.get("disturbance")
    if d is not None and d.step_end < d.step_start:
        errors.append("disturbance.step_end must be >= disturbance.step_start")
    lk, sim = sc.get("link"), sc.get("simulation")
    if lk is not None:
        if lk.loss_model == "bernoulli" and lk.burst != 1.0:
            errors.append(f'link.burst = {lk.burst} needs link.loss_model = "gilbert-elliott"')
        for side in ("sensor_loss", "actuator_loss"):
            p = getattr(lk, side)
            # Gilbert-Elliott (L1): P(good -> bad) = p / (burst (1 - p)) must be a probability
            if lk.loss_model == "gilbert-elliott" and p > 0 and p / (lk.burst * (1 - p)) > 1:
                errors.append(
                    f"link.{side} = {p} with link.burst = {lk.burst} gives P(good -> bad) > 1"
                )
        if lk.delay > MAX_DELAY:
            errors.append(f"link.delay = {lk.delay} must be <= {MAX_DELAY} periods")
        if sim is not None and lk.delay >= sim.duration / sim.dt:
            errors.append(f"link.delay = {lk.delay} periods must be shorter than the run")


# keys that exist only as overrides (module docstring): current.speed, current.direction
_POLAR = ("current.speed", "current.direction")


def _known_keys(table: str, data: dict[str, Any]) -> list[str] | None:
    """The keys ``table`` takes (for a path: its kind's, from ``data``); None: any."""
    if table in _TABLES:
        return [f.name for f in fields(_TABLES[table])]
    if table == "plant":
        return [f.name for f in fields(Remus6Params)]
    if table == "path":
        from study.model.path3d import PATHS3D

        cls = PATHS3D.get(data.get("path", {}).get("kind"))
        return None if cls is None else ["kind", *(f.name for f in fields(cls) if f.init)]
    return None


def apply_overrides3d(
    data: dict[str, Any], overrides: Mapping[str, Any], errors: list[str]
) -> dict[str, Any]:
    """A copy of parsed TOML ``data`` with dotted-key ``overrides`` applied (module docstring).

    A key that names no table, or a key a table does not have (with the closest one), is
    appended to ``errors`` as ``--set KEY: ...``; values are checked when the copy is built.
    """
    out = copy.deepcopy(data)
    polar = {k: v for k, v in overrides.items() if k in _POLAR}
    for key, value in overrides.items():
        if key in _POLAR:
            continue
        table, _, name = key.partition(".")
        if not name and table in _ALL and isinstance(value, dict):
            out[table] = dict(value)  # a whole table
            continue
        if not name or table not in _ALL:
            hint = did_you_mean(table, list(_ALL)) if name else ""
            errors.append(
                f"--set {key}: expected TABLE.KEY with TABLE one of {', '.join(_ALL)}"
                + (f"; unknown table {table!r}{hint}" if name else "")
            )
            continue
        known = _known_keys(table, out)
        if known is not None and name not in known:
            errors.append(f"--set {key}: unknown key {table}.{name}{did_you_mean(name, known)}")
            continue
        if not isinstance(out.setdefault(table, {}), dict):
            errors.append(f"--set {key}: [{table}] must be a table")
            continue
        out[table][name] = value
    if polar:
        if len(polar) == 1:
            (k,) = polar
            other = _POLAR[1 - _POLAR.index(k)]
            errors.append(f"--set {k}: needs {other} too (together they set the NED current)")
        elif {"current.north", "current.east"} & set(overrides):
            errors.append(
                "--set current.speed/current.direction: they set current.north and "
                "current.east; give one form, not both"
            )
        elif not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in polar.values()
        ):
            errors.append(
                "--set current.speed/current.direction: must be finite numbers, got "
                f"{polar['current.speed']!r}, {polar['current.direction']!r}"
            )
        elif polar["current.speed"] < 0:
            errors.append(f"--set current.speed must be >= 0, got {polar['current.speed']!r}")
        else:
            speed, direction = polar["current.speed"], math.radians(polar["current.direction"])
            cur = out.setdefault("current", {})
            if isinstance(cur, dict):
                cur["north"] = float(speed * math.cos(direction))
                cur["east"] = float(speed * math.sin(direction))
    return out


def scenario3d_from_dict(
    name: str, data: dict[str, Any], overrides: Mapping[str, Any] | None = None
) -> Scenario3D:
    """A :class:`Scenario3D` from parsed TOML with ``overrides`` applied
    (:func:`apply_overrides3d`); every error, the overrides' too, in one line."""
    errors: list[str] = []
    if overrides:
        data = apply_overrides3d(data, overrides, errors)
    for key in data:
        if key == "base":
            errors.append(
                "base: 3-D scenario files do not inherit; copy a shipped one "
                f"(study/scenarios3d/: {', '.join(scenario3d_names())}) and change it"
            )
        elif key not in _ALL:
            errors.append(f"unknown table [{key}]{did_you_mean(key, list(_ALL))}")
    built: dict[str, Any] = {}
    for tname, cls in _TABLES.items():
        if tname not in data:
            if all(f.default is not dataclasses.MISSING for f in fields(cls)):
                built[tname] = cls()
            else:
                errors.append(f"missing table [{tname}]")
            continue
        built[tname] = _table(tname, cls, data[tname], errors)
    if "path" not in data:
        errors.append("missing table [path]")
    else:
        try:
            built["path"] = path3d_from_table(data["path"])
        except PathError as exc:
            errors.append(str(exc))
    plant = data.get("plant", {})
    plant_fields = {f.name for f in fields(Remus6Params)}
    bad = [k for k in plant if k not in plant_fields]
    for k in bad:
        errors.append(f"unknown key plant.{k}{did_you_mean(k, sorted(plant_fields))}")
    if not bad:
        try:
            built["plant"] = Remus6Params(**{k: float(v) for k, v in plant.items()})
        except (TypeError, ValueError) as exc:
            errors.append(str(exc))
    _cross_checks(built, errors)
    if errors:
        where = f"{name} (with --set)" if overrides else name
        head = f"{where}: {len(errors)} error{'s' if len(errors) > 1 else ''}: "
        raise ScenarioError(head + "; ".join(errors))
    return Scenario3D(name=name, **built)


def scenario3d_names() -> list[str]:
    """The shipped 3-D scenarios."""
    return sorted(p.stem for p in SHIPPED.glob("*.toml"))


def read_scenario3d(path: str | Path) -> tuple[str, dict[str, Any]]:
    """The name and parsed TOML of a ``.toml`` file or a shipped name (not yet validated).

    Raises
    ------
    ScenarioError
        One line: an unknown name, a missing or unreadable file, or bad TOML.
    """
    p = Path(path)
    if p.suffix != ".toml" and not p.exists():
        if str(path) not in scenario3d_names():
            raise ScenarioError(
                f"unknown 3-D scenario {str(path)!r}{did_you_mean(str(path), scenario3d_names())}"
                f"; one of {', '.join(scenario3d_names())}"
            )
        p = SHIPPED / f"{path}.toml"
    if not p.is_file():
        raise ScenarioError(f"{p}: not a regular file")
    try:
        data = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: bad TOML ({exc})") from None
    return p.stem, data


def load_scenario3d(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario3D:
    """A scenario from a ``.toml`` file or a shipped name (``helix-3d``, ``survey-3d``).

    Parameters
    ----------
    path : str or Path
        A shipped name (:func:`scenario3d_names`) or a ``.toml`` file.
    overrides : mapping, optional
        Dotted keys and values applied to the file's tables before validation
        (:func:`apply_overrides3d`; ``{"governor.e_max": 35.0, "initial.x": 20}``).

    Raises
    ------
    ScenarioError
        One line: a missing or unreadable file, bad TOML, or every bad key and value (the
        overrides' included, each named).

    Examples
    --------
    >>> load_scenario3d("helix-3d", {"governor.e_max": 35.0}).governor.e_max
    35.0
    """
    name, data = read_scenario3d(path)
    return scenario3d_from_dict(name, data, overrides)


def _resolved(sc: Scenario3D) -> dict[str, Any]:
    """Every value of ``sc`` as plain data (the path by its kind and its own fields)."""
    path = {f.name: getattr(sc.path, f.name) for f in fields(sc.path) if f.init}
    out: dict[str, Any] = {"name": sc.name, "path": [type(sc.path).__name__, path]}
    for table in (*_TABLES, "plant"):
        out[table] = dataclasses.asdict(getattr(sc, table))
    return out


def dump_toml3d(sc: Scenario3D, header: str = "") -> str:
    """The resolved scenario as TOML, every value (:func:`load_scenario3d` reads it back equal).

    ``header`` (lines without ``#``) heads the file as comments.
    """
    from study.model.path3d import PATHS3D
    from study.model.scenario import _toml_value

    kind = next(k for k, c in PATHS3D.items() if isinstance(sc.path, c))
    res = _resolved(sc)
    body = {"path": {"kind": kind, **res["path"][1]}}
    body |= {t: res[t] for t in (*_TABLES, "plant")}
    lines = [f"# {h}" for h in (header or f"resolved 3-D scenario {sc.name!r}").splitlines()]
    for table, values in body.items():
        lines += ["", f"[{table}]"] + [
            f"{k} = {_toml_value(v)}"
            for k, v in values.items()
            if not (isinstance(v, float) and math.isnan(v))  # NaN: a default (initial.s0)
        ]
    return "\n".join(lines) + "\n"


def scenario3d_key(sc: Scenario3D, *extra: object) -> str:
    """A hash of the resolved 3-D scenario, anything else that defines a run, and the code
    version (the 3-D counterpart of :func:`study.model.scenario.scenario_key`)."""
    from solvers import code_version

    h = hashlib.sha256(json.dumps(_resolved(sc), sort_keys=True, default=repr).encode())
    for x in (*extra, code_version()):
        h.update(b"\0" + repr(x).encode())
    return h.hexdigest()[:20]
