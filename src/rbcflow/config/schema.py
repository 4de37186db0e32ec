"""The configuration's schema: every key with its kind, SI unit, default, range and meaning.

Generated into the documentation (docs/reference/configuration.md, tools/docs_hooks.py), read by
the parser (rbcflow.config.parser) and by the sweep files' key checks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

SETUPS = ("stretch", "shear", "fourroll")

# Box sizes of MODEL.md section 7 (m).
DEFAULT_BOX: dict[str, tuple[float, float, float]] = {
    "stretch": (28e-6, 12e-6, 12e-6),
    "shear": (20e-6, 32e-6, 20e-6),
    "fourroll": (48e-6, 48e-6, 20e-6),
}

# Nodes beyond which a run cannot fit in memory anyway (two D3Q19 fp64 populations use 304 B/node).
MAX_LATTICE_NODES = 1_000_000_000


@dataclass(frozen=True)
class Key:
    """One configuration key: its kind, SI unit (for quantities), default and allowed range."""

    kind: str  # "quantity" | "int" | "choice" | "length3" | "acceleration"
    unit: str = ""  # SI unit string for quantities ("" = dimensionless)
    default: Any = None  # None = required (or resolved from other keys)
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    doc: str = ""

    def range_text(self) -> str:
        """Describe the allowed values, e.g. ``"> 0 N/m and <= 1 N/m"`` or ``"one of bgk, trt"``."""
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        parts = []
        unit = f" {self.unit}" if self.unit else ""
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}{unit}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}{unit}")
        return " and ".join(parts) if parts else "any value"


def _q(unit: str, default: Any, lo=None, hi=None, lo_open=False, hi_open=False, doc=""):
    return Key("quantity", unit, default, lo, hi, lo_open, hi_open, doc=doc)


SCHEMA: dict[str, dict[str, Key]] = {
    "fluid": {
        "mu_out": _q("Pa s", 1.2e-3, 0.0, 1.0, lo_open=True, doc="plasma viscosity"),
        "viscosity_ratio": _q("", 5.0, 0.0, 100.0, lo_open=True, doc="lambda = mu_in / mu_out"),
        "rho": _q("kg/m^3", 1000.0, 0.0, 1e5, lo_open=True, doc="density of both fluids"),
    },
    "cell": {
        "radius": _q("m", 3.91e-6, 0.5e-6, 50e-6, doc="large radius r of the rest shape"),
        "C0": _q("m", 0.81e-6, -50e-6, 50e-6, doc="Evans-Fung coefficient C0"),
        "C1": _q("m", 7.83e-6, -50e-6, 50e-6, doc="Evans-Fung coefficient C1"),
        "C2": _q("m", -4.39e-6, -50e-6, 50e-6, doc="Evans-Fung coefficient C2"),
        "kS": _q("N/m", 5.3e-6, 0.0, 1.0, lo_open=True, doc="elastic shear modulus"),
        "kalpha": _q("N/m", None, 0.0, 1e3, lo_open=True, doc="area dilation modulus"),
        "kalpha_ratio": _q("", None, 0.0, 1e4, lo_open=True, doc="kalpha / kS (default 50)"),
        "kB": _q("N m", 2e-19, 0.0, 1e-15, doc="bending modulus"),
        "mu_m": _q("N s/m", 0.0, 0.0, 1e-4, doc="membrane viscosity, mu_s = mu_d = mu_m"),
        "kprime_ratio": _q("", 300.0, 0.0, 1e6, lo_open=True, doc="c in k' = c kS (SLS spring)"),
        "skalak_form": Key(
            "choice",
            default="barthes-biesel",
            choices=("barthes-biesel", "paper", "neo-hookean"),
            doc="in-plane elastic energy (barthes-biesel: shear modulus kS; paper: kS/3)",
        ),
        "viscosity_frame": Key(
            "choice",
            default="current",
            choices=("current", "reference"),
            doc="frame of the SLS viscous law: current (Boussinesq-Scriven on the current "
            "surface's rate of deformation) or reference (on the Green-strain rate)",
        ),
    },
    "load": {
        # Unit and range depend on the setup, see LOAD_STRENGTH.
        "strength": Key("quantity", default=None, doc="force (stretch) or rate gdot (flows)"),
        "fraction": _q("", 0.05, 0.0, 0.5, True, True, doc="eps, forced vertex fraction per end"),
        "far_field": Key(
            "choice",
            default="instant",
            choices=("instant", "diffuse"),
            doc="flows: undisturbed flow set at switch-on and removed at release (Stokes limit), "
            "or built up by the walls / body force",
        ),
        "centring": Key(
            "choice",
            default="auto",
            choices=("auto", "on", "off"),
            doc="hold the cell at the load's reference point (the four-roll mill's stagnation "
            "point, a saddle); auto: on for fourroll only",
        ),
    },
    "box": {
        "size": Key("length3", "m", default=None, doc="box edge lengths (x, y, z)"),
    },
    "numerics": {
        "radius_lattice": _q("", 8.0, 4.0, 64.0, doc="R = r / dx"),
        "tau": _q("", 1.0, 0.5, 10.0, lo_open=True, doc="outside relaxation time (lattice)"),
        "mesh_frequency": Key("int", default=8, lo=2, hi=64, doc="icosphere frequency n"),
        "collision": Key(
            "choice",
            default="bgk",
            choices=("bgk", "trt"),
            doc="LBM collision: BGK (the paper's) or TRT with magic parameter 3/16",
        ),
        "precision": Key(
            "choice",
            default="fp32",
            choices=("fp64", "fp32"),
            doc=(
                "storage of the lattice populations (shifted by w_q) and force; the membrane, "
                "the IBM coupling and all observables are always fp64. fp32 is the default: "
                "on the three examples it changes D_av, t_L and t_R by at most 5.5e-5 relative "
                "(below their fit uncertainties) and saves 8-28 % of the wall time "
                "(docs/performance.md)"
            ),
        ),
        "ibm_kernel": Key(
            "choice",
            default="peskin4",
            choices=("peskin2", "peskin3", "peskin4"),
            doc="IBM kernel (docs/validation.md: volume conservation)",
        ),
        "classify_every": Key(
            "int",
            default=10,
            lo=1,
            hi=100000,
            doc="lattice steps between two inside/outside classifications of the nodes",
        ),
        "time_acceleration": Key(
            "acceleration",
            default=1.0,
            lo=1.0,
            hi=1000.0,
            doc=(
                'a: scale stiffness and load. A number (fixed), "auto" (adaptive: chosen and '
                "changed during each phase from the time scale on which the cell and the flow "
                "change, under the inertia, stiffness and Mach bounds; docs/units.md) or a "
                "range [lo, hi] (adaptive within it)"
            ),
        ),
    },
    "protocol": {
        "steady_tolerance": _q("", 1e-2, 0.0, 0.1, lo_open=True, doc="|dD/dt| t / D at steady"),
        "oscillation_tolerance": _q(
            "", 0.05, 0.0, 1.0, lo_open=True, doc="shear: (max - min)/(2 mean) of D at steady"
        ),
        "max_load_time": _q("s", 20e-3, 0.0, 10.0, lo_open=True, doc="loading time limit"),
        "max_relax_time": _q("s", 20e-3, 0.0, 10.0, lo_open=True, doc="relaxation time limit"),
        "relax_threshold": _q("", 0.01, 0.0, 0.5, True, True, doc="D/D_av counted as decayed"),
        "sample_interval": _q("s", 10e-6, 0.0, 1.0, lo_open=True, doc="time-series sampling"),
    },
    "output": {
        "snapshot_interval": _q("s", 0.0, 0.0, 10.0, doc="0 = only at the phase ends"),
        "fluid_output": Key(
            "choice",
            default="none",
            choices=("none", "slices", "volume"),
            doc="fluid fields with each snapshot: none, a slice through the cell, or the box",
        ),
        "checkpoint_interval": _q("s", 300.0, 0.0, 1e6, doc="wall-clock s; 0 = signals only"),
    },
}

# load.strength: (SI unit, lower bound (open), upper bound, what it is) per setup. The bounds are
# plausibility limits around the paper's ranges (F 5-90 pN, gdot 1-123 1/s); the solver applies
# its own Mach/Reynolds guard once the lattice is known.
LOAD_STRENGTH: dict[str, tuple[str, float, float, str]] = {
    "stretch": ("N", 0.0, 200e-12, "the stretching force F"),
    "shear": ("1/s", 0.0, 200.0, "the shear rate gdot"),
    "fourroll": ("1/s", 0.0, 200.0, "the four-roll-mill rate gdot"),
}

TOP_KEYS = ("setup",)


def load_unit(setup: str) -> str:
    """The SI unit of ``load.strength`` for a setup: "N" (stretch) or "1/s" (the flows)."""
    return LOAD_STRENGTH[setup][0]


def all_keys() -> list[str]:
    """Every valid dotted key name, for suggestions and documentation."""
    return list(TOP_KEYS) + [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]


def describe_schema() -> list[tuple[str, str, str, str]]:
    """(key, unit, default, allowed) for every key, e.g. to print a reference table."""
    rows: list[tuple[str, str, str, str]] = [("setup", "", "(required)", ", ".join(SETUPS))]
    fmt: Callable[[Any], str] = lambda v: "(required)" if v is None else str(v)  # noqa: E731
    for section, keys in SCHEMA.items():
        for key, spec in keys.items():
            rows.append((f"{section}.{key}", spec.unit, fmt(spec.default), spec.range_text()))
    return rows
