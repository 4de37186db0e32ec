"""Run configuration: one TOML file per run, validated before any work starts.

A physical value is either a bare number, read as SI, or a string with a unit that pint parses
("35 pN", "1.59e-7 N s/m", "28 um"). Every key has a dimension; the value is checked against it
and converted to an SI float. Every problem (unknown key, wrong type, wrong dimension, out of
range, malformed TOML) raises ``ConfigError`` naming the file, the key and the reason. The full
schema, with units, defaults and ranges, is documented in docs/configuration.md.

Typical use::

    cfg = load_config("examples/stretch.toml", ["cell.mu_m=1.59e-7 N s/m"])
    cfg.cell.mu_m           # 1.59e-07 (N s/m)
    cfg.to_dict()           # the resolved configuration, SI floats, written into every output
    RunConfig.from_dict(d)  # the same configuration again (resume)
"""

from __future__ import annotations

import difflib
import functools
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NoReturn

import pint

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from rbcflow.errors import ConfigError

SETUPS = ("stretch", "shear", "fourroll")

# Box sizes of MODEL.md section 7 (m).
DEFAULT_BOX: dict[str, tuple[float, float, float]] = {
    "stretch": (28e-6, 12e-6, 12e-6),
    "shear": (20e-6, 32e-6, 20e-6),
    "fourroll": (48e-6, 48e-6, 20e-6),
}

# Nodes beyond which a run cannot fit in memory anyway (two D3Q19 fp64 populations use 304 B/node).
MAX_LATTICE_NODES = 1_000_000_000


@functools.lru_cache(maxsize=1)
def unit_registry() -> pint.UnitRegistry:
    """Return the one pint registry rbcflow uses (two registries' quantities cannot mix)."""
    return pint.UnitRegistry()


# --------------------------------------------------------------------------------------------
# Schema


@dataclass(frozen=True)
class Key:
    """One configuration key: its kind, SI unit (for quantities), default and allowed range."""

    kind: str  # "quantity" | "int" | "choice" | "length3"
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
        "time_acceleration": _q("", 1.0, 1.0, 1000.0, doc="a: scale stiffness and load"),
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


def all_keys() -> list[str]:
    """Every valid dotted key name, for suggestions and documentation."""
    return list(TOP_KEYS) + [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]


# --------------------------------------------------------------------------------------------
# Result dataclasses (all SI floats)


@dataclass(frozen=True)
class FluidConfig:
    """The ``[fluid]`` section: ``mu_out`` (Pa s), ``viscosity_ratio`` (-), ``rho`` (kg/m^3)."""

    mu_out: float
    viscosity_ratio: float
    rho: float

    @property
    def mu_in(self) -> float:
        """Viscosity of the cytoplasm, mu_out * viscosity_ratio (Pa s)."""
        return self.mu_out * self.viscosity_ratio


@dataclass(frozen=True)
class CellConfig:
    """The ``[cell]`` section: rest shape (m), moduli kS, kalpha (N/m), kB (N m), mu_m (N s/m).

    ``kalpha`` is resolved (given, or ``kalpha_ratio`` x kS, 50 kS by default).
    """

    radius: float
    C0: float
    C1: float
    C2: float
    kS: float
    kalpha: float
    kB: float
    mu_m: float
    kprime_ratio: float
    skalak_form: str

    @property
    def kprime(self) -> float:
        """Spring constant k' of the standard-linear-solid Maxwell branch (N/m)."""
        return self.kprime_ratio * self.kS


@dataclass(frozen=True)
class LoadConfig:
    """The ``[load]`` section: ``strength`` in ``unit`` (N for stretch, 1/s for the flows)."""

    strength: float
    fraction: float
    unit: str  # SI unit of strength: "N" or "1/s"
    far_field: str = "instant"  # "instant" | "diffuse" (flows only)


@dataclass(frozen=True)
class BoxConfig:
    """The ``[box]`` section: ``size``, the box edge lengths (x, y, z) in m, shape (3,)."""

    size: tuple[float, float, float]


