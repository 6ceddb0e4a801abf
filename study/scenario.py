"""Scenario files: TOML tables loaded into frozen dataclasses, with ``base`` inheritance.

A scenario names another with ``base = "NAME"`` and overrides only the keys it gives (table by
table). A malformed file (unknown table or key, wrong type, missing value, unknown path kind)
raises :class:`ScenarioError`, whose message names the file and the key.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "Bounds", "Disturbance", "Gains", "GovernorSettings", "Initial", "PathSpec", "Scenario",
    "ScenarioError", "SimulationSettings", "Vehicle", "load_scenario", "scenario_names",
]  # fmt: skip

SCENARIO_DIR = Path(__file__).with_name("scenarios")


class ScenarioError(ValueError):
    """A scenario that cannot be loaded; the message names the file and the key."""


@dataclass(frozen=True)
class Vehicle:
    """Hidden plant parameters (SI units) and the nominal masses the controllers see."""

    m_u: float  # kg, surge mass incl. added mass
    m_w: float  # kg, heave mass incl. added mass
    m_q: float  # kg m^2, pitch inertia incl. added inertia
    X_uu: float  # kg/m, surge quadratic drag
    Z_ww: float  # kg/m, heave quadratic drag
    Z_uw: float  # kg/m, heave body/fin lift
    M_qq: float  # kg m^2, pitch quadratic damping
    M_uw: float  # kg, pitch Munk plus lift moment
    M_uq: float  # kg m, pitch fin damping
    BG_W: float  # N m, restoring moment coefficient z_G * W
    nominal_m_u: float  # kg, what the controllers believe m_u is
    nominal_m_q: float  # kg m^2, what the controllers believe m_q is


@dataclass(frozen=True)
class PathSpec:
    kind: str  # polynomial | line | sine
    coefficients: tuple[float, ...] = ()
    depth: float = 0.0
    slope: float = 0.0
    amplitude: float = 0.0
    wavelength: float = 1.0
    speed: float = 0.2  # v_s, path-update speed (chi/s)
    chi0: float = 0.0  # initial path parameter


@dataclass(frozen=True)
class Disturbance:
    seed: int
    tau_u: float  # s, Gauss-Markov time constant, surge
    sigma_u: float  # N, stationary standard deviation, surge
    tau_w: float
    sigma_w: float  # N
    tau_q: float
    sigma_q: float  # N m
    step_start: float  # s, sudden change window start
    step_end: float  # s
    step_u: float  # N added in the window
    step_w: float  # N
    step_q: float  # N m


@dataclass(frozen=True)
class Initial:
    x: float
    z: float
    theta: float
    u: float
    w: float
    q: float


@dataclass(frozen=True)
class Bounds:
    u_upper: float  # m/s
    u_lower: float  # m/s
    q_gain: float  # q_upper = q_gain (s^2 + s)
    tau_u_max: float  # N
    tau_u_min: float  # N
    tau_q_gain: float  # tau_q_max = tau_q_gain (s^2 + s)
    speed_floor: float  # m/s: s = max(|u|, speed_floor); 0 and signed u = "as printed"
    as_printed: bool  # True: s = u exactly as printed (bounds vanish at rest, flip for u < 0)
    saturate: bool  # True: the actuator clips tau to its bounds


@dataclass(frozen=True)
class Gains:
    k_x: float
    k_theta: float
    delta: float  # m, look-ahead distance
    k_chi: float
    mu: float
    k_u: float
    k_q: float
    k1_u: float
    k2_u: float
    k1_q: float
    k2_q: float
    kp_u: float  # PI baseline
    ki_u: float
    kp_q: float
    ki_q: float
    theta_dot_filter: float  # s, time constant of the dirty derivative of theta_c


@dataclass(frozen=True)
class GovernorSettings:
    solver: str
    lam1_u: float
    lam2_u: float
    lam1_q: float
    lam2_q: float
    e_max: float  # J
    epsilon: float  # s, PNN time constant
    warm: bool  # carry the network state over steps (the paper's running network)


@dataclass(frozen=True)
class SimulationSettings:
    duration: float  # s
    dt: float  # s, control period
    substeps: int  # RK4 steps per period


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

    def replace(self, table: str, **changes: Any) -> Scenario:
        """A copy with keys of one table changed.

        Raises
        ------
        ScenarioError
            For a table or key that does not exist.
        """
        if table not in _TABLES:
            raise ScenarioError(f"<{self.name}>: unknown table [{table}]")
        try:
            new = dataclasses.replace(getattr(self, table), **changes)
        except TypeError as exc:
            raise ScenarioError(f"<{self.name}>: {table}: {exc}") from None
        return dataclasses.replace(self, **{table: new})


_TABLES = {
    "vehicle": Vehicle, "path": PathSpec, "disturbance": Disturbance, "initial": Initial,
    "bounds": Bounds, "gains": Gains, "governor": GovernorSettings,
    "simulation": SimulationSettings,
}  # fmt: skip
_PATH_KEYS = {
    "polynomial": {"coefficients"},
    "line": {"depth", "slope"},
    "sine": {"depth", "amplitude", "wavelength"},
}
_COMMON_PATH_KEYS = {"kind", "speed", "chi0"}


def scenario_names() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def _read(path: Path) -> dict:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None


def _resolve(name_or_file: str) -> Path:
    p = Path(name_or_file)
    if p.suffix == ".toml" or p.exists():
        return p
    shipped = SCENARIO_DIR / f"{name_or_file}.toml"
    if not shipped.exists():
        raise ScenarioError(
            f"unknown scenario {name_or_file!r}; shipped: {', '.join(scenario_names())}"
        )
    return shipped


def _merged(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    if path.resolve() in seen:
        raise ScenarioError(f"{path}: base chain loops back to itself")
    data = _read(path)
    base = data.pop("base", None)
    for table, body in data.items():
        if table not in _TABLES:
            raise ScenarioError(f"{path}: unknown table [{table}]")
        if not isinstance(body, dict):
            raise ScenarioError(f"{path}: {table} must be a table")
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError(f"{path}: base must be a scenario name")
    parent = _resolve(base) if not Path(base).is_absolute() else Path(base)
    if not parent.exists() and (path.parent / base).exists():
        parent = path.parent / base
    merged = _merged(parent, (*seen, path.resolve()))
    for table, body in data.items():
        old_kind = merged.get("path", {}).get("kind")
        if table == "path" and "kind" in body and body["kind"] != old_kind:
            merged["path"] = dict(body)  # a new path kind replaces the old path whole
        else:
            merged.setdefault(table, {}).update(body)
    return merged


def _coerce(source: str, where: str, value: Any, typ: Any) -> Any:
    if typ in (float, "float"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{source}: {where} must be a number, got {value!r}")
        return float(value)
    if typ in (int, "int"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{source}: {where} must be an integer, got {value!r}")
        return value
    if typ in (bool, "bool"):
        if not isinstance(value, bool):
            raise ScenarioError(f"{source}: {where} must be true or false, got {value!r}")
        return value
    if typ in (str, "str"):
        if not isinstance(value, str):
            raise ScenarioError(f"{source}: {where} must be a string, got {value!r}")
        return value
    # tuple[float, ...]
    if not isinstance(value, list) or not value:
        raise ScenarioError(f"{source}: {where} must be a non-empty list of numbers")
    return tuple(_coerce(source, f"{where}[{i}]", v, float) for i, v in enumerate(value))


def _build(name: str, data: dict, source: str) -> Scenario:
    tables = {}
    for table, cls in _TABLES.items():
        body = dict(data.get(table, {}))
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if table == "path":
            kind = body.get("kind")
            if kind not in _PATH_KEYS:
                raise ScenarioError(
                    f"{source}: path.kind must be one of {', '.join(_PATH_KEYS)}, got {kind!r}"
                )
            allowed = _PATH_KEYS[kind] | _COMMON_PATH_KEYS
            for key in body:
                if key not in allowed:
                    raise ScenarioError(f"{source}: unknown key path.{key} for kind {kind!r}")
            for key in _PATH_KEYS[kind]:
                if key not in body:
                    raise ScenarioError(f"{source}: missing value path.{key}")
        values = {}
        for key, value in body.items():
            if key not in fields:
                raise ScenarioError(f"{source}: unknown key {table}.{key}")
            values[key] = _coerce(source, f"{table}.{key}", value, fields[key].type)
        for key, f in fields.items():
            has_default = f.default is not dataclasses.MISSING
            if key not in values and not has_default:
                raise ScenarioError(f"{source}: missing value {table}.{key}")
        tables[table] = cls(**values)
    sim = tables["simulation"]
    if sim.dt <= 0 or sim.duration <= 0 or sim.substeps < 1:
        raise ScenarioError(f"{source}: simulation.dt, duration must be > 0 and substeps >= 1")
    if tables["governor"].epsilon <= 0:
        raise ScenarioError(f"{source}: governor.epsilon must be > 0")
    return Scenario(name=name, **tables)


def load_scenario(name_or_file: str) -> Scenario:
    """Load a shipped scenario by name, or a TOML file by path.

    Raises
    ------
    ScenarioError
        For an unknown name, a missing or malformed file; the message names the file and key.

    Examples
    --------
    >>> load_scenario("paper").gains.k_q
    4.0
    """
    path = _resolve(name_or_file)
    return _build(path.stem, _merged(path), str(path))
