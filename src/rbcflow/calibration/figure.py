"""The calibration's figure: the data with their error bars and the model at the estimate.

A stretching curve: the axial and transverse diameters against the force; dynamics: the
observable against time, loading and relaxation side by side; summary numbers: data against
model, each in its own panel. The model at the estimate is the surrogate's prediction there
(exact at the direct simulations, the last of which is next to the estimate); the design's runs
are drawn faintly behind. Written as PNG through rbcflow.io.atomic, with matplotlib's object API
on an Agg canvas: no pyplot, so a caller's backend and figures (a notebook's inline plots) are
left alone.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow.calibration.data import Dataset
from rbcflow.io.atomic import atomic_write_bytes

UNITS = {"axial_um": "um", "transverse_um": "um", "D": "", "t_L": "s", "t_R": "s", "D_av": ""}


def _errorbar(ax: Any, x: np.ndarray, y: np.ndarray, sd: np.ndarray, label: str) -> None:
    err = sd if np.all(np.isfinite(sd)) else None
    ax.errorbar(x, y, yerr=err, fmt="o", color="k", ms=4, capsize=3, label=label)


def _panels(data: Dataset) -> list[tuple[str, np.ndarray, str]]:
    """(title, mask of observations, x axis) per panel."""
    q = np.array([o.quantity for o in data.observations])
    ph = np.array([o.phase for o in data.observations])
    if data.kind == "static_stretch":
        return [(name, q == name, "force (pN)") for name in ("axial_um", "transverse_um")]
    if data.kind == "dynamics":
        return [
            (f"{qq} ({p})", (q == qq) & (ph == p), f"time from the {what} (s)")
            for qq in dict.fromkeys(q)
            for p, what in (("loading", "switch-on"), ("relaxation", "release"))
            if np.any((q == qq) & (ph == p))
        ]
    return [(name, q == name, "") for name in dict.fromkeys(q)]


def _x(data: Dataset, mask: np.ndarray) -> np.ndarray:
    obs = [o for o, m in zip(data.observations, mask, strict=True) if m]
    if data.kind == "static_stretch":
        return np.array([data.loads[o.run] * 1e12 for o in obs])
    if data.kind == "dynamics":
        return np.array([o.time_s for o in obs])
    return np.zeros(len(obs))


def draw(path: Path, data: Dataset, at_estimate: np.ndarray, design: np.ndarray, title: str):
    """The figure, one panel per observable (and phase)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = _panels(data)
    fig = Figure(figsize=(4.2 * len(panels), 3.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, (name, mask, xlabel) in zip(axes[0], panels, strict=True):
        x = _x(data, mask)
        order = np.argsort(x, kind="stable")
        for row in design:
            ax.plot(x[order], np.asarray(row)[mask][order], "-", color="0.8", lw=0.8, zorder=0)
        _errorbar(ax, x, data.values[mask], data.sd[mask], "data")
        ax.plot(
            x[order],
            at_estimate[mask][order],
            "s-" if len(x) > 1 else "s",
            color="C3",
            ms=4,
            label="model at the estimate",
        )
        unit = UNITS.get(name.split(" ")[0], "")
        ax.set_title(name)
        ax.set_xlabel(xlabel)
        change = "change of " if data.change and name.split(" ")[0].endswith("_um") else ""
        ax.set_ylabel(f"{change}{name.split(' ')[0]}" + (f" ({unit})" if unit else ""))
        if data.kind == "times":
            ax.set_xticks([])
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write_bytes(path, buf.getvalue())
