"""Scenario files: TOML tables loaded into frozen dataclasses, validated before any work.

A scenario names another with ``base = "NAME"`` (a shipped scenario) or ``base = "x.toml"``
(a file, relative to the including file's folder) and overrides only the keys it gives, table by
table. ``--set table.key=value`` overrides apply last. Every value is checked at load: its type,
that it is finite, its range (positive masses, ``dt > 0``, ``dt <= duration``, a step count under
:data:`MAX_STEPS`, an ``epsilon`` the network's kernel can take, ...). A failure raises
:class:`ScenarioError`, whose one-line message names the file and the key.

:func:`dump_toml` writes the resolved scenario (every value after inheritance and overrides),
and :func:`scenario_key` hashes it with the code version: what a run ran, and the key of
resumable studies.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import stat
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field
from pathlib import Path
from typing import Any

from study.errors import StudyError
from study.registry import GUIDANCE, PATHS, VEHICLES, did_you_mean

__all__ = [
    "MAX_STEPS",
    "Bounds",
    "Disturbance",
    "Gains",
    "GovernorSettings",
    "Initial",
    "Link",
    "MpcSettings",
    "PathSpec",
    "Scenario",
    "ScenarioError",
    "SimulationSettings",
    "Vehicle",
    "apply_overrides",
    "dump_toml",
    "load_scenario",
    "parse_overrides",
    "scenario_key",
    "scenario_names",
]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
# Control periods a run may have: 2e6 is 5.5 h at 100 Hz and a 0.8 GB log; beyond it a typing
# slip (duration = 1e7) would allocate tens of GB before failing.
MAX_STEPS = 2_000_000
# MPC prediction steps: 500 is 250 s at the 0.5 s grid, far past any useful horizon here; the
# NLP grows with it (a horizon of 1e6 builds gigabytes before the first period).
MAX_HORIZON = 500
# Euler steps of the PNN one control period may give (dt / epsilon / h): the kernel's loop
# counter and the run time stay bounded.
MAX_PNN_BUDGET = 1_000_000
_SEED_MAX = 2**63
# Sensor-to-controller delay a scenario may ask for, in control periods: 100 is 1 s at 100 Hz,
# five times the fastest loop's time constant; the loop keeps this many past packets.
MAX_DELAY = 100


class ScenarioError(StudyError):
    """A scenario that cannot be loaded; the message names the file and the key.

    One load reports every error it finds: ``lines`` holds a one-line summary first, then one
    line per error (the command line prints them all); the message itself is one line.
    """

    def __init__(self, message: str, lines: list[str] | None = None) -> None:
        super().__init__(message)
        self.lines = list(lines) if lines else [message]


class _Errors:
    """The errors of one scenario load, gathered so that all are reported at once."""

    def __init__(self, source: str) -> None:
        self.source, self.items = source, []

    def add(self, message: str) -> None:
        if message not in self.items:
            self.items.append(message)

    def check(self, fn, *args: Any) -> Any:
        """``fn(*args)``; a :class:`ScenarioError` it raises is recorded (returns None)."""
        try:
            return fn(*args)
        except ScenarioError as exc:
            for line in exc.lines if len(exc.lines) == 1 else exc.lines[1:]:
                self.add(line)
            return None

    def raise_any(self) -> None:
        """Raise one :class:`ScenarioError` with every error recorded, if any."""
        if len(self.items) == 1:
            raise ScenarioError(self.items[0])
        if self.items:
            n = len(self.items)
            own = f"{self.source}: "
            short = [m.removeprefix(own) for m in self.items]
            raise ScenarioError(
                f"{self.source}: {n} errors: " + "; ".join(short),
                [f"{self.source}: {n} errors (each below)", *self.items],
            )


def _f(rule: str, unit: str = "", default: Any = MISSING) -> Any:
    """A dataclass field with its validation rule and unit."""
    meta = {"rule": rule, "unit": unit}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Vehicle:
    """Hidden plant parameters (SI units) and the nominal masses the controllers see.

    Hydrodynamics of (2) (see :mod:`study.model.vehicle`)::

        f_u = -m_w w q + X_uu u|u| - (W - B) sin(theta)
        f_w =  Z_uq u q + Z_ww w|w| + Z_uw u w + (W - B) cos(theta)
        f_q =  M_uw u w + M_uq u q + M_qq q|q| - BG_W sin(theta)
    """

    label: str = _f("str")  # what the model is, e.g. "REMUS 100-like, hypothetical trim"
    m_u: float = _f("positive", "kg")  # surge mass incl. added mass
    m_w: float = _f("positive", "kg")  # heave mass incl. added mass
    m_q: float = _f("positive", "kg m^2")  # pitch inertia incl. added inertia
    X_uu: float = _f("nonpositive", "kg/m")  # surge quadratic drag
    Z_ww: float = _f("nonpositive", "kg/m")  # heave cross-flow drag
    Z_uw: float = _f("finite", "kg/m")  # heave body and fin lift
    Z_uq: float = _f("finite", "kg")  # heave u q term: rigid-body Coriolis m, added mass, fins
    M_qq: float = _f("nonpositive", "kg m^2")  # pitch cross-flow drag
    M_uw: float = _f("finite", "kg")  # pitch Munk plus lift moment
    M_uq: float = _f("finite", "kg m")  # pitch fin damping
    BG_W: float = _f("finite", "N m")  # restoring moment coefficient z_G W
    W_minus_B: float = _f("finite", "N")  # net weight; 0 = neutral buoyancy
    nominal_m_u: float = _f("positive", "kg")  # what the controllers believe m_u is
    nominal_m_q: float = _f("positive", "kg m^2")  # what the controllers believe m_q is
    # the plant's model: a registered vehicle (study.registry.VEHICLES); the built-in integrates
    # the equations above compiled
    model: str = _f("vehicle_model", "", "remus-vertical")


@dataclass(frozen=True)
class PathSpec:
    """The desired path ``x_d = chi``, ``z_d(chi)`` (z down) and its update speed."""

    kind: str = _f("path_kind")  # polynomial | line | sine, or a registered path
    coefficients: tuple[float, ...] = _f("floats", "m", ())  # z_d = sum c_k chi^k
    depth: float = _f("finite", "m", 0.0)  # line and sine
    slope: float = _f("finite", "", 0.0)  # line
    amplitude: float = _f("finite", "m", 0.0)  # sine
    wavelength: float = _f("positive", "m", 1.0)  # sine
    speed: float = _f("positive", "1/s", 0.2)  # v_s, path-update speed (chi/s)
    chi0: float = _f("finite", "m", 0.0)  # initial path parameter


@dataclass(frozen=True)
class Disturbance:
    """Band-limited Gauss-Markov processes per channel plus sudden changes in a window.

    The changes' shape is :func:`study.model.disturbance.sudden_change_envelope`.
    """

    seed: int = _f("seed")
    tau_u: float = _f("positive", "s")  # Gauss-Markov correlation time, surge
    sigma_u: float = _f("nonnegative", "N")  # stationary standard deviation, surge
    tau_w: float = _f("positive", "s")
    sigma_w: float = _f("nonnegative", "N")
    tau_q: float = _f("positive", "s")
    sigma_q: float = _f("nonnegative", "N m")
    band: float = _f("nonnegative", "s")  # second shaping stage's time constant (0: none)
    step_start: float = _f("nonnegative", "s")  # sudden-change window start
    step_end: float = _f("nonnegative", "s")  # ... end
    step_u: float = _f("finite", "N")  # added in the window
    step_w: float = _f("finite", "N")
    step_q: float = _f("finite", "N m")
    # raised-cosine onset and offset of the sudden changes, inside the window (0: a hard step,
    # the value of a file that does not give it)
    step_ramp: float = _f("nonnegative", "s", 0.0)


@dataclass(frozen=True)
class Initial:
    """The vehicle's initial state."""

    x: float = _f("finite", "m")
    z: float = _f("finite", "m")
    theta: float = _f("finite", "rad")
    u: float = _f("finite", "m/s")
    w: float = _f("finite", "m/s")
    q: float = _f("finite", "rad/s")


