"""The grid error of the study's main resolution, per load type: what its figures carry.

For each load type (setup) and quantity (t_L, t_R, D_av, t~) the largest relative error of a
main-resolution value that the table lets one measure:

- from a point run at three resolutions or more, the main one among them
  (rbcflow.study.convergence): |f_main - f_0| / |f_0| against the Richardson-extrapolated f_0,
  or, where the sequence has no observed order, the spread of its three finest values;
- otherwise from a point run at the main and one other resolution: |f_main - f_other| / f_other,
  the change to the other grid (not an error bound: the finer of two grids is not converged).

Only decisive rows (quality "ok") at R = n count, as for the observed orders. The figures state
it in a corner of each panel of their load type; results.md says how each was obtained.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rbcflow.study.convergence import QUANTITIES, grid_convergence
from rbcflow.study.data import LABEL, Study, close_to, same_point

QUANTITY_LABEL = {"t_L": "t_L", "t_R": "t_R", "D_av": "D_av", "t_ratio": "t~"}


@dataclass(frozen=True)
class GridError:
    """The grid error of one quantity of one load type at the main resolution."""

    value: float  # relative
    how: str  # "extrapolated", "spread" or "difference"
    resolutions: tuple[float, ...]  # the R it was measured from


def _main_r(st: Study) -> float | None:
    r = st.resolution.get("radius_lattice")
    return float(r) if r is not None else None


def _from_orders(st: Study, main_r: float) -> dict[str, dict[str, GridError]]:
    out: dict[str, dict[str, GridError]] = {}
    for keys, res in grid_convergence(st.table):
        for q, c in res.items():
            if main_r not in c.resolutions:
                continue
            f = c.values[c.resolutions.index(main_r)]
            if c.extrapolated is not None and c.extrapolated != 0.0:
                err = GridError(abs(f - c.extrapolated) / abs(c.extrapolated), "extrapolated",
                                c.resolutions)  # fmt: skip
            else:
                err = GridError(c.grid_error, "spread", c.resolutions)
            _keep_largest(out, str(keys["setup"]), q, err)
    return out


def _from_pairs(st: Study, main_r: float, have: dict[str, dict[str, GridError]]) -> None:
    t = st.table
    other = t[(t["status"] == "done") & (t["quality"] == "ok")]
    other = other[~close_to(other["radius_lattice"], main_r, 1e-9)]
    main = st.decisive
    from_orders = {(s, q) for s, qs in have.items() for q in qs}
    for _, o in other.iterrows():
        s = str(o["setup"])
        m = same_point(main, o)
        if not len(m):
            continue
        for q in QUANTITIES:
            if (s, q) in from_orders:
                continue  # measured from three resolutions: that one stands
            f, g = float(m.iloc[0][q]), float(o[q])
            if math.isfinite(f) and math.isfinite(g) and g != 0.0:
                err = GridError(abs(f - g) / abs(g), "difference", (float(o["radius_lattice"]),))
                _keep_largest(have, s, q, err)


def _keep_largest(out: dict[str, dict[str, GridError]], s: str, q: str, err: GridError) -> None:
    cur = out.setdefault(s, {}).get(q)
    if cur is None or err.value > cur.value:
        out[s][q] = err


def grid_errors(st: Study) -> dict[str, dict[str, GridError]]:
    """{setup: {quantity: GridError}} for the load types whose error the table measures;
    computed once per Study (every figure panel and results.md read it)."""
    if "grid_errors" not in st.derived:
        main_r = _main_r(st)
        out: dict[str, dict[str, GridError]] = {}
        if main_r is not None:
            out = _from_orders(st, main_r)
            _from_pairs(st, main_r, out)
        st.derived["grid_errors"] = out
    return st.derived["grid_errors"]


def panel_note(errors: dict[str, dict[str, GridError]], q: str, setups: tuple[str, ...]) -> str:
    """The text a panel of quantity q carries: its load types' grid errors."""
    parts = []
    for s in setups:
        e = errors.get(s, {}).get(q)
        if e is not None:
            prefix = f"{LABEL[s]} " if len(setups) > 1 else ""
            parts.append(f"{prefix}{100 * e.value:.2g} %{'*' if e.how == 'difference' else ''}")
    if not parts:
        return ""
    return "grid error " + ", ".join(parts)


def draw_note(ax: object, text: str) -> str:
    """Write a panel's grid error in its lower right corner; returns the text."""
    if text:
        ax.text(0.98, 0.02, text, transform=ax.transAxes, ha="right", va="bottom",  # type: ignore[attr-defined]
                fontsize=6, color="0.3")  # fmt: skip
    return text


def grid_error_summary(st: Study) -> str:
    """One sentence for a figure's lines: the grid error per load type and quantity."""
    errors = grid_errors(st)
    if not errors:
        return "No grid error is measured (no point at a second resolution)."
    parts = []
    for s in LABEL:
        if s in errors:
            qs = ", ".join(
                f"{QUANTITY_LABEL[q]} {100 * e.value:.2g} %{'*' if e.how == 'difference' else ''}"
                for q, e in errors[s].items()
            )
            parts.append(f"{LABEL[s]}: {qs}")
    return (
        "Grid error of the main resolution per load type, written in each panel's corner "
        '(section "Grid error of the main resolution"; * a difference to one other grid, not '
        "an extrapolation; the error bars are the fit standard errors only): "
        + "; ".join(parts)
        + "."
    )


def grid_error_lines(st: Study) -> list[str]:
    """results.md's statement of the grid errors the figures carry, per load type."""
    errors = grid_errors(st)
    res = ", ".join(f"{k} = {v:g}" for k, v in st.resolution.items())
    if not errors:
        return [f"No grid error is measured for the main resolution ({res})."]
    lines = [
        f"Grid error of the main resolution ({res}), per load type, as each figure's panels "
        "carry it (extrapolated: against the Richardson-extrapolated value of a point run at "
        "three resolutions; spread: the three values' spread where they show no order; "
        "difference, marked * on the figures: the change to the one other resolution run):",
        "",
        "| load | " + " | ".join(QUANTITY_LABEL[q] for q in QUANTITIES) + " |",
        "|---|" + "---|" * len(QUANTITIES),
    ]
    for s in LABEL:
        if s not in errors:
            continue
        cells = []
        for q in QUANTITIES:
            e = errors[s].get(q)
            if e is None:
                cells.append("n/a")
                continue
            rs = ", ".join(f"{r:g}" for r in e.resolutions)
            where = "to R" if e.how == "difference" else "R"
            cells.append(f"{100 * e.value:.2g} % ({e.how}, {where} = {rs})")
        lines.append(f"| {LABEL[s]} | " + " | ".join(cells) + " |")
    return lines
