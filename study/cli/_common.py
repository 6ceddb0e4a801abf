"""What the commands share: argument types, the one-line-error parser, scenario and solver
checks, output checks, the compile notice and progress reporting.

Nothing here imports numpy, numba, pandas or a solver at module level: building the parser,
--help and every argument check stay fast; each helper imports what it needs when called.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

EXIT_USAGE = 2

# The upper limit of every count a command takes, checked as its arguments are parsed (one
# line, exit 2, before any work); each option's --help states its limit and this reason.
# Campaign runs and claim seeds: study.experiments.campaign.MAX_RUNS (validating a draw takes
# about 1.2 ms: a million is 20 minutes before the first run; a test holds the two equal).
MAX_RUNS = 1_000_000
MAX_TUNE = 1000  # claims --tune: trials per controller, each a run per tuning draw
MAX_DRAWS = 4096  # claims --draws: study.experiments.population.MAX_DRAWS (a test checks)
# Dask worker processes: each holds numba's compiled loop and the scientific stack (about
# 0.3 GB): 64 are about 20 GB, and workers beyond the machine's cores only queue.
MAX_WORKERS = 64
# verify's problems: each is held with every solver's answer (about 3 kB) and judged in long
# double (about 2 ms per solver here): a million is about 3 GB and half an hour per solver.
MAX_INSTANCES = 1_000_000
# verify's channels: the governors have 2 (vertical plane) or 3 (6-DOF); the judge and the
# conic back-ends grow with N (64 channels: about 4 s an instance for every solver here).
MAX_CHANNELS = 64
# bench's instances per case (6 cases): 10 000 is 60 000 solves per solver and repetition,
# about 5 h for the slowest back-end (cvxpy-scs, 0.3 s a solve).
MAX_CASES = 10_000
# bench's repetitions (the fastest kept): past 100 the minimum no longer moves, the time does.
MAX_REPEAT = 100
# sensitivity's seeds per cell: about 210 cells (and the bisections) of 3 controllers each:
# 1000 seeds are over 600 000 closed-loop runs, days on 2 cores.
MAX_SENSITIVITY_SEEDS = 1_000
# plot's run folders: each run is drawn in its own dash pattern and width (5 of each); past 8
# two runs of one controller would be drawn alike, and every log is held in memory.
MAX_PLOT_RUNS = 8


# the command line being parsed (main sets it): a missing argument's error first names a
# mistyped --scenario, which would otherwise hide behind it
ARGV: list[str] = []


def _scenario_hint(argv: list[str]) -> str | None:
    """The one-line error of an unknown ``--scenario`` in ``argv`` (None if it is known, not
    given, or a ``--plugin`` may yet register it)."""
    if any(a == "--plugin" or a.startswith("--plugin=") for a in argv):
        return None
    name = None
    for i, a in enumerate(argv):
        if a == "--scenario" and i + 1 < len(argv):
            name = argv[i + 1]
        elif a.startswith("--scenario="):
            name = a.split("=", 1)[1]
    if name is None:
        return None
    from study.errors import StudyError
    from study.family import family_of

    try:
        family_of(name)
    except StudyError as exc:
        return str(exc)
    return None


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (the usage goes to --help)."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        if message.startswith("the following arguments are required"):
            message = _scenario_hint(ARGV) or message
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text} is negative")
    return v


def _count(limit: int, minimum: int = 1):
    """An argparse type: an integer in [minimum, limit] (the limit's reason is in --help)."""

    def count(text: str) -> int:
        v = _nonneg_int(text)
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{text} must be >= {minimum}")
        if v > limit:
            raise argparse.ArgumentTypeError(f"{text} is over the limit of {limit:,}")
        return v

    return count


def _channels(text: str) -> int:
    v = _nonneg_int(text)
    if v < 2:
        raise argparse.ArgumentTypeError(f"must be >= 2, got {text}")
    if v > MAX_CHANNELS:
        raise argparse.ArgumentTypeError(f"{text} is over the limit of {MAX_CHANNELS}")
    return v


def _add_workers(p: argparse.ArgumentParser, help: str) -> None:
    p.add_argument(
        "--workers",
        type=_count(MAX_WORKERS),
        metavar="N",
        help=f"{help}; at most {MAX_WORKERS} (a worker process holds about 0.3 GB)",
    )


def _pos_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return v


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value (dotted key, TOML value), e.g. --set "
        "governor.e_max=0.9; repeatable, each key once: a key given twice, a table as value or "
        "a line break is refused",
    )


def _add_solve_timeout(p) -> None:
    p.add_argument(
        "--solve-timeout",
        type=_pos_float,
        metavar="S",
        help="wall-clock limit of one solve for plugin solvers and pnn-reference "
        "(default 10 s; a solve over it is an error with raw status timeout)",
    )


def _add_call_timeout(p) -> None:
    p.add_argument(
        "--call-timeout",
        type=_pos_float,
        metavar="S",
        help="wall-clock limit of one call into a plugin's controller, guidance law, path, "
        "vehicle or solver (default 10 s: a control step takes micro- to milliseconds); a run "
        "with a plugin's code runs in a worker process stopped at the limit, its periods "
        "before the call kept",
    )


