"""Every controller tuned with the same budget: one tuner (Optuna's TPE sampler, seeded), the
same number of trials and the same tuning draws for each, the verdicts on other draws.

Each controller's free choices (:data:`SPACES`) are searched to minimise its mean IAE of the
path-error norm ||e|| over the tuning draws (:func:`objective`; a run that diverges or fails
scores :data:`FAILED_SCORE`). The draws are the first :data:`TUNING_DRAWS` of the population's
design under another seed (:func:`tuning_draws`), so the claims' own draws never inform a
choice. The first trial of every controller is its untuned values (the scenario's), so a tuned
choice is never worse than the untuned one on the tuning draws; where the untuned value lies
outside a range, the range is widened to take it in (``Tuned.widened``).

Ranges: the proposed and the ESO-based laws' gains k_u, k_q within the paper's guideline
[omega_o/10, omega_o/5] (Sec. III-D) and the LOS look-ahead Delta from 0.5 to 8 m (log
scale; the paper's 2 m); PI's proportional gains from a quarter to four times the paper's
(K^P = m k) and its integral gains from a tenth to ten times (log scales), with the same
Delta range. What the tuning optimises is tracking alone; the bounds (4) stay what the claims
measure.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_TRIALS",
    "FAILED_SCORE",
    "SPACES",
    "TUNING_DRAWS",
    "Tuned",
    "objective",
    "search_space",
    "tune",
    "tuning_draws",
]

DEFAULT_TRIALS = 30
TUNING_DRAWS = 8
FAILED_SCORE = 1e3  # m s: above the IAE of any run that ends (||e|| ~ 1 over 100 s is 100)
_SEED_OFFSET = 7919  # the tuning design's seed: the population's plus this (another sequence)


@dataclass(frozen=True)
class Param:
    """One free choice: its dotted key and its interval (``log``: searched in log scale)."""

    key: str
    low: float
    high: float
    log: bool = False


def _guideline(sc: Any, ch: str) -> tuple[float, float]:
    w = getattr(sc.gains, f"k1_{ch}") / 2.0  # omega_o = k1 / 2
    return w / 10.0, w / 5.0


def search_space(sc: Any, controller: str) -> tuple[Param, ...]:
    """The controller's free choices on the scenario ``sc`` (module docstring)."""
    g = sc.gains
    delta = Param("gains.delta", 0.5, 8.0, log=True)
    if controller in ("proposed", "eso"):
        (lu, hu), (lq, hq) = _guideline(sc, "u"), _guideline(sc, "q")
        return (delta, Param("gains.k_u", lu, hu), Param("gains.k_q", lq, hq))
    if controller == "pi":
        return (
            delta,
            Param("gains.kp_u", g.kp_u / 4, g.kp_u * 4, log=True),
            Param("gains.ki_u", g.ki_u / 10, g.ki_u * 10, log=True),
            Param("gains.kp_q", g.kp_q / 4, g.kp_q * 4, log=True),
            Param("gains.ki_q", g.ki_q / 10, g.ki_q * 10, log=True),
        )
    raise ValueError(f"no tuning space for {controller!r}")


SPACES = ("proposed", "eso", "pi")


@dataclass(frozen=True)
class Tuned:
    """One controller's tuning: its untuned and tuned values, their scores (mean IAE of ||e||
    over the tuning draws, m s), the trials and the draws."""

    controller: str
    untuned: dict[str, float]
    tuned: dict[str, float]
    untuned_score: float
    tuned_score: float
    trials: int
    draws: int
    widened: tuple[str, ...] = ()  # ranges widened to take in the untuned value

    def record(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def tuning_draws(population: str | Path | None, scenario: str, sets: dict, n: int = TUNING_DRAWS):
    """The tuning draws' overrides: the first ``n`` points of the population's design under
    the seed ``seed + 7919`` (another scrambled sequence, other disturbance seeds)."""
    from study.experiments.population import design, load_population, scenario_keys
    from study.model.scenario import load_scenario

    sc = load_scenario(scenario, sets)
    pop = load_population(population, scenario_keys(sc))
    pop = dataclasses.replace(pop, seed=(pop.seed + _SEED_OFFSET) % 2**32)
    return design(pop, sc, n).overrides


def objective(scenario: Any, controller: str, draws: list[dict], params: dict) -> float:
    """The mean IAE of ||e|| of ``controller`` with ``params`` over the ``draws`` (overrides
    of ``scenario``); :data:`FAILED_SCORE` for a draw that diverges or fails."""
    from study.errors import StudyError
    from study.sim.simulate import simulate

    scores = []
    for ov in draws:
        try:
            run = simulate(scenario.with_overrides(ov | params), controller)
        except (StudyError, ValueError, ArithmeticError):
            scores.append(FAILED_SCORE)
            continue
        s = run.summary
        iae = s.tracking.norm_iae
        scores.append(FAILED_SCORE if run.diverged or not math.isfinite(iae) else float(iae))
    return float(np.mean(scores))


def tune(
    scenario: str,
    sets: dict,
    controllers: tuple[str, ...] = SPACES,
    trials: int = DEFAULT_TRIALS,
    population: str | Path | None = None,
    seed: int = 0,
    draws: int = TUNING_DRAWS,
    say: Callable[[str], None] | None = None,
) -> tuple[Tuned, ...]:
    """Tune each controller with the same ``trials`` on the same tuning draws; returns one
    :class:`Tuned` per controller."""
    import optuna

    from study.experiments.population import scenario_value
    from study.model.scenario import load_scenario

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sc = load_scenario(scenario, sets)
    ovs = tuning_draws(population, scenario, sets, draws)
    out = []
    for c in controllers:
        own = {p.key: float(scenario_value(sc, p.key)) for p in search_space(sc, c)}
        # a space widened to the scenario's own value where it lies outside (the paper's
        # k_q = 4 against the guideline's [1, 2]): the untuned choice is a trial of its own
        space = tuple(
            dataclasses.replace(p, low=min(p.low, own[p.key]), high=max(p.high, own[p.key]))
            for p in search_space(sc, c)
        )
        widened = tuple(
            p.key
            for p, q in zip(space, search_space(sc, c), strict=True)
            if (p.low, p.high) != (q.low, q.high)
        )
        sampler = optuna.samplers.TPESampler(seed=seed)
        study = optuna.create_study(direction="minimize", sampler=sampler)
        study.enqueue_trial(own)  # the untuned values first

        def fn(trial, space=space, c=c):
            params = {p.key: trial.suggest_float(p.key, p.low, p.high, log=p.log) for p in space}
            return objective(sc, c, ovs, params)

        study.optimize(fn, n_trials=trials)
        best = {k: float(v) for k, v in study.best_params.items()}
        untuned = study.trials[0].value
        out.append(Tuned(c, own, best, float(untuned), float(study.best_value), trials, draws,
                         widened))  # fmt: skip
        if say is not None:
            say(
                f"tuned {c}: mean IAE {untuned:.3g} -> {study.best_value:.3g} m s ({trials} trials)"
            )
    return tuple(out)
