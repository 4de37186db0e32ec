"""Fig. 5 and the ESI Table 2: t_L and t_R against mu_m at fixed sigma, with linear fits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from rbcflow.config import SETUPS
from rbcflow.formatting import number
from rbcflow.io.atomic import atomic_write_text
from rbcflow.study.data import FIG5_SIGMA, KS_DEFAULT, LABEL, Study, close_to
from rbcflow.study.figures.style import (
    ERR_NOTE,
    FigureResult,
    errbar,
    is_ok,
    new_figure,
    save_figure,
)
from rbcflow.study.grid_error import draw_note, grid_errors, panel_note
from rbcflow.study.markdown import md_table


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


MU_MAX = 3.18e-7  # N s/m: the paper's range of mu_m for Table 2


def table2_fit(mu: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    """One Table 2 line t = a + b mu_m with what claim 5 judges it by: the largest residual
    relative to t, max |t - fit| / t, and whether a is extrapolated (no mu_m = 0 point)."""
    f: dict[str, Any] = linear_fit(mu, t)
    fit = f["intercept"] + f["slope"] * mu
    f["max_rel_residual"] = float(np.max(np.abs(t - fit) / np.abs(t)))
    f["intercept_extrapolated"] = bool(not np.any(mu == 0))
    f["mu_m_values"] = " ".join(f"{m:.3g}" for m in mu)
    return f


def fig5_fits(st: Study) -> list[dict[str, Any]]:
    """ESI Table 2: t_L and t_R linear in mu_m over [0, 3.18e-7] at each sigma of Fig. 5, per
    load, on the decisive rows at the default kS only (quality "ok"); points at one mu_m
    (duplicates) are averaged, mu_m = 0 enters where the table has it."""
    d = st.decisive
    d = d[close_to(d["kS"], KS_DEFAULT)]
    d = d[d["mu_m"].to_numpy(float) <= MU_MAX * (1 + 0.01)]
    fits = []
    for s in SETUPS:
        for sig in FIG5_SIGMA:
            g = d[(d["setup"] == s) & close_to(d["sigma_Pa"], sig)]
            for q in ("t_L", "t_R"):
                ok = g[np.isfinite(g[q].to_numpy(float))]
                mu = ok["mu_m"].round(12)  # one mu_m however it was printed
                mean = ok.groupby(mu)[q].mean()
                if len(mean) >= 2:
                    f = table2_fit(mean.index.to_numpy(float), mean.to_numpy(float))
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
    fig, axes = new_figure(2, 3)
    colours = dict(zip(FIG5_SIGMA, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    hollow = 0
    errors = grid_errors(st)
    for j, s in enumerate(SETUPS):
        for i, q in enumerate(("t_L", "t_R")):
            ax = axes[i, j]
            draw_note(ax, panel_note(errors, q, (s,)))
            for sig in FIG5_SIGMA:
                g = d[(d["setup"] == s) & close_to(d["sigma_Pa"], sig)]
                if not len(g):
                    continue
                lab = rf"$\sigma$ = {sig:g} Pa"
                hollow += errbar(ax, g["mu_m"], g[q], g[f"{q}_err"], colours[sig], lab, is_ok(g))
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
    r.data = {"hollow": hollow}
    r.files = save_figure(fig, st.figdir, r.name)
    rows = [
        (
            LABEL[f["setup"]],
            f["sigma_Pa"],
            f["quantity"],
            f["n"],
            f"{number(f['intercept'])} ± {number(f['intercept_err'], 2)}"
            + (" (extrapolated)" if f.get("intercept_extrapolated") else ""),
            f"{number(f['slope'])} ± {number(f['slope_err'], 2)}",
            number(f["r2"]),
            f"{100 * f['max_rel_residual']:.2g} %" if "max_rel_residual" in f else "n/a",
        )
        for f in fits
    ]
    r.lines = [
        ERR_NOTE + " Dashed: the linear fits of Table 2.",
        "",
        "Table 2 (linear fits t = a + b mu_m over the decisive points with mu_m in "
        "[0, 3.18e-7] N s/m; a in s, b in s per N s/m; an intercept without a mu_m = 0 point is "
        "extrapolated; the largest |t - fit| / t; also table2_linear_fits.csv):",
        "",
        *md_table(
            [
                "load",
                "sigma [Pa]",
                "time",
                "n",
                "a [s]",
                "b [s m/(N s)]",
                "R^2",
                "max residual / t",
            ],
            rows,
        ),
    ]
    csv = pd.DataFrame(fits)
    atomic_write_text(st.figdir / "table2_linear_fits.csv", csv.to_csv(index=False))
    r.files.append("table2_linear_fits.csv")
    return r