def _set_call_timeout(value: float | None) -> None:
    """The CLI's --call-timeout as this process's limit (study.sim.guard; None: its default)."""
    if value is not None:
        from study.sim.guard import set_call_timeout

        set_call_timeout(value)


def _timeout(value: float | None):
    """The CLI's --solve-timeout for solvers.registry.make_solver (None: its default)."""
    return "default" if value is None else value


def _scenario_names() -> list[str]:
    from study.model.scenario import scenario_names

    return scenario_names()


def _shipped_names() -> str:
    """Every family's shipped scenarios, for a help text (read from the folders, no numpy)."""
    from study.family import family_names, get_family

    return "; ".join(f"{f}: {', '.join(get_family(f).scenario_names())}" for f in family_names())


def _scenario(name: str, sets: list[str]):
    """The scenario with its overrides, its governor's solver checked before any work (every
    command that runs a scenario runs that solver, so a name the registry lacks ends here)."""
    from study.family import get_family
    from study.model.scenario import load_scenario, parse_overrides

    sc = load_scenario(name, parse_overrides(sets))
    solver = getattr(getattr(sc, "governor", None), "solver", None)  # none: no governor
    if solver:
        channels = getattr(get_family(sc.family).loop_part(), "governor_channels", 2)
        _check_solvers([solver], channels)
    return sc


def _check_solvers(names, channels: int = 2) -> None:
    """Unknown names, missing back-ends and solvers that do not take ``channels`` channels
    fail before the long run."""
    names = list(names or [])
    if not names:
        return
    if "solvers.registry" not in sys.modules:  # no plugin registered a solver: names suffice
        from solvers.errors import UnknownSolver, UnsupportedChannels
        from solvers.names import (
            BUILTIN_CHANNELS,
            BUILTIN_SOLVER_NAMES,
            unknown_solver_message,
            unsupported_channels_message,
        )

        for n in names:
            if n not in BUILTIN_SOLVER_NAMES:
                raise UnknownSolver(unknown_solver_message(n, list(BUILTIN_SOLVER_NAMES)))
            if channels not in BUILTIN_CHANNELS.get(n, (channels,)):
                raise UnsupportedChannels(
                    unsupported_channels_message(n, BUILTIN_CHANNELS[n], channels)
                )
    from solvers import make_solver

    for n in names:
        make_solver(n).check_channels(channels)


def check_controllers(names, sc, family: str | None = None) -> None:
    """Every name a registered controller of the scenario's family, and each able to run here
    (before any work): :func:`study.sim.family.check_controllers`."""
    from study.sim.family import check_controllers as check

    check(family or sc.family, names, sc)


def _json_text(obj) -> str:
    from study.sim.metrics import jsonable

    return json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n"


def _out_file(path: Path | None, inputs=()) -> None:
    if path is not None:
        from study.files import check_output_file

        check_output_file(path, inputs)


def _print_key(names) -> None:
    """What the networks among the rows ``names`` are (pnn, pnn-paper), one line."""
    from solvers.registry import solver_key

    key = solver_key(names)
    if key:
        print(key)


def _compile_first(family: str = "vertical") -> None:
    """Compile the family's closed loop now if numba's cache lacks it, saying so (first run
    only).

    Before any progress bar (none sits at 0 % while numba works), and in this process before
    a Dask cluster starts (its workers then load the cache instead of compiling at once).
    """
    from study.family import get_family

    get_family(family).loop_part().compile_ahead(
        lambda line: print(line, file=sys.stderr, flush=True)
    )


def _stage_progress(command: str):
    """A callback ``(stage, done, total)``: a tqdm bar per stage when stderr is a terminal,
    else one line as each stage ends (with its time)."""
    import time

    tty = sys.stderr.isatty()
    state: dict = {}

    def update(stage: str, done: int, total: int) -> None:
        if state.get("stage") != stage:
            if "bar" in state:
                state.pop("bar").close()
            state.update(stage=stage, t0=time.perf_counter())
            if tty:
                from tqdm import tqdm

                state["bar"] = tqdm(total=total, desc=f"{command}: {stage}", unit="cell")
        if "bar" in state:
            state["bar"].update(done - state["bar"].n)
        if done >= total and "stage" in state:
            if "bar" in state:
                state.pop("bar").close()
            else:
                took = time.perf_counter() - state["t0"]
                print(
                    f"{command}: {stage}: {total} cells done in {took:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            state.pop("stage")

    return update


def _bar(desc: str):
    """A tqdm progress callback ``(done, total)`` when stderr is a terminal, else None (off a
    terminal a run's one stage is its summary line on stdout; the compile notice comes first)."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    state: dict = {}

    def update(done: int, total: int) -> None:
        if "bar" not in state:
            state["bar"] = tqdm(total=total, desc=desc, unit="step", leave=False)
        b = state["bar"]
        b.update(done - b.n)
        if done >= total:
            b.close()

    return update
