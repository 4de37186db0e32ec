"""Figures of the fitted times: t_L, t_R, t~ against load and sigma (Figs. 2, 3) and the ESI."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from matplotlib.lines import Line2D

from rbcflow.config import SETUPS
from rbcflow.formatting import number
from rbcflow.study.data import LABEL, Study
from rbcflow.study.figures.style import (
    ERR_NOTE,
    FigureResult,
    by_mu,
    errbar,
    is_ok,
    load_axis,
    mu_colour,
    mu_label,
    new_figure,
    ratio_reference,
    save_figure,
)
from rbcflow.study.grid_error import draw_note, grid_errors, panel_note
from rbcflow.study.markdown import md_table

MARKERS = {"stretch": ("o", "-"), "shear": ("s", "--"), "fourroll": ("^", ":")}
TIME_QS = (("t_L", r"$t_L$ [s]"), ("t_R", r"$t_R$ [s]"), ("t_ratio", r"$\tilde t = t_L/t_R$"))


def fitted_times(st: Study) -> Any:
    """The default-kS main rows with a fitted t_L or t_R: what Figs. 2 and 3 draw."""
    d = st.default_ks()
    return d[np.isfinite(d["t_L"].to_numpy(float)) | np.isfinite(d["t_R"].to_numpy(float))]


def fig_times_sigma(st: Study) -> FigureResult:
    """Fig. 3 as the paper draws it: t_L, t_R and t~ against sigma, the three loads on common
    axes (marker and line style per load, colour per mu_m), so that the loads compare at equal
    stress; the t~ panel has the line t~ = 1 of Claims 1-3."""
    r = FigureResult("fig3_times_vs_sigma", "Fig. 3: t_L, t_R, t~ = t_L/t_R vs sigma, all loads")
    d = fitted_times(st)
    if not len(d):
        r.missing = "done points with fitted t_L, t_R at kS = 5.3e-6 N/m"
        return r
    fig, axes = new_figure(1, 3, 4.2, 3.6)
    hollow, series = 0, []
    errors, notes = grid_errors(st), {}
    for ax, (q, ylabel) in zip(axes[0], TIME_QS, strict=True):
        notes[q] = draw_note(ax, panel_note(errors, q, SETUPS))
        for s in SETUPS:
            marker, ls = MARKERS[s]
            for mu, g in by_mu(d[d["setup"] == s]):
                ok = is_ok(g)
                hollow += errbar(
                    ax, g["sigma_Pa"], g[q], g[f"{q}_err"], mu_colour(mu), None, ok, marker, ls
                )
                if q == "t_L":
                    series.append((s, mu, len(g), int(ok.sum())))
        ax.set_xscale("log")
        ax.set_yscale("log" if q != "t_ratio" else "linear")
        ax.set_xlabel(r"$\sigma$ [Pa]")
        ax.set_ylabel(ylabel)
        if q == "t_ratio":
            ratio_reference(ax)
    loads = [Line2D([], [], color="k", marker=m, ls=ls, label=LABEL[s])
             for s, (m, ls) in MARKERS.items() if (d["setup"] == s).any()]  # fmt: skip
    mus = [Line2D([], [], color=mu_colour(mu), marker="o", ls="", label=mu_label(mu))
           for mu in sorted(set(d["mu_m"].astype(float)))]  # fmt: skip
    mus.append(Line2D([], [], color="k", marker="o", mfc="none", ls="", label="quality not ok"))
    axes[0, 0].legend(handles=loads + mus, fontsize=6)
    axes[0, 2].legend(
        handles=[Line2D([], [], color="0.4", ls=":", label=r"$\tilde t$ = 1")], fontsize=6
    )
    r.data = {"panels": [q for q, _ in TIME_QS], "hollow": hollow, "series": series,
              "grid_notes": notes}  # fmt: skip
    r.lines = [ERR_NOTE, "", *_time_rows(d, "sigma_Pa", lambda s: (r"sigma [Pa]", 1.0))]
    r.files = save_figure(fig, st.figdir, r.name)
    return r


def _time_rows(d: Any, xkey: str, axis: Callable[[str], tuple[str, float]]) -> list[str]:
    """The numbers behind a times figure, one table per load, with each point's quality."""
    out: list[str] = []
    for s in SETUPS:
        ds = d[d["setup"] == s]
        if not len(ds):
            continue
        xlabel, factor = axis(s)
        rows = [
            (number(g[xkey] * factor), number(g["mu_m"]), number(g["t_L"]), number(g["t_R"]),
             number(g["t_ratio"]), str(g.get("quality", "ok")))
            for _, g in ds.sort_values(["mu_m", xkey]).iterrows()
        ]  # fmt: skip
        header = [xlabel.replace("$", ""), "mu_m [N s/m]", "t_L [s]", "t_R [s]", "t_L/t_R"]
        out += [f"{LABEL[s]}:", "", *md_table([*header, "quality"], rows), ""]
    return out


