"""``auv-study``: the command line; the only place that prints, exits, or turns errors into text.

Every user error (a bad file, a bad value, an unknown name) ends in one line per problem on
standard error and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from solvers import SolverPackageError, available_solvers
from study.scenario import ScenarioError

EXIT_USAGE = 2

_DESCRIPTION = """\
Constrained path following of an underactuated AUV in the vertical plane (Peng, Wang, Han 2019):
the closed loop and its baselines, python-control analyses, and the reference governor's
problem (22) solved by a projection neural network, Clarabel, cvxpy and an exact oracle, compared
offline and in the loop. `auv-study report` regenerates the whole study."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="auv-study", description=_DESCRIPTION)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    solve = sub.add_parser(
        "solve",
        help="solve a CSV batch of governor problems with one solver",
        description=(
            "Read one governor problem (22) per row (columns id, lam1_u, lam2_u, lam1_q, lam2_q, "
            "u_c, u, q_c, q, lo_u, hi_u, lo_q, hi_q, m_u, m_q, e_max; bounds may be inf/-inf; "
            "extra columns pass through) and write every input column plus u_o, q_o, y, status, "
            "objective, max_violation, iterations, solve_time_s, in input order. If any row is "
            "invalid nothing is written and each offending row is reported; OUT is replaced "
            "atomically."
        ),
    )
    solve.add_argument("--solver", required=True, metavar="NAME",
                       help=f"one of: {', '.join(available_solvers())}")  # fmt: skip
    solve.add_argument("--input", required=True, type=Path, metavar="IN.csv")
    solve.add_argument("--output", required=True, type=Path, metavar="OUT.csv")

    bench = sub.add_parser(
        "bench",
        help="time every solver on a seeded instance set and print a table",
        description=(
            "Solve a fixed, seeded set of governor problems spanning every active-set case "
            "(none, box, energy, both, infeasible) plus badly scaled ones with every installed "
            "solver; print median, p95 and max microseconds per solve, iterations, the largest "
            "objective gap to the exact oracle, the largest violation, and each solver's median "
            "time as a ratio to cvxpy-clarabel measured in the same run."
        ),
    )
    bench.add_argument("--cases", type=int, default=100, metavar="N",
                       help="instances per case (default 100)")  # fmt: skip
    bench.add_argument("--seed", type=int, default=0, help="instance-set seed (default 0)")
    bench.add_argument("--repeat", type=int, default=3, metavar="K",
                       help="repetitions per instance, fastest kept (default 3)")  # fmt: skip
    bench.add_argument("--solvers", nargs="+", metavar="NAME",
                       help="solvers to run (default: every installed one, plus pnn-unscaled)")
    bench.add_argument("--json", type=Path, metavar="FILE",
                       help="also write the table as a list of records")  # fmt: skip
    bench.add_argument("--csv", type=Path, metavar="FILE",
                       help="also write every (solver, instance) result in long format")
    bench.add_argument("--no-loop", action="store_true",
                       help="skip the closed-loop benchmark (PNN governor against ESO-only)")
    simulate = sub.add_parser(
        "simulate",
        help="run one closed loop and write its log and summary",
        description=(
            "Simulate a scenario (a shipped name or a TOML file) with the proposed controller "
            "(reference governor + law (17)), the ESO-based law, or the PI baseline. Writes "
            "DIR/timeseries.csv (one row per control period) and DIR/summary.json (tracking, "
            "input-bound violations, ESO accuracy, governor figures)."
        ),
    )
    simulate.add_argument("--scenario", required=True, metavar="NAME_OR_FILE",
                          help="shipped: " + ", ".join(_scenario_names()))  # fmt: skip
    simulate.add_argument("--controller", choices=("proposed", "eso", "pi"), default="proposed")
    simulate.add_argument("--solver", metavar="NAME",
                          help="governor solver (default: the scenario's)")  # fmt: skip
    simulate.add_argument("--seed", type=int, help="disturbance seed (default: the scenario's)")
    simulate.add_argument("--out", required=True, type=Path, metavar="DIR")
    analyse = sub.add_parser(
        "analyse",
        help="python-control analyses: bandwidths, guideline, Theorem 1 bounds, cross-check",
        description=(
            "Analyse a scenario's loops with python-control: the ESO per channel (poles, "
            "sigma -> sigma_hat bandwidth, step response), the bandwidths from outer to inner "
            "loop, the gain guideline of Sec. III-D, the Lyapunov matrix and the Theorem 1 "
            "bounds held against a simulation, a pitch-gain sweep, and the fixed-step "
            "simulator against control.input_output_response."
        ),
    )
    analyse.add_argument("--scenario", default="paper", metavar="NAME_OR_FILE")
    analyse.add_argument("--json", type=Path, metavar="FILE", help="also write the figures")
    analyse.add_argument("--figures", type=Path, metavar="DIR",
                         help="write Bode, pole map, step response and gain sweep PNGs")
    analyse.add_argument("--quick", action="store_true",
                         help="shorter sweep and cross-check (for tests)")
    compare = sub.add_parser(
        "compare",
        help="cross-validate the governor solvers offline and in the loop",
        description=(
            "Capture every governor instance of each scenario's closed loop, solve them with "
            "every solver under three accuracy profiles (cold, and warm for the PNN), run each "
            "scenario with each solver as the governor's, and sweep the PNN's epsilon. Writes "
            "DIR/results.csv, DIR/inloop.csv, DIR/eps.csv and DIR/summary.md; a rerun into "
            "the same DIR keeps finished units unless --rerun."
        ),
    )
    compare.add_argument("--scenarios", nargs="+", metavar="NAME",
                         help="default: every shipped scenario")  # fmt: skip
    compare.add_argument("--solvers", nargs="+", metavar="NAME",
                         help="default: exact pnn clarabel cvxpy-clarabel cvxpy-ecos cvxpy-scs")
    compare.add_argument("--quick", action="store_true",
                         help="10 s runs and one instance in 500 (about a minute)")
    compare.add_argument("--rerun", action="store_true", help="recompute finished units")
    compare.add_argument("--out", required=True, type=Path, metavar="DIR")
    report = sub.add_parser(
        "report",
        help="regenerate the whole study into reports/ (the main job)",
        description=(
            "Simulate the paper's scenario with the three controllers, every shipped scenario, "
            "the python-control analyses, the solver benchmark and the cross-validation, and "
            "write OUT/index.md with PNG figures and CSV tables beside it. Built in a temporary "
            "folder and moved into place: a failure leaves the previous report as it was."
        ),
    )
    report.add_argument("--out", type=Path, default=Path("reports"), metavar="DIR",
                        help="default: reports")  # fmt: skip
    report.add_argument("--quick", action="store_true", help="shortened runs (for tests)")
    return parser


