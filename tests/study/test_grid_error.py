"""The grid error each figure carries, per load type (rbcflow.study.grid_error), on a synthetic
table whose errors are known."""

from __future__ import annotations

from pathlib import Path

import pytest

from rbcflow.study.data import Study
from rbcflow.study.figures.times import times_grid
from rbcflow.study.grid_error import grid_error_lines, grid_errors, panel_note
from rbcflow.study.table import frame, write_frame

F0, C, P = 0.030, 0.06, 1.0  # shear's t_L = F0 + C / R^P: first order, extrapolates to F0


def _row(setup: str, load: float, mu: float, r: int, **kw) -> dict:
    name = f"{setup}-{load:g}-{mu:g}-R{r}"
    row = {
        "point": name, "status": "done", "quality": "ok", "quality_reason": "", "setup": setup,
        "load": load, "load_unit": "N" if setup == "stretch" else "1/s", "mu_m": mu,
        "sigma_Pa": 0.1, "kS": 5.3e-6, "D_av": 0.2, "t_L": 0.02, "t_R": 0.025, "t_ratio": 0.8,
        "t_L_err": 1e-4, "t_R_err": 1e-4, "t_ratio_err": 1e-3, "delta_L": 1.0, "delta_R": 1.0,
        "loading_model": "L1", "radius_lattice": float(r), "mesh_frequency": r,
        "path": f"points/{name}", "wall_time_s": 1.0,
    }  # fmt: skip
    row.update(kw)
    return row


def _study(tmp_path: Path) -> Study:
    rows = []
    # the main resolution R = 8 (most rows), a shear point also at R = 5 and 11 of known order
    for mu in (0.0, 1.59e-7, 3.18e-7):
        rows.append(_row("stretch", 35e-12, mu, 8))
        rows.append(_row("fourroll", 8.33, mu, 8))
    for r in (5, 8, 11):
        t_l = F0 + C / r**P
        rows.append(_row("shear", 41.67, 0.0, r, t_L=t_l, t_ratio=t_l / 0.025))
    # stretching: one other grid only, t_R 10 % above the main value there
    rows.append(_row("stretch", 35e-12, 0.0, 5, t_R=0.025 / 0.9))
    # a non-ok point at another grid decides nothing
    rows.append(_row("fourroll", 8.33, 0.0, 5, quality="limit", t_L=1.0))
    write_frame(frame(rows), tmp_path)
    figdir = tmp_path / "figs"
    figdir.mkdir()
    return Study.from_dir(tmp_path, figdir)


def test_grid_errors_per_load(tmp_path):
    st = _study(tmp_path)
    errors = grid_errors(st)
    shear = errors["shear"]["t_L"]
    exact = (C / 8**P) / F0  # |f(8) - f_0| / f_0
    print(f"shear t_L grid error at R = 8: {shear.value:.6f} (exact {exact:.6f}, {shear.how})")
    assert shear.how == "extrapolated" and shear.resolutions == (5.0, 8.0, 11.0)
    assert shear.value == pytest.approx(exact, rel=1e-8)
    # D_av equal at the three grids: converged to round-off, the spread (0) bounds it
    assert errors["shear"]["D_av"].value == 0.0 and errors["shear"]["D_av"].how == "spread"
    stretch = errors["stretch"]["t_R"]
    assert stretch.how == "difference" and stretch.value == pytest.approx(0.1, rel=1e-12)
    assert "fourroll" not in errors  # its only other grid point is not ok
    assert panel_note(errors, "t_R", ("stretch",)) == "grid error 10 %*"
    assert panel_note(errors, "t_L", ("stretch", "shear", "fourroll")) == (
        f"grid error STS 0 %*, SHS {100 * exact:.2g} %"
    )
    lines = "\n".join(grid_error_lines(st))
    assert "| SHS |" in lines and "extrapolated, R = 5, 8, 11" in lines
    assert "| FRMS |" not in lines


def test_times_figure_states_each_loads_grid_error(tmp_path):
    st = _study(tmp_path)
    r = times_grid(st, "fig2_times_vs_load", "Fig. 2", "load")
    assert r.files and (st.figdir / "fig2_times_vs_load.png").is_file()
    notes = r.data["grid_notes"]
    print(notes)
    assert (
        notes["shear/t_L"].startswith("grid error ") and notes["stretch/t_R"] == "grid error 10 %*"
    )
    assert notes["fourroll/t_L"] == ""  # nothing measured for it: nothing drawn
