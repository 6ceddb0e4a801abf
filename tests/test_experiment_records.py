"""Experiments return records; the report layer renders them. The shared rules, by hand."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from solvers import Solution, Status
from study.experiments.scoring import SUCCESS_DEFINITION, status_right, succeeded
from study.experiments.sensitivity import Sensitivity
from study.sim.timing import control_time_stats


def _sol(status: Status, viol: float = 0.0, gap: float = 0.0) -> Solution:
    return Solution("x", status, np.array([0.0, 0.0]), 0.0, rel_violation=viol, rel_gap=gap)


@pytest.mark.parametrize(
    ("status", "viol", "gap", "tol", "expected"),
    [
        (Status.OPTIMAL, 0.0, 1e-7, 1e-6, True),
        (Status.INACCURATE, 5e-7, 5e-7, 1e-6, True),  # a point within tolerance counts
        (Status.OPTIMAL, 0.0, 1e-7, 1e-9, False),  # the high profile's tolerance
        (Status.INACCURATE, 2e-6, 0.0, 1e-6, False),  # violation beyond it
        (Status.INACCURATE, 0.0, 1e-4, 1e-3, True),  # the low profile
        (Status.MAX_ITERATIONS, 0.0, 0.0, 1e-3, False),  # not a returned answer
        (Status.INFEASIBLE, math.nan, math.nan, 1e-3, False),  # never a success
        (Status.ERROR, math.nan, math.nan, 1e-3, False),
    ],
)
def test_success_rule_case_by_case(status, viol, gap, tol, expected):
    assert succeeded(_sol(status, viol, gap), tol) is expected


def test_status_right_and_the_caption_say_the_rule():
    assert status_right(_sol(Status.OPTIMAL), feasible=True)
    assert status_right(_sol(Status.INFEASIBLE), feasible=False)
    assert not status_right(_sol(Status.INACCURATE), feasible=True)
    assert not status_right(_sol(Status.OPTIMAL), feasible=False)
    assert "never a success" in SUCCESS_DEFINITION and "tolerance" in SUCCESS_DEFINITION


def test_control_time_statistics_by_hand():
    # the first period (kernel loading) and the NaN are left out: [1, 2, 3, 4] ms remain
    t = np.array([0.5, 1e-3, 2e-3, np.nan, 3e-3, 4e-3])
    s = control_time_stats(t, dt=2.5e-3)
    assert s.periods == 4
    assert s.p50_s == pytest.approx(2.5e-3) and s.max_s == 4e-3
    assert s.p99_s == pytest.approx(3e-3 + 0.97 * 1e-3)  # linear interpolation at 0.99 * 3
    assert s.overrun_share == 0.5 and s.p50_us == pytest.approx(2500.0)
    assert math.isnan(control_time_stats(t).overrun_share)  # no period, no overrun
    empty = control_time_stats(np.array([1.0]))
    assert empty.periods == 0 and math.isnan(empty.p99_s)


def _sensitivity() -> Sensitivity:
    rows = []
    for value, own, verdict in ((0.01, True, "holds"), (0.02, False, "fails")):
        for claim in ("C2", "C10", "K1"):
            rows.append(
                {
                    "factor": "simulation.dt",
                    "value": value,
                    "own": own,
                    "stage": "grid",
                    "claim": claim,
                    "n": 20,
                    "holds": 20 if claim != "C2" or verdict == "holds" else 0,
                    "partly": 0,
                    "rate": 1.0,
                    "ci_low": 0.84,
                    "ci_high": 1.0,
                    "verdict": verdict if claim == "C2" else "holds",
                }
            )
    flips = pd.DataFrame(
        [
            {
                "factor": "simulation.dt",
                "claim": "C2",
                "from_verdict": "holds",
                "to_verdict": "fails",
                "low": 0.0145,
                "high": 0.0152,
                "at": 0.01485,
                "width": 0.047,
            }
        ]
    )
    return Sensitivity("paper", False, 20, 3, pd.DataFrame(rows), flips)


def test_sensitivity_is_rendered_from_its_record(tmp_path):
    from study.report import sensitivity as rs

    s = _sensitivity()
    assert s.claims == ["C2", "C10", "K1"]  # claims in number order, then the checks
    grid = rs.claim_grid(s)
    assert grid.loc[0, "C2"] == "H ↯ F at 0.0149" and grid.loc[0, "C10"] == "H"
    fp = rs.flip_points(s)
    assert fp.loc[0, "verdict changes"] == "holds → fails"
    assert fp.loc[0, "between"] == "0.0145 and 0.0152"
    body = rs.render_body(s)
    assert body.startswith(
        "3 cells, each the proposed, ESO-based and PI controllers on the same 20"
    )
    assert "**Where each verdict flips**" in body
    title = "## Sensitivity of the claims to each open choice (paper)"
    assert rs.render(s, level=2) == f"{title}\n\n{body}"
    text = rs.write_sensitivity(tmp_path, s)
    assert (tmp_path / "summary.md").read_text() == text == rs.render(s)
    assert json.loads((tmp_path / "sensitivity.json").read_text())["cells"] == 3
    assert pd.read_csv(tmp_path / "flips.csv")["claim"].tolist() == ["C2"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.quick = True  # type: ignore[misc]


def test_campaign_summary_is_rendered_from_its_record(tmp_path):
    from study.experiments.campaign import CampaignResult, CampaignSpec
    from study.report import campaign as rc

    spec = CampaignSpec("mini", "mini.toml", "paper", 4, 7, ("proposed",), "pnn")
    stats = {
        "name": "mini",
        "runs": 4,
        "controllers": {
            "proposed": {
                "hold_rates": {"tracked": {"share": 0.75, "ci95": [0.3, 0.95], "n": 4}},
                "quantiles": {},
                "associated_with_failure": [],
                "failures": 1,
            }
        },
        "wall_s_this_invocation": 1.5,
        "computed_this_invocation": 4,
    }
    result = CampaignResult(spec, pd.DataFrame(), stats)
    plain = rc.hold_rates(stats)
    assert plain.to_dict(orient="records") == [
        {
            "controller": "proposed",
            "property": "tracked",
            "holds in": "75.0%",
            "95 % CI": "[30.0%, 95.0%]",
            "runs": 4,
        }
    ]
    assert list(rc.hold_rates(stats, display_names=True)["95 % interval"]) == ["[30.0%, 95.0%]"]
    text = rc.write_campaign(tmp_path, result)
    assert text.startswith("# Campaign mini\n") and "4 computed in this invocation" in text
    assert "## Figures" not in text  # an empty table draws nothing
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 4


def test_experiments_import_no_renderer():
    # what tests/test_layering.py enforces, seen from the import system: the data modules load
    # without the report layer (matplotlib is not checked here: python-control imports it)
    import subprocess
    import sys

    code = (
        "import sys; import study.experiments.harness, study.experiments.testset, "
        "study.experiments.campaign, study.experiments.sensitivity, study.experiments.compare; "
        "bad = [m for m in sys.modules if m.startswith('study.report')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