def times_grid(st: Study, name: str, title: str, xkey: str) -> FigureResult:
    """Fig. 2: t_L, t_R, t~ against each load's own strength, one column per load."""
    r = FigureResult(name, title)
    d = fitted_times(st)
    if not len(d):
        r.missing = "done points with fitted t_L, t_R at kS = 5.3e-6 N/m"
        return r
    fig, axes = new_figure(3, 3)
    hollow = 0
    errors, notes = grid_errors(st), {}
    for j, s in enumerate(SETUPS):
        ds = d[d["setup"] == s]
        xlabel, factor = (r"$\sigma$ [Pa]", 1.0) if xkey == "sigma_Pa" else load_axis(s)
        for i, (q, ylabel) in enumerate(TIME_QS):
            ax = axes[i, j]
            notes[f"{s}/{q}"] = draw_note(ax, panel_note(errors, q, (s,)))
            for mu, g in by_mu(ds):
                lab = mu_label(mu) if i == 0 else None
                ok = is_ok(g)
                hollow += errbar(ax, g[xkey] * factor, g[q], g[f"{q}_err"], mu_colour(mu), lab, ok)
            if (xkey == "sigma_Pa" or s == "stretch") and len(ds):
                ax.set_xscale("log")
            if q != "t_ratio" and len(ds):
                ax.set_yscale("log")
            if q == "t_ratio":
                ratio_reference(ax)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            if i == 0:
                ax.set_title(LABEL[s])
                if len(ds):
                    ax.legend(fontsize=6)
    r.data = {"hollow": hollow, "grid_notes": notes}
    axis = (lambda s: (r"sigma [Pa]", 1.0)) if xkey == "sigma_Pa" else load_axis
    r.lines = [ERR_NOTE, "", *_time_rows(d, xkey, axis)]
    r.files = save_figure(fig, st.figdir, r.name)
    return r


TLCOS_RESOLVED = 10.0  # t_L^cos gdot above this: the cosine's first zero is far beyond the data


