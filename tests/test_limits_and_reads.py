"""Every count a command takes has a stated upper limit, checked before any work; what
``load_run``, ``plot`` and ``testset run`` read is validated (types, ranges, required columns,
the test set's manifest and hash) and refused in one line."""

from __future__ import annotations

import argparse
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from solvers import FIELDS, Problem, make_solver
from study.cli import _common, _parser, main
from study.sim.results import NotARunError, load_run

# (command, option, limit): every count option of every command
COUNTS = [
    ("campaign", "--runs", _common.MAX_RUNS),
    ("campaign", "--workers", _common.MAX_WORKERS),
    ("claims", "--seeds", _common.MAX_RUNS),
    ("claims", "--workers", _common.MAX_WORKERS),
    ("claims", "--mpc-draws", _common.MAX_RUNS),
    ("claims", "--draws", _common.MAX_DRAWS),
    ("claims", "--tune", _common.MAX_TUNE),
    ("sensitivity", "--seeds", _common.MAX_SENSITIVITY_SEEDS),
    ("sensitivity", "--workers", _common.MAX_WORKERS),
    ("verify", "--instances", _common.MAX_INSTANCES),
    ("verify", "--slow-instances", _common.MAX_INSTANCES),
    ("verify", "--channels", _common.MAX_CHANNELS),
    ("bench", "--cases", _common.MAX_CASES),
    ("bench", "--repeat", _common.MAX_REPEAT),
]
NEEDS = {"campaign": ["paper-mc"], "claims": [], "sensitivity": []}
OUT = {"campaign", "claims", "sensitivity"}


def _argv(command, option, value, tmp_path):
    out = ["--out", str(tmp_path / "out")] if command in OUT else []
    return [command, *NEEDS.get(command, []), option, str(value), *out]


def _subparser(command) -> argparse.ArgumentParser:
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]


@pytest.mark.parametrize(("command", "option", "limit"), COUNTS)
def test_a_count_over_its_limit_is_one_line_before_any_work(
    tmp_path, capsys, command, option, limit
):
    code = main(_argv(command, option, limit + 1, tmp_path))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"argument {option}: {limit + 1} is over the limit of {limit:,}" in err[0]
    assert not (tmp_path / "out").exists()
    # the limit itself is taken, and the help states it
    args = _parser().parse_args(_argv(command, option, limit, tmp_path))
    assert getattr(args, option[2:].replace("-", "_")) == limit
    (action,) = [a for a in _subparser(command)._actions if option in a.option_strings]
    assert f"{limit:,}" in action.help or str(limit) in action.help, action.help


def test_every_count_option_has_a_limit():
    """A new count option without a limit fails here: every int-typed option of every command
    that is not a seed is in COUNTS."""
    listed = {(c, o) for c, o, _ in COUNTS}
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        for a in p._actions:
            t = getattr(a.type, "__name__", "")
            if t in ("count", "_channels", "_pos_int"):
                assert (name, a.option_strings[0]) in listed, (name, a.option_strings)
            if t == "_nonneg_int":  # seeds, not counts: the scenario or numpy bounds them
                assert a.dest == "seed", (name, a.dest)


def test_the_cli_run_limit_is_the_campaign_engines():
    from study.experiments import campaign as cp

    assert _common.MAX_RUNS == cp.MAX_RUNS


