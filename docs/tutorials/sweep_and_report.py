# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Tutorial 2: a sweep and its report
#
# A sweep is a base configuration plus a grid (and/or a list of points); each point runs as an
# ordinary `rbcflow run` in its own directory, and the results land in one table. Here: a 2 x 2
# grid over the membrane viscosity mu_m and the stretching force F, run on two workers, its table
# as a pandas DataFrame, and one figure of the report.
#
# The runs are coarse (R = 5) and stop after 1.5 ms per phase, long before they are steady, so
# that the four of them finish in about a minute on two cores: the fitted times are those of
# truncated curves. The same sweep with the limits left at their defaults gives converged ones
# (and takes hours: `rbcflow sweep FILE --dry-run` estimates the core-hours first).

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

import rbcflow

work = Path(tempfile.mkdtemp(prefix="rbcflow-tutorial2-"))

# %% [markdown]
# ## The sweep
#
# The same content as a sweep TOML file (docs/study.md), as a dict. Values take units; `grid`
# keys are dotted configuration keys, and the grid is their product. mu_m = 0 runs need
# `time_acceleration` <= 6 (the particle-Reynolds guard of docs/units.md): a sweep checks every
# point before it starts any.

# %%
sweep = {
    "setup": "stretch",
    "numerics": {"radius_lattice": 5, "mesh_frequency": 5, "time_acceleration": 6},
    "protocol": {
        "max_load_time": "1.5 ms",
        "max_relax_time": "1.5 ms",
        "sample_interval": "20 us",
    },
    "output": {"checkpoint_interval": 0},
    "load": {"strength": "35 pN"},
    "grid": {"cell.mu_m": [0, "1e-8 N s/m"], "load.strength": ["20 pN", "35 pN"]},
}
table = rbcflow.sweep(sweep, work / "sweep", workers=2, threads_per_run=1)

# %% [markdown]
# ## The table
#
# One row per point, SI columns (`load` in N here, `sigma_Pa` in Pa, `mu_m` in N s/m, times in
# s), the same as `results.csv` and `results.parquet` in the sweep directory. A fit that failed
# is NaN; `loading_reason` says why a phase stopped.

# %%
columns = ["point", "status", "mu_m", "load", "sigma_Pa", "D_av", "t_L", "t_R", "loading_reason"]
print(table.shape)
table[columns]

# %%
# The table is an ordinary DataFrame: e.g. D_av against the force, one column per mu_m.
table.pivot(index="load", columns="mu_m", values="D_av")

# %% [markdown]
# Rerunning `rbcflow.sweep` with the same directory resumes: the finished points are kept, and
# the table comes back at once.

# %%
again = rbcflow.sweep(sweep, work / "sweep", workers=2)
pd.testing.assert_frame_equal(
    again[["point", "D_av", "t_L"]], table[["point", "D_av", "t_L"]], check_exact=True
)
print("resumed: nothing ran again")

# %% [markdown]
# ## The report
#
# `rbcflow.report` draws every figure the table allows (PNG and PDF) and writes `results.md`
# with the numbers behind them; the figures this small sweep cannot fill are skipped, and
# results.md says what they would need.

# %%
figures = rbcflow.report(work / "sweep")
print(sorted(p.name for p in figures.iterdir()))

# %% [markdown]
# Figure 2 of the report: t_L, t_R and t_L/t_R against the force, one colour per mu_m: the
# membrane viscosity slows the relaxation (t_R grows with mu_m), and in this linear range the
# times hardly depend on the force.

# %%
image = plt.imread(figures / "fig2_times_vs_load.png")
fig, ax = plt.subplots(figsize=(9, 9 * image.shape[0] / image.shape[1]))
ax.imshow(image)
ax.axis("off")
plt.show()

# %%
print((figures / "results.md").read_text()[:1500])
