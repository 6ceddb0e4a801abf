"""
Loading and plotting a campaign
===============================

A campaign writes one row per (draw, controller) to ``DIR/runs.parquet/``, a folder of Parquet
parts written as batches finish; pandas reads the folder as one table. Columns: ``run``,
``controller``, ``status``, ``sample.KEY`` per sampled key, ``m.PATH`` per scalar of the run's
summary (:func:`study.sim.metrics.summarise_run`), ``p.NAME`` per claim property, ``wall_s``.

:func:`study.load_campaign` reads a campaign folder back: the rows of the spec that wrote it
(a folder can also hold the parts of other specs; each part carries its spec's key), the
statistics of ``summary.json`` and, for a shipped spec, the spec itself.

This example first makes a small campaign (6 draws of the disturbance seed and of the
controllers' belief about the pitch inertia, 20 s runs, one Dask worker), then reads it back as a
user would, from the folder alone.
"""

# %%
# A small campaign to read
# ------------------------
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
from dask.distributed import LocalCluster

import study
from study.experiments.campaign import load_spec, run_campaign
from study.report.campaign import write_campaign

folder = Path(tempfile.mkdtemp(prefix="auv-docs-load-"))
(folder / "small.toml").write_text("""
name = "small"
base = "paper"
runs = 6
seed = 3
controllers = ["proposed", "eso"]

[set]
"simulation.duration" = 20.0

[sample]
"disturbance.seed" = { kind = "integers", low = 0, high = 1000000 }
"vehicle.nominal_m_q" = { kind = "normal", mean = 8.33, std = 0.833, low = 4.0, high = 13.0 }
""")
# one Dask worker, a thread of this process (see the example of your own controller)
with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
                  protocol="tcp", dashboard_address="127.0.0.1:0") as cluster:  # fmt: skip
    result = run_campaign(load_spec(str(folder / "small.toml")), folder / "mc",
                          scheduler=cluster.scheduler_address)  # fmt: skip
# the summary, figures and summary.json, as `auv-study campaign` writes them
write_campaign(folder / "mc", result)

# %%
# Read the table
# --------------
camp = study.load_campaign(folder / "mc")
table = camp.table
print(sorted(camp.statistics["controllers"]), "in summary.json")
print(len(table), "rows;", table["status"].value_counts().to_dict())
print(sorted(c for c in table.columns if c.startswith("sample.")))
cols = ["run", "controller", "sample.vehicle.nominal_m_q", "m.tracking.final_norm",
        "m.input_violations.q.all.largest", "wall_s"]  # fmt: skip
print(table.sort_values(["run", "controller"])[cols].to_string(index=False))

# %%
# Per controller: quantiles of the final error
# --------------------------------------------
ok = table[table["status"] == "ok"]
print(ok.groupby("controller")["m.tracking.final_norm"].describe(percentiles=[0.5, 0.9]))

# %%
# The pitch input's excess over its bound (4) against the controllers' belief about the pitch
# inertia (the sampled nominal ``m_q``; the hidden plant's is 8.33 kg m^2).
fig, (left, right) = plt.subplots(1, 2, figsize=(8, 3.5))
for name, g in ok.groupby("controller"):
    left.plot(g["sample.vehicle.nominal_m_q"], g["m.input_violations.q.all.largest"], "o",
              label=name)  # fmt: skip
    right.hist(g["m.tracking.final_norm"], bins=6, alpha=0.6, label=name)
left.set_xlabel("nominal m_q (kg m^2)")
left.set_ylabel("largest tau_q excess (N m)")
left.legend()
right.set_xlabel("final tracking error")
right.set_ylabel("runs")
right.legend()
fig.tight_layout()
