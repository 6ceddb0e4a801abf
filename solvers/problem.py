"""The reference governor's problem (22) of Peng, Wang and Han (2019), and its solution record.

With rho = (u_o, q_o) the problem is

    minimise   J(rho) = lam1_u/2 (u_o - u_c)^2 + lam2_u/2 (u_o - u)^2
                      + lam1_q/2 (q_o - q_c)^2 + lam2_q/2 (q_o - q)^2          (22)
    subject to lo <= rho <= hi                                                 (21)
               g(rho) = m_u u_o^2/2 + m_q q_o^2/2 - e_max <= 0.

The objective is separable: channel i has curvature L_i = lam1_i + lam2_i and unconstrained
minimiser a_i / L_i with a_i = lam1_i c_i + lam2_i v_i (c the command, v the current value).
Only g couples the two channels. Nothing here knows what the channels mean physically.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from solvers import packed as pk
from solvers.errors import InvalidProblem

__all__ = [
    "FIELDS",
    "KKTResiduals",
    "Problem",
    "Solution",
    "Status",
]


class Status(enum.StrEnum):
    """Outcome of a solve. Only ``OPTIMAL`` promises a feasible, accurate answer."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    INACCURATE = "inaccurate"
    MAX_ITERATIONS = "max_iterations"
    ERROR = "error"


# Column order of the batch contract and of Problem's fields.
FIELDS: tuple[str, ...] = (
    "lam1_u",
    "lam2_u",
    "lam1_q",
    "lam2_q",
    "u_c",
    "u",
    "q_c",
    "q",
    "lo_u",
    "hi_u",
    "lo_q",
    "hi_q",
    "m_u",
    "m_q",
    "e_max",
)

_WEIGHTS = ("lam1_u", "lam2_u", "lam1_q", "lam2_q")
_BOUNDS = ("lo_u", "hi_u", "lo_q", "hi_q")
_MASSES = ("m_u", "m_q")

# Magnitudes a field may have (zero apart). Every quantity the solvers form is a product of at
# most five fields (y m rho^2, a^2/m, ...), which stays inside float64's range (1e+-308) when each
# factor lies within 1e+-60; the study's data lie within 1e+-3. Outside, the problem is invalid
# with a message naming the field, not a NaN answer or an OverflowError.
MAGNITUDE_MAX = 1e60
MAGNITUDE_MIN = 1e-60


@dataclass(frozen=True, slots=True)
class KKTResiduals:
    """Absolute optimality measures of a candidate (rho, y) for problem (22).

    Attributes
    ----------
    primal : float
        Largest constraint violation: box (21) and energy ``max(g, 0)``.
    dual : float
        Stationarity residual ``max_i |rho_i - clip(rho_i - r_i, lo_i, hi_i)|`` with
        ``r = grad J + y grad g``: zero exactly when nonnegative box multipliers exist that make
        the Lagrangian stationary, and continuous as rho approaches a bound (so interior-point
        answers a hair away from a bound are not penalised).
    complementarity : float
        ``|y g(rho)|`` plus ``max(-y, 0)`` (dual feasibility of the energy multiplier).
    """

    primal: float
    dual: float
    complementarity: float

    @property
    def max(self) -> float:
        """The largest of the three residuals."""
        return max(self.primal, self.dual, self.complementarity)


