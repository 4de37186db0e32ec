"""The study's report: the paper's figures, results.md and the shape animation, from a sweep.

`make_report(DIR)` reads DIR/results.parquet (or .csv; rbcflow.study.table) and, for the time-series
figures, the points' timeseries.csv and snapshots, and writes into FIGDIR (default DIR/report):
fig1 ... fig6 and the ESI figures as PNG and PDF (SI axes, one colour per mu_m), table2 (the
linear fits of t_L, t_R in mu_m, the paper's ESI Table 2) as CSV, shape.gif, and results.md. That
reads as a paper's results section: the verdict on each claim of MODEL.md section 9 (computed
from the table) and the headline figure first, then the figures with the numbers behind them,
then the decisive points and those that decide nothing (quality not "ok", drawn hollow), the
provenance last. A figure whose data the table lacks is skipped, and results.md says what is
missing.

Which rows: the figures use the done points at the table's main resolution (the most common
radius_lattice / mesh_frequency); points at other resolutions give the
coarse-grid error section. Every figure but Fig. 6 uses the default kS = 5.3e-6 N/m.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rbcflow.formatting import number
from rbcflow.io.atomic import atomic_write_text
from rbcflow.study.animation import shape_animation
from rbcflow.study.claims import evaluate_claims
from rbcflow.study.convergence import convergence_section
from rbcflow.study.data import LABEL, STATUS_ORDER, Study, same_point
from rbcflow.study.figures.curves import fig_deformation, fig_phi
from rbcflow.study.figures.stiffness import fig_ks
from rbcflow.study.figures.style import FigureResult
from rbcflow.study.figures.times import (
    fig_loglin,
    fig_times_sigma,
    fig_tlcos,
    times_grid,
    two_quantities,
)
from rbcflow.study.figures.viscosity import fig5_fits, fig_mu
from rbcflow.study.grid_error import grid_error_lines, grid_error_summary
from rbcflow.study.markdown import md_table


def resolution_error(st: Study) -> list[str]:
    """Relative differences of t_L, t_R, D_av between the main and any other resolution."""
    done = st.table[st.table["status"] == "done"]
    other = done[~done["point"].isin(st.main["point"])]
    if not len(other):
        return ["No point was run at a second resolution: the grid error is not estimated here."]
    rows, rel = [], {"t_L": [], "t_R": [], "D_av": []}
    for _, o in other.iterrows():
        m = same_point(st.main, o)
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
            (
                o["point"],
                f"R {number(o['radius_lattice'])}, n {number(o['mesh_frequency'])}",
                *diffs,
            )
        )
    if not rows:
        return ["Points at a second resolution have no counterpart at the main one."]
    res = ", ".join(f"{k} {number(v)}" for k, v in st.resolution.items())
    out = [f"Main resolution ({res}) against the other points (main - other) / other:", ""]
    out += md_table(["point (other resolution)", "its resolution", "t_L", "t_R", "D_av"], rows)
    summ = ", ".join(f"{q} {100 * max(v):.3g} %" for q, v in rel.items() if v)
    out += ["", f"{GRID_NOTE}: {summ}."]
    return out


GRID_NOTE = "Largest coarse-grid error"
# the figures whose numbers a grid error bounds: drawn in their panels, stated in their lines
_GRID_FIGURES = ("fig2", "fig3", "fig4", "fig5", "fig6", "esi_tLcos", "esi_times")


def _add_grid_error(results: list[FigureResult], st: Study) -> None:
    """State the measured grid error per load type in the lines of each figure that shows
    fitted times or D_av."""
    text = grid_error_summary(st)
    for r in results:
        if not r.missing and r.name.startswith(_GRID_FIGURES):
            r.lines = [text, "", *r.lines]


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
    return ", ".join(f"{k} = {number(v)}" for k, v in st.resolution.items()) or "n/a"


def make_report(root: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Draw every figure the table allows, write results.md; returns the figure directory."""
    rootp = Path(root)
    figdir = Path(out) if out is not None else rootp / "report"
    figdir.mkdir(parents=True, exist_ok=True)
    st = Study.from_dir(rootp, figdir)
    fits = fig5_fits(st)
    results = [build() for build in _figure_builders(st, fits)]
    _add_grid_error(results, st)
    gif = shape_animation(st, figdir / "shape.gif")
    lines = _results_md(st, results, gif, fits)
    atomic_write_text(figdir / "results.md", "\n".join(lines) + "\n")
    return figdir


def _figure_builders(st: Study, fits: list[dict[str, Any]]) -> list[Callable[[], FigureResult]]:
    return [
        lambda: fig_deformation(st),
        lambda: times_grid(
            st, "fig2_times_vs_load", "Fig. 2: t_L, t_R, t_L/t_R vs load strength", "load"
        ),
        lambda: fig_times_sigma(st),
        lambda: fig_phi(st),
        lambda: fig_mu(st, fits),
        lambda: fig_ks(st),
        lambda: fig_tlcos(st),
        lambda: two_quantities(
            st,
            "esi_deltas_vs_load",
            "ESI: delta_L and delta_R vs load strength",
            (("delta_L", r"$\delta_L$"), ("delta_R", r"$\delta_R$")),
            "load",
        ),
        lambda: two_quantities(
            st,
            "esi_times_vs_Dav",
            "ESI: t_L and t_R vs D_av",
            (("t_L", r"$t_L$ [s]"), ("t_R", r"$t_R$ [s]")),
            "D_av",
        ),
        lambda: fig_loglin(st),
    ]


