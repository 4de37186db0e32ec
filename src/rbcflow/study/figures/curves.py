"""Figures of D(t) and phi(t): Fig. 1 (the three loads, one curve per mu_m, with the fits) and
Fig. 4 (phi(t) with D/D_av, and D_av against sigma)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from rbcflow.config import SETUPS, load_unit
from rbcflow.driver.fitting import loading_L1, loading_L2, relaxation_R
from rbcflow.formatting import load_strength, number
from rbcflow.study.data import LABEL, PHI_MU, Study, close_to
from rbcflow.study.figures.style import (
    FigureResult,
    errbar,
    is_ok,
    mu_colour,
    mu_label,
    new_figure,
    save_figure,
)
from rbcflow.study.grid_error import draw_note, grid_errors, panel_note
from rbcflow.study.markdown import md_table

# The loads of the paper's Fig. 1 and videos, in SI (N for stretching, 1/s for the flows).
PAPER_LOADS = {"stretch": 90e-12, "shear": 86.0, "fourroll": 80.0}
PHI_ZERO = 1e-9  # rad: a |phi| below this over the whole run is round-off of phi = 0


def load_text(setup: str, load: float) -> str:
    """A load strength with its symbol and unit, e.g. "F = 35 pN", "gdot = 86 1/s"."""
    symbol = "F" if setup == "stretch" else "gdot"
    return f"{symbol} = {load_strength(load, load_unit(setup), 3)}"


def paper_load_rows(st: Study, setup: str, mu: float | None = None) -> tuple[list[pd.Series], str]:
    """The rows with a time series at the paper's load of ``setup`` (one per mu_m, or for one
    mu_m), else at the strength nearest it on a log scale; and a line saying which it is."""
    d = st.default_ks()
    d = d[d["setup"] == setup]
    if mu is not None:
        d = d[close_to(d["mu_m"], mu, 0.01) | ((mu == 0) & (d["mu_m"] == 0))]
    d = d[[(st.root / str(p) / "timeseries.csv").is_file() for p in d["path"]]]
    target = PAPER_LOADS[setup]
    if not len(d):
        return [], f"{LABEL[setup]}: no point with a time series"
    dist = np.abs(np.log(d["load"].to_numpy(float).clip(1e-300) / target))
    load = float(d["load"].to_numpy(float)[np.argmin(dist)])
    pick = d[close_to(d["load"], load, 1e-6)].sort_values("mu_m").drop_duplicates("mu_m")
    if close_to(load, target, 0.02):
        note = f"{LABEL[setup]}: the paper's {load_text(setup, target)}"
    else:
        note = (
            f"{LABEL[setup]}: {load_text(setup, load)}, the strength nearest the paper's "
            f"{load_text(setup, target)} (the table has no point there)"
        )
    return [r for _, r in pick.iterrows()], note


def fitted_curve(row: pd.Series, ts: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """The fitted D/D_av over the run from the row's fit values: L1 or L2 in the loading (from
    t = 0), R in the relaxation (from the release); nan where a fit is missing."""
    t = ts["time_s"].to_numpy(float)
    rel = (ts["phase"] == "relaxation").to_numpy()
    release = float(t[rel][0]) if rel.any() else math.inf
    y = np.full(len(t), np.nan)
    f = {k: float(row[k]) for k in ("t_L", "delta_L", "t_L_cos", "t_R", "delta_R")}
    load = t < release
    if math.isfinite(f["t_L"]) and math.isfinite(f["delta_L"]):
        if str(row.get("loading_model")) == "L2" and math.isfinite(f["t_L_cos"]):
            y[load] = loading_L2(t[load], f["t_L"], f["delta_L"], f["t_L_cos"])
        else:
            y[load] = loading_L1(t[load], f["t_L"], f["delta_L"])
    if math.isfinite(f["t_R"]) and math.isfinite(f["delta_R"]):
        y[~load] = relaxation_R(t[~load] - release, f["t_R"], f["delta_R"])
    return t, y


def fig_deformation(st: Study) -> FigureResult:
    """Fig. 1: D(t)/D_av at the paper's loads (90 pN, 86 1/s, 80 1/s) or the nearest the table
    has, one curve per mu_m, the fitted L1/L2 and R curves overlaid (dashed)."""
    r = FigureResult("fig1_deformation", "Fig. 1: D(t)/D_av at the paper's loads, with the fits")
    picks = {s: paper_load_rows(st, s) for s in SETUPS}
    if not any(rows for rows, _ in picks.values()):
        r.missing = "done points with kS = 5.3e-6 N/m and their timeseries.csv"
        return r
    fig, axes = new_figure(1, 3)
    r.data = {"loads": {}, "notes": {}}
    for ax, s in zip(axes[0], SETUPS, strict=True):
        rows, note = picks[s]
        r.data["notes"][s] = note
        r.lines.append(f"- {note}.")
        for row in rows:
            ts = st.timeseries(row)
            if ts is None or not float(row["D_av"]):
                continue
            r.data["loads"][s] = float(row["load"])
            c, ok = mu_colour(row["mu_m"]), row.get("quality", "ok") == "ok"
            lab = mu_label(row["mu_m"]) + ("" if ok else f" ({row['quality']})")
            ax.plot(ts["time_s"], ts["D"] / row["D_av"], color=c, lw=1.2 if ok else 0.7, label=lab)
            t, y = fitted_curve(row, ts)
            ax.plot(t, y, "--", color="k", lw=0.7)
            r.lines.append(
                f"    - {row['point']}: mu_m {number(row['mu_m'])} N s/m, D_av = "
                f"{number(row['D_av'])}, t_L = {number(row['t_L'])} s ({row['loading_model']}), "
                f"t_R = {number(row['t_R'])} s, quality {row.get('quality', 'ok')}"
            )
        ax.set_title(load_text(s, r.data["loads"][s]) if s in r.data["loads"] else LABEL[s])
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"$D(t)/D_{av}$")
        if rows:
            ax.plot([], [], "--", color="k", lw=0.7, label="fit (L1/L2, R)")
            ax.legend(fontsize=6)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", transform=ax.transAxes)
    r.files = save_figure(fig, st.figdir, r.name)
    return r


def _phi_panel(ax: Any, st: Study, s: str, r: FigureResult) -> None:
    """One load's phi(t) at mu_m = 3.18e-7 with loading/relaxation shading and D/D_av beside."""
    rows, note = paper_load_rows(st, s, PHI_MU)
    ax.set_title(f"{LABEL[s]}, " + r"$\mu_m$ = 3.18e-7 N s/m", fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\varphi$ [rad]")
    if not rows or (ts := st.timeseries(rows[0])) is None:
        ax.text(0.5, 0.5, "no point at\nmu_m = 3.18e-7", ha="center", transform=ax.transAxes)
        return
    row = rows[0]
    t = ts["time_s"].to_numpy(float)
    phi = np.unwrap(ts["phi_rad"].to_numpy(float))
    zero = bool(np.nanmax(np.abs(phi)) < PHI_ZERO)
    if zero:  # round-off of an exact zero: drawn as zero, not on an autoscaled 1e-12 axis
        phi = np.zeros_like(phi)
        ax.set_ylim(-0.1, 0.1)
    rel = (ts["phase"] == "relaxation").to_numpy()
    release = float(t[rel][0]) if rel.any() else float(t[-1])
    ax.axvspan(t[0], release, color="tab:orange", alpha=0.12, lw=0, label="loading")
    ax.axvspan(release, t[-1], color="tab:blue", alpha=0.08, lw=0, label="relaxation")
    ax.plot(t, phi, color=mu_colour(PHI_MU), label=rf"$\varphi$, {load_text(s, row['load'])}")
    tw = ax.twinx()
    tw.plot(t, ts["D"] / row["D_av"], color="0.5", lw=0.8, ls="--")
    tw.set_ylabel(r"$D/D_{av}$ (dashed)", fontsize=7)
    ax.legend(fontsize=6, loc="best")
    r.data.setdefault("phi_zero", {})[s] = zero
    r.data.setdefault("labels", {})[s] = load_text(s, row["load"])
    r.lines.append(
        f"- phi(t), {note}: {row['point']}: "
        + (
            f"|phi| < {PHI_ZERO:g} rad over the run (drawn as 0)"
            if zero
            else f"from {phi[0]:.4g} to {phi[-1]:.4g} rad, range {np.ptp(phi):.4g} rad"
        )
    )


def fig_phi(st: Study) -> FigureResult:
    """Fig. 4: phi(t) (and D/D_av) of the three loads at mu_m = 3.18e-7; D_av against sigma."""
    r = FigureResult(
        "fig4_phi_Dav", "Fig. 4: phi(t) for the three loads at mu_m = 3.18e-7 N s/m; D_av vs sigma"
    )
    d = st.default_ks()
    if not len(d):
        r.missing = "done points (phi(t) needs mu_m = 3.18e-7 N s/m)"
        return r
    fig, axes = new_figure(1, 4)
    for ax, s in zip(axes[0][:3], SETUPS, strict=True):
        _phi_panel(ax, st, s, r)
    ax = axes[0][3]
    draw_note(ax, panel_note(grid_errors(st), "D_av", SETUPS))
    markers = {"stretch": "o", "shear": "s", "fourroll": "^"}
    rows = []
    hollow = 0
    for (s, mu), g in d.groupby(["setup", "mu_m"]):
        lab = f"{LABEL[str(s)]}, {float(mu):.3g} N s/m"
        c = mu_colour(float(mu))
        hollow += errbar(
            ax, g["sigma_Pa"], g["D_av"], np.zeros(len(g)), c, lab, is_ok(g), markers[str(s)]
        )
        rows += [
            (LABEL[str(s)], number(mu), number(x), number(y), q)
            for x, y, q in zip(g["sigma_Pa"], g["D_av"], g["quality"].astype(str), strict=True)
        ]
    r.data["hollow"] = hollow
    ax.set_xscale("log")
    ax.set_xlabel(r"$\sigma$ [Pa]")
    ax.set_ylabel(r"$D_{av}$")
    ax.legend(fontsize=5, ncol=2)
    r.lines += ["", "D_av vs sigma (hollow: quality not ok):", ""]
    r.lines += md_table(["load", "mu_m", "sigma [Pa]", "D_av", "quality"], rows)
    r.files = save_figure(fig, st.figdir, r.name)
    return r