@dataclass(frozen=True)
class NumericsConfig:
    """The ``[numerics]`` section: lattice, mesh, collision, kernel and time acceleration."""

    radius_lattice: float
    tau: float
    mesh_frequency: int
    collision: str
    precision: str
    ibm_kernel: str
    classify_every: int
    time_acceleration: float


@dataclass(frozen=True)
class ProtocolConfig:
    """The ``[protocol]`` section: stop criteria (-) and time limits, sample interval (s)."""

    steady_tolerance: float
    oscillation_tolerance: float
    max_load_time: float
    max_relax_time: float
    relax_threshold: float
    sample_interval: float


@dataclass(frozen=True)
class OutputConfig:
    """The ``[output]`` section: snapshot interval (s), fluid fields, checkpoint interval (s)."""

    snapshot_interval: float
    fluid_output: str
    checkpoint_interval: float


@dataclass(frozen=True)
class RunConfig:
    """A validated run configuration: ``setup`` and one frozen dataclass per section, SI floats.

    Build it with `load_config` or `parse_config`, never by hand (they validate and resolve).

    Examples
    --------
    >>> cfg = load_config(None, ["numerics.radius_lattice=5"])
    >>> cfg.setup, cfg.cell.kS, cfg.box.size
    ('stretch', 5.3e-06, (2.8e-05, 1.2e-05, 1.2e-05))
    >>> cfg.box_nodes()
    (36, 15, 15)
    >>> RunConfig.from_dict(cfg.to_dict()) == cfg
    True
    """

    setup: str
    fluid: FluidConfig
    cell: CellConfig
    load: LoadConfig
    box: BoxConfig
    numerics: NumericsConfig
    protocol: ProtocolConfig
    output: OutputConfig
    source: str = field(default="<dict>", compare=False)

    @property
    def lattice_spacing(self) -> float:
        """Lattice spacing dx = r / R (m)."""
        return self.cell.radius / self.numerics.radius_lattice

    @property
    def elastic_time(self) -> float:
        """t_el = mu_out r / kS (s), the scale of the loading and relaxation times."""
        return self.fluid.mu_out * self.cell.radius / self.cell.kS

    @property
    def response_time(self) -> float:
        """The cell's viscoelastic response time t_cell = (mu_out r + mu_m) / G (s).

        G is the small-strain shear modulus of the chosen elastic law (kS; kS/3 for the paper's
        printed form).
        """
        from rbcflow.membrane import MembraneParams

        law = MembraneParams(
            kS=self.cell.kS, kalpha=self.cell.kalpha, skalak_form=self.cell.skalak_form
        )
        return (self.fluid.mu_out * self.cell.radius + self.cell.mu_m) / law.shear_modulus()

    def box_nodes(self) -> tuple[int, int, int]:
        """Lattice nodes along x, y, z (box length / dx, rounded)."""
        dx = self.lattice_spacing
        n = tuple(max(1, round(length / dx)) for length in self.box.size)
        return (n[0], n[1], n[2])

    def to_dict(self) -> dict[str, Any]:
        """Return the resolved configuration: TOML-shaped, every value an SI float, int or str."""
        out: dict[str, Any] = {"setup": self.setup}
        for section in SCHEMA:
            values = asdict(getattr(self, section))
            values.pop("unit", None)  # derived from setup
            if "size" in values:
                values["size"] = list(values["size"])
            out[section] = values
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> RunConfig:
        """Rebuild (and re-validate) a configuration from ``to_dict()`` output or raw TOML."""
        return parse_config(data, source)