def fig_tlcos(st: Study) -> FigureResult:
    """ESI: t_L^cos gdot, the shear loading's oscillation time in units of the shear time.
    The resolved fits give ~0.9-1.2 (the tank-treading period); a degenerate one (standard
    error at least its value, or t_L^cos gdot > TLCOS_RESOLVED: 1e4-1e5 s on a 0.1 s loading)
    is left out of the axes and listed, so that it cannot stretch the axis over ten decades."""
    r = FigureResult("esi_tLcos_vs_shear_rate", "ESI: t_L^cos * gdot vs shear rate (SHS)")
    d = st.default_ks()
    d = d[(d["setup"] == "shear") & np.isfinite(d["t_L_cos"].to_numpy(float))].copy()
    if not len(d):
        r.missing = "done shear points with a fitted t_L_cos"
        return r
    d["x"] = d["t_L_cos"] * d["load"]
    d["x_err"] = d["t_L_cos_err"] * d["load"]
    err = d["t_L_cos_err"].to_numpy(float)
    resolved = (d["x"] <= TLCOS_RESOLVED) & np.isfinite(err) & (err < d["t_L_cos"])
    shown, left = d[resolved], d[~resolved]
    fig, axes = new_figure(1, 1)
    ax = axes[0, 0]
    for mu, g in by_mu(shown):
        errbar(ax, g["load"], g["x"], g["x_err"], mu_colour(mu), mu_label(mu), is_ok(g))
    ax.axhline(1.0, color="0.4", ls=":", lw=1)
    ax.set_xlabel(r"$\dot\gamma$ [1/s]")
    ax.set_ylabel(r"$t_L^{\cos}\,\dot\gamma$")
    ax.set_xscale("log")
    if len(shown):
        ax.legend(fontsize=7, title="error bars: fit standard error", title_fontsize=6)
    r.data = {
        "shown": [(float(x["load"]), float(x["mu_m"]), float(x["x"])) for _, x in shown.iterrows()],
        "left_out": list(left["point"].astype(str)),
    }
    r.files = save_figure(fig, st.figdir, r.name)
    r.lines = [
        ERR_NOTE,
        "",
        *md_table(
            ["gdot [1/s]", "mu_m", "t_L_cos [s]", "t_L_cos gdot", "quality", "drawn"],
            [(number(x["load"]), number(x["mu_m"]), number(x["t_L_cos"]), number(x["x"]),
              str(x.get("quality", "ok")), "yes" if ok else "no: degenerate")
             for (_, x), ok in zip(d.iterrows(), resolved, strict=True)],
        ),
    ]  # fmt: skip
    return r


def two_quantities(
    st: Study, name: str, title: str, qs: Sequence[tuple[str, str]], xkey: str
) -> FigureResult:
    r = FigureResult(name, title)
    d = st.default_ks()
    d = d[np.isfinite(d[qs[0][0]].to_numpy(float))]
    if not len(d):
        r.missing = f"done points with a fitted {qs[0][0]}"
        return r
    fig, axes = new_figure(len(qs), 3)
    rows = []
    for j, s in enumerate(SETUPS):
        ds = d[d["setup"] == s]
        xl, fac = (r"$D_{av}$", 1.0) if xkey == "D_av" else load_axis(s)
        for i, (q, yl) in enumerate(qs):
            ax = axes[i, j]
            for mu, g in by_mu(ds):
                errbar(
                    ax, g[xkey] * fac, g[q], g[f"{q}_err"], mu_colour(mu), mu_label(mu), is_ok(g)
                )
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            if q.startswith("t_") and len(ds):
                ax.set_yscale("log")
            ax.set_title(LABEL[s])
        if len(ds):
            axes[0, j].legend(fontsize=6)
        rows += [
            (LABEL[s], number(x[xkey] * fac), number(x["mu_m"]), *(number(x[q]) for q, _ in qs))
            for _, x in ds.iterrows()
        ]
    r.files = save_figure(fig, st.figdir, r.name)
    r.lines = [
        ERR_NOTE,
        "",
        *md_table(
            ["load", xkey if xkey == "D_av" else "strength", "mu_m", *(q for q, _ in qs)], rows
        ),
    ]
    return r


def fig_loglin(st: Study) -> FigureResult:
    r = FigureResult(
        "esi_D_over_Dav_loglin", "ESI: 1 - D/D_av (loading) and D/D_av (relaxation), log-lin"
    )
    picks = st.with_timeseries({s: st.representative(s) for s in SETUPS})
    if not any(picks.values()):
        r.missing = "done points with kS = 5.3e-6 N/m and their timeseries.csv"
        return r
    fig, axes = new_figure(2, 3)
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
                label=mu_label(row["mu_m"]),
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
    r.files = save_figure(fig, st.figdir, r.name)
    return r
