"""``auv-study testset``: the governor's instances as a public, solver-neutral benchmark.

``export`` captures the governor problem (22) posed in every control period of closed-loop
runs (every shipped scenario, and the first runs of each shipped campaign) and writes one
instance per row to ``DIR/instances.csv`` in the column contract of ``auv-study solve``
(``id`` and the 15 fields, ``inf``/``-inf`` bounds), with where it came from and the reference
answer: the exact oracle's point, multiplier and objective, and its certificate (the reason a
problem is infeasible, or ``feasible``). ``DIR/README.md`` documents the format.

``run`` solves every instance with each solver under the three accuracy profiles of the
comparison, cold and (where the solver takes one) warm-started from the previous instance of
the same run's reference answer, and reports what qpbenchmark reports: the success rate (a point
within the profile's tolerance of relative violation and gap, judged by the project's check),
the shifted geometric mean of the time with failures charged the time limit, p50/p95/p99/max,
and the build and solve times apart.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from solvers import FIELDS, Problem, Status, make_solver
from study.experiments.harness import PROFILES, SGM_SHIFT_US, TIME_LIMIT_S, shifted_geomean
from study.files import write_csv, write_text
from study.report.tables import markdown_table

__all__ = ["DEFAULT_SOLVERS", "export", "run"]

DEFAULT_SOLVERS = ["exact", "explicit", "pnn", "clarabel", "qoco", "ecosgen"]
_WARM = {"pnn"}
_README = """# Governor instances of the AUV path-following study (problem (22))

One convex problem per row: minimise
`lam1_u/2 (u_o - u_c)^2 + lam2_u/2 (u_o - u)^2 + lam1_q/2 (q_o - q_c)^2 + lam2_q/2 (q_o - q)^2`
over `rho = (u_o, q_o)` subject to `lo_u <= u_o <= hi_u`, `lo_q <= q_o <= hi_q` and
`m_u u_o^2/2 + m_q q_o^2/2 <= e_max`: a box and one ellipse in two variables, posed by the
reference governor of Peng, Wang and Han (2019) in every 10 ms control period of a simulated
underwater vehicle.

Columns of `instances.csv`:

| column | meaning |
|---|---|
| `id` | unique instance id |
| `source` | the run it was captured from (scenario, or campaign and run) |
| `step`, `t` | control period and time (s) within that run |
| `lam1_u` ... `e_max` | the 15 fields, in the order of `auv-study solve` (`inf`, `-inf` allowed) |
| `ref_status` | `optimal` or `infeasible` (the exact oracle, checked) |
| `ref_u_o`, `ref_q_o`, `ref_y` | its point and energy multiplier (`inf`: no Slater point) |
| `ref_objective` | J at that point |
| `certificate` | `feasible`, or why the problem is infeasible (exact) |

