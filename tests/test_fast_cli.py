"""A fast, talkative command line and honest summaries.

Properties, never timings: what building the parser imports, what a bad input imports before
it is refused, the messages, every error of a file at once, the compile notice, verify's
default table with a solver that ignores a constraint, and the external solve time beside the
solver's own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import solvers
import study
from solvers import FIELDS, Solution, Status, register_solver
from study.cli import main

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "cvxpy", "numba", "casadi", "pandas", "scipy", "control", "matplotlib")


def _python(code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )


def test_building_the_parser_imports_no_heavy_package():
    r = _python(
        f"""
        import json, sys
        import study.cli
        study.cli._parser()
        print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))
        """
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == []


def test_every_command_module_is_one_registered_command():
    """Each module of study/cli/ but the package and its shared helpers is one command, in the
    order of --help, its parser named after it and answering with the module's run."""
    import argparse

    import study.cli as cli

    files = {p.stem for p in (ROOT / "study" / "cli").glob("*.py")} - {"__init__", "_common"}
    names = [m.__name__.rpartition(".")[2] for m in cli.COMMANDS]
    assert sorted(names) == sorted(files) and len(files) == 13
    sub = next(a for a in cli._parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub.choices) == names
    for m in cli.COMMANDS:
        assert sub.choices[m.__name__.rpartition(".")[2]].get_default("_run") is m.run


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--scenario", "paper", "--set", "simulaton.duration=5", "--out", "{tmp}"],
        ["simulate", "--scenario", "papr", "--out", "{tmp}"],
        ["simulate", "--scenario", "paper", "--controller", "propsed", "--out", "{tmp}"],
        ["simulate", "--scenario", "paper", "--solver", "pnm", "--out", "{tmp}"],
        ["sensitivity", "--set", "gains.k_q=-1", "--out", "{tmp}"],
        ["claims", "--set", "gains.k_qq=1", "--out", "{tmp}"],
        ["campaign", "paper-m", "--out", "{tmp}"],
        ["verify", "--solvers", "pnm"],
        ["solve", "--solver", "pnm", "--input", "a.csv", "--output", "b.csv"],
        ["report", "--set", "simulation.dt=-1", "--out", "{tmp}"],
    ],
)
def test_a_bad_input_is_refused_before_any_heavy_import(tmp_path, argv):
    argv = [a.replace("{tmp}", str(tmp_path / "out")) for a in argv]
    r = _python(
        f"""
        import json, sys
        from study.cli import main
        code = main({argv!r})
        print(json.dumps([code, [m for m in {HEAVY!r} if m in sys.modules]]))
        """
    )
    code, heavy = json.loads(r.stdout.splitlines()[-1])
    assert code == 2 and heavy == [], (r.stderr, heavy)
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()  # no work, no folder


def test_the_lazy_packages_keep_their_public_names():
    for pkg in (study, solvers):
        assert set(pkg.__all__) <= set(dir(pkg))
        for name in pkg.__all__:
            assert getattr(pkg, name) is not None, name
        with pytest.raises(AttributeError):
            pkg.no_such_name  # noqa: B018
    from study import ControlOutput, simulate  # noqa: F401 - the import is the test
    from study.control.controllers import ControlOutput as same

    assert ControlOutput is same


def test_the_cheap_solver_names_are_the_registry_builtins():
    from solvers.names import BUILTIN_SOLVER_NAMES
    from solvers.registry import SOLVER_NAMES

    assert BUILTIN_SOLVER_NAMES == SOLVER_NAMES


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        (["--set", "simulaton.duration=5"], "table 'simulaton' (did you mean 'simulation'?)"),
        (["--set", "simulation.durtion=5"], "key simulation.durtion (did you mean 'duration'?)"),
        (["--controller", "propsed"], "unknown controller 'propsed' (did you mean 'proposed'?)"),
        (["--solver", "pnm"], "unknown solver 'pnm' (did you mean 'pnn'?)"),
    ],
)  # fmt: skip
def test_did_you_mean_on_simulate(tmp_path, capsys, argv, hint):
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", "paper", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and hint in err[0], err
    assert not out.exists()


