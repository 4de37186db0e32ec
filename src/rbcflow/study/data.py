"""The study's data model: a sweep's table read for the report, and the selections it makes.

`Study` holds every row of the table (rbcflow.study.table), the done rows at the main resolution
(the most common radius_lattice / mesh_frequency; the others give the grid-error section), of
those the decisive ones (quality "ok", rbcflow.driver.quality) and where the figures go. The
figures, the claims and results.md all select their points here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rbcflow.study.table import read_table

LABEL = {"stretch": "STS", "shear": "SHS", "fourroll": "FRMS"}
PAPER_MU_M = (0.0, 0.64e-7, 1.59e-7, 3.18e-7)  # N s/m
FIG5_SIGMA = (0.001, 0.01, 0.1)  # Pa
KS_DEFAULT = 5.3e-6  # N/m
KS_STUDY = (5.3e-6, 53e-6, 530e-6)
KS_STUDY_MU = 1.59e-7
PHI_MU = 3.18e-7
REL = 0.02  # relative tolerance when matching a value of the table to a target
# what tells a coarse point from a fine one (the time acceleration is not among them: its effect
# on t_L, t_R is measured to be < 0.3 %, docs/units.md, and the kS study needs its own)
RES_KEYS = ("radius_lattice", "mesh_frequency")
STATUS_ORDER = ("done", "running", "interrupted", "failed", "pending")


def close_to(a: Any, b: float, rel: float = REL) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.abs(a - b) <= rel * abs(b) + 1e-30


def same_point(rows: pd.DataFrame, row: Any) -> pd.DataFrame:
    """The rows of ``rows`` that are ``row``'s physical point (load type, load, mu_m, kS), at
    whatever resolution: a point's counterparts on other grids."""
    same = (rows["setup"] == row["setup"]) & close_to(rows["load"], row["load"], 1e-6)
    same &= close_to(rows["mu_m"], row["mu_m"], 1e-6) & close_to(rows["kS"], row["kS"], 1e-6)
    return rows[same]


@dataclass
class Study:
    root: Path
    table: pd.DataFrame  # every row
    main: pd.DataFrame  # done rows at the main resolution
    resolution: dict[str, float]
    figdir: Path  # where the report's figures go
    # what the figures and results.md derive from the table once per report (grid_error)
    derived: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_dir(cls, root: Path, figdir: Path) -> Study:
        df = read_table(root)
        done = df[df["status"] == "done"].copy()
        res: dict[str, float] = {}
        if len(done):
            groups = done.groupby(list(RES_KEYS), dropna=False).size()
            key = groups.idxmax()
            res = dict(zip(RES_KEYS, (float(k) for k in key), strict=True))
            mask = np.ones(len(done), dtype=bool)
            for k, v in res.items():
                mask &= close_to(done[k], v, 1e-9)
            main = done[mask].copy()
        else:
            main = done
        return cls(root, df, main, res, figdir)

    @property
    def decisive(self) -> pd.DataFrame:
        """The main rows whose quality is "ok": the only ones that decide a claim or enter a fit
        (MODEL.md section 9); the figures draw the others hollow."""
        return self.main[self.main["quality"] == "ok"]

    def default_ks(self) -> pd.DataFrame:
        return self.main[close_to(self.main["kS"], KS_DEFAULT)]

    def timeseries(self, row: pd.Series) -> pd.DataFrame | None:
        path = self.root / str(row["path"]) / "timeseries.csv"
        try:
            return pd.read_csv(path)
        except (OSError, ValueError):
            return None

    def with_timeseries(self, picks: dict[str, list[pd.Series]]) -> dict[str, list[pd.Series]]:
        return {
            s: [r for r in rows if (self.root / str(r["path"]) / "timeseries.csv").is_file()]
            for s, rows in picks.items()
        }

    def representative(self, setup: str, mu: float | None = None) -> list[pd.Series]:
        """One row per mu_m (or for one mu_m) at the load strength most mu_m values share, the
        median one of those: the curves of Figs. 1 and 4."""
        d = self.default_ks()
        d = d[d["setup"] == setup]
        if mu is not None:
            d = d[close_to(d["mu_m"], mu, 0.01) | ((mu == 0) & (d["mu_m"] == 0))]
        if not len(d):
            return []
        loads = d.groupby("load")["mu_m"].nunique()
        best = loads[loads == loads.max()].index.to_numpy()
        load = float(np.sort(best)[len(best) // 2])
        pick = d[close_to(d["load"], load, 1e-9)].sort_values("mu_m")
        return [r for _, r in pick.drop_duplicates("mu_m").iterrows()]


def ks_rows(st: Study) -> pd.DataFrame:
    d = st.main[close_to(st.main["mu_m"], KS_STUDY_MU, 0.01)]
    return d[np.isfinite(d["t_L"].to_numpy(float)) | np.isfinite(d["t_R"].to_numpy(float))]
