"""The study's report: the paper's figures, results.md and the shape animation, from a sweep.

`make_report(DIR)` reads DIR/results.parquet (or .csv; rbcflow.table) and, for the time-series
figures, the points' timeseries.csv and snapshots, and writes into FIGDIR (default DIR/report):
fig1 ... fig6 and the ESI figures as PNG and PDF (SI axes, one colour per mu_m), table2 (the
linear fits of t_L, t_R in mu_m, the paper's ESI Table 2) as CSV, shape.gif, and results.md with
the numbers behind every figure and a verdict on each claim of MODEL.md section 9, computed from
the table. A figure whose data the table lacks is skipped, and results.md says what is missing.

Which rows: the figures use the done points at the table's main resolution (the most common
radius_lattice / mesh_frequency); points at other resolutions give the
coarse-grid error section. Every figure but Fig. 6 uses the default kS = 5.3e-6 N/m.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rbcflow.io.atomic import atomic_open, atomic_write_text
from rbcflow.table import read_table

SETUPS = ("stretch", "shear", "fourroll")
LABEL = {"stretch": "STS", "shear": "SHS", "fourroll": "FRMS"}
PAPER_MU_M = (0.0, 0.64e-7, 1.59e-7, 3.18e-7)  # N s/m
MU_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
EXTRA_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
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


def _close(a: Any, b: float, rel: float = REL) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.abs(a - b) <= rel * abs(b) + 1e-30


def mu_colour(mu: float) -> str:
    for value, colour in zip(PAPER_MU_M, MU_COLOURS, strict=True):
        if abs(mu - value) <= 0.01 * max(value, 1e-9):
            return colour
    return EXTRA_COLOURS[int(round(mu * 1e9)) % len(EXTRA_COLOURS)]


def load_axis(setup: str) -> tuple[str, float]:
    """Axis label and factor from SI for a setup's load strength."""
    return (r"$F$ [pN]", 1e12) if setup == "stretch" else (r"$\dot\gamma$ [1/s]", 1.0)


def fmt(v: Any, digits: int = 4) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if not math.isfinite(x) else f"{x:.{digits}g}"


def md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines


@dataclass
class FigureResult:
    name: str
    title: str
    files: list[str] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)  # the numbers behind it (markdown)
    missing: str | None = None  # why it was skipped


# --------------------------------------------------------------------------------------------
# Data selection


