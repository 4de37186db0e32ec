"""The resolved run configuration: `RunConfig`, and `parse_config`, which builds it.

`parse_config` validates a TOML-shaped mapping against the schema (rbcflow.config.schema) and
resolves what depends on other keys (kalpha from kalpha_ratio, the load's unit and range from the
setup, the default box); it refuses a box that cannot hold the cell at rest and a lattice too
large for any machine. The solver adds the checks that need the lattice (rbcflow.solver.checks).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from rbcflow.config.checker import Checker, unknown_key_text
from rbcflow.config.schema import (
    DEFAULT_BOX,
    LOAD_STRENGTH,
    MAX_LATTICE_NODES,
    SCHEMA,
    SETUPS,
    TOP_KEYS,
)
from rbcflow.config.sections import (
    BoxConfig,
    CellConfig,
    FluidConfig,
    LoadConfig,
    NumericsConfig,
    OutputConfig,
    ProtocolConfig,
)


@dataclass(frozen=True)
class RunConfig:
    """A validated run configuration: ``setup`` and one frozen dataclass per section, SI floats.

    Build it with `load_config` or `parse_config`, never by hand (they validate and resolve).

    Examples
    --------
    >>> from rbcflow.config import load_config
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
            for key in ("size", "time_acceleration"):  # TOML has arrays, not tuples
                if isinstance(values.get(key), tuple):
                    values[key] = list(values[key])
            out[section] = values
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> RunConfig:
        """Rebuild (and re-validate) a configuration from ``to_dict()`` output or raw TOML."""
        return parse_config(data, source)


def _section(raw: Mapping[str, Any], name: str, chk: Checker) -> dict[str, Any]:
    sub = raw.get(name, {})
    if not isinstance(sub, Mapping):
        chk.fail(name, sub, "expected a table [" + name + "]")
    for key in sub:
        if key not in SCHEMA[name]:
            chk.fail(f"{name}.{key}", sub[key], unknown_key_text(f"{name}.{key}"))
    return dict(sub)


def parse_config(
    raw: Mapping[str, Any], source: str = "<dict>", overridden: frozenset[str] = frozenset()
) -> RunConfig:
    """Validate a TOML-shaped mapping and resolve it into a frozen ``RunConfig`` of SI floats."""
    chk = Checker(source, overridden)
    for key in raw:
        if key not in TOP_KEYS and key not in SCHEMA:
            chk.fail(key, raw[key], unknown_key_text(key))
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
        centring=load_values["centring"],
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
    setup: str, cell: CellConfig, box: BoxConfig, given: Any, chk: Checker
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