# --------------------------------------------------------------------------------------------
# Reading, overrides, validation


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a TOML file; a missing/unreadable file or a syntax error is a ConfigError."""
    name = os.fspath(path)
    try:
        with open(name, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError("config", name, "file not found") from None
    except IsADirectoryError:
        raise ConfigError("config", name, "is a directory, not a TOML file") from None
    except OSError as exc:
        raise ConfigError("config", name, f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError("config", name, "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        # The message carries the parser's "(at line L, column C)".
        raise ConfigError("config", name, f"malformed TOML: {exc}") from None


def _parse_override_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()  # bare words and "35 pN" are strings


def apply_overrides(raw: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Return a copy of ``raw`` with each ``"key=value"`` override applied.

    The value is read as a TOML value (``8``, ``1.5e-7``, ``"x"``, ``[1, 2, 3]``); anything that
    is not valid TOML is taken as a string ("1.59e-7 N s/m", "shear"). Keys are dotted names
    (``cell.mu_m``); an unknown key is a ConfigError with source ``--set``.
    """
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in raw.items()}
    for item in overrides:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--set", item, "expected KEY=VALUE, e.g. cell.mu_m='1.59e-7 N s/m'")
        if key not in all_keys():
            raise ConfigError(key, text, _unknown_key_text(key), source="--set")
        set_dotted(out, key, _parse_override_value(text))
    return out


