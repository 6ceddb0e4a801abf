"""``auv-study claims``: the paper's claims as rates over disturbance seeds."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from study.cli._common import (
    MAX_DRAWS,
    MAX_RUNS,
    MAX_TUNE,
    _add_call_timeout,
    _add_set,
    _add_workers,
    _bar,
    _compile_first,
    _count,
    _json_text,
    _out_file,
)
from study.errors import StudyError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``claims`` command's arguments and help, added to ``sub``; returns its parser."""
    claims = sub.add_parser(
        "claims",
        help="the paper's claims over a designed population of set-ups and over seeds",
        description=(
            "Decide C1-C11 and the checks K1-K3 with the proposed, ESO-based and PI "
            "controllers over a designed population of set-ups (quasi-random draws of the "
            "start, path.chi0, the sudden changes, the trim, E_max, the disturbance intensity "
            "and the nominal masses around the scenario, each with a fresh noise seed; the "
            "default population or --population FILE) and, beside it, over disturbance seeds "
            "alone (the scenario's own seed and the next ones). Each sample is drawn in looks "
            "of 25, 50, 100, ... up to its cap (--draws, --seeds) until every claim's "
            "family-wise interval decides; a claim still open is 'undecided at n'. Every "
            "controller is first tuned with the same budget (--tune) on draws of its own and "
            "the set-ups decided again with the tuned controllers. On a Dask LocalCluster of N "
            "worker processes or an existing cluster at ADDRESS; resumable (DIR/population/, "
            "DIR/tuned/ and DIR/noise/ are the campaigns, DIR/tuning.json the tuned values). "
            "Writes DIR/claims.md, "
            "DIR/claims.json (one record per claim), DIR/claims.csv (one row per sample, draw "
            "and claim), DIR/population.csv (the draws' factor values) and DIR/scenario.toml "
            "(every value of the scenario, --set applied). On a 3-D "
            "scenario (helix-3d, survey-3d or a 3-D file): the 3-D claims over N draws (a seed, "
            "a moved start and a random current each) with the proposed, ESO-based, PI and "
            "ALOS controllers, and the 3-D MPC on the first --mpc-draws of them; writes "
            "DIR/claims.md, DIR/claims.csv, DIR/runs.csv and DIR/scenario.toml."
        ),
    )
    claims.add_argument("--scenario", default="paper", metavar="NAME_OR_FILE")
    _add_set(claims)
    claims.add_argument(
        "--seeds",
        type=_count(MAX_RUNS),
        metavar="N",
        help="the noise sample's cap (200; 3-D: its draws, 100); at most "
        f"{MAX_RUNS:,}, as a campaign's runs (each draw is validated before the first run)",
    )
    claims.add_argument(
        "--draws",
        type=_count(MAX_DRAWS),
        metavar="N",
        help=f"the population's cap (200); at most {MAX_DRAWS:,}; 'holds' needs about 9 z^2 "
        "draws that all hold (100 at the four looks of a cap of 200)",
    )
    claims.add_argument(
        "--tune",
        type=_count(MAX_TUNE, minimum=0),
        metavar="N",
        help=f"tune each controller with N trials (30; at most {MAX_TUNE:,}; 0: no tuning) on "
        "draws of their own, and decide the claims with the tuned controllers too",
    )
    claims.add_argument(
        "--population",
        metavar="FILE",
        help="a population of set-ups (TOML, as study/populations/vertical.toml)",
    )
    _add_workers(claims, "LocalCluster workers")
    _add_call_timeout(claims)
    claims.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler")
    claims.add_argument("--out", required=True, type=Path, metavar="DIR")
    claims.add_argument("--json", type=Path, metavar="FILE", help="also write the records")
    claims.add_argument(
        "--mpc-draws",
        type=_count(MAX_RUNS, minimum=0),
        metavar="N",
        help="3-D scenarios: how many of the draws run the 3-D MPC too, for M1-M3 (default: "
        f"20, at most --seeds and {MAX_RUNS:,}; 0: none; an MPC run takes about 20 s)",
    )
    return claims


_OPTIONS = (
    ("--scheduler", "scheduler"),
    ("--json", "json"),
    ("--mpc-draws", "mpc_draws"),
    ("--draws", "draws"),
    ("--population", "population"),
    ("--tune", "tune"),
)


def run(args: argparse.Namespace) -> int:
    """Run ``auv-study claims`` on a scenario of any model family; returns the exit status."""
    from study.experiments.family import ClaimsRequest
    from study.family import family_of
    from study.model.scenario import scenario_files

    fam = family_of(args.scenario)  # one line for an unknown name, before numpy
    part = fam.study_part()
    given = [flag for flag, opt in _OPTIONS if getattr(args, opt) is not None]
    refused = [flag for flag in given if dict(_OPTIONS)[flag] not in part.claims_options]
    if refused:
        raise StudyError(
            f"{args.scenario} is a {fam.name} scenario ({fam.title}): {', '.join(refused)} "
            f"{'does' if len(refused) == 1 else 'do'} not apply to its claims"
        )
    req = ClaimsRequest(
        scenario=args.scenario,
        sets=tuple(args.set),
        seeds=args.seeds,
        out=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        plugins=tuple(args.plugins or ()),
        mpc_draws=args.mpc_draws,
        call_timeout=args.call_timeout,
        draws=args.draws,
        population=args.population,
        tune=args.tune,
    )
    part.check_claims(req)  # the scenario, the seeds' cap, the folder: before any work
    report = fam.report_part()
    inputs = scenario_files(args.scenario)
    if args.out.is_dir():
        for name in report.claims_files:
            _out_file(args.out / name, inputs)
    if args.json is not None:
        _out_file(args.json, inputs)
    _compile_first(fam.name)

    def say(line: str) -> None:
        print(f"claims: {line}", file=sys.stderr, flush=True)

    outcome = part.run_claims(req, say, progress=_bar(f"claims {args.scenario}"))
    text = report.write_claims(args.out, outcome)
    print(text)
    if args.json is not None:
        from study.files import write_text

        write_text(args.json, _json_text(outcome.records))
    if outcome.retry:
        print(
            f"auv-study claims: {outcome.retry} runs failed for reasons of the machine; run the "
            "same command again to compute them",
            file=sys.stderr,
        )
        return 1
    return 0