@dataclass(frozen=True, slots=True)
class Problem:
    """Validated data of the governor problem (22).

    Parameters
    ----------
    lam1_u, lam2_u, lam1_q, lam2_q : float
        Nonnegative weights on the distance to the command and to the current value.
        ``lam1 + lam2`` must be positive in each channel.
    u_c, u, q_c, q : float
        Command and current value of each channel (finite).
    lo_u, hi_u, lo_q, hi_q : float
        Box bounds (21); may be ``-inf``/``+inf`` but not NaN. ``lo > hi`` is allowed and makes
        the problem infeasible.
    m_u, m_q : float
        Positive, finite masses of the energy constraint.
    e_max : float
        Energy bound (finite). A negative value makes the problem infeasible.

    Raises
    ------
    InvalidProblem
        If a value is not a real number, is NaN, is infinite where it must be finite, if a
        weight is negative, if both weights of a channel are zero, or if a mass is not positive.

    Examples
    --------
    >>> p = Problem(1, 1, 1, 1, u_c=0.5, u=0.1, q_c=0.0, q=0.0,
    ...             lo_u=-0.1, hi_u=0.25, lo_q=-1, hi_q=1, m_u=30, m_q=8, e_max=10)
    >>> p.unconstrained_minimiser()
    array([0.3, 0. ])
    """

    lam1_u: float
    lam2_u: float
    lam1_q: float
    lam2_q: float
    u_c: float
    u: float
    q_c: float
    q: float
    lo_u: float
    hi_u: float
    lo_q: float
    hi_q: float
    m_u: float
    m_q: float
    e_max: float
    # Derived arrays, computed once; not part of the data.
    curvature: np.ndarray = field(init=False, repr=False, compare=False)
    linear: np.ndarray = field(init=False, repr=False, compare=False)
    lo: np.ndarray = field(init=False, repr=False, compare=False)
    hi: np.ndarray = field(init=False, repr=False, compare=False)
    mass: np.ndarray = field(init=False, repr=False, compare=False)
    packed: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The governor builds one of these every control period: plain float checks first, the
        # detailed message only on failure.
        setter = object.__setattr__
        for name in FIELDS:
            value = getattr(self, name)
            if value.__class__ is not float:
                if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                    raise InvalidProblem(f"{name} must be a real number, got {value!r}")
                value = float(value)
                setter(self, name, value)
            if value != value:
                raise InvalidProblem(f"{name} is NaN")
            if (value == math.inf or value == -math.inf) and name not in _BOUNDS:
                raise InvalidProblem(f"{name} must be finite, got {value}")
            mag = abs(value)
            if mag != math.inf and value != 0.0 and not (MAGNITUDE_MIN <= mag <= MAGNITUDE_MAX):
                raise InvalidProblem(
                    f"{name} = {value!r} is outside the supported magnitude range "
                    f"[{MAGNITUDE_MIN:g}, {MAGNITUDE_MAX:g}] (products of the data would "
                    f"overflow or underflow)"
                )
        l1u, l2u, l1q, l2q = self.lam1_u, self.lam2_u, self.lam1_q, self.lam2_q
        if min(l1u, l2u, l1q, l2q) < 0.0:
            name = next(n for n in _WEIGHTS if getattr(self, n) < 0.0)
            raise InvalidProblem(f"{name} must be >= 0, got {getattr(self, name)}")
        for ch, total in (("u", l1u + l2u), ("q", l1q + l2q)):
            if total <= 0.0:
                raise InvalidProblem(
                    f"lam1_{ch} + lam2_{ch} must be > 0 (the {ch} channel has no objective), "
                    f"got lam1_{ch}={getattr(self, f'lam1_{ch}')}, "
                    f"lam2_{ch}={getattr(self, f'lam2_{ch}')}"
                )
        for name in _MASSES:
            if getattr(self, name) <= 0.0:
                raise InvalidProblem(f"{name} must be > 0, got {getattr(self, name)}")
        # One contiguous array for the compiled kernels (layout of solvers.packed); the named
        # arrays are read-only views of it.
        packed = pk.pack(*(getattr(self, f) for f in FIELDS))
        packed.flags.writeable = False
        setter(self, "packed", packed)
        setter(self, "curvature", packed[pk.L_U : pk.L_Q + 1])
        setter(self, "linear", packed[pk.A_U : pk.A_Q + 1])
        setter(self, "lo", packed[pk.LO_U : pk.LO_Q + 1])
        setter(self, "hi", packed[pk.HI_U : pk.HI_Q + 1])
        setter(self, "mass", packed[pk.M_U : pk.M_Q + 1])

    # -- construction helpers -------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: dict) -> Problem:
        """Build from a mapping holding at least the keys of :data:`FIELDS` (extras ignored).

        Raises
        ------
        InvalidProblem
            If a key is missing or a value is invalid.
        """
        missing = [k for k in FIELDS if k not in data]
        if missing:
            raise InvalidProblem(f"missing field(s): {', '.join(missing)}")
        return cls(**{k: data[k] for k in FIELDS})

    def as_dict(self) -> dict[str, float]:
        """The data fields as a plain dict, in :data:`FIELDS` order."""
        return {k: getattr(self, k) for k in FIELDS}

    # -- functions of the problem ---------------------------------------------------------
    def unconstrained_minimiser(self) -> np.ndarray:
        """``a / L`` per channel: the minimiser of J without constraints."""
        return self.linear / self.curvature

    def objective_constant(self) -> float:
        """The constant of J: ``1/2 sum_i (lam1_i c_i^2 + lam2_i v_i^2)``."""
        return 0.5 * (
            self.lam1_u * self.u_c * self.u_c
            + self.lam2_u * self.u * self.u
            + self.lam1_q * self.q_c * self.q_c
            + self.lam2_q * self.q * self.q
        )

    def objective(self, rho: np.ndarray) -> float:
        """J(rho) of (22) as a sum of squares.

        The same function as :func:`solvers.packed.reduced_objective` plus
        :meth:`objective_constant`, written as squares of differences because that form keeps
        full relative accuracy when J is small against its constant.
        """
        u_o, q_o = float(rho[0]), float(rho[1])
        # products, not ** 2: a float power raises OverflowError on a huge finite point (a
        # diverged integrator's), where the product gives inf like every other measure
        du_c, du, dq_c, dq = u_o - self.u_c, u_o - self.u, q_o - self.q_c, q_o - self.q
        return 0.5 * (
            self.lam1_u * du_c * du_c
            + self.lam2_u * du * du
            + self.lam1_q * dq_c * dq_c
            + self.lam2_q * dq * dq
        )

    def gradient(self, rho: np.ndarray) -> np.ndarray:
        """grad J(rho) = L rho - a."""
        return self.curvature * np.asarray(rho, dtype=float) - self.linear

    def energy(self, rho: np.ndarray) -> float:
        """g(rho) of (22) (:func:`solvers.packed.energy`); negative inside the ellipse."""
        return pk.energy(self.packed, float(rho[0]), float(rho[1]))

    def box_violation(self, rho: np.ndarray) -> float:
        """Largest absolute violation of the box (21); 0 inside."""
        u_o, q_o = float(rho[0]), float(rho[1])
        return max(0.0, self.lo_u - u_o, u_o - self.hi_u, self.lo_q - q_o, q_o - self.hi_q)

    def max_violation(self, rho: np.ndarray) -> float:
        """Largest absolute violation of the box and of the energy constraint; 0 if feasible."""
        return max(self.box_violation(rho), max(self.energy(rho), 0.0))

    def kkt_residuals(self, rho: np.ndarray, y: float) -> KKTResiduals:
        """KKT residuals of the candidate (rho, y); see :class:`KKTResiduals`."""
        rho = np.asarray(rho, dtype=float)
        r = self.gradient(rho) + y * self.mass * rho
        dual = float(np.max(np.abs(rho - np.clip(rho - r, self.lo, self.hi))))
        comp = abs(y * self.energy(rho)) + max(-y, 0.0)
        return KKTResiduals(self.max_violation(rho), dual, comp)

    # -- feasibility ----------------------------------------------------------------------
    def closest_to_origin(self) -> np.ndarray:
        """The point of the box nearest the origin, which minimises g over the box.

        Only meaningful when the box is not empty.
        """
        return np.clip(0.0, self.lo, self.hi)

    def infeasibility(self) -> str | None:
        """Why the problem is infeasible, or ``None`` if it is feasible.

        The certificate is exact: the box is empty, or g is positive at the box point nearest the
        origin (where g is smallest over the box).
        """
        for i, ch in enumerate(("u", "q")):
            if self.lo[i] > self.hi[i]:
                return f"empty box in {ch}: lo_{ch}={self.lo[i]} > hi_{ch}={self.hi[i]}"
        if self.e_max < 0.0:
            return f"negative energy bound e_max={self.e_max}"
        c = self.closest_to_origin()
        sign = pk.energy_sign(self.packed, float(c[0]), float(c[1]))  # exact
        if sign > 0:
            g_min = max(self.energy(c), math.ulp(0.0))  # positive, perhaps below float resolution
            return f"the box misses the energy ellipse (min of g over the box is {g_min:.6g} > 0)"
        return None

    @property
    def is_feasible(self) -> bool:
        """``True`` if some rho satisfies (21) and the energy constraint."""
        return self.infeasibility() is None


