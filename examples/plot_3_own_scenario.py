"""
Your own scenario: overrides, a run and its summary
===================================================

A scenario is a validated set of TOML tables (:mod:`study.model.scenario`). Yours is a file that
starts with ``base = "paper"`` and changes some keys, or the same changes as dotted overrides
(``--set`` on the command line); every value is validated like a shipped file, and a bad one
is refused naming the key.

Here: a tighter energy bound of the governor, a sudden pitch moment 60 % larger than the
paper's, 40 s of simulation; the proposed controller (governor and law (17)) against the
ESO-based law without the governor.
"""

# %%
# A scenario file and overrides on top
# ------------------------------------
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from study import ScenarioError, load_scenario, simulate
from study.sim.metrics import summarise_run

folder = Path(tempfile.mkdtemp(prefix="auv-docs-scenario-"))
(folder / "tight.toml").write_text(
    'base = "paper"\n\n[governor]\ne_max = 0.6  # J, the paper has 0.85\n'
)
sc = load_scenario(folder / "tight.toml", {"disturbance.step_q": 0.8, "simulation.duration": 40.0})
print("e_max", sc.governor.e_max, "| step_q", sc.disturbance.step_q, "N m | duration",
      sc.simulation.duration, "s")  # fmt: skip

try:
    load_scenario("paper", {"governor.e_max": -1.0})
except ScenarioError as exc:  # one line naming the key
    print("refused:", exc)

# %%
# Two runs and their summaries
# ----------------------------
runs = {name: simulate(sc, name) for name in ("proposed", "eso")}
for name, run in runs.items():
    s = summarise_run(run)
    iv = s.input_violations
    print(
        f"{name:>8} ({run.loop} loop): final error {s.tracking.final_norm:.4f}, "
        f"IAE {s.tracking.norm_iae:.2f}, input excess: surge {iv.u.all.largest:.3g} N "
        f"over {iv.u.all.duration_s:.2f} s, pitch {iv.q.all.largest:.3g} N m "
        f"over {iv.q.all.duration_s:.2f} s"
    )
gov = summarise_run(runs["proposed"]).governor
print("governor:", gov.status_counts, f"energy bound active {gov.energy_active_share:.0%},",
      f"median {gov.iterations_median:.0f} PNN iterations")  # fmt: skip

# %%
# The paths and the pitch input against its bounds
# ------------------------------------------------
# The bounds (4) move with the surge speed; the governor keeps the proposed input inside them,
# the ESO-based law alone leaves them at the start and in the sudden change (20-30 s).
fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6.5))
log = runs["proposed"].log
top.plot(log["x_d"], log["z_d"], "k--", lw=1, label="desired path")
for name, run in runs.items():
    top.plot(run.log["x"], run.log["z"], label=name)
top.invert_yaxis()  # z is down
top.set_xlabel("x (m)")
top.set_ylabel("z (m, down)")
top.legend()
for name, run in runs.items():
    bottom.plot(run.log["t"], run.log["tau_q"], label=f"tau_q, {name}")
bottom.plot(log["t"], log["tau_q_max"], "k:", lw=1, label="bounds (4), proposed run")
bottom.plot(log["t"], log["tau_q_min"], "k:", lw=1)
bottom.axvspan(sc.disturbance.step_start, sc.disturbance.step_end, color="0.9")
bottom.set_xlabel("t (s)")
bottom.set_ylabel("tau_q (N m)")
bottom.legend(fontsize="small")
fig.tight_layout()