@dataclass
class Study:
    root: Path
    table: pd.DataFrame  # every row
    main: pd.DataFrame  # done rows at the main resolution
    resolution: dict[str, float]

    @classmethod
    def from_dir(cls, root: Path) -> Study:
        df = read_table(root)
        done = df[df["status"] == "done"].copy()
        res: dict[str, float] = {}
        if len(done):
            groups = done.groupby(list(RES_KEYS), dropna=False).size()
            key = groups.idxmax()
            res = dict(zip(RES_KEYS, (float(k) for k in key), strict=True))
            mask = np.ones(len(done), dtype=bool)
            for k, v in res.items():
                mask &= _close(done[k], v, 1e-9)
            main = done[mask].copy()
        else:
            main = done
        return cls(root, df, main, res)

    def default_ks(self) -> pd.DataFrame:
        return self.main[_close(self.main["kS"], KS_DEFAULT)]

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
            d = d[_close(d["mu_m"], mu, 0.01) | ((mu == 0) & (d["mu_m"] == 0))]
        if not len(d):
            return []
        loads = d.groupby("load")["mu_m"].nunique()
        best = loads[loads == loads.max()].index.to_numpy()
        load = float(np.sort(best)[len(best) // 2])
        pick = d[_close(d["load"], load, 1e-9)].sort_values("mu_m")
        return [r for _, r in pick.drop_duplicates("mu_m").iterrows()]


# --------------------------------------------------------------------------------------------
# Figures


def _figure(nrows: int, ncols: int, w: float = 4.0, h: float = 3.2) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(w * ncols, h * nrows), dpi=90, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(np.asarray(fig.subplots(nrows, ncols, squeeze=False)))
    return fig, axes


def _save(fig: Figure, figdir: Path, name: str) -> list[str]:
    files = []
    for ext in ("png", "pdf"):
        path = figdir / f"{name}.{ext}"
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, format=ext)
        files.append(path.name)
    return files


def _mu_label(mu: float) -> str:
    return rf"$\mu_m$ = {mu:.3g} N s/m"


def _by_mu(d: pd.DataFrame) -> Iterable[tuple[float, pd.DataFrame]]:
    for mu, g in d.groupby("mu_m"):
        yield float(mu), g


def _errbar(ax: Any, x: Any, y: Any, yerr: Any, colour: str, label: str | None) -> None:
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    err = np.asarray(yerr, float)[order]
    err = np.where(np.isfinite(err), err, 0.0)
    ax.errorbar(x[order], y[order], yerr=err, fmt="o-", ms=4, color=colour, label=label, capsize=2)


def fig_deformation(st: Study) -> FigureResult:
    r = FigureResult("fig1_deformation", "Fig. 1: D(t) for the three loads, one curve per mu_m")
    picks = st.with_timeseries({s: st.representative(s) for s in SETUPS})
    if not any(picks.values()):
        r.missing = "done points with kS = 5.3e-6 N/m and their timeseries.csv"
        return r
    fig, axes = _figure(1, 3)
    for ax, s in zip(axes[0], SETUPS, strict=True):
        ax.set_title(LABEL[s])
        ax.set_xlabel("t [s]")
        ax.set_ylabel("D")
        for row in picks[s]:
            ts = st.timeseries(row)
            if ts is None:
                continue
            ax.plot(
                ts["time_s"], ts["D"], color=mu_colour(row["mu_m"]), label=_mu_label(row["mu_m"])
            )
            rel = ts[ts["phase"] == "relaxation"]
            if len(rel):
                ax.axvline(rel["time_s"].iloc[0], color="0.7", ls=":", lw=0.8)
            r.lines.append(
                f"- {LABEL[s]}, {row['point']}: load {fmt(row['load'])} {row['load_unit']}, mu_m "
                f"{fmt(row['mu_m'])} N s/m: D_av = {fmt(row['D_av'])}, t_L = {fmt(row['t_L'])} s, "
                f"t_R = {fmt(row['t_R'])} s ({len(ts)} samples)"
            )
        if picks[s]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", transform=ax.transAxes)
    r.files = _save(fig, st.figdir, r.name)
    return r


def _times_grid(st: Study, name: str, title: str, xkey: str) -> FigureResult:
    r = FigureResult(name, title)
    d = st.default_ks()
    d = d[np.isfinite(d["t_L"].to_numpy(float)) | np.isfinite(d["t_R"].to_numpy(float))]
    if not len(d):
        r.missing = "done points with fitted t_L, t_R at kS = 5.3e-6 N/m"
        return r
    qs = (("t_L", r"$t_L$ [s]"), ("t_R", r"$t_R$ [s]"), ("t_ratio", r"$t_L/t_R$"))
    fig, axes = _figure(3, 3)
    for j, s in enumerate(SETUPS):
        ds = d[d["setup"] == s]
        xlabel, factor = (r"$\sigma$ [Pa]", 1.0) if xkey == "sigma_Pa" else load_axis(s)
        for i, (q, ylabel) in enumerate(qs):
            ax = axes[i, j]
            for mu, g in _by_mu(ds):
                _errbar(
                    ax,
                    g[xkey] * factor,
                    g[q],
                    g[f"{q}_err"],
                    mu_colour(mu),
                    _mu_label(mu) if i == 0 else None,
                )
            if xkey == "sigma_Pa" or s == "stretch" and len(ds):
                ax.set_xscale("log")
            if q != "t_ratio" and len(ds):
                ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            if i == 0:
                ax.set_title(LABEL[s])
                if len(ds):
                    ax.legend(fontsize=6)
        rows = [
            (fmt(g[xkey] * factor), fmt(g["mu_m"]), fmt(g["t_L"]), fmt(g["t_R"]), fmt(g["t_ratio"]))
            for _, g in ds.sort_values(["mu_m", xkey]).iterrows()
        ]
        if rows:
            r.lines += [
                f"{LABEL[s]}:",
                "",
                *md_table(
                    [xlabel.replace("$", ""), "mu_m [N s/m]", "t_L [s]", "t_R [s]", "t_L/t_R"], rows
                ),
                "",
            ]
    r.files = _save(fig, st.figdir, r.name)
    return r


def fig_phi(st: Study) -> FigureResult:
    r = FigureResult(
        "fig4_phi_Dav", "Fig. 4: phi(t) for the three loads at mu_m = 3.18e-7 N s/m; D_av vs sigma"
    )
    picks = st.with_timeseries({s: st.representative(s, PHI_MU) for s in SETUPS})
    d = st.default_ks()
    if not any(picks.values()) and not len(d):
        r.missing = "done points (phi(t) needs mu_m = 3.18e-7 N s/m)"
        return r
    fig, axes = _figure(1, 4)
    for ax, s in zip(axes[0][:3], SETUPS, strict=True):
        ax.set_title(f"{LABEL[s]}, " + r"$\mu_m$ = 3.18e-7 N s/m")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"$\varphi$ [rad]")
        for row in picks[s]:
            ts = st.timeseries(row)
            if ts is None:
                continue
            phi = np.unwrap(ts["phi_rad"].to_numpy(float))
            ax.plot(ts["time_s"], phi, color=mu_colour(PHI_MU))
            r.lines.append(
                f"- phi(t), {LABEL[s]}, {row['point']}: from {phi[0]:.4g} to {phi[-1]:.4g} rad, "
                f"range {np.ptp(phi):.4g} rad"
            )
        if not picks[s]:
            ax.text(0.5, 0.5, "no point at\nmu_m = 3.18e-7", ha="center", transform=ax.transAxes)
    ax = axes[0][3]
    markers = {"stretch": "o", "shear": "s", "fourroll": "^"}
    rows = []
    for (s, mu), g in d.groupby(["setup", "mu_m"]):
        g = g.sort_values("sigma_Pa")
        ax.plot(
            g["sigma_Pa"],
            g["D_av"],
            marker=markers[str(s)],
            color=mu_colour(float(mu)),
            label=f"{LABEL[str(s)]}, {float(mu):.3g}",
        )
        rows += [
            (LABEL[str(s)], fmt(mu), fmt(x), fmt(y))
            for x, y in zip(g["sigma_Pa"], g["D_av"], strict=True)
        ]
    ax.set_xscale("log")
    ax.set_xlabel(r"$\sigma$ [Pa]")
    ax.set_ylabel(r"$D_{av}$")
    ax.legend(fontsize=5, ncol=2)
    r.lines += ["", "D_av vs sigma:", "", *md_table(["load", "mu_m", "sigma [Pa]", "D_av"], rows)]
    r.files = _save(fig, st.figdir, r.name)
    return r