@dataclass(slots=True)
class Solution:
    """What every solver returns.

    Attributes
    ----------
    solver : str
        Registry name of the solver that produced it.
    status : Status
        See :class:`Status`. ``OPTIMAL`` is reported only for a feasible, accurate answer.
    rho : numpy.ndarray
        (u_o, q_o); NaN where the solver produced nothing (infeasible, error).
    y : float
        Multiplier of the energy constraint (NaN where not available).
    iterations : int
        Iterations of the method (Euler steps for the PNN, interior-point iterations, ...).
    build_time_s, solve_time_s : float
        Time to turn the problem into the solver's data, and time in the solver proper
        (``time.perf_counter``), as the solver itself reports them (a plugin may leave 0).
    wall_time_s : float
        The wall time of the back-end's ``solve()`` call measured around it by the toolkit
        (:class:`solvers.registry.CheckedSolver`, ``time.perf_counter_ns``), the project's
        check excluded: the time every table reports first, the solver's own figures beside
        it. NaN on a Solution no wrapper timed.
    objective : float
        J(rho) evaluated by :meth:`Problem.objective` (the same formula for every solver).
    max_violation : float
        :meth:`Problem.max_violation` at rho (absolute, in the problem's units).
    message : str
        Free text: the infeasibility reason, the third-party error, the check's figures, ...
    extras : dict
        Solver-specific information (the PNN's fast time, box duals, ...).
    raw_status : str
        What the back-end itself said, before the project's check (:mod:`solvers.check`).
    rel_violation : float
        Largest constraint violation relative to the problem's own scale (box bounds, reach on
        the ellipse, energy scale).
    rel_gap : float
        The share of what is at stake that rho loses, ``(J(rho) - LB) / scale`` with LB a
        certified lower bound (the Lagrangian dual) and scale the improvement a trivial feasible
        answer leaves (:mod:`solvers.check`); at most the check's tolerance for ``optimal``.
    """

    solver: str
    status: Status
    rho: np.ndarray
    y: float
    iterations: int = 0
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    objective: float = math.nan
    max_violation: float = math.nan
    message: str = ""
    extras: dict = field(default_factory=dict)
    raw_status: str = ""
    rel_violation: float = math.nan
    rel_gap: float = math.nan
    wall_time_s: float = math.nan

    @property
    def u_o(self) -> float:
        return float(self.rho[0])

    @property
    def q_o(self) -> float:
        return float(self.rho[1])

    @property
    def ok(self) -> bool:
        """``True`` when the status is optimal."""
        return self.status is Status.OPTIMAL