@dataclass(frozen=True)
class Bounds:
    """Velocity bounds (20) and input bounds (4); the pitch ones grow with speed."""

    u_upper: float = _f("finite", "m/s")
    u_lower: float = _f("finite", "m/s")
    q_gain: float = _f("positive", "s/m")  # q_upper = q_gain (s^2 + s), s the speed below
    tau_u_max: float = _f("finite", "N")
    tau_u_min: float = _f("finite", "N")
    tau_q_gain: float = _f("positive", "N s/m")  # tau_q_max = tau_q_gain (s^2 + s)
    speed_floor: float = _f("nonnegative", "m/s")  # s = max(|u|, speed_floor)
    as_printed: bool = _f("bool")  # True: s = u exactly as printed (bounds vanish at rest)
    saturate: bool = _f("bool")  # True: the actuator clips tau to its bounds


@dataclass(frozen=True)
class Gains:
    """Guidance, kinetic, observer and baseline gains; how theta_dot_c is obtained."""

    k_x: float = _f("positive", "1/s")
    k_theta: float = _f("positive", "1/s")
    delta: float = _f("positive", "m")  # look-ahead distance
    k_chi: float = _f("positive", "1/s")
    mu: float = _f("positive", "")
    k_u: float = _f("positive", "1/s")
    k_q: float = _f("positive", "1/s")
    k1_u: float = _f("positive", "1/s")
    k2_u: float = _f("positive", "1/s^2")
    k1_q: float = _f("positive", "1/s")
    k2_q: float = _f("positive", "1/s^2")
    kp_u: float = _f("nonnegative", "kg/s")  # PI baseline
    ki_u: float = _f("nonnegative", "kg/s^2")
    kp_q: float = _f("nonnegative", "kg m^2/s")
    ki_q: float = _f("nonnegative", "kg m^2/s^2")
    theta_dot_mode: str = _f("theta_dot_mode")  # analytic | dirty
    beta_filter: float = _f("positive", "s")  # analytic: time constant of the beta_dot filter
    theta_dot_filter: float = _f("positive", "s")  # dirty: time constant of d/dt theta_c
    # the guidance law: "los" is (5)-(9) compiled; a registered one (study.registry.GUIDANCE)
    guidance: str = _f("guidance_law", "", "los")