def test_a_specs_runs_over_the_limit_is_one_line(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(f'base = "paper"\nruns = {_common.MAX_RUNS + 1}\n')
    assert main(["campaign", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "over the limit of 1,000,000 runs" in err[0]


def test_plot_takes_at_most_its_limit_of_runs(tmp_path, capsys):
    dirs = [str(tmp_path / f"r{i}") for i in range(_common.MAX_PLOT_RUNS + 1)]
    assert main(["plot", *dirs, "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "9 run folders, over the limit of 8" in err[0]
    assert not (tmp_path / "f").exists()


# -- load_run and plot: what a run folder holds ----------------------------------------------
@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("lr") / "run"
    argv = ["simulate", "--scenario", "paper", "--set", "simulation.duration=1", "--out", str(out)]
    assert main(argv) == 0
    return out


def _edit(run_folder, tmp_path, change) -> str:
    d = tmp_path / "run"
    shutil.copytree(run_folder, d)
    data = json.loads((d / "summary.json").read_text())
    change(data)
    (d / "summary.json").write_text(json.dumps(data))
    return str(d)


@pytest.mark.parametrize(
    ("change", "says"),
    [
        (lambda d: d.update(steps="many"), "summary.steps must be int, got 'many'"),
        (lambda d: d.update(steps=-5), "summary.steps must be an integer >= 0, got -5"),
        (lambda d: d.update(dt=True), "summary.dt must be float, got True"),
        (lambda d: d["tracking"].update(final_norm="x"), "summary.tracking.final_norm must be"),
        (lambda d: d.update(controller=5), "summary.controller must be str, got 5"),
        (lambda d: d.update(seed=-1), "summary.seed must be an integer >= 0, got -1"),
        (lambda d: d["provenance"].update(status_column=3), "status_column must be a name"),
        (lambda d: d.update(provenance=[1]), "provenance must be a mapping"),
    ],
)  # fmt: skip
def test_a_summary_of_the_wrong_types_is_one_line(run_folder, tmp_path, capsys, change, says):
    d = _edit(run_folder, tmp_path, change)
    with pytest.raises(NotARunError, match="not a run summary") as info:
        load_run(d)
    assert says in str(info.value)
    assert main(["plot", d, "--out", str(tmp_path / "figs")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]


def test_a_huge_summary_is_refused_unread(run_folder, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(run_folder, d)
    with open(d / "summary.json", "ab") as fh:
        fh.truncate(2 << 20)  # sparse: 2 MiB of zeros after the JSON
    with pytest.raises(NotARunError, match="more than a run summary's"):
        load_run(d)


def test_a_log_without_a_time_column_is_one_line(run_folder, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(run_folder, d)
    log = pd.read_parquet(d / "timeseries.parquet").drop(columns="t")
    log.to_parquet(d / "timeseries.parquet")
    with pytest.raises(NotARunError, match="no rows of a numeric time column t"):
        load_run(d)
    pd.DataFrame({"t": ["a", "b"]}).to_parquet(d / "timeseries.parquet")
    with pytest.raises(NotARunError, match="numeric time column"):
        load_run(d)


def test_the_folder_as_written_still_loads(run_folder):
    r = load_run(run_folder)
    assert len(r.log) == 101 and r.controller == "proposed"


# -- testset run: the manifest and its hash --------------------------------------------------
@pytest.fixture
def testset(tmp_path):
    """A small test set written as `testset export` writes one (three seeded problems)."""
    from study.experiments.testset import TestSet
    from study.report.testset import write_testset

    rng = np.random.default_rng(0)
    exact = make_solver("exact")
    rows = []
    for k in range(3):
        vals = dict(lam1_u=1.0, lam2_u=1.0, lam1_q=1.0, lam2_q=1.0, u_c=0.6 + 0.1 * rng.random(),
                    u=0.1, q_c=0.3, q=0.0, lo_u=-0.1, hi_u=0.25, lo_q=-0.4, hi_q=0.4,
                    m_u=31.4, m_q=8.33, e_max=0.5)  # fmt: skip
        p = Problem.two_channel(*[vals[f] for f in FIELDS])
        ref = exact.solve(p)
        rows.append({"id": f"x/{k}", "source": "x", "step": k, "t": 0.01 * k, **vals,
                     "ref_status": ref.status.value, "ref_u_o": ref.rho[0], "ref_q_o": ref.rho[1],
                     "ref_y": ref.y, "ref_objective": ref.objective,
                     "certificate": p.infeasibility() or "feasible"})  # fmt: skip
    out = tmp_path / "ts"
    out.mkdir()
    write_testset(out, TestSet(pd.DataFrame(rows), 1, 1, "test"))
    return out


def _run(capsys, folder) -> tuple[int, list[str]]:
    code = main(["testset", "run", str(folder), "--solvers", "exact"])
    return code, capsys.readouterr().err.strip().splitlines()


def test_a_test_set_as_exported_runs(testset, capsys):
    manifest = json.loads((testset / "manifest.json").read_text())
    assert manifest["instances"] == 3 and len(manifest["instances_sha256"]) == 64
    assert _run(capsys, testset) == (0, [])


def test_an_edited_instance_is_refused_by_its_hash(testset, capsys):
    f = testset / "instances.csv"
    text = f.read_text()
    assert "31.399999999999999" in text
    f.write_text(text.replace("31.399999999999999", "31.5", 1))  # one value changed
    code, err = _run(capsys, testset)
    assert (
        code == 2 and len(err) == 1 and "its SHA-256 is not the one manifest.json records" in err[0]
    )
    (testset / "manifest.json").unlink()  # without a manifest: run as it is
    assert _run(capsys, testset) == (0, [])


def test_a_test_set_short_of_its_count_is_refused(testset, capsys):
    m = json.loads((testset / "manifest.json").read_text())
    m.pop("instances_sha256")
    m["instances"] = 4
    (testset / "manifest.json").write_text(json.dumps(m))
    code, err = _run(capsys, testset)
    assert code == 2 and len(err) == 1 and "3 instances, the manifest records 4" in err[0]


@pytest.mark.parametrize("text", ["not json", "[1, 2]", '{"instances": "three"}'])
def test_a_manifest_that_is_not_one_is_refused(testset, capsys, text):
    (testset / "manifest.json").write_text(text)
    code, err = _run(capsys, testset)
    assert code == 2 and len(err) == 1 and "not a test set's manifest" in err[0]
