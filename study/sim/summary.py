"""The run summary as named records: what ``summary.json`` holds, typed and versioned.

:func:`study.sim.metrics.summarise_run` returns a :class:`RunSummary`; every reader uses its
fields (``s.tracking.final_norm``), so a renamed field fails where it is read.
:meth:`RunSummary.to_dict` is the JSON form (the keys are the field names, nested the same
way), :meth:`RunSummary.from_dict` reads it back and refuses unknown or missing keys, and
:meth:`RunSummary.flat` gives the dotted columns of a campaign's table, derived from the
fields (:func:`flat_columns` lists them without a run).

Units: seconds (``_s``), the error norm ``||e||`` of Fig. 7 (m and rad mixed), N and N m for
the inputs, m/s and rad/s for the speeds.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from functools import cache
from typing import Any, Union

__all__ = [
    "SUMMARY_VERSION",
    "Actuator",
    "ByWindow",
    "ControlEffort",
    "ControlTime",
    "ErrorStats",
    "Eso",
    "EsoAccuracy",
    "EsoChannel",
    "GovernorSummary",
    "InputViolations",
    "LinkSummary",
    "MpcSummary",
    "Realism",
    "RunSummary",
    "SummaryError",
    "Tracking",
    "Velocity",
    "Violations",
    "Windows",
    "flat_columns",
]

# Bumped whenever a field is added, removed or changes meaning.
SUMMARY_VERSION = 4  # 3: the MPC's iterations, phase times and energy bound; 4: C5's and C6's
# figures (the first entry into the band, the transient IAE, the counterfactual inputs)


class SummaryError(ValueError):
    """A summary mapping that does not have this version's fields (the message names the key)."""


@dataclass(frozen=True)
class ErrorStats:
    """One path error's integral, RMS and RMS over the last 20 % of the run."""

    iae: float
    rms: float
    rms_last20: float


@dataclass(frozen=True)
class Tracking:
    """Path errors (5) and the error norm of Fig. 7."""

    x_e: ErrorStats
    z_e: ErrorStats
    theta_e: ErrorStats
    norm_iae: float
    norm_max: float  # the largest ||e|| of the run: the height of Fig. 7's axis
    final_norm: float
    norm_max_last20: float
    norm_rms_last20: float
    band: float
    time_to_band_s: float | None  # last entry into the band; None if it ends outside
    # first entry before the sudden-change window after which it stays 2 s (metrics.settle_time)
    settle_transient_s: float | None
    first_band_s: float | None  # the first time ||e|| <= band (no hold)
    transient_iae: float  # IAE of ||e|| before the sudden-change window


@dataclass(frozen=True)
class Violations:
    """Steps beyond a bound by more than ``metrics.EXCESS_TOL``, the largest excess, time."""

    count: int
    largest: float
    duration_s: float


@dataclass(frozen=True)
class ByWindow:
    """:class:`Violations` over the whole run, the transient and the sudden-change window."""

    all: Violations
    transient: Violations
    window: Violations


@dataclass(frozen=True)
class InputViolations:
    """The inputs against (4)."""

    u: ByWindow
    q: ByWindow


@dataclass(frozen=True)
class Velocity:
    """Speeds, commands and governor outputs against (20)."""

    u: ByWindow
    q: ByWindow
    u_c: ByWindow
    q_c: ByWindow
    u_o: ByWindow
    q_o: ByWindow


@dataclass(frozen=True)
class EsoAccuracy:
    """RMS of sigma_hat - sigma, RMS of sigma, and their ratio (None where undefined)."""

    rms_error: float | None
    rms_sigma: float | None
    relative: float | None


@dataclass(frozen=True)
class EsoChannel:
    """The ESO's accuracy after it settles (5 s), and within the sudden-change window.

    ``relative`` divides by the RMS of sigma (its static part included);
    ``relative_to_variation`` by its standard deviation, what an estimator has to follow.
    ``step_lag_s`` is the ESO's delay through the sudden changes (the larger of onset and
    offset; None without a step in this channel) and ``near_step_error_share`` the share of the
    error energy after 5 s that lies within 1 s after an onset or offset.
    """

    rms_error: float | None
    rms_sigma: float | None
    relative: float | None
    std_sigma: float | None
    relative_to_variation: float | None
    step_lag_s: float | None
    near_step_error_share: float | None
    window: EsoAccuracy