@dataclass(frozen=True)
class GovernorSettings:
    """The reference governor (22) and its solver."""

    solver: str = _f("str")
    lam1_u: float = _f("nonnegative", "")
    lam2_u: float = _f("nonnegative", "")
    lam1_q: float = _f("nonnegative", "")
    lam2_q: float = _f("nonnegative", "")
    e_max: float = _f("finite", "J")
    epsilon: float = _f("positive", "s")  # PNN time constant
    warm: bool = _f("bool")  # carry the network state over steps (the paper's running network)


@dataclass(frozen=True)
class SimulationSettings:
    duration: float = _f("positive", "s")
    dt: float = _f("positive", "s")  # control period
    substeps: int = _f("int_positive")  # RK4 steps per period


@dataclass(frozen=True)
class MpcSettings:
    """Nonlinear MPC path following (:mod:`study.control.mpc`); each value's reason in the TOML."""

    horizon: int = _f("int_positive", "", 10)  # prediction steps (every back-end)
    dt_pred: float = _f("positive", "s", 0.5)  # prediction sampling period
    w_x: float = _f("nonnegative", "1/m^2", 1.0)  # along-track error weight
    w_z: float = _f("nonnegative", "1/m^2", 100.0)  # cross-track error weight
    w_theta: float = _f("nonnegative", "1/rad^2", 1.0)  # flight-path angle error weight
    w_progress: float = _f("nonnegative", "s^2/m^2", 10.0)  # (chi_dot - v_s)^2 weight
    w_speed: float = _f("nonnegative", "s^2/m^2", 10.0)  # along-path speed - u_d* chi_dot
    u_min: float = _f("finite", "m/s", 0.0)  # the MPC's own lower surge bound (with u_lower)
    w_tau_u: float = _f("nonnegative", "1/N^2", 0.01)  # inputs less the steady input
    w_tau_q: float = _f("nonnegative", "1/(N m)^2", 0.01)
    slack_weight: float = _f("positive", "", 100.0)  # exact (L1) penalty on the slacks
    slack_quadratic: float = _f("nonnegative", "", 1.0)  # a unit quadratic on the slacks
    slack_scale: float = _f("positive", "", 100.0)  # softened rows: violation x this = slack
    beta_speed: float = _f("positive", "m/s", 0.02)  # u kept off zero in beta = atan2(w, u)
    delta: float = _f("positive", "m", 2.0)  # look-ahead of the approach angle atan(z_e/delta)
    solver: str = _f("mpc_solver", "", "rti")  # rti | ipopt | realtime | fatrop | acados
    max_iter: int = _f("int_positive", "", 100)  # ipopt: iterations (the reference)
    rt_max_iter: int = _f("int_positive", "", 10)  # realtime: IPOPT iteration cap
    jit: bool = _f("bool", "", True)  # ipopt, realtime: compile the problem's functions to C
    regularisation: float = _f("nonnegative", "", 1e-6)  # rti: added to the Gauss-Newton H
    qp_max_iter: int = _f("int_positive", "", 50)  # rti: HPIPM iteration cap
    qp_inf: float = _f("positive", "", 1e3)  # rti: what HPIPM gets for an infinite bound
    hpipm_mode: str = _f("hpipm_mode", "", "speed_abs")  # rti: HPIPM's preset
    fatrop_max_iter: int = _f("int_positive", "", 10)  # fatrop: iteration cap
    fatrop_tol: float = _f("positive", "", 1e-6)  # fatrop: its convergence tolerance
    fatrop_mu_init: float = _f("positive", "", 1e-5)  # fatrop: the warm start's barrier
    fatrop_bound_push: float = _f("positive", "", 1e-6)  # fatrop: how far inside the bounds
    acados_qp_mu0: float = _f("positive", "", 10.0)  # acados: HPIPM's initial barrier
    acados_cond_n: int = _f("int_positive", "", 2)  # acados: stages after partial condensing