def _cmd_report(args: argparse.Namespace) -> int:
    from study.report import build_report

    if args.out.exists() and not args.out.is_dir():
        raise SolverPackageError(f"{args.out}: exists and is not a folder")
    try:
        path = build_report(args.out, quick=args.quick,
                            progress=_progress(desc="report", unit="stage"))  # fmt: skip
    except Exception as exc:
        raise SolverPackageError(f"report failed, previous report kept: {exc}") from exc
    print(f"report written: {path / 'index.md'}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from solvers import make_solver
    from study.compare import run_compare
    from study.harness import HARNESS_SOLVERS
    from study.scenario import load_scenario

    scenarios = args.scenarios or _scenario_names()
    for name in scenarios:
        load_scenario(name)  # unknown names fail before the long run
    solvers = args.solvers or list(HARNESS_SOLVERS)
    for name in solvers:
        make_solver(name)
    if "exact" not in solvers:
        solvers = ["exact", *solvers]
    if args.out.exists() and not args.out.is_dir():
        raise SolverPackageError(f"{args.out}: exists and is not a folder")
    text = run_compare(args.out, scenarios, solvers, args.quick, args.rerun,
                       progress=_progress(desc="compare", unit="unit"))  # fmt: skip
    print(text)
    return 0


def _cmd_analyse(args: argparse.Namespace) -> int:
    from study.analysis_report import analyse_scenario, format_analysis, write_figures
    from study.scenario import load_scenario

    sc = load_scenario(args.scenario)
    for target in (args.json, args.figures):
        if target is not None and not target.parent.is_dir():
            raise SolverPackageError(f"{target}: folder {target.parent} does not exist")
    result = analyse_scenario(sc, quick=args.quick)
    print(format_analysis(result))
    if args.json is not None:
        _write_text(args.json, json.dumps(result["json"], indent=2) + "\n")
    if args.figures is not None:
        args.figures.mkdir(exist_ok=True)
        for f in write_figures(sc, result, args.figures):
            print(f"figure: {f}")
    return 0


def _scenario_names() -> list[str]:
    from study.scenario import scenario_names

    return scenario_names()


def _cmd_simulate(args: argparse.Namespace) -> int:
    from study.metrics import summarise_run
    from study.scenario import load_scenario
    from study.simulate import simulate

    sc = load_scenario(args.scenario)
    if args.solver is not None:
        from solvers import make_solver

        make_solver(args.solver)  # an unknown name fails before the run
    if args.out.exists() and not args.out.is_dir():
        raise SolverPackageError(f"{args.out}: exists and is not a folder")
    progress = _progress(desc=f"{sc.name}/{args.controller}", unit="step", mininterval=0.5)
    log = simulate(sc, args.controller, solver=args.solver, seed=args.seed, progress=progress)
    seed = sc.disturbance.seed if args.seed is None else args.seed
    summary = summarise_run(log, sc.name, args.controller, seed)
    args.out.mkdir(parents=True, exist_ok=True)
    from solvers.batch import write_atomic

    write_atomic(log, args.out / "timeseries.csv")
    _write_text(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    tr, vi = summary["tracking"], summary["input_violations"]
    print(f"{sc.name}/{args.controller}: {len(log)} steps; final error norm "
          f"{tr['final_norm']:.3g}; input excess tau_u {vi['u']['all']['largest']:.3g} N, "
          f"tau_q {vi['q']['all']['largest']:.3g} N m -> {args.out}")  # fmt: skip
    return 0


def _cmd_solve(args: argparse.Namespace) -> int:
    from solvers import make_solver
    from solvers.batch import read_batch, solve_batch, write_atomic

    solver = make_solver(args.solver)  # before reading: an unknown name fails fast
    frame, problems = read_batch(args.input)
    result = solve_batch(frame, problems, solver)
    write_atomic(result, args.output)
    counts = result["status"].value_counts().to_dict()
    summary = ", ".join(f"{v} {k}" for k, v in counts.items())
    print(f"{len(result)} problems solved with {args.solver} ({summary}) -> {args.output}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from solvers.benchmark import run_benchmark, summarise
    from solvers.registry import make_solver

    if args.cases < 1 or args.repeat < 1:
        raise SolverPackageError("--cases and --repeat must be >= 1")
    for name in args.solvers or []:
        make_solver(name)  # unknown names fail before the long run
    progress = _progress(desc="solvers", unit="solver")
    results = run_benchmark(args.cases, args.seed, args.repeat, args.solvers, progress)
    table = summarise(results)
    print(f"auv-study bench: {len(results)} solves, {args.cases} instances per case, "
          f"seed {args.seed}, fastest of {args.repeat}")  # fmt: skip
    print(format_bench_table(table))
    loop = None
    if not args.no_loop:
        from study.harness import closed_loop_benchmark
        from study.scenario import load_scenario

        loop = closed_loop_benchmark(load_scenario("paper"))
        print(f"\nclosed loop, paper scenario ({loop['duration_s']:g} s simulated, fastest of 3): "
              f"PNN governor {loop['proposed_wall_s']:.3f} s wall "
              f"({loop['proposed_sim_s_per_s']:.0f} sim-s/s), ESO-only {loop['eso_wall_s']:.3f} s "
              f"({loop['eso_sim_s_per_s']:.0f} sim-s/s): governor overhead "
              f"{loop['overhead_ratio']:.2f}x")  # fmt: skip
    if args.json is not None:
        records = table.to_dict(orient="records")
        if loop is not None:
            records.append({"solver": "closed-loop", **loop})
        _write_text(args.json, json.dumps(records, indent=2) + "\n")
    if args.csv is not None:
        from solvers.batch import write_atomic

        write_atomic(results, args.csv)
    return 0


def format_bench_table(table) -> str:
    """The benchmark summary as a Markdown table with readable number formats."""
    shown = table[[
        "solver", "median_us", "p95_us", "max_us", "speedup", "ratio_to_cvxpy_clarabel",
        "iterations_median", "max_objective_gap", "max_violation", "optimal_rate",
        "infeasible_detected",
    ]].rename(columns={"speedup": "x faster than cvxpy-clarabel"})  # fmt: skip
    return shown.to_markdown(index=False, floatfmt=".3g")


def _progress(**kwargs):
    """A tqdm wrapper when standard error is a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return lambda it: tqdm(it, **kwargs)


def _write_text(path: Path, text: str) -> None:
    from study.files import write_text_atomic

    if not path.parent.is_dir() and str(path.parent):
        raise SolverPackageError(f"{path}: folder {path.parent} does not exist")
    write_text_atomic(path, text)


_COMMANDS = {"solve": _cmd_solve, "bench": _cmd_bench, "simulate": _cmd_simulate,
             "analyse": _cmd_analyse, "compare": _cmd_compare, "report": _cmd_report}


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``auv-study``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except (SolverPackageError, ScenarioError) as exc:
        for line in getattr(exc, "lines", None) or [str(exc)]:
            print(f"auv-study {args.command}: error: {line}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("auv-study: interrupted", file=sys.stderr)
        return 130