@dataclass(frozen=True)
class Eso:
    u: EsoChannel
    q: EsoChannel


@dataclass(frozen=True)
class Realism:
    """Chatter and saturation of one input (:func:`study.sim.metrics.actuator_realism`)."""

    rms_above_1hz: float
    hf_power_share: float
    rms_slew: float
    at_bound_share: float


@dataclass(frozen=True)
class Actuator:
    """:class:`Realism` of both inputs over the steady part, from ``from_s``."""

    from_s: float
    u: Realism
    q: Realism


@dataclass(frozen=True)
class ControlTime:
    """Per-period control time (:func:`study.sim.timing.control_time_stats`), None untimed."""

    p50_s: float | None
    p99_s: float | None
    max_s: float | None
    overrun_share: float | None
    measured_in: str  # "compiled" or "python"


@dataclass(frozen=True)
class ControlEffort:
    """Integral of tau^2 over the run (N^2 s, N^2 m^2 s)."""

    tau_u: float
    tau_q: float


@dataclass(frozen=True)
class Windows:
    transient_end_s: float
    window_s: tuple[float, float]
    steady_from_s: float


@dataclass(frozen=True)
class GovernorSummary:
    """The governor's figures (proposed controller only)."""

    status_counts: dict[str, int]
    status_shares: dict[str, float]
    energy_active_share: float
    energy_active_steps: int
    energy_active_from_s: float | None  # first and last period the energy bound binds
    energy_active_to_s: float | None
    max_input_excess_when_feasible: float
    max_u_o_excess_of_20_when_feasible: float
    max_q_o_excess_of_20_when_feasible: float
    q_o_outside_20_steps: int
    q_o_outside_20_relaxed_steps: int
    max_q_o_excess_of_20_relaxed: float  # on the steps the governor relaxed (20) to be feasible
    u_o_range: tuple[float, float]
    gap_max: float | None
    gap_median: float | None
    iterations_median: float
    iterations_p99: float
    window_max_modification_u: float
    window_max_modification_q: float
    window_modified_share: float
    constraint_active_share: float
    # law (17) applied to (22)'s unconstrained minimiser, against (4), in the window: the
    # largest excess, the periods where it exceeds, and the share of those the answer moved
    window_free_input_excess: float
    window_free_excess_steps: int
    window_free_excess_moved_share: float | None


@dataclass(frozen=True)
class MpcSummary:
    """The MPC's periods: statuses, slacks, iterations, its phase times, the energy bound."""

    status_counts: dict[str, int]
    slack_active_steps: int
    slack_max: float
    iterations_p50: float  # the QP's (rti, acados) or the NLP's (ipopt, fatrop) per period
    iterations_max: int
    # per-period phase times (None where the back-end has no such phase: ipopt has no
    # preparation, the QP's own time is rti's and acados's)
    prep_time_p50_s: float | None
    prep_time_p99_s: float | None
    feedback_time_p50_s: float | None
    feedback_time_p99_s: float | None
    qp_time_p50_s: float | None
    qp_time_p99_s: float | None
    # the energy bound of (22) on the measured speeds, nominal masses
    energy_excess_steps: int  # periods with m_u u^2/2 + m_q q^2/2 above e_max (1e-9 J)
    energy_max: float  # J


@dataclass(frozen=True)
class LinkSummary:
    """What the links did (a run whose scenario has a ``[link]`` that is not perfect)."""

    sensor_lost_share: float  # share of periods whose measurement was lost
    actuator_lost_share: float  # share of periods whose command was lost
    longest_sensor_burst_s: float  # the longest run of lost measurements
    longest_actuator_burst_s: float