def _short_verdict(verdict: str) -> str:
    """ "not testable with this table: needs ..." reads "not testable" in the findings table (the
    detail says what is needed)."""
    return "not testable" if verdict.startswith("not testable") else verdict


def _findings(st: Study, fits: list[dict[str, Any]], results: list[FigureResult]) -> list[str]:
    """The opening: the claims' verdicts in one table, the headline figure, then each claim's
    detail as a numbered list."""
    claims = evaluate_claims(st, fits)
    lines = ["## Findings", ""]
    lines += md_table(
        ["#", "claim (MODEL.md section 9)", "verdict", "per load or reading"],
        [
            (
                c.number,
                _cell(c.claim),
                f"**{_short_verdict(c.verdict)}**",
                _cell("; ".join(f"{k}: {_short_verdict(v)}" for k, v in c.per_load.items())),
            )
            for c in claims
        ],
    )
    head = next((r for r in results if r.name == "fig3_times_vs_sigma" and not r.missing), None)
    if head is not None:
        lines += ["", f"![{head.title}]({head.name}.png)"]
    lines += ["", "How each verdict was reached:", ""]
    lines += [f"{c.number}. **{c.verdict}**: {c.claim} {c.detail}" for c in claims]
    return lines


def _cell(text: Any) -> str:
    """A table cell: no pipe or newline to break the row."""
    return str(text).replace("|", "/").replace("\n", " ")


def _point_lists(st: Study) -> list[str]:
    """The decisive points, per load, and the main points that decide nothing, with their quality
    and its reasons (rbcflow.driver.quality): the figures draw the latter hollow."""
    dec = st.decisive
    lines = ["## Decisive points", "", f"{len(dec)} of the {len(st.main)} main points are ok:", ""]
    for setup, g in dec.groupby("setup", sort=False):
        lines.append(f"- {LABEL.get(str(setup), setup)} ({len(g)} points):")
        lines += [f"    - `{p}`" for p in g["point"].astype(str)]
    nd = st.main[st.main["quality"] != "ok"]
    lines += ["", "## Points that decide nothing", ""]
    if not len(nd):
        return [*lines, "None: every main point is ok."]
    lines += [
        "Drawn hollow in the figures, left out of every fit and claim:",
        "",
        *md_table(
            ["point", "quality", "reason"],
            [
                (f"`{x['point']}`", x["quality"], _cell(x["quality_reason"]))
                for _, x in nd.iterrows()
            ],
        ),
    ]
    return lines


def _provenance(st: Study) -> list[str]:
    """Where the numbers come from, last: the table (by its directory's name, not the machine's
    path), the resolution, the sessions as a nested list, the wall time."""
    t = st.table
    counts = t["status"].value_counts().to_dict()
    done = t[t["status"] == "done"]
    hosts = ", ".join(sorted(set(done["host"].dropna().astype(str)))) or "n/a"
    status = ", ".join(f"{counts[s]} {s}" for s in STATUS_ORDER if s in counts)
    sessions = _sessions(st.root)
    lines = [
        "## Provenance",
        "",
        f"- Sweep table: `{st.root.name}/results.parquet` ({len(t)} points: {status}).",
        f"- Main resolution: {_resolution_text(st)} ({len(st.main)} done points, "
        f"{len(st.decisive)} of them ok).",
        f"- Wall time of the done runs: {number(done['wall_time_s'].sum() / 3600, 3)} h summed "
        f"over points, hosts {hosts}.",
    ]
    if sessions:
        lines += ["- Sessions:", *("    " + x for x in sessions)]
    return lines


def _results_md(
    st: Study,
    results: list[FigureResult],
    gif: tuple[str | None, str],
    fits: list[dict[str, Any]],
) -> list[str]:
    """results.md as a paper's results section: findings, figures, point lists, provenance."""
    lines = ["# Results", "", *_findings(st, fits, results), "", "## Figures", ""]
    for r in results:
        lines += [f"### {r.title}", ""]
        if r.missing:
            lines.append(f"Skipped: the table has no {r.missing}.")
        else:
            if r.files and r.files[0].endswith(".png"):
                lines += [f"![{r.title}]({r.files[0]})", ""]
            lines.append("Files: " + ", ".join(f"`{f}`" for f in r.files))
            lines += ["", *r.lines]
        lines.append("")
    gif_point, gif_text = gif
    lines += ["### Animation", ""]
    if gif_point:
        lines += ["![The shape animation](shape.gif)", "", f"`shape.gif`: {gif_point}, {gif_text}."]
    else:
        lines.append(f"Skipped: {gif_text}.")
    lines += ["", "## Grid error of the main resolution", "", *grid_error_lines(st), ""]
    lines += ["## Coarse-grid error", "", *resolution_error(st), ""]
    lines += ["## Grid convergence (observed order)", "", *convergence_section(st.table), ""]
    lines += [*_point_lists(st), ""]
    failed = st.table[st.table["status"] == "failed"]
    if len(failed):
        lines += ["## Failed points", ""]
        lines += [f"- {x['point']}: {x['error']}" for _, x in failed.iterrows()]
        lines.append("")
    return [*lines, *_provenance(st)]
