"""
Your own controller in a campaign
=================================

A controller is any object with ``reset(setup)`` and ``step(measurement)``; registered with
:func:`study.register_controller` it is a name wherever a controller is named: ``simulate``,
``--controller``, a campaign spec's ``controllers``. A campaign's Dask workers are other
processes, so the registration lives in a *plugin*: a module that registers at import, named
to :func:`~study.experiments.campaign.run_campaign` (``--plugin`` on the command line), which
every worker imports before its first run.

This example writes such a module, runs a tiny campaign (4 disturbance draws, 15 s each, one
Dask worker) with it beside the built-in ESO-based law (17), and compares the two.
"""

# %%
# The plugin module
# -----------------
# The README's saturated ESO-based law: (17) on the guidance commands, clipped to this
# instant's input bounds (4), with a per-period status for the log.
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
from dask.distributed import LocalCluster

from study.experiments.campaign import load_spec, run_campaign
from study.plugins import load_plugins

PLUGIN = '''
from study import ControlOutput, register_controller


class SaturatedEso:
    """The ESO-based law (17) on the guidance commands, clipped to this instant's bounds."""

    name = "eso-saturated"

    def reset(self, setup):
        self.k_u, self.k_q = setup.gains.k_u, setup.gains.k_q

    def step(self, m):
        tau_u = m.m_u * (-self.k_u * (m.u - m.u_c) - m.sigma_u_hat)
        tau_q = m.m_q * (-self.k_q * (m.q - m.q_c) - m.sigma_q_hat)
        clipped = not m.tau_q_min <= tau_q <= m.tau_q_max
        tau_u = min(max(tau_u, m.tau_u_min), m.tau_u_max)
        tau_q = min(max(tau_q, m.tau_q_min), m.tau_q_max)
        return ControlOutput(tau_u, tau_q, status="clipped" if clipped else "ok")


register_controller("eso-saturated", SaturatedEso, replace=True)
'''

work = Path(tempfile.mkdtemp(prefix="auv-docs-campaign-"))
(work / "my_controllers.py").write_text(PLUGIN)
sys.path.insert(0, str(work))  # importable by name, as a plugin must be
print("loaded:", load_plugins(["my_controllers"], entry_points=False))

# %%
# A tiny campaign spec
# --------------------
# The paper's scenario, 15 s instead of its full duration, four draws of the disturbance seed
# and of the initial depth offset; every draw is validated before any run.
(work / "mine.toml").write_text("""
name = "mine"
base = "paper"
runs = 4
seed = 7
controllers = ["eso-saturated", "eso"]

[set]
"simulation.duration" = 15.0

[sample]
"disturbance.seed" = { kind = "integers", low = 0, high = 10000 }
"initial.z" = { kind = "uniform", low = -1.0, high = 1.0 }
""")
spec = load_spec(str(work / "mine.toml"))
print(spec.name, spec.runs, "runs x", spec.controllers)

# %%
# Run it on one Dask worker
# -------------------------
# ``auv-study --plugin my_controllers campaign mine.toml --workers 1 --out mc/`` starts a
# ``LocalCluster`` of worker *processes*, which import ``my_controllers`` (``plugins``) before
# their first run. A script that starts worker processes must guard its top level with
# ``if __name__ == "__main__":`` (they import it again); this one passes the address of a
# cluster whose worker is a thread of this process instead (``--scheduler ADDRESS`` takes any
# running Dask scheduler the same way). Rerun into the same folder, a campaign computes only
# what is missing.
with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
                  protocol="tcp", dashboard_address="127.0.0.1:0") as cluster:  # fmt: skip
    result = run_campaign(
        spec, work / "mc", scheduler=cluster.scheduler_address, plugins=["my_controllers"]
    )
table = result.table
print(table[["run", "controller", "status", "sample.initial.z", "m.tracking.final_norm"]])

# %%
# The two laws draw for draw
# --------------------------
# The final tracking error ``||(x_e, z_e, theta_e)||`` of each run, and the worst input excess
# over the bounds (4): the clipped law never leaves them, by construction.
pivot = table.pivot(index="run", columns="controller", values="m.tracking.final_norm")
print(pivot.round(4))
excess = ["m.input_violations.u.all.largest", "m.input_violations.q.all.largest"]
print(table.groupby("controller")[excess].max().T)

fig, ax = plt.subplots(figsize=(6, 3.5))
for name, g in table.groupby("controller"):
    ax.plot(g["sample.initial.z"], g["m.tracking.final_norm"], "o", label=name)
ax.set_xlabel("initial depth offset (m)")
ax.set_ylabel("final tracking error")
ax.set_title(f"campaign {spec.name!r}: {spec.runs} draws")
ax.legend()
fig.tight_layout()