@dataclass(frozen=True)
class RunSummary:
    """The summary of one closed-loop run (``summary.json``)."""

    scenario: str
    controller: str
    solver: str | None
    seed: int
    steps: int
    dt: float
    loop: str
    diverged_at_s: float | None
    wall_s: float
    tracking: Tracking
    input_violations: InputViolations
    velocity: Velocity
    eso: Eso
    actuator: Actuator
    control_time: ControlTime
    control_effort: ControlEffort
    windows: Windows
    governor: GovernorSummary | None = None  # the proposed controller's family only
    mpc: MpcSummary | None = None  # an MPC only
    link: LinkSummary | None = None  # an imperfect link only
    version: int = SUMMARY_VERSION

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: nested mappings by field name; absent parts left out."""
        out = dataclasses.asdict(self)
        for part in ("governor", "mpc", "link"):
            if out[part] is None:
                del out[part]
        out["windows"]["window_s"] = list(out["windows"]["window_s"])
        if "governor" in out:
            out["governor"]["u_o_range"] = list(out["governor"]["u_o_range"])
        out["summary_version"] = out.pop("version")
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunSummary:
        """The record of a ``to_dict`` mapping (or ``summary.json``); strict about keys.

        The ``provenance`` block and the ``family`` ``simulate`` adds to ``summary.json``
        (overrides, version, code: :mod:`study.sim.results`) are not part of the record and
        are left out.
        """
        data = dict(data)
        data.pop("provenance", None)
        data.pop("family", None)  # the run folder's: study.sim.results
        version = data.pop("summary_version", SUMMARY_VERSION)
        if version != SUMMARY_VERSION:
            raise SummaryError(f"summary version {version}, this code reads {SUMMARY_VERSION}")
        return _build(cls, {**data, "version": version}, "summary")

    def to_frame(self):
        """The summary as a table: one row per scalar figure (:meth:`flat`), indexed by its
        dotted name, with its ``value`` (a run read at a glance: ``print(run.summary.to_frame())``
        or ``.loc["tracking.final_norm"]``)."""
        import pandas as pd

        flat = self.flat()
        return pd.DataFrame(
            {"value": list(flat.values())}, index=pd.Index(list(flat), name="figure")
        )

    def flat(self) -> dict[str, Any]:
        """Dotted columns (``tracking.final_norm``, ...) of every scalar field; the dict-valued
        status counts become ``governor.status_counts.<label>``; ranges are left out."""
        out: dict[str, Any] = {}
        _flatten("", self.to_dict(), out)
        return out


def _flatten(prefix: str, obj: Any, out: dict[str, Any]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}{k}.", v, out)
    elif isinstance(obj, list | tuple):
        return  # ranges stay in summary.json; a table keeps scalars
    else:
        out[prefix[:-1]] = obj


def _record_type(tp: Any) -> type | None:
    """The dataclass in ``tp`` (``X`` or ``X | None``), else None."""
    if dataclasses.is_dataclass(tp):
        return tp
    if typing.get_origin(tp) in (Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(inner) == 1 and dataclasses.is_dataclass(inner[0]):
            return inner[0]
    return None


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


@cache
def _layout(cls: type) -> tuple[tuple[str, bool, type | None], ...]:
    """Per field: its name, whether it has a default, and its record type (or None); cached,
    since a campaign's claims read hundreds of summaries back."""
    return tuple(
        (f.name, f.default is not dataclasses.MISSING, _record_type(_hints(cls)[f.name]))
        for f in dataclasses.fields(cls)
    )


def _build(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise SummaryError(f"{where} must be a mapping, got {type(data).__name__}")
    layout = _layout(cls)
    unknown = set(data) - {name for name, _, _ in layout}
    if unknown:
        raise SummaryError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    values = {}
    for name, has_default, sub in layout:
        if name not in data:
            if has_default:
                continue
            raise SummaryError(f"{where}: missing key {name!r}")
        v = data[name]
        if sub is not None and v is not None:
            v = _build(sub, v, f"{where}.{name}")
        elif isinstance(v, list):
            v = tuple(v)
        values[name] = v
    return cls(**values)


def flat_columns(governor: bool = True, mpc: bool = False) -> list[str]:
    """The dotted scalar columns a campaign row has (status counts aside, whose labels vary)."""
    out = []

    def walk(cls: type, prefix: str) -> None:
        for f in dataclasses.fields(cls):
            sub = _record_type(_hints(cls)[f.name])
            if f.name == "version":
                out.append("summary_version")
            elif sub is GovernorSummary and not governor or sub is MpcSummary and not mpc:
                continue
            elif sub is not None:
                walk(sub, f"{prefix}{f.name}.")
            elif f.name not in ("status_counts", "status_shares", "window_s", "u_o_range"):
                out.append(prefix + f.name)

    walk(RunSummary, "")
    return out