def set_dotted(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set ``raw["cell"]["mu_m"] = value`` for ``key = "cell.mu_m"`` (a top key: ``raw[key]``)."""
    if "." in key:
        section, name = key.split(".", 1)
        sub = raw.get(section)
        if not isinstance(sub, dict):
            sub = {}
            raw[section] = sub
        sub[name] = value
    else:
        raw[key] = value


def load_config(path: str | os.PathLike | None = None, overrides: Sequence[str] = ()) -> RunConfig:
    """Read, override and validate a run configuration (``path=None``: the embedded default)."""
    if path is None:
        raw: dict[str, Any] = tomllib.loads(DEFAULT_TOML)
        source = "<default config>"
    else:
        raw = read_toml(path)
        source = os.fspath(path)
    overridden = frozenset(o.partition("=")[0].strip() for o in overrides)
    return parse_config(apply_overrides(raw, overrides), source, overridden)


def _unknown_key_text(key: str) -> str:
    close = difflib.get_close_matches(key, all_keys(), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"unknown key{hint} (valid keys: see docs/configuration.md)"


class _Checker:
    """Validates values, naming the file (or --set) and the dotted key in every error."""

    def __init__(self, source: str, overridden: frozenset[str]):
        self.source = source
        self.overridden = overridden

    def fail(self, key: str, value: Any, reason: str) -> NoReturn:
        src = "--set" if key in self.overridden else self.source
        raise ConfigError(key, value, reason, source=src)

    def quantity(self, key: str, value: Any, unit: str, what: str = "") -> float:
        ureg = unit_registry()
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            self.fail(key, value, f"expected a number (SI, {unit or 'dimensionless'}) or a string")
        if isinstance(value, str):
            try:
                q = ureg.Quantity(value)
            except Exception:
                self.fail(key, value, "not a quantity with a unit pint understands")
            target = ureg.Quantity(1.0, unit or "dimensionless")
            if not isinstance(q, pint.Quantity):  # pint returns a plain number for "5"
                q = ureg.Quantity(float(q), "dimensionless")
            if q.dimensionality != target.dimensionality:
                want = unit or "dimensionless"
                self.fail(key, value, f"wrong dimension: expected {what or 'a value'} in {want}")
            # 15 significant digits drop the last-bit noise of unit factors ("20 us" would give
            # 1.9999999999999998e-05), so the resolved value reads as the user wrote it.
            number = float(f"{float(q.to(target.units).magnitude):.15g}")
        else:
            number = float(value)
        if not math.isfinite(number):
            self.fail(key, value, "must be finite")
        return number

    def bounds(self, key: str, number: float, spec: Key, shown: Any) -> None:
        lo_bad = spec.lo is not None and (number <= spec.lo if spec.lo_open else number < spec.lo)
        hi_bad = spec.hi is not None and (number >= spec.hi if spec.hi_open else number > spec.hi)
        if lo_bad or hi_bad:
            self.fail(key, shown, f"out of range: must be {spec.range_text()}")

    def value(self, key: str, raw: Any, spec: Key) -> Any:
        if spec.kind == "choice":
            if not isinstance(raw, str) or raw not in spec.choices:
                self.fail(key, raw, spec.range_text())
            return raw
        if spec.kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                self.fail(key, raw, f"expected an integer ({spec.range_text()})")
            self.bounds(key, float(raw), spec, raw)
            return int(raw)
        if spec.kind == "length3":
            if not isinstance(raw, list) or len(raw) != 3:
                self.fail(key, raw, 'expected three lengths, e.g. ["28 um", "12 um", "12 um"]')
            sizes = tuple(self.quantity(key, v, spec.unit) for v in raw)
            if any(s <= 0 for s in sizes):
                self.fail(key, raw, "every length must be > 0")
            return sizes
        number = self.quantity(key, raw, spec.unit)
        self.bounds(key, number, spec, raw)
        return number


def _section(raw: Mapping[str, Any], name: str, chk: _Checker) -> dict[str, Any]:
    sub = raw.get(name, {})
    if not isinstance(sub, Mapping):
        chk.fail(name, sub, "expected a table [" + name + "]")
    for key in sub:
        if key not in SCHEMA[name]:
            chk.fail(f"{name}.{key}", sub[key], _unknown_key_text(f"{name}.{key}"))
    return dict(sub)


def parse_config(
    raw: Mapping[str, Any], source: str = "<dict>", overridden: frozenset[str] = frozenset()
) -> RunConfig:
    """Validate a TOML-shaped mapping and resolve it into a frozen ``RunConfig`` of SI floats."""
    chk = _Checker(source, overridden)
    for key in raw:
        if key not in TOP_KEYS and key not in SCHEMA:
            chk.fail(key, raw[key], _unknown_key_text(key))
    if "setup" not in raw:
        chk.fail("setup", None, "required: one of " + ", ".join(SETUPS))
    setup = raw["setup"]
    if not isinstance(setup, str) or setup not in SETUPS:
        chk.fail("setup", setup, "one of " + ", ".join(SETUPS))

    sections = {name: _section(raw, name, chk) for name in SCHEMA}

    def resolve(name: str, skip: tuple[str, ...] = ()) -> dict[str, Any]:
        values: dict[str, Any] = {}
        for key, spec in SCHEMA[name].items():
            if key in skip:
                continue
            given = sections[name].get(key)
            if given is None:
                values[key] = spec.default
            else:
                values[key] = chk.value(f"{name}.{key}", given, spec)
        return values

    fluid = FluidConfig(**resolve("fluid"))

    cell_values = resolve("cell")
    ratio, kalpha = cell_values.pop("kalpha_ratio"), cell_values.pop("kalpha")
    if ratio is not None and kalpha is not None:
        chk.fail("cell.kalpha", sections["cell"]["kalpha"], "give kalpha or kalpha_ratio, not both")
    if kalpha is None:
        kalpha = (50.0 if ratio is None else ratio) * cell_values["kS"]
    cell = CellConfig(kalpha=kalpha, **cell_values)

    load_values = resolve("load", skip=("strength",))
    unit, lo, hi, what = LOAD_STRENGTH[setup]
    given = sections["load"].get("strength")
    if given is None:
        chk.fail("load.strength", None, f"required: {what} in {unit}")
    strength = chk.quantity("load.strength", given, unit, f"{what} (setup = {setup})")
    if not (lo < strength <= hi):
        chk.fail("load.strength", given, f"{what} must be > {lo:g} and <= {hi:g} {unit}")
    if setup != "stretch" and "fraction" in sections["load"]:
        default = SCHEMA["load"]["fraction"].default
        if load_values["fraction"] != default:
            chk.fail("load.fraction", sections["load"]["fraction"], "only used by setup = stretch")
    load = LoadConfig(
        strength=strength,
        fraction=load_values["fraction"],
        unit=unit,
        far_field=load_values["far_field"],
    )

    size = resolve("box")["size"] or DEFAULT_BOX[setup]
    box = BoxConfig(size=tuple(float(s) for s in size))  # type: ignore[arg-type]
    _check_cell_fits(setup, cell, box, sections["box"].get("size"), chk)

    numerics = NumericsConfig(**resolve("numerics"))
    protocol = ProtocolConfig(**resolve("protocol"))
    output = OutputConfig(**resolve("output"))
    cfg = RunConfig(setup, fluid, cell, load, box, numerics, protocol, output, source=source)

    nodes = cfg.box_nodes()
    total = nodes[0] * nodes[1] * nodes[2]
    if total > MAX_LATTICE_NODES:
        chk.fail(
            "numerics.radius_lattice",
            numerics.radius_lattice,
            f"gives {nodes[0]}x{nodes[1]}x{nodes[2]} = {total:.3g} lattice nodes "
            f"(at most {MAX_LATTICE_NODES:.0e})",
        )
    if protocol.sample_interval > min(protocol.max_load_time, protocol.max_relax_time) / 10:
        chk.fail(
            "protocol.sample_interval",
            protocol.sample_interval,
            "must be at most a tenth of max_load_time and max_relax_time (the fits need points)",
        )
    return cfg


def max_thickness(cell: CellConfig | Any) -> float:
    """Largest thickness 2 z(rho) of the Evans-Fung rest shape (MODEL.md section 2, with 1/2)."""
    best = 0.0
    for i in range(2001):
        s = i / 2000  # rho / r
        z = 0.5 * math.sqrt(max(0.0, 1 - s * s)) * (cell.C0 + cell.C1 * s**2 + cell.C2 * s**4)
        best = max(best, 2 * abs(z))
    return best


def _check_cell_fits(
    setup: str, cell: CellConfig, box: BoxConfig, given: Any, chk: _Checker
) -> None:
    # The disc lies in the x-y plane (stretch, fourroll) or in the x-z plane (shear); the solver
    # adds its own margin for the IBM kernel and the deformed shape, this only catches a box that
    # cannot hold the cell at rest.
    disc_axes = (0, 2) if setup == "shear" else (0, 1)
    thick_axis = 1 if setup == "shear" else 2
    diameter, thickness = 2 * cell.radius, max_thickness(cell)
    names = "xyz"
    for ax in disc_axes:
        if box.size[ax] <= diameter:
            chk.fail(
                "box.size",
                given if given is not None else list(box.size),
                f"{names[ax]} length {box.size[ax]:.3g} m must exceed the cell diameter "
                f"{diameter:.3g} m",
            )
    if box.size[thick_axis] <= thickness:
        chk.fail(
            "box.size",
            given if given is not None else list(box.size),
            f"{names[thick_axis]} length must exceed the cell thickness {thickness:.3g} m",
        )


# --------------------------------------------------------------------------------------------
# The embedded default: a coarse stretching run (rbcflow run without CONFIG).

DEFAULT_TOML = """\
# Embedded default of `rbcflow run`: optical-tweezers stretching of a coarse cell (R = 6,
# 720 triangles) with F = 35 pN and no membrane viscosity (mu_m = 0, the first of the paper's
# four values), accelerated 6 times, the most the particle-Reynolds bound allows for the
# cell's response time mu_out r / kS = 0.885 ms (docs/units.md). Without membrane viscosity
# the last few per cent of D decay on the slow time scale of the cell's thickness (bending,
# tens of ms; docs/validation.md), so this quick run counts the relaxation as done at 3 %
# of D_av instead of 1 %. About a minute on two cores.
setup = "stretch"

[cell]
mu_m = "0 N s/m"

[load]
strength = "35 pN"

[numerics]
radius_lattice = 6
mesh_frequency = 6
time_acceleration = 6

[protocol]
max_load_time = "40 ms"
max_relax_time = "60 ms"
relax_threshold = 0.03
sample_interval = "40 us"
"""


def default_config() -> RunConfig:
    """Return the configuration ``rbcflow run`` uses without a CONFIG file (`DEFAULT_TOML`)."""
    return load_config(None)


def describe_schema() -> list[tuple[str, str, str, str]]:
    """(key, unit, default, allowed) for every key, e.g. to print a reference table."""
    rows: list[tuple[str, str, str, str]] = [("setup", "", "(required)", ", ".join(SETUPS))]
    fmt: Callable[[Any], str] = lambda v: "(required)" if v is None else str(v)  # noqa: E731
    for section, keys in SCHEMA.items():
        for key, spec in keys.items():
            rows.append((f"{section}.{key}", spec.unit, fmt(spec.default), spec.range_text()))
    return rows
