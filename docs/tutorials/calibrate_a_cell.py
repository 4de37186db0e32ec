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
# # Tutorial 4: calibrate a cell
#
# `rbcflow calibrate` answers the inverse question: which membrane parameters make the
# simulated cell behave as measured, and how sure is that (docs/calibration.md). Here a cell of
# known shear modulus kS is "measured" by the solver itself, the measurement gets the noise of
# real optical-tweezers diameters, and the calibration reads kS back with its 95 % interval.
#
# Everything is coarse so that it runs in under a minute and a half on two cores (79 s measured
# on the project's 2-core machine beside another study; 18 runs of a few seconds): the
# "measurement" at R = 5, the calibration's runs at R = 4 (the coarser grid is part of what the
# calibration has to absorb, as it is against a real cell), three forces, and the widened 28 x
# 14 x 14 um box R = 4 needs. `rbcflow validate calibration` runs the same recovery on finer
# grids and for mu_m (docs/validation.md, "Calibration by recovery").

# %%
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import rbcflow

work = Path(tempfile.mkdtemp(prefix="rbcflow-tutorial4-"))
TRUE_KS = 7.0e-6  # N/m: what the calibration should find

# %% [markdown]
# ## The measurement
#
# A stretching curve: the steady axial and transverse diameters at three forces. A static
# curve does not depend on the membrane viscosity (it sets how fast the cell deforms, not how
# far), so mu_m is 0 here and held at 0 in the calibration; with mu_m = 0 a loading is steady
# within a few ms, and 60 ms is a generous limit. The relaxation is not needed: 0.5 ms.

# %%
setup = {
    "setup": "stretch",
    "cell": {"kS": TRUE_KS, "mu_m": 0},
    "box": {"size": ["28 um", "14 um", "14 um"]},
    "numerics": {"time_acceleration": "auto"},
    "protocol": {"max_load_time": "60 ms", "max_relax_time": "0.5 ms", "sample_interval": "20 us"},
    "output": {"snapshot_interval": 0, "checkpoint_interval": 0},
}
measured = rbcflow.sweep(
    {
        **setup,
        "numerics": {**setup["numerics"], "radius_lattice": 5, "mesh_frequency": 5},
        "grid": {"load.strength": ["10 pN", "40 pN", "70 pN"]},
    },
    work / "measurement",
    workers=2,
    threads_per_run=1,
)
measured[["load", "caliper_axial_um", "caliper_transverse_um", "loading_reason"]]

# %% [markdown]
# Optical tweezers measure a diameter to about +-0.5 um: each diameter gets a normal error of
# that sd (seeded), and the CSV states it in its sd columns.

# %%
rng = np.random.default_rng(2)
rows = ["force_pN,axial_um,transverse_um,axial_sd_um,transverse_sd_um"]
for _, r in measured.sort_values("load").iterrows():
    a, b = np.array([r.caliper_axial_um, r.caliper_transverse_um]) + rng.normal(0, 0.5, 2)
    rows.append(f"{r.load * 1e12:.0f},{a:.3f},{b:.3f},0.5,0.5")
(work / "curve.csv").write_text("\n".join(rows) + "\n")
print((work / "curve.csv").read_text())

# %% [markdown]
# ## The experiment file
#
# The run configuration (here inline as a base file), the data, the parameter to estimate with
# its bounds and what is held. The calibration's runs are at R = 4: one grid coarser than the
# measurement. `kS` starts from the base's value, the bounds' geometric middle, not the truth.

# %%
(work / "base.toml").write_text(
    """setup = "stretch"
[cell]
kS = "6e-6 N/m"
mu_m = 0
[box]
size = ["28 um", "14 um", "14 um"]
[numerics]
radius_lattice = 4
mesh_frequency = 4
time_acceleration = "auto"
[protocol]
max_load_time = "60 ms"
max_relax_time = "0.5 ms"
sample_interval = "20 us"
[output]
snapshot_interval = 0
checkpoint_interval = 0
"""
)
experiment = work / "experiment.toml"
experiment.write_text(
    """name = "tutorial-cell"
base = "base.toml"
[data]
kind = "static_stretch"
file = "curve.csv"
[estimate]
"cell.kS" = ["2e-6 N/m", "1.8e-5 N/m"]
[fixed]
"cell.mu_m" = "0 N s/m"
[method]
levels = 3
"""
)
print(experiment.read_text())

# %% [markdown]
# ## The calibration
#
# A design of three values of kS (the bounds and their geometric middle) x three forces, a
# surrogate of the six diameters over log kS, the weighted least-squares fit, then direct
# simulations at the optimum until it moves less than its own 1-sigma, and one run along the
# least constrained direction. The same as `rbcflow calibrate experiment.toml --out calib
# --workers 2`.

# %%
result = rbcflow.calibrate(experiment, work / "calib", workers=2, threads_per_run=1)
print((work / "calib" / "summary.txt").read_text())

# %% [markdown]
# calibration.json holds the estimate, its interval and what it cost: every run is an ordinary
# run directory under `calib/runs/<stage>/points/`.

# %%
key = "cell.kS"
estimate = result["estimate"][key]
lo, hi = result["intervals"]["lo95"][key], result["intervals"]["hi95"][key]
print(f"true kS   {TRUE_KS:.3g} N/m")
print(f"estimate  {estimate:.3g} N/m, 95 % interval [{lo:.3g}, {hi:.3g}] N/m")
print(f"inside: {lo <= TRUE_KS <= hi}")
print(f"{result['simulations']} parameter sets, {result['runs_count']} runs, "
      f"{result['core_h']:.3g} core-hours")  # fmt: skip
assert lo <= TRUE_KS <= hi

# %% [markdown]
# The figure: the data with their error bars, the model at the estimate, and the design's
# runs faintly behind (kS = 2e-6 N/m stretches the cell most, 1.8e-5 N/m least).

# %%
image = plt.imread(work / "calib" / "calibration.png")
fig, ax = plt.subplots(figsize=(9, 9 * image.shape[0] / image.shape[1]))
ax.imshow(image)
ax.axis("off")
plt.show()

# %% [markdown]
# ## Resume, and what changes for a real cell
#
# Calling it again with the same directory runs nothing: the design and the fits are
# deterministic and every simulated parameter set is read back.

# %%
again = rbcflow.calibrate(experiment, work / "calib", workers=2)
assert again["estimate"] == result["estimate"] and again["model_calls_this_session"] == 0
print(json.dumps(again["estimate"]), "- nothing ran again")

# %% [markdown]
# For a measured cell: give its radius and the buffer's viscosity in the base configuration,
# its forces and diameters (with their sd) in the CSV, and run at the resolution of the study
# (R = 8) with a second calibration at another R for the grid error. A static curve identifies
# kS only; mu_m needs a recovery time or a loading/relaxation curve (`kind = "times"` or
# `"dynamics"`), and t_R alone fixes only mu_m / kS unless kS is known (docs/calibration.md,
# "What the data can and cannot identify").