def linear_fit(x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Least-squares line y = a + b x with the standard errors of a and b (nan for n < 3)."""
    n = len(x)
    A = np.vstack([np.ones(n), x]).T
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    ss_res = float(resid @ resid)
    ss_tot = float(((y - y.mean()) ** 2).sum())
    out = {
        "n": n,
        "intercept": coef[0],
        "slope": coef[1],
        "intercept_err": math.nan,
        "slope_err": math.nan,
        "r2": 1 - ss_res / ss_tot if ss_tot > 0 else math.nan,
    }
    if n >= 3:
        cov = ss_res / (n - 2) * np.linalg.inv(A.T @ A)
        out["intercept_err"], out["slope_err"] = (
            float(np.sqrt(cov[0, 0])),
            float(np.sqrt(cov[1, 1])),
        )
    return out


def fig5_fits(st: Study) -> list[dict[str, Any]]:
    d = st.default_ks()
    fits = []
    for s in SETUPS:
        for sig in FIG5_SIGMA:
            g = d[(d["setup"] == s) & _close(d["sigma_Pa"], sig)]
            for q in ("t_L", "t_R"):
                ok = g[np.isfinite(g[q].to_numpy(float))]
                ok = ok.drop_duplicates("mu_m")
                if ok["mu_m"].nunique() >= 2:
                    f = linear_fit(ok["mu_m"].to_numpy(float), ok[q].to_numpy(float))
                    fits.append({"setup": s, "sigma_Pa": sig, "quantity": q, **f})
    return fits


def fig_mu(st: Study, fits: list[dict[str, Any]]) -> FigureResult:
    r = FigureResult(
        "fig5_times_vs_mu_m", "Fig. 5: t_L, t_R vs mu_m at sigma = 0.001, 0.01, 0.1 Pa"
    )
    d = st.default_ks()
    if not fits:
        r.missing = (
            "points at sigma = 0.001, 0.01 or 0.1 Pa (within 2 %) for at least two mu_m of one load"
        )
        return r
    fig, axes = _figure(2, 3)
    colours = dict(zip(FIG5_SIGMA, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for j, s in enumerate(SETUPS):
        for i, q in enumerate(("t_L", "t_R")):
            ax = axes[i, j]
            for sig in FIG5_SIGMA:
                g = d[(d["setup"] == s) & _close(d["sigma_Pa"], sig)]
                if not len(g):
                    continue
                _errbar(ax, g["mu_m"], g[q], g[f"{q}_err"], colours[sig], rf"$\sigma$ = {sig:g} Pa")
                f = next(
                    (f for f in fits if (f["setup"], f["sigma_Pa"], f["quantity"]) == (s, sig, q)),
                    None,
                )  # noqa: E501
                if f:
                    xs = np.linspace(0, float(g["mu_m"].max()), 20)
                    ax.plot(xs, f["intercept"] + f["slope"] * xs, "--", color=colours[sig], lw=1)
            ax.set_xlabel(r"$\mu_m$ [N s/m]")
            ax.set_ylabel(rf"${q[0]}_{q[2]}$ [s]")
            ax.set_title(LABEL[s])
            if ax.get_legend_handles_labels()[0]:  # a load without Fig. 5 points draws none
                ax.legend(fontsize=6)
    r.files = _save(fig, st.figdir, r.name)
    rows = [
        (
            LABEL[f["setup"]],
            f["sigma_Pa"],
            f["quantity"],
            f["n"],
            f"{fmt(f['intercept'])} ± {fmt(f['intercept_err'], 2)}",
            f"{fmt(f['slope'])} ± {fmt(f['slope_err'], 2)}",
            fmt(f["r2"]),
        )
        for f in fits
    ]
    r.lines = [
        "Table 2 (linear fits t = a + b mu_m; a in s, b in s per N s/m; also "
        "table2_linear_fits.csv):",
        "",
        *md_table(["load", "sigma [Pa]", "time", "n", "a [s]", "b [s m/(N s)]", "R^2"], rows),
    ]
    csv = pd.DataFrame(fits)
    atomic_write_text(st.figdir / "table2_linear_fits.csv", csv.to_csv(index=False))
    r.files.append("table2_linear_fits.csv")
    return r


def ks_rows(st: Study) -> pd.DataFrame:
    d = st.main[_close(st.main["mu_m"], KS_STUDY_MU, 0.01)]
    return d[np.isfinite(d["t_L"].to_numpy(float)) | np.isfinite(d["t_R"].to_numpy(float))]


def fig_ks(st: Study) -> FigureResult:
    r = FigureResult("fig6_kS", "Fig. 6: t_L, t_R and t_L/t_R vs kS at mu_m = 1.59e-7 N s/m")
    d = ks_rows(st)
    counts = d.groupby(["setup", "load"])["kS"].nunique() if len(d) else pd.Series(dtype=int)
    if not len(counts) or counts.max() < 2:
        r.missing = "points at mu_m = 1.59e-7 N s/m with at least two kS at one load"
        return r
    fig, axes = _figure(2, 3)
    rows = []
    for j, s in enumerate(SETUPS):
        ds = d[d["setup"] == s]
        for k, (load, g) in enumerate(ds.groupby("load")):
            if g["kS"].nunique() < 2:
                continue
            g = g.sort_values("kS")
            lab, fac = load_axis(s)
            c = EXTRA_COLOURS[k % len(EXTRA_COLOURS)]
            name = f"{lab.split(' ')[0]} = {float(load) * fac:.3g}"
            axes[0, j].errorbar(
                g["kS"],
                g["t_L"],
                yerr=g["t_L_err"].fillna(0),
                fmt="o-",
                color=c,
                label=f"$t_L$, {name}",
            )
            axes[0, j].errorbar(
                g["kS"],
                g["t_R"],
                yerr=g["t_R_err"].fillna(0),
                fmt="s--",
                color=c,
                label=f"$t_R$, {name}",
            )
            axes[1, j].plot(g["kS"], g["t_ratio"], "o-", color=c)
            rows += [
                (
                    LABEL[s],
                    fmt(float(load) * fac),
                    fmt(x["kS"]),
                    fmt(x["t_L"]),
                    fmt(x["t_R"]),
                    fmt(x["t_ratio"]),
                )
                for _, x in g.iterrows()
            ]
        for i in (0, 1):
            axes[i, j].set_xscale("log")
            axes[i, j].set_xlabel(r"$k_S$ [N/m]")
        axes[0, j].set_yscale("log")
        axes[0, j].set_ylabel("time [s]")
        axes[1, j].set_ylabel(r"$t_L/t_R$")
        axes[0, j].set_title(LABEL[s])
        axes[0, j].legend(fontsize=6)
    r.files = _save(fig, st.figdir, r.name)
    r.lines = md_table(["load", "strength", "kS [N/m]", "t_L [s]", "t_R [s]", "t_L/t_R"], rows)
    return r


def fig_tlcos(st: Study) -> FigureResult:
    r = FigureResult("esi_tLcos_vs_shear_rate", "ESI: t_L^cos vs shear rate (SHS)")
    d = st.default_ks()
    d = d[(d["setup"] == "shear") & np.isfinite(d["t_L_cos"].to_numpy(float))]
    if not len(d):
        r.missing = "done shear points with a fitted t_L_cos"
        return r
    fig, axes = _figure(1, 1)
    ax = axes[0, 0]
    for mu, g in _by_mu(d):
        _errbar(ax, g["load"], g["t_L_cos"], g["t_L_cos_err"], mu_colour(mu), _mu_label(mu))
    ax.set_xlabel(r"$\dot\gamma$ [1/s]")
    ax.set_ylabel(r"$t_L^{\cos}$ [s]")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    r.files = _save(fig, st.figdir, r.name)
    r.lines = md_table(
        ["gdot [1/s]", "mu_m", "t_L_cos [s]"],
        [(fmt(x["load"]), fmt(x["mu_m"]), fmt(x["t_L_cos"])) for _, x in d.iterrows()],
    )
    return r


def _two_quantities(
    st: Study, name: str, title: str, qs: Sequence[tuple[str, str]], xkey: str
) -> FigureResult:
    r = FigureResult(name, title)
    d = st.default_ks()
    d = d[np.isfinite(d[qs[0][0]].to_numpy(float))]
    if not len(d):
        r.missing = f"done points with a fitted {qs[0][0]}"
        return r
    fig, axes = _figure(len(qs), 3)
    rows = []
    for j, s in enumerate(SETUPS):
        ds = d[d["setup"] == s]
        xl, fac = (r"$D_{av}$", 1.0) if xkey == "D_av" else load_axis(s)
        for i, (q, yl) in enumerate(qs):
            ax = axes[i, j]
            for mu, g in _by_mu(ds):
                _errbar(ax, g[xkey] * fac, g[q], g[f"{q}_err"], mu_colour(mu), _mu_label(mu))
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            if q.startswith("t_") and len(ds):
                ax.set_yscale("log")
            ax.set_title(LABEL[s])
        if len(ds):
            axes[0, j].legend(fontsize=6)
        rows += [
            (LABEL[s], fmt(x[xkey] * fac), fmt(x["mu_m"]), *(fmt(x[q]) for q, _ in qs))
            for _, x in ds.iterrows()
        ]
    r.files = _save(fig, st.figdir, r.name)
    r.lines = md_table(
        ["load", xkey if xkey == "D_av" else "strength", "mu_m", *(q for q, _ in qs)], rows
    )
    return r


def fig_loglin(st: Study) -> FigureResult:
    r = FigureResult(
        "esi_D_over_Dav_loglin", "ESI: 1 - D/D_av (loading) and D/D_av (relaxation), log-lin"
    )
    picks = st.with_timeseries({s: st.representative(s) for s in SETUPS})
    if not any(picks.values()):
        r.missing = "done points with kS = 5.3e-6 N/m and their timeseries.csv"
        return r
    fig, axes = _figure(2, 3)
    for j, s in enumerate(SETUPS):
        for row in picks[s]:
            ts = st.timeseries(row)
            if ts is None or not math.isfinite(row["D_av"]) or row["D_av"] == 0:
                continue
            c = mu_colour(row["mu_m"])
            ld, rl = ts[ts["phase"] == "loading"], ts[ts["phase"] == "relaxation"]
            axes[0, j].plot(
                ld["time_s"],
                np.abs(1 - ld["D"] / row["D_av"]),
                color=c,
                label=_mu_label(row["mu_m"]),
            )
            if len(rl):
                axes[1, j].plot(rl["time_s"] - rl["time_s"].iloc[0], rl["D"] / row["D_av"], color=c)
                last = float(rl["D"].iloc[-1] / row["D_av"])
                r.lines.append(
                    f"- {LABEL[s]}, {row['point']}: D/D_av at the end of relaxation {last:.3g}"
                )
        axes[0, j].set_title(f"{LABEL[s]}: loading")
        axes[1, j].set_title(f"{LABEL[s]}: relaxation")
        for i, yl in enumerate((r"$|1 - D/D_{av}|$", r"$D/D_{av}$")):
            axes[i, j].set_yscale("log")
            axes[i, j].set_xlabel("t [s]")
            axes[i, j].set_ylabel(yl)
        if picks[s]:
            axes[0, j].legend(fontsize=6)
    r.files = _save(fig, st.figdir, r.name)
    return r


# --------------------------------------------------------------------------------------------
# Animation


def shape_animation(st: Study, path: Path, max_frames: int = 40) -> tuple[str | None, str]:
    """A GIF of the membrane over one run (its snapshots), two views; (point, text)."""
    from PIL import Image

    from rbcflow.io.pvd import read_pvd
    from rbcflow.io.vtk import read_polydata

    order = [*st.representative("stretch", PHI_MU), *st.representative("stretch")]
    order += [r for _, r in st.main.iterrows()]
    for row in order:
        pvd = st.root / str(row["path"]) / "membrane.pvd"
        if not pvd.is_file():
            continue
        entries = read_pvd(pvd)
        if len(entries) >= 2:
            break
    else:
        return None, "no done point with at least two membrane snapshots"
    step = max(1, math.ceil(len(entries) / max_frames))
    entries = entries[::step]
    frames_pts = [read_polydata(pvd.parent / e.file) for e in entries]
    tri = frames_pts[0][1]
    setup = str(row["setup"])
    views = (
        ((0, 1, "x", "y"), (0, 2, "x", "z"))
        if setup != "shear"
        else ((0, 2, "x", "z"), (0, 1, "x", "y"))
    )
    allp = np.concatenate([f[0] for f in frames_pts])
    centre = allp.mean(axis=0)
    half = 0.55 * float(np.ptp(allp, axis=0).max())
    images = []
    for e, (pts, *_rest) in zip(entries, frames_pts, strict=True):
        fig, axes = _figure(1, 2, 3.0, 3.0)
        for ax, (a, b, la, lb) in zip(axes[0], views, strict=True):
            depth = 3 - a - b
            faces = pts[tri]
            order_f = np.argsort(faces[:, :, depth].mean(axis=1))
            from matplotlib.collections import PolyCollection

            shade = 0.35 + 0.6 * (
                faces[order_f, :, depth].mean(axis=1) - pts[:, depth].min()
            ) / max(np.ptp(pts[:, depth]), 1e-12)
            pc = PolyCollection(
                faces[order_f][:, :, [a, b]],
                facecolors=[(0.8 * s, 0.1, 0.1 * s) for s in shade],
                edgecolors="k",
                linewidths=0.1,
            )
            ax.add_collection(pc)
            ax.set_xlim(centre[a] - half, centre[a] + half)
            ax.set_ylim(centre[b] - half, centre[b] + half)
            ax.set_aspect("equal")
            ax.set_xlabel(f"{la} [um]")
            ax.set_ylabel(f"{lb} [um]")
        fig.suptitle(f"{row['point']}: t = {1e3 * e.time_s:.2f} ms", fontsize=7)
        canvas = fig.canvas
        canvas.draw()
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("P"))
    with atomic_open(path, "wb") as fh:
        images[0].save(
            fh, format="GIF", save_all=True, append_images=images[1:], duration=150, loop=0
        )
    return str(row["point"]), f"{len(images)} frames from {len(entries) * step} snapshots"


# --------------------------------------------------------------------------------------------
# results.md


def resolution_error(st: Study) -> list[str]:
    """Relative differences of t_L, t_R, D_av between the main and any other resolution."""
    done = st.table[st.table["status"] == "done"]
    other = done[~done["point"].isin(st.main["point"])]
    if not len(other):
        return ["No point was run at a second resolution: the grid error is not estimated here."]
    rows, rel = [], {"t_L": [], "t_R": [], "D_av": []}
    for _, o in other.iterrows():
        m = st.main[
            (st.main["setup"] == o["setup"])
            & _close(st.main["load"], o["load"], 1e-6)
            & _close(st.main["mu_m"], o["mu_m"], 1e-6)
            & _close(st.main["kS"], o["kS"], 1e-6)
        ]
        if not len(m):
            continue
        m = m.iloc[0]
        diffs = []
        for q in rel:
            v = (m[q] - o[q]) / o[q] if o[q] else math.nan
            if math.isfinite(v):
                rel[q].append(abs(v))
            diffs.append(f"{100 * v:+.3g} %" if math.isfinite(v) else "n/a")
        rows.append(
            (o["point"], f"R {fmt(o['radius_lattice'])}, n {fmt(o['mesh_frequency'])}", *diffs)
        )
    if not rows:
        return ["Points at a second resolution have no counterpart at the main one."]
    res = ", ".join(f"{k} {fmt(v)}" for k, v in st.resolution.items())
    out = [f"Main resolution ({res}) against the other points (main - other) / other:", ""]
    out += md_table(["point (other resolution)", "its resolution", "t_L", "t_R", "D_av"], rows)
    summ = ", ".join(f"{q} {100 * max(v):.3g} %" for q, v in rel.items() if v)
    out += ["", f"Largest coarse-grid error: {summ}."]
    return out


def _sessions(root: Path) -> list[str]:
    try:
        state = json.loads((root / "sweep-state.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    out = []
    for s in state.get("sessions", []):
        out.append(
            f"- session on {s.get('host')}: {s.get('started')} -> {s.get('finished', '?')}, "
            f"{s.get('workers', s.get('scheduler', '?'))} x {s.get('threads_per_run')} thread(s)"
        )
    return out


def _resolution_text(st: Study) -> str:
    return ", ".join(f"{k} = {fmt(v)}" for k, v in st.resolution.items()) or "n/a"


def make_report(root: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Draw every figure the table allows, write results.md; returns the figure directory."""
    from rbcflow.study_claims import evaluate_claims

    rootp = Path(root)
    st = Study.from_dir(rootp)
    figdir = Path(out) if out is not None else rootp / "report"
    figdir.mkdir(parents=True, exist_ok=True)
    st.figdir = figdir  # type: ignore[attr-defined]
    fits = fig5_fits(st)
    builders: list[Callable[[], FigureResult]] = [
        lambda: fig_deformation(st),
        lambda: _times_grid(
            st, "fig2_times_vs_load", "Fig. 2: t_L, t_R, t_L/t_R vs load strength", "load"
        ),
        lambda: _times_grid(
            st, "fig3_times_vs_sigma", "Fig. 3: t_L, t_R, t_L/t_R vs sigma", "sigma_Pa"
        ),
        lambda: fig_phi(st),
        lambda: fig_mu(st, fits),
        lambda: fig_ks(st),
        lambda: fig_tlcos(st),
        lambda: _two_quantities(
            st,
            "esi_deltas_vs_load",
            "ESI: delta_L and delta_R vs load strength",
            (("delta_L", r"$\delta_L$"), ("delta_R", r"$\delta_R$")),
            "load",
        ),
        lambda: _two_quantities(
            st,
            "esi_times_vs_Dav",
            "ESI: t_L and t_R vs D_av",
            (("t_L", r"$t_L$ [s]"), ("t_R", r"$t_R$ [s]")),
            "D_av",
        ),
        lambda: fig_loglin(st),
    ]
    results = [b() for b in builders]
    gif_point, gif_text = shape_animation(st, figdir / "shape.gif")

    t = st.table
    counts = t["status"].value_counts().to_dict()
    done = t[t["status"] == "done"]
    lines = [
        "# Results",
        "",
        f"From the table of `{rootp}` ({len(t)} points: "
        + ", ".join(f"{counts[s]} {s}" for s in STATUS_ORDER if s in counts)
        + ").",
        f"Main resolution: {_resolution_text(st)} ({len(st.main)} done points).",
        f"Wall time of the done runs: {fmt(done['wall_time_s'].sum() / 3600, 3)} h summed over "
        f"points, hosts {', '.join(sorted(set(done['host'].dropna().astype(str)))) or 'n/a'}.",
        *_sessions(rootp),
        "",
        "## Figures",
        "",
    ]
    for r in results:
        lines.append(f"### {r.title}")
        lines.append("")
        if r.missing:
            lines.append(f"Skipped: the table has no {r.missing}.")
        else:
            lines.append("Files: " + ", ".join(f"`{f}`" for f in r.files))
            lines += ["", *r.lines]
        lines.append("")
    lines += ["### Animation", ""]
    lines.append(f"`shape.gif`: {gif_point}, {gif_text}." if gif_point else f"Skipped: {gif_text}.")
    lines += [
        "",
        "## Coarse-grid error",
        "",
        *resolution_error(st),
        "",
        "## Claims (MODEL.md section 9)",
        "",
    ]
    for c in evaluate_claims(st, fits):
        lines.append(f"{c.number}. **{c.verdict}**: {c.claim} {c.detail}")
    failed = t[t["status"] == "failed"]
    if len(failed):
        lines += ["", "## Failed points", ""]
        lines += [f"- {x['point']}: {x['error']}" for _, x in failed.iterrows()]
    atomic_write_text(figdir / "results.md", "\n".join(lines) + "\n")
    return figdir
