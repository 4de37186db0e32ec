"""Fig. 6: the kS study at mu_m = 1.59e-7 N s/m, as the paper draws it: t_L, t_R and t~ against
the load strength, one colour per kS."""

from __future__ import annotations

import math

from rbcflow.config import SETUPS
from rbcflow.formatting import number
from rbcflow.study.data import LABEL, Study, ks_rows
from rbcflow.study.figures.style import (
    ERR_NOTE,
    EXTRA_COLOURS,
    MU_COLOURS,
    FigureResult,
    errbar,
    is_ok,
    load_axis,
    new_figure,
    ratio_reference,
    save_figure,
)
from rbcflow.study.grid_error import draw_note, grid_errors, panel_note
from rbcflow.study.markdown import md_table

QS = (("t_L", r"$t_L$ [s]"), ("t_R", r"$t_R$ [s]"), ("t_ratio", r"$\tilde t = t_L/t_R$"))
KS_COLOURS = (MU_COLOURS[0], MU_COLOURS[3], MU_COLOURS[2], *EXTRA_COLOURS)


def ks_label(ks: float) -> str:
    """ "kS = 5.3e-6 N/m": the value as the paper writes it, with its unit."""
    exp = math.floor(math.log10(ks)) if ks > 0 else 0
    return f"kS = {ks / 10.0**exp:.3g}e{exp} N/m"


def fig_ks(st: Study) -> FigureResult:
    """Times against load strength per kS; only the loads with points get a column (a load the
    kS study has not run draws no empty panel)."""
    r = FigureResult("fig6_kS", "Fig. 6: t_L, t_R and t~ vs load strength per kS, mu_m = 1.59e-7")
    d = ks_rows(st)
    if not len(d) or d.groupby("setup")["kS"].nunique().max() < 2:
        r.missing = "points at mu_m = 1.59e-7 N s/m with at least two kS"
        return r
    # a load the kS study ran (two kS or more); the others would be Fig. 2's curves again
    setups = [s for s in SETUPS if d.loc[d["setup"] == s, "kS"].nunique() >= 2]
    kss = sorted(set(d["kS"].astype(float)))
    colours = {ks: KS_COLOURS[i % len(KS_COLOURS)] for i, ks in enumerate(kss)}
    fig, axes = new_figure(len(QS), len(setups))
    rows, labels, hollow = [], [], 0
    errors = grid_errors(st)  # measured at the default kS: the scale of the others' error
    for j, s in enumerate(setups):
        ds = d[d["setup"] == s]
        xlabel, fac = load_axis(s)
        for i, (q, ylabel) in enumerate(QS):
            ax = axes[i, j]
            draw_note(ax, panel_note(errors, q, (s,)))
            for ks, g in ds.groupby("kS"):
                lab = ks_label(float(ks)) if i == 0 else None
                ok = is_ok(g)
                hollow += errbar(
                    ax, g["load"] * fac, g[q], g[f"{q}_err"], colours[float(ks)], lab, ok
                )
            ax.set_xscale("log")
            ax.set_yscale("log" if q != "t_ratio" else "linear")
            if q == "t_ratio":
                ratio_reference(ax)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
        axes[0, j].set_title(LABEL[s])
        axes[0, j].legend(fontsize=6)
        labels += [t.get_text() for t in axes[0, j].get_legend().get_texts()]
        rows += [
            (LABEL[s], number(x["load"] * fac), number(x["kS"]), number(x["t_L"]),
             number(x["t_R"]), number(x["t_ratio"]), str(x["quality"]))
            for _, x in ds.sort_values(["kS", "load"]).iterrows()
        ]  # fmt: skip
    r.data = {"panels": axes.size, "setups": setups, "labels": labels, "hollow": hollow}
    r.files = save_figure(fig, st.figdir, r.name)
    header = ["load", "strength", "kS [N/m]", "t_L [s]", "t_R [s]", "t_L/t_R", "quality"]
    r.lines = [ERR_NOTE, "", *md_table(header, rows)]
    return r