def test_did_you_mean_on_a_scenario_a_campaign_and_a_table(tmp_path, capsys):
    assert main(["simulate", "--scenario", "papr", "--out", str(tmp_path / "o")]) == 2
    assert "unknown scenario 'papr' (did you mean 'paper'?)" in capsys.readouterr().err
    assert main(["campaign", "paper-m", "--out", str(tmp_path / "o")]) == 2
    assert "unknown campaign 'paper-m' (did you mean 'paper-mc'?)" in capsys.readouterr().err
    f = tmp_path / "mine.toml"
    f.write_text('base = "paper"\n[simulaton]\nduration = 5.0\n')
    assert main(["simulate", "--scenario", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"auv-study simulate: error: {f}: unknown table [simulaton] (did you mean 'simulation'?)"
    ]


BAD = """\
base = "paper"
[simulaton]
duration = 5.0
[gains]
k_q = -1.0
k_qq = 2.0
[simulation]
dt = "x"
"""


def test_every_error_of_a_scenario_file_at_once(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(BAD)
    out = tmp_path / "out"
    assert (
        main(["simulate", "--scenario", str(f), "--set", "governor.e_maxx=1", "--out", str(out)])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    prefix = "auv-study simulate: error: "
    assert all(line.startswith(prefix) for line in err)
    assert err[0].endswith("5 errors (each below)"), err[0]
    found = "\n".join(err[1:])
    for what in (
        "unknown table [simulaton]",
        "gains.k_q must be > 0, got -1.0",
        "unknown key gains.k_qq (did you mean 'k_q'?)",
        "simulation.dt must be a number, got 'x'",
        "unknown key governor.e_maxx (did you mean 'e_max'?)",
    ):
        assert what in found, what
    assert len(err) == 6 and not out.exists()
    # the library's exception: one line, every error in it, the lines for the command line
    from study.model.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    assert "\n" not in str(e.value) and str(e.value).startswith(f"{f}: 4 errors: ")
    assert len(e.value.lines) == 5


def test_every_cross_check_that_fails_is_reported(capsys, tmp_path):
    from study.model.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError) as e:
        load_scenario("paper", {"bounds.u_lower": 5.0, "bounds.tau_u_min": 1e9})
    text = str(e.value)
    assert "2 errors" in text and "bounds.u_lower = 5.0" in text and "bounds.tau_u_min" in text
    # one error keeps its one line as before
    with pytest.raises(
        ScenarioError, match=r"^\S+paper.toml \(with --set\): gains.k_q must be > 0"
    ):
        load_scenario("paper", {"gains.k_q": -1.0})


class _FloatController:
    """Returns one number where a ControlOutput is due."""

    name = "returns-a-float"

    def reset(self, setup):
        pass

    def step(self, m):
        return 0.5


def test_a_controller_returning_a_float_names_itself_and_the_record():
    from study.errors import StudyError
    from study.model.scenario import load_scenario
    from study.sim.simulate import simulate

    sc = load_scenario("paper", {"simulation.duration": 0.05})
    with pytest.raises(StudyError) as e:
        simulate(sc, _FloatController())
    msg = str(e.value)
    assert "'returns-a-float'" in msg and "ControlOutput" in msg and "0.5 (float)" in msg


def test_the_compile_notice_comes_before_the_compilation(monkeypatch, capsys):
    from study.cli import _common
    from study.sim import warmup

    calls = []
    monkeypatch.setattr(warmup, "loop_cached", lambda: False)
    monkeypatch.setattr(
        warmup, "compile_loop", lambda: calls.append(capsys.readouterr().err) or 42.0
    )
    monkeypatch.setattr(warmup, "expected_compile_s", lambda: 51.0)
    _common._compile_first()
    assert calls == ["compiling the closed loop (first run only, about 51 s)...\n"]
    assert "compiled in 42 s" in capsys.readouterr().err
    monkeypatch.setattr(warmup, "loop_cached", lambda: True)
    _common._compile_first()  # cached: nothing said, nothing compiled
    assert capsys.readouterr().err == "" and len(calls) == 1


def test_the_loop_is_cached_once_it_ran():
    from study.model.scenario import load_scenario
    from study.sim.simulate import simulate
    from study.sim.warmup import loop_cached

    simulate(load_scenario("paper", {"simulation.duration": 0.02}), "eso")
    assert loop_cached()  # compiled in this process, or loaded from numba's cache


def test_an_empty_numba_cache_holds_no_loop(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "nb")}
    r = subprocess.run(
        [sys.executable, "-c", "from study.sim.warmup import loop_cached; print(loop_cached())"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    assert r.stdout.strip() == "False", r.stderr


def test_the_kernel_cache_key_covers_every_module_a_kernel_imports():
    """The static closure of :func:`solvers._version.kernel_files` against the modules that
    importing every kernel module really loads (an independent reference)."""
    from solvers._version import kernel_files

    files = {str(f.relative_to(ROOT)) for f in kernel_files()}
    roots = [f for f in files if "import numba" in (ROOT / f).read_text()]
    modules = [r.removesuffix(".py").replace("/", ".") for r in roots]
    r = _python(
        f"""
        import json, sys, importlib
        for m in {modules!r}:
            importlib.import_module(m)
        mods = [m.__file__ for n, m in list(sys.modules.items())
                if n.split(".")[0] in ("study", "solvers") and getattr(m, "__file__", None)]
        print(json.dumps(mods))
        """
    )
    assert r.returncode == 0, r.stderr
    loaded = {str(Path(p).resolve().relative_to(ROOT)) for p in json.loads(r.stdout)}
    assert loaded <= files, loaded - files
    assert "study/sim/loop.py" in files and "solvers/packed.py" in files
    assert not {f for f in files if f.startswith("study/cli/")}  # the command line, every module
    for edited_often in ("study/report/build.py", "study/experiments/claims.py"):
        assert edited_often not in files


def test_stage_progress_prints_one_line_per_stage_off_a_terminal(capsys):
    from study.cli._common import _stage_progress

    update = _stage_progress("sensitivity")
    for k in range(4):
        update("grid", k, 3)
    update("bisection 1", 0, 1)
    update("bisection 1", 1, 1)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0].startswith("sensitivity: grid: 3 cells done in ")
    assert err[1].startswith("sensitivity: bisection 1: 1 cells done in ")


class _IgnoresTheEllipse:
    """Projected gradient on the box, the energy ellipse ignored; always says optimal."""

    name = "t-ignores-ellipse"

    def solve(self, problem, warm_start=None):
        rho = np.clip(problem.unconstrained_minimiser(), problem.lo, problem.hi)
        return Solution(self.name, Status.OPTIMAL, rho, 0.0)


def test_verify_shows_a_plugins_downgraded_answers_by_default(capsys):
    register_solver("t-ignores-ellipse", _IgnoresTheEllipse, replace=True)
    try:
        code = main(["verify", "--instances", "200", "--solvers", "exact", "t-ignores-ellipse"])
    finally:
        solvers.unregister_solver("t-ignores-ellipse")
    out = capsys.readouterr().out
    assert code == 1  # a target missed
    header = next(line for line in out.splitlines() if line.startswith("| solver"))
    cols = [c.strip() for c in header.strip("|").split("|")]
    row = next(line for line in out.splitlines() if line.startswith("| t-ignores-ellipse"))
    vals = dict(zip(cols, [c.strip() for c in row.strip("|").split("|")], strict=True))
    for status in Status:  # every status count is in the default table
        assert status.value in cols
    # it says optimal every time: every answer not optimal after the check was downgraded
    n = int(vals["instances"])
    assert int(vals["downgraded"]) == n - int(vals["optimal"]) > 0
    assert vals["target"].startswith("NOT met") and out.rstrip().endswith("NOT met")
    exact = next(line for line in out.splitlines() if line.startswith("| exact"))
    assert "| met" in exact


class _Sleepy:
    """The right answer after a 2 ms sleep, reporting no time at all."""

    name = "t-sleepy"

    def __init__(self):
        from solvers import make_solver

        self.exact = make_solver("exact")

    def solve(self, problem, warm_start=None):
        time.sleep(0.002)
        s = self.exact.solve(problem)
        return Solution(self.name, s.status, s.rho, s.y)  # build and solve times left at 0


# time.sleep sleeps at least its argument: 2 ms is a floor of the external time, never flaky
FLOOR_US = 2000.0


def test_the_benchmark_times_a_solver_from_outside():
    from solvers.benchmark import run_benchmark, summarise

    register_solver("t-sleepy", _Sleepy, replace=True)
    try:
        res = run_benchmark(n_per_case=1, repeat=1, solvers=["t-sleepy"])
    finally:
        solvers.unregister_solver("t-sleepy")
    assert (res["time_us"] >= FLOOR_US).all() and (res["reported_us"] == 0.0).all()
    row = summarise(res).iloc[0]
    assert row["median_us"] >= FLOOR_US and row["reported_median_us"] == 0.0


def test_the_harness_and_the_test_set_time_a_solver_from_outside(tmp_path, capsys):
    from solvers.instances import instance_set
    from study.experiments import testset
    from study.experiments.harness import offline, offline_table
    from study.files import write_csv

    probs = [p for _, p in instance_set(1, 0)]
    fields = np.array([[getattr(p, f) for f in FIELDS] for p in probs])
    register_solver("t-sleepy", _Sleepy, replace=True)
    try:
        rows = offline("hand", fields, "t-sleepy", 1)
        import pandas as pd

        frame = pd.DataFrame(fields, columns=list(FIELDS))
        frame.insert(0, "id", [f"i{k}" for k in range(len(frame))])
        write_csv(tmp_path / "instances.csv", frame)
        run = testset.run(tmp_path, ["t-sleepy"])
    finally:
        solvers.unregister_solver("t-sleepy")
    assert (rows["wall_time_s"] * 1e6 >= FLOOR_US).all()
    table = offline_table(rows)
    assert (table["time_p50_us"] >= FLOOR_US).all() and (table["reported_p50_us"] == 0).all()
    assert (run.results["p50_us"] >= FLOOR_US).all()
    assert (run.results["reported_p50_us"] == 0).all()
    from study.report.testset import render_run

    text = render_run(run, tmp_path)
    assert "external p50 µs" in text and "solver-reported p50 µs" in text and " us" not in text