Run any solver registered in the toolkit with `auv-study testset run DIR --solvers NAME ...`,
or read the CSV with any tool: every instance is self-contained.
"""


def export(out: Path, quick: bool = False, shown: str | None = None) -> str:
    """Write the test set into ``out``; returns a one-paragraph summary.

    ``shown`` names the folder in that summary (default: ``out`` itself).
    """
    from solvers import code_version
    from study.experiments.campaign import campaign_names, draw, load_spec
    from study.model.scenario import load_scenario, scenario_names
    from study.sim.simulate import simulate

    stride = 500 if quick else 10
    sources = [(name, load_scenario(name)) for name in scenario_names()]
    for cname in campaign_names():
        spec = load_spec(cname, runs=3 if quick else 5)
        base = load_scenario(spec.base, spec.fixed)
        for i in range(spec.runs):
            sources.append((f"campaign:{cname}#{i}", base.with_overrides(draw(spec, i))))
    exact = make_solver("exact")
    rows = []
    for label, sc in sources:
        if quick:
            sc = sc.with_overrides({"simulation.duration": min(sc.simulation.duration, 10.0)})
        run = simulate(sc, "proposed", solver="pnn", capture=True)
        cap = run.capture
        for k in range(0, len(cap), stride):
            if not np.all(np.isfinite(cap[k])):
                continue
            p = Problem(*cap[k].tolist())
            ref = exact.solve(p)
            rows.append(
                {
                    "id": f"{label}/{k}",
                    "source": label,
                    "step": k,
                    "t": k * sc.simulation.dt,
                    **dict(zip(FIELDS, cap[k].tolist(), strict=True)),
                    "ref_status": ref.status.value,
                    "ref_u_o": ref.rho[0],
                    "ref_q_o": ref.rho[1],
                    "ref_y": ref.y,
                    "ref_objective": ref.objective,
                    "certificate": p.infeasibility() or "feasible",
                }
            )
    df = pd.DataFrame(rows)
    write_csv(out / "instances.csv", df)
    write_text(out / "README.md", _README)
    manifest = {
        "instances": len(df),
        "sources": len(sources),
        "stride": stride,
        "infeasible": int((df.ref_status == "infeasible").sum()),
        "code_version": code_version(),
    }
    write_text(out / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return (
        f"{len(df)} instances from {len(sources)} runs (one period in {stride}; "
        f"{manifest['infeasible']} infeasible) -> {shown or out}/instances.csv"
    )


def run(
    folder: Path,
    solvers: list[str],
    width: int | None = None,
    level: int = 1,
    shown: str | None = None,
) -> tuple[str, dict]:
    """Solve the test set in ``folder`` with each solver; returns (Markdown, record).

    ``level`` is the heading level of the title, ``shown`` the folder's name in it.
    """
    from solvers.batch import read_batch

    frame, problems = read_batch(Path(folder) / "instances.csv")
    src = frame["source"].tolist() if "source" in frame else [""] * len(problems)
    exact = make_solver("exact")
    refs = [exact.solve(p) for p in problems]
    rows = []
    for name in solvers:
        for profile, spec in PROFILES.items():
            tol = spec["tol"]
            s = make_solver(name, **spec["settings"].get(name, {}))
            for p in problems[:3]:
                s.solve(p)
            for mode in ("cold", "warm") if name in _WARM else ("cold",):
                ok, t_build, t_solve = [], [], []
                for i, p in enumerate(problems):
                    warm = None
                    if mode == "warm" and i > 0 and src[i] == src[i - 1] and refs[i - 1].ok:
                        warm = (refs[i - 1].rho, refs[i - 1].y)
                    sol = s.solve(p, warm) if warm is not None else s.solve(p)
                    good = (
                        sol.status in (Status.OPTIMAL, Status.INACCURATE)
                        and sol.rel_violation <= tol
                        and sol.rel_gap <= tol
                    ) or (sol.status is Status.INFEASIBLE and not refs[i].ok)
                    ok.append(good)
                    t_build.append(sol.build_time_s)
                    t_solve.append(sol.solve_time_s)
                ok_a = np.array(ok)
                t = (np.array(t_build) + np.array(t_solve)) * 1e6
                charged = np.where(ok_a, t, TIME_LIMIT_S * 1e6)
                rows.append(
                    {
                        "solver": name,
                        "profile": profile,
                        "mode": mode,
                        "instances": len(problems),
                        "success_rate": float(ok_a.mean()),
                        "sgm_us": shifted_geomean(charged, SGM_SHIFT_US),
                        "p50_us": float(np.percentile(t, 50)),
                        "p95_us": float(np.percentile(t, 95)),
                        "p99_us": float(np.percentile(t, 99)),
                        "max_us": float(t.max()),
                        "build_p50_us": float(np.median(t_build) * 1e6),
                        "solve_p50_us": float(np.median(t_solve) * 1e6),
                    }
                )
    table = pd.DataFrame(rows)
    text = "\n".join(
        [
            f"{'#' * level} Test set {shown or folder}: {len(problems)} instances",
            "",
            "success: a point within the profile's tolerance (or infeasible where the problem "
            f"is); sgm_us: shifted geometric mean, shift {SGM_SHIFT_US:g} us, failures "
            f"charged {TIME_LIMIT_S * 1e3:g} ms; warm: from the previous instance's reference "
            "answer.",
            "",
            markdown_table(
                table[
                    [
                        "solver",
                        "profile",
                        "mode",
                        "success_rate",
                        "sgm_us",
                        "p50_us",
                        "p99_us",
                        "max_us",
                    ]
                ],
                max_width=width,
                full="--json",
            ),
        ]
    )
    return text, {"instances": len(problems), "results": table.to_dict(orient="records")}
