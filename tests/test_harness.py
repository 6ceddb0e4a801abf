"""The cross-validation harness and the compare command."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from study import harness as h
from study.cli import main
from study.scenario import load_scenario


def test_shifted_geometric_mean_by_hand():
    # exp(mean(log([1, 3] + 1))) - 1 = sqrt(2 * 4) - 1
    assert h.shifted_geomean(np.array([1.0, 3.0]), 1.0) == pytest.approx(math.sqrt(8) - 1)


@pytest.fixture(scope="module")
def short():
    sc = load_scenario("paper")
    import dataclasses

    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, duration=5.0))


def test_offline_rows_against_the_oracle(short):
    inst = h.capture(short)
    assert len(inst) == 501  # every step posed a problem (no energy relaxation here)
    r = h.offline("paper", inst, ["exact", "pnn", "clarabel"], stride=50)
    assert list(r.columns) == list(h.RESULT_DTYPES)
    assert dict(r.dtypes.astype(str)) == {k: v if v != "string" else "string"
                                          for k, v in h.RESULT_DTYPES.items()}
    ex = r[r.solver == "exact"]
    assert ex["success"].all() and (ex["objective_gap"] == 0).all()  # its own reference
    pnn = r[(r.solver == "pnn") & (r.profile == "default")]
    assert set(pnn["mode"]) == {"cold", "warm"}
    assert (pnn["objective_gap"] <= 1e-8).all() and pnn["status_right"].all()
    clar = r[(r.solver == "clarabel") & (r.profile == "default")]
    assert (clar["objective_gap"] <= 1e-6).all()  # IPM at its default tolerances


def test_compare_writes_resumes_and_reruns(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", "--scenarios", "paper", "--solvers", "pnn", "clarabel", "--quick",
            "--out", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    for title in ("## Offline: right, accurate, fast", "## In the loop: same trajectory",
                  "## The PNN's real-time question", "## Accuracy profiles"):
        assert title in text
    res = pd.read_csv(out / "results.csv")
    for col in ("scenario", "solver", "profile", "instance", "status", "objective_gap",
                "primal_residual", "dual_residual", "solve_time_s"):
        assert col in res.columns
    assert set(res.solver) == {"exact", "pnn", "clarabel"}
    assert set(res.profile) == {"default", "high", "low"}
    loop = pd.read_csv(out / "inloop.csv")
    assert (loop["max_deviation_m"] < 1e-3).all()  # the loop behaves the same with each
    before = (out / "results.csv").read_text()
    assert main(args) == 0
    assert "kept: offline paper" in capsys.readouterr().out
    assert (out / "results.csv").read_text() == before  # resumed: finished rows kept
    assert main([*args, "--rerun"]) == 0
    assert "kept:" not in capsys.readouterr().out


def test_compare_unknown_names_exit_2(tmp_path, capsys):
    assert main(["compare", "--scenarios", "nowhere", "--out", str(tmp_path / "c")]) == 2
    assert "unknown scenario 'nowhere'" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