@dataclass(frozen=True)
class Link:
    """The sensor and actuator links: quantisation, delay and packet loss (none by default).

    Each period the sensor samples the plant, rounds each signal to the nearest multiple of its
    step (0: exact) and sends one packet, which reaches the controller ``delay`` periods later
    unless it is lost; the controller's command reaches the actuator in the same period unless
    it is lost. On a lost measurement the controller holds the last one it received
    (``on_sensor_loss = "hold"``) or predicts it one period on: the kinematics (1) from its
    last state, u and q from the ESO's estimates, w held (``"predict"``); on a lost command the
    actuator holds the last input it applied (zero before the first). Neither end
    is told of a loss (no acknowledgements): the ESO is fed the input the controller sent.
    Losses are Bernoulli or Gilbert-Elliott bursts (:mod:`study.model.link`), drawn from the
    disturbance seed and ``seed``. The paper leaves this as future work; the defaults are a
    perfect link, which gives the earlier runs sample for sample.
    """

    seed: int = _f("seed", "", 0)  # added to the disturbance seed for the loss draws
    quant_x: float = _f("nonnegative", "m", 0.0)  # quantisation step of each measured signal
    quant_z: float = _f("nonnegative", "m", 0.0)
    quant_theta: float = _f("nonnegative", "rad", 0.0)
    quant_u: float = _f("nonnegative", "m/s", 0.0)
    quant_w: float = _f("nonnegative", "m/s", 0.0)
    quant_q: float = _f("nonnegative", "rad/s", 0.0)
    delay: int = _f("int_nonnegative", "periods", 0)  # sensor-to-controller delay
    sensor_loss: float = _f("probability", "", 0.0)  # long-run share of measurements lost
    actuator_loss: float = _f("probability", "", 0.0)  # long-run share of commands lost
    loss_model: str = _f("loss_model", "", "bernoulli")  # bernoulli | gilbert-elliott
    burst: float = _f("at_least_one", "periods", 1.0)  # gilbert-elliott: mean loss-burst length
    on_sensor_loss: str = _f("on_loss", "", "hold")  # hold | predict


@dataclass(frozen=True)
class Scenario:
    name: str
    vehicle: Vehicle
    path: PathSpec
    disturbance: Disturbance
    initial: Initial
    bounds: Bounds
    gains: Gains
    governor: GovernorSettings
    simulation: SimulationSettings
    mpc: MpcSettings = MpcSettings()
    link: Link = Link()

    @property
    def n_steps(self) -> int:
        """Control periods of a run, the initial instant included."""
        return int(round(self.simulation.duration / self.simulation.dt)) + 1

    def replace(self, table: str, **changes: Any) -> Scenario:
        """A copy with keys of one table changed, validated like a file.

        Raises
        ------
        ScenarioError
            For a table or key that does not exist or a value out of range.
        """
        if table not in _TABLES:
            raise ScenarioError(f"<{self.name}>: unknown table [{table}]")
        data = _as_dict(self)
        for key, value in changes.items():
            if key not in data[table]:
                raise ScenarioError(f"<{self.name}>: unknown key {table}.{key}")
            data[table][key] = list(value) if isinstance(value, tuple) else value
        return _build(self.name, data, f"<{self.name}>")

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A copy with dotted keys (``"vehicle.BG_W": 1.5``) changed, validated."""
        data = _as_dict(self)
        apply_overrides(data, overrides, f"<{self.name}>")
        return _build(self.name, data, f"<{self.name}>")


_TABLES: dict[str, type] = {
    "vehicle": Vehicle,
    "path": PathSpec,
    "disturbance": Disturbance,
    "initial": Initial,
    "bounds": Bounds,
    "gains": Gains,
    "governor": GovernorSettings,
    "simulation": SimulationSettings,
    "mpc": MpcSettings,
    "link": Link,
}
_PATH_KEYS = {
    "polynomial": {"coefficients"},
    "line": {"depth", "slope"},
    "sine": {"depth", "amplitude", "wavelength"},
}
_COMMON_PATH_KEYS = {"kind", "speed", "chi0"}
_CHOICES = {
    "theta_dot_mode": ("analytic", "dirty"),
    "mpc_solver": ("rti", "ipopt", "realtime", "fatrop", "acados"),
    "hpipm_mode": ("speed", "speed_abs", "balance", "robust"),
    "loss_model": ("bernoulli", "gilbert-elliott"),
    "on_loss": ("hold", "predict"),
}
_OPTIONAL_TABLES = {"mpc", "link"}
# rules whose values are registry names (plugins may add to them)
_REGISTERED = {"path_kind": PATHS, "vehicle_model": VEHICLES, "guidance_law": GUIDANCE}


def scenario_names() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


# A scenario file larger than this is not one (the shipped ones are under 10 kB): refused before
# reading, so /dev/zero or a huge file cannot fill the memory.
MAX_SCENARIO_BYTES = 1 << 20


def _read(path: Path) -> dict:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ScenarioError(f"{path}: is a folder, not a scenario file")
    if not stat.S_ISREG(st.st_mode):
        raise ScenarioError(f"{path}: is not a regular file (a device or a FIFO)")
    if st.st_size > MAX_SCENARIO_BYTES:
        raise ScenarioError(
            f"{path}: {st.st_size} bytes, more than a scenario's {MAX_SCENARIO_BYTES}"
        )
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a folder, not a scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None


def scenario_files(ref: str) -> tuple[Path, ...]:
    """The files a scenario reference reads: the file itself and its ``base`` chain (a shipped
    name's file included), for the outputs that must not overwrite them."""
    out: list[Path] = []
    path = _resolve(ref)
    while path.resolve() not in out:
        out.append(path.resolve())
        base = _read(path).get("base")
        if not isinstance(base, str) or not base:
            break
        path = _resolve(base, relative_to=path.parent)
    return tuple(out)


def _is_file_ref(ref: str) -> bool:
    return ref.endswith(".toml") or "/" in ref or os.sep in ref


def _resolve(ref: str, relative_to: Path | None = None) -> Path:
    """A shipped scenario by name, or a file (relative to ``relative_to`` when given)."""
    if _is_file_ref(ref):
        p = Path(ref)
        if relative_to is not None and not p.is_absolute():
            p = relative_to / p
        return p
    shipped = SCENARIO_DIR / f"{ref}.toml"
    if not shipped.is_file():
        raise ScenarioError(
            f"unknown scenario {ref!r}{did_you_mean(ref, scenario_names())}; shipped: "
            f"{', '.join(scenario_names())} (a file must end in .toml)"
        )
    return shipped


def _merged(path: Path, seen: tuple[Path, ...] = (), errors: _Errors | None = None) -> dict:
    """The file's tables over its ``base`` chain's; a table that is not one is recorded in
    ``errors`` (and left out) when given, else raised."""
    own = errors is None
    errors = errors if errors is not None else _Errors(str(path))
    if path.resolve() in seen:
        raise ScenarioError(f"{path}: base chain loops back to itself")
    data = _read(path)
    base = data.pop("base", None)
    for table, body in list(data.items()):
        if table not in _TABLES:
            errors.add(f"{path}: unknown table [{table}]{did_you_mean(table, list(_TABLES))}")
            del data[table]
        elif not isinstance(body, dict):
            errors.add(f"{path}: {table} must be a table")
            del data[table]
    if base is not None and (not isinstance(base, str) or not base):
        errors.add(f"{path}: base must be a scenario name or a .toml file")
        base = None
    if base is None:
        if own:
            errors.raise_any()
        return data
    parent = _resolve(base, relative_to=path.parent)
    merged = _merged(parent, (*seen, path.resolve()), errors)
    if own:
        errors.raise_any()
    for table, body in data.items():
        old_kind = merged.get("path", {}).get("kind")
        if table == "path" and "kind" in body and body["kind"] != old_kind:
            merged["path"] = dict(body)  # a new path kind replaces the old path whole
        else:
            merged.setdefault(table, {}).update(body)
    return merged


def _check(source: str, where: str, rule: str, value: Any) -> Any:
    """One value against its rule; returns it coerced (int -> float where a float is meant)."""

    def fail(what: str):
        raise ScenarioError(f"{source}: {where} must be {what}, got {value!r}")

    if rule == "bool":
        if not isinstance(value, bool):
            fail("true or false")
        return value
    if rule in _REGISTERED:
        if not isinstance(value, str) or value not in _REGISTERED[rule]:
            names = list(_REGISTERED[rule].names())
            hint = did_you_mean(value, names) if isinstance(value, str) else ""
            fail(f"one of {', '.join(names)}{hint} (or a registered name)")
        return value
    if rule in ("str", *_CHOICES):
        if not isinstance(value, str) or not value:
            fail("a non-empty string")
        if rule in _CHOICES and value not in _CHOICES[rule]:
            fail("one of " + ", ".join(_CHOICES[rule]))
        return value
    if rule in ("int_positive", "int_nonnegative", "seed"):
        if isinstance(value, bool) or not isinstance(value, int):
            fail("an integer")
        if rule == "int_positive" and value < 1:
            fail("an integer >= 1")
        if rule == "int_nonnegative" and value < 0:
            fail("an integer >= 0")
        if rule == "seed" and not 0 <= value < _SEED_MAX:
            fail("an integer in [0, 2^63)")
        return value
    if rule == "floats":
        if not isinstance(value, list | tuple) or not value:
            fail("a non-empty list of numbers")
        return tuple(_check(source, f"{where}[{i}]", "finite", v) for i, v in enumerate(value))
    if isinstance(value, bool) or not isinstance(value, int | float):
        fail("a number")
    value = float(value)
    if not math.isfinite(value):
        fail("finite")
    if rule == "positive" and not value > 0:
        fail("> 0")
    if rule == "nonnegative" and not value >= 0:
        fail(">= 0")
    if rule == "nonpositive" and not value <= 0:
        fail("<= 0 (a damping coefficient)")
    if rule == "probability" and not 0 <= value < 1:
        fail("a probability in [0, 1)")
    if rule == "at_least_one" and not value >= 1:
        fail(">= 1")
    return value


def apply_overrides(
    data: dict, overrides: Mapping[str, Any], source: str, errors: _Errors | None = None
) -> None:
    """Apply dotted-key overrides (``{"vehicle.BG_W": 1.5}``) to merged TOML data in place.

    A key naming a whole table (``"path"``) with a table as value replaces that table. A key
    whose table does not exist is recorded in ``errors`` when given, else raised.
    """
    for key, value in overrides.items():
        table, _, name = key.partition(".")
        if not name and table in _TABLES and isinstance(value, dict):
            data[table] = dict(value)  # a whole table (a campaign's choice of paths)
            continue
        if not name or table not in _TABLES:
            hint = did_you_mean(table, list(_TABLES)) if name else ""
            msg = (
                f"{source}: --set {key}: unknown table {table!r}{hint}; expected TABLE.KEY "
                f"with TABLE one of {', '.join(_TABLES)}"
                if name
                else f"{source}: --set {key}: expected TABLE.KEY with TABLE one of "
                f"{', '.join(_TABLES)}"
            )
            if errors is None:
                raise ScenarioError(msg)
            errors.add(msg)
            continue
        if table == "path" and name == "kind" and value != data.get("path", {}).get("kind"):
            data["path"] = {k: v for k, v in data.get("path", {}).items() if k in _COMMON_PATH_KEYS}
        data.setdefault(table, {})[name] = value


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """``["a.b=1.5", "path.kind=line"]`` as ``{"a.b": 1.5, "path.kind": "line"}``.

    Each value is read as a TOML value (numbers, booleans, quoted strings, lists); a bare word
    that is not one is taken as a string. A number with an underscore is refused: TOML reads
    ``3_1.4`` as 31.4, which on a command line is more likely a slip than a digit group.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ScenarioError(f"--set {item!r}: expected TABLE.KEY=VALUE")
        text = text.strip()
        if (
            "_" in text
            and text.replace("_", "")
            .replace(".", "")
            .replace("e", "")
            .replace("-", "")
            .replace("+", "")
            .isdigit()
        ):
            raise ScenarioError(
                f"--set {key}: {text!r}: write numbers without underscores "
                "(TOML reads 3_1.4 as 31.4)"
            )
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            if (
                not text
                or not text.replace("-", "").replace("_", "").isalnum()
                or (text[0].isdigit() or text[0] in "+-.")
            ):
                raise ScenarioError(f"--set {key}: {text!r} is not a TOML value") from None
            value = text
        out[key] = value
    return out


def _build(name: str, data: dict, source: str, errors: _Errors | None = None) -> Scenario:
    """The scenario of merged TOML ``data``; raises one :class:`ScenarioError` naming every
    bad key and value (the checks across values run once every value passes its own)."""
    errors = errors if errors is not None else _Errors(source)
    tables = {}
    for table, cls in _TABLES.items():
        body = dict(data.get(table, {}))
        if table in _OPTIONAL_TABLES and not body:
            tables[table] = cls()
            continue
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if table == "path":
            kind = body.get("kind")
            if not isinstance(kind, str) or kind not in PATHS:
                names = list(PATHS.names())
                hint = did_you_mean(kind, names) if isinstance(kind, str) else ""
                errors.add(
                    f"{source}: path.kind must be one of {', '.join(names)}{hint}, got {kind!r}"
                )
                continue
            # a registered path kind reads whichever PathSpec fields it documents
            allowed = _PATH_KEYS.get(kind, set(fields)) | _COMMON_PATH_KEYS
            for key in body:
                if key not in allowed and key in fields:
                    errors.add(f"{source}: unknown key path.{key} for kind {kind!r}")
            for key in _PATH_KEYS.get(kind, ()):
                if key not in body:
                    errors.add(f"{source}: missing value path.{key}")
        values = {}
        for key, value in body.items():
            if key not in fields:
                hint = did_you_mean(key, list(fields))
                errors.add(f"{source}: unknown key {table}.{key}{hint}")
                continue
            rule = fields[key].metadata["rule"]
            checked = errors.check(_check, source, f"{table}.{key}", rule, value)
            if checked is not None:
                values[key] = checked
        for key, f in fields.items():
            if key not in body and f.default is MISSING:
                errors.add(f"{source}: missing value {table}.{key}")
        if not errors.items:
            tables[table] = cls(**values)
    errors.raise_any()
    sc = Scenario(name=name, **tables)
    _validate(sc, source)
    return sc


def _validate(sc: Scenario, source: str) -> None:
    """The checks that involve more than one value; every one that fails is reported."""
    errors = _Errors(source)
    try:
        _cross_checks(sc, source, errors)
    finally:
        errors.raise_any()


def _cross_checks(sc: Scenario, source: str, errors: _Errors) -> None:
    def fail(msg: str):
        errors.add(f"{source}: {msg}")

    sim, gov, b, dist = sc.simulation, sc.governor, sc.bounds, sc.disturbance
    if sim.dt > sim.duration:
        fail(f"simulation.dt = {sim.dt} must be <= simulation.duration = {sim.duration}")
    ratio = sim.duration / sim.dt  # a float first: 1e308 / 0.01 is inf, no integer
    if not ratio + 1 <= MAX_STEPS:
        fail(f"simulation.duration / simulation.dt gives {ratio:.3g} steps, more than {MAX_STEPS}")
    if sim.substeps > 1000:
        fail(f"simulation.substeps = {sim.substeps} must be <= 1000")
    if sc.mpc.horizon > MAX_HORIZON:
        fail(f"mpc.horizon = {sc.mpc.horizon} must be <= {MAX_HORIZON}")
    for key in ("max_iter", "rt_max_iter", "qp_max_iter", "fatrop_max_iter"):
        if getattr(sc.mpc, key) > 10_000:
            fail(f"mpc.{key} = {getattr(sc.mpc, key)} must be <= 10000")
    if sim.dt / gov.epsilon / 0.5 > MAX_PNN_BUDGET:
        fail(
            f"governor.epsilon = {gov.epsilon} gives the network more than {MAX_PNN_BUDGET} "
            f"Euler steps a period (dt / epsilon / 0.5); use epsilon >= "
            f"{sim.dt / 0.5 / MAX_PNN_BUDGET:g}"
        )
    if gov.epsilon > sim.dt:
        fail(
            f"governor.epsilon = {gov.epsilon} must be <= simulation.dt = {sim.dt} (the "
            f"network runs faster than the control period)"
        )
    for ch in ("u", "q"):
        if getattr(gov, f"lam1_{ch}") + getattr(gov, f"lam2_{ch}") <= 0:
            fail(f"governor.lam1_{ch} + governor.lam2_{ch} must be > 0")
    if not b.u_lower < b.u_upper:
        fail(f"bounds.u_lower = {b.u_lower} must be < bounds.u_upper = {b.u_upper}")
    if not b.tau_u_min < b.tau_u_max:
        fail(f"bounds.tau_u_min = {b.tau_u_min} must be < bounds.tau_u_max = {b.tau_u_max}")
    if not b.as_printed and b.speed_floor <= 0:
        fail("bounds.speed_floor must be > 0 unless bounds.as_printed = true")
    if dist.step_end < dist.step_start:
        fail(f"disturbance.step_end = {dist.step_end} must be >= disturbance.step_start")
    half = (dist.step_end - dist.step_start) / 2
    if dist.step_ramp > 0 and not dist.step_ramp < half:
        fail(
            f"disturbance.step_ramp = {dist.step_ramp} must be < half the window "
            f"(step_end - step_start) / 2 = {half:g} s, or 0 (a hard step)"
        )
    for k in ("u", "w", "q"):
        if getattr(dist, f"tau_{k}") < sim.dt:
            fail(f"disturbance.tau_{k} = {getattr(dist, f'tau_{k}')} must be >= simulation.dt")
    for key in ("beta_filter", "theta_dot_filter"):
        if getattr(sc.gains, key) < sim.dt:
            fail(f"gains.{key} = {getattr(sc.gains, key)} must be >= simulation.dt")
    link = sc.link
    if link.delay > MAX_DELAY:
        fail(f"link.delay = {link.delay} must be <= {MAX_DELAY} periods")
    if link.loss_model == "bernoulli" and link.burst != 1.0:
        fail(f'link.burst = {link.burst} needs link.loss_model = "gilbert-elliott"')
    for key in ("sensor_loss", "actuator_loss"):
        p = getattr(link, key)
        # Gilbert-Elliott: P(good -> bad) = p / (burst (1 - p)) must be a probability
        if link.loss_model == "gilbert-elliott" and p > 0 and p / (link.burst * (1 - p)) > 1:
            fail(
                f"link.{key} = {p} with link.burst = {link.burst}: a burst that short cannot "
                f"lose that share (burst must be >= {p / (1 - p):.3g})"
            )


def _as_dict(sc: Scenario) -> dict:
    out = {}
    for table in _TABLES:
        body = dataclasses.asdict(getattr(sc, table))
        out[table] = {k: list(v) if isinstance(v, tuple) else v for k, v in body.items()}
        if table == "path":
            keep = _PATH_KEYS[sc.path.kind] | _COMMON_PATH_KEYS
            out[table] = {k: v for k, v in out[table].items() if k in keep}
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: JSON's escapes (\\n, \\", \\uXXXX) are TOML's
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def dump_toml(sc: Scenario) -> str:
    """The resolved scenario as TOML: every value, no ``base``; :func:`load_scenario` reads it."""
    lines = [f"# resolved scenario {sc.name!r}: every value after inheritance and overrides"]
    for table, body in _as_dict(sc).items():
        lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in body.items()]
    return "\n".join(lines) + "\n"


def scenario_key(sc: Scenario, *extra: object) -> str:
    """A hash of the resolved scenario, anything else that defines a run, and the code version."""
    from solvers import code_version

    h = hashlib.sha256(dump_toml(sc).encode())
    for x in (*extra, code_version()):
        h.update(b"\0" + repr(x).encode())
    return h.hexdigest()[:20]


def load_scenario(
    name_or_file: str | os.PathLike, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    """Load a shipped scenario by name, or a TOML file by path (it must end in ``.toml``).

    Parameters
    ----------
    name_or_file : str or path
        A shipped name (:func:`scenario_names`) or a ``.toml`` file.
    overrides : mapping, optional
        Dotted keys and values applied last (``{"governor.e_max": 0.9}``).

    Raises
    ------
    ScenarioError
        For an unknown name, a missing, unreadable or malformed file, or a value out of range;
        the message names the file and the key.

    Examples
    --------
    >>> load_scenario("paper").gains.k_q
    4.0
    >>> load_scenario("paper", {"governor.e_max": 0.5}).governor.e_max
    0.5
    """
    ref = os.fspath(name_or_file)
    path = _resolve(ref) if not isinstance(name_or_file, Path) else name_or_file
    source = str(path)
    errors = _Errors(source)
    data = _merged(path, errors=errors)
    if overrides:
        apply_overrides(data, overrides, source + " (--set)", errors)
        source += " (with --set)"
        errors.source = source
    return _build(path.stem if path.suffix == ".toml" else ref, data, source, errors)
