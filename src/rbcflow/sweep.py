"""A sweep: one base configuration and the points to run from it, resolved and validated.

A sweep file (TOML, docs/study.md) names a base configuration (``base = "stretch.toml"``,
relative to the sweep file, and/or the configuration's own tables inline) and its points: product
grids (``[grid]`` or ``[[grid]]``: dotted key -> list of values) and/or explicit points
(``[[points]]``: dotted key -> value), in the keys and unit strings of ``rbcflow run --set``. A
point may give ``sigma`` (the load's characteristic stress, Pa) instead of ``load.strength``; it is
converted per setup with the solver's own definition of sigma (MODEL.md section 7).

`load_sweep` resolves every point into a full run configuration and checks it with the same
checks `rbcflow run` makes before it creates its directory (the configuration schema, then the
derived settings of `Simulation`: geometry, mesh, Mach number, inertia, stiffness), so that one
bad point refuses the whole sweep before anything runs. Execution is in rbcflow.sweep_exec.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from rbcflow.config import (
    DEFAULT_TOML,
    LOAD_STRENGTH,
    SCHEMA,
    TOP_KEYS,
    RunConfig,
    all_keys,
    parse_config,
    read_toml,
    set_dotted,
    tomllib,
    unit_registry,
)
from rbcflow.errors import ConfigError, RbcflowError

# Top-level keys of a sweep file besides the configuration's own tables.
SWEEP_KEYS = ("name", "description", "base", "grid", "points", "cluster")
# Keys a grid or a point may carry besides configuration keys.
POINT_META = ("name", "base", "sigma")
CLUSTER_KINDS = ("slurm", "pbs")
CLUSTER_KEYS = (
    "kind",
    "cores",
    "processes",
    "memory",
    "walltime",
    "queue",
    "account",
    "jobs",
    "job_extra_directives",
    "job_script_prologue",
    "local_directory",
    "interface",
)
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+=-]{0,150}$")
MAX_NAME = 120

# Cost model of one coupled step in core-seconds: lattice nodes and membrane vertices. Fitted to
# the three examples' runs (docs/performance.md: 0.75, 1.19 and 2.94 ms per step at 2 threads for
# 35.6k, 109k and 394k nodes with 642 vertices) and checked on a tiny run (8100 nodes, 252
# vertices: 0.52 ms per step at 1 thread predicted, 0.53 measured).
CORE_S_PER_NODE = 12.2e-9
CORE_S_PER_VERTEX = 1.65e-6
# Physical time of a whole run (loading + relaxation) in units of the cell's response time
# (mu_out r + mu_m) / G that the solver's inertia guard uses; the three examples took 11.3, 9.2
# and 7.4 of it. Each phase is still capped by its max time.
RUN_LENGTH_RESPONSE_TIMES = 12.0


@dataclass(frozen=True)
class Point:
    """One resolved point of a sweep: its own overrides and the full configuration they give."""

    name: str
    overrides: dict[str, Any]  # dotted key -> value as written in the sweep file
    config: dict[str, Any]  # RunConfig.to_dict(): SI floats, what the run is started with
    load_given: str  # "strength" or "sigma"
    sigma_given_Pa: float | None
    sigma_Pa: float  # the solver's sigma for the resolved load.strength
    conversion: str  # how load.strength was obtained
    base: str | None  # the base config file, if any
    est_steps: int  # lattice steps expected (see estimate_cost)
    max_steps: int  # lattice steps if both phases run to their max time
    est_core_s: float
    max_core_s: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Point:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})

    @property
    def setup(self) -> str:
        return str(self.config["setup"])


@dataclass(frozen=True)
class Sweep:
    name: str
    source: str
    points: tuple[Point, ...]
    cluster: dict[str, Any] | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "source": self.source,
            "cluster": self.cluster,
            "points": [p.to_dict() for p in self.points],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Sweep:
        return cls(
            str(d["name"]),
            str(d["source"]),
            tuple(Point.from_dict(p) for p in d["points"]),
            d.get("cluster"),
        )

    def identity(self) -> list[tuple[str, Any]]:
        """What makes two sweeps the same one (resume) rather than different ones."""
        return [(p.name, p.config) for p in self.points]

    def point(self, name: str) -> Point:
        for p in self.points:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def est_core_hours(self) -> float:
        return sum(p.est_core_s for p in self.points) / 3600.0

    @property
    def max_core_hours(self) -> float:
        return sum(p.max_core_s for p in self.points) / 3600.0


# --------------------------------------------------------------------------------------------
# Reading


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested TOML tables ({"cell": {"mu_m": x}}) to dotted keys ({"cell.mu_m": x}); quoted
    dotted keys ("cell.mu_m" = x) arrive already flat."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in base.items()}
    for k, v in top.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = dict(v) if isinstance(v, Mapping) else v
    return out


def _slug(value: Any) -> str:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float):
        text = f"{value:g}"
    elif isinstance(value, (list, tuple)):
        text = "x".join(_slug(v) for v in value)
    else:
        text = str(value)
    # "123 1/s" -> "123_1pers", "1.59e-7 N s/m" -> "1.59e-7Nsperm": unambiguous and short
    text = re.sub(r"(?<=\d)\s+(?=\d)", "_", text)
    text = re.sub(r"\s+", "", text).replace("/", "per").replace("^", "")
    return re.sub(r"[^A-Za-z0-9.+=_-]", "_", text)


def point_name(setup: str, overrides: Mapping[str, Any]) -> str:
    """A stable, filesystem-safe name from the setup and the point's own overrides.

    Each override is written ``key=value`` with the key's last part (``mu_m``), or its whole
    dotted name with "-" for "." where two overrides share a last part; the order is that of the
    sweep file's keys, so the name does not depend on the point's position in the sweep. Very
    long names are cut and end in a hash of the whole name."""
    short = [k.rsplit(".", 1)[-1] for k in overrides]
    parts = []
    for k, s in zip(overrides, short, strict=True):
        label = s if short.count(s) == 1 else k.replace(".", "-")
        parts.append(f"{label}={_slug(overrides[k])}")
    name = "__".join([setup, *parts])
    if len(name) > MAX_NAME:
        digest = hashlib.sha1(name.encode()).hexdigest()[:10]
        name = f"{name[: MAX_NAME - 11]}-{digest}"
    return name


@dataclass
class _Draft:
    overrides: dict[str, Any]
    base: str | None
    sigma: Any
    name: str | None
    where: str  # "grid 1, point 3" / "points[2]", for errors before the name is known


def _check_keys(table: Mapping[str, Any], where: str, source: str) -> dict[str, Any]:
    flat = _flatten({k: v for k, v in table.items() if k not in POINT_META})
    for key in flat:
        if key not in all_keys():
            raise ConfigError(f"{where}: {key}", flat[key], "unknown configuration key", source)
    return flat


def _grid_drafts(grid: Any, source: str) -> list[_Draft]:
    grids = [grid] if isinstance(grid, Mapping) else grid
    if not isinstance(grids, list) or not all(isinstance(g, Mapping) for g in grids):
        raise ConfigError("grid", grid, "expected a table [grid] or tables [[grid]]", source)
    drafts: list[_Draft] = []
    for gi, g in enumerate(grids, 1):
        where = f"grid {gi}" if len(grids) > 1 else "grid"
        axes = _check_keys(g, where, source)
        if "sigma" in g:
            axes["sigma"] = g["sigma"]
            if "load.strength" in axes:
                raise ConfigError(
                    f"{where}: sigma", g["sigma"], "give sigma or load.strength, not both", source
                )
        if not axes:
            raise ConfigError(where, dict(g), "a grid needs at least one key with values", source)
        for key, values in axes.items():
            if not isinstance(values, list) or not values:
                raise ConfigError(
                    f"{where}: {key}", values, "expected a non-empty list of values", source
                )
        base = g.get("base")
        if "name" in g:
            raise ConfigError(
                f"{where}: name",
                g["name"],
                "grid points are named from their values; give name only in [[points]]",
                source,
            )
        keys = list(axes)
        combos: list[dict[str, Any]] = [{}]
        for key in keys:
            combos = [{**c, key: v} for c in combos for v in axes[key]]
        for ci, combo in enumerate(combos, 1):
            sigma = combo.pop("sigma", None)
            drafts.append(_Draft(combo, base, sigma, None, f"{where}, point {ci}"))
    return drafts


def _point_drafts(points: Any, source: str) -> list[_Draft]:
    if not isinstance(points, list) or not all(isinstance(p, Mapping) for p in points):
        raise ConfigError("points", points, "expected tables [[points]]", source)
    drafts = []
    for i, p in enumerate(points, 1):
        where = f"points[{i}]"
        over = _check_keys(p, where, source)
        if "sigma" in p and "load.strength" in over:
            raise ConfigError(
                f"{where}: sigma", p["sigma"], "give sigma or load.strength, not both", source
            )
        name = p.get("name")
        if name is not None and (not isinstance(name, str) or not NAME_RE.match(name)):
            raise ConfigError(
                f"{where}: name",
                name,
                "must start with a letter or digit and use only letters, digits and . _ + = -",
                source,
            )
        drafts.append(_Draft(over, p.get("base"), p.get("sigma"), name, where))
    return drafts


def _sigma_value(value: Any, setting: str, source: str) -> float:
    """A stress in Pa from a number (SI) or a unit string ("0.01 Pa")."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ConfigError(setting, value, "expected a stress: a number (Pa) or '0.01 Pa'", source)
    if isinstance(value, str):
        ureg = unit_registry()
        try:
            q = ureg.Quantity(value)
            number = float(q.to("Pa").magnitude)
        except Exception:
            raise ConfigError(
                setting, value, "not a stress pint understands (e.g. '0.01 Pa')", source
            ) from None
    else:
        number = float(value)
    if not (math.isfinite(number) and number > 0):
        raise ConfigError(setting, value, "must be a finite stress > 0 Pa", source)
    return number


def sigma_per_strength(cfg: RunConfig) -> tuple[float, str]:
    """sigma (Pa) per unit load.strength (N or 1/s) of a configuration, and how it is defined.

    Uses the solver's own load and rest mesh (rbcflow.loads, rbcflow.mesh: what Simulation.sigma
    evaluates), so a converted point runs at exactly the requested sigma. Every load's sigma is
    linear in its strength (MODEL.md section 7)."""
    import numpy as np

    from rbcflow.loads import make_load
    from rbcflow.mesh import rbc_mesh

    cell, num = cfg.cell, cfg.numerics
    load = make_load(cfg.setup, 1.0, cfg.fluid.mu_out, cfg.load.fraction)
    if cfg.setup == "stretch":
        mesh = rbc_mesh(num.mesh_frequency, cell.radius, (cell.C0, cell.C1, cell.C2))
        x_rest = load.orient(np.asarray(mesh.points, dtype=np.float64))
        tri = np.ascontiguousarray(mesh.triangles, dtype=np.int32)
        area = load.end_area(x_rest, tri)  # type: ignore[attr-defined]
        return 1.0 / area, f"F = sigma * A, A = {area * 1e12:.4g} um^2 (forced end, rest shape)"
    per = load.sigma(np.zeros((1, 3)), np.zeros((0, 3), dtype=np.int32))
    mu = cfg.fluid.mu_out
    text = {
        "shear": f"gdot = sigma / (2 mu_out), mu_out = {mu:g} Pa s",
        "fourroll": f"gdot = sigma / mu_out, mu_out = {mu:g} Pa s",
    }[cfg.setup]
    return per, text


def estimate_cost(cfg: RunConfig, dt_s: float) -> tuple[int, int, float, float]:
    """(expected steps, max steps, expected core-seconds, max core-seconds) of one run.

    Expected: each phase lasts half of RUN_LENGTH_RESPONSE_TIMES response times, capped at its
    max time; a rough figure (factor ~2), for planning. Max: both phases reach their max time."""
    cell, fluid, num = cfg.cell, cfg.fluid, cfg.numerics
    g = cell.kS / (3.0 if cell.skalak_form == "paper" else 1.0)
    t_cell = (fluid.mu_out * cell.radius + cell.mu_m) / g
    half = 0.5 * RUN_LENGTH_RESPONSE_TIMES * t_cell
    pr = cfg.protocol
    t_est = min(half, pr.max_load_time) + min(half, pr.max_relax_time)
    t_max = pr.max_load_time + pr.max_relax_time
    nx, ny, nz = cfg.box_nodes()
    vertices = 10 * num.mesh_frequency**2 + 2
    per_step = CORE_S_PER_NODE * nx * ny * nz + CORE_S_PER_VERTEX * vertices
    est, mx = int(t_est / dt_s), int(t_max / dt_s)
    return est, mx, est * per_step, mx * per_step


def _load_base(name: str | None, root: Path, source: str, where: str) -> tuple[dict, str | None]:
    if name is None:
        return {}, None
    if not isinstance(name, str):
        raise ConfigError(f"{where}base", name, "expected a path to a TOML config", source)
    path = Path(name)
    if not path.is_absolute():
        path = root / path
    try:
        return read_toml(path), os.fspath(path)
    except ConfigError as exc:
        raise ConfigError(f"{where}base", name, f"{exc.allowed} ({path})", source) from None


def _resolve(
    draft: _Draft,
    sweep_base: tuple[dict, str | None],
    inline: Mapping[str, Any],
    root: Path,
    source: str,
) -> tuple[str | None, RunConfig, dict[str, Any]]:
    """The point's RunConfig (strength converted from sigma if given) and its conversion."""
    if draft.base is not None:
        raw_base, base_path = _load_base(draft.base, root, source, f"{draft.where}: ")
    else:
        raw_base, base_path = sweep_base
    raw = _merge(raw_base, inline)
    if not raw and base_path is None:
        raw = tomllib.loads(DEFAULT_TOML)
    for key, value in draft.overrides.items():
        set_dotted(raw, key, value)
    info: dict[str, Any] = {"load_given": "strength", "sigma_given_Pa": None, "conversion": ""}
    setup = raw.get("setup")
    if draft.sigma is not None:
        sigma = _sigma_value(draft.sigma, f"{draft.where}: sigma", source)
        if setup not in LOAD_STRENGTH:
            parse_config(raw, source)  # reports the missing or bad setup
        # A placeholder strength inside the allowed range lets the rest be validated first.
        unit, _, hi, _ = LOAD_STRENGTH[str(setup)]
        probe = _merge(raw, {"load": {"strength": 0.5 * hi}})
        per, text = sigma_per_strength(parse_config(probe, source))
        strength = float(f"{sigma / per:.15g}")
        set_dotted(raw, "load.strength", strength)
        info = {"load_given": "sigma", "sigma_given_Pa": sigma, "conversion": text}
        try:
            cfg = parse_config(raw, source)
        except ConfigError as exc:
            raise ConfigError(
                "sigma",
                draft.sigma,
                f"gives load.strength = {strength:.4g} {unit} ({text}): {exc.allowed}",
                source,
            ) from None
    else:
        cfg = parse_config(raw, source)
    return base_path, cfg, info


def load_sweep(
    spec: str | os.PathLike | Mapping[str, Any],
    root: str | os.PathLike | None = None,
    solver_checks: bool = True,
) -> Sweep:
    """Read a sweep file (or an already-parsed mapping), resolve and validate every point.

    ``root`` is the directory relative ``base`` paths are read from (default: the sweep file's
    directory, or the current directory for a mapping). Any bad point raises ConfigError naming
    the point and the reason; nothing is run or written. ``solver_checks=False`` skips the
    derived-setting checks of Simulation (the configuration schema is still checked; the cost
    estimate then takes dt from rbcflow.units): for quick looks at large sweeps only, since
    `rbcflow sweep` always makes them."""
    if isinstance(spec, Mapping):
        data: dict[str, Any] = dict(spec)
        source = "<sweep>"
        root_dir = Path(root) if root is not None else Path.cwd()
    else:
        data = read_toml(spec)
        source = os.fspath(spec)
        root_dir = Path(root) if root is not None else Path(spec).resolve().parent
    config_sections = set(TOP_KEYS) | set(SCHEMA)
    for key in data:
        if key not in SWEEP_KEYS and key not in config_sections:
            allowed = ", ".join([*SWEEP_KEYS, *sorted(config_sections)])
            raise ConfigError(key, data[key], f"unknown sweep key (allowed: {allowed})", source)
    inline = {k: v for k, v in data.items() if k in config_sections}
    name = data.get("name", Path(source).stem if source != "<sweep>" else "sweep")
    if not isinstance(name, str):
        raise ConfigError("name", name, "expected a string", source)
    cluster = _check_cluster(data.get("cluster"), source)

    drafts: list[_Draft] = []
    if "grid" in data:
        drafts += _grid_drafts(data["grid"], source)
    if "points" in data:
        drafts += _point_drafts(data["points"], source)
    if not drafts:
        raise ConfigError("grid", None, "a sweep needs a [grid] and/or [[points]]", source)

    sweep_base = _load_base(data.get("base"), root_dir, source, "")
    points: list[Point] = []
    seen: dict[str, str] = {}
    for d in drafts:
        try:
            base_path, cfg, info = _resolve(d, sweep_base, inline, root_dir, source)
        except ConfigError as exc:
            raise ConfigError(f"{d.where}: {exc.setting}", exc.value, exc.allowed, source) from None
        overrides = dict(d.overrides)
        if d.sigma is not None:
            overrides["sigma"] = d.sigma
        pname = d.name or point_name(cfg.setup, overrides)
        if pname in seen:
            raise ConfigError(
                f"{d.where}: name",
                pname,
                f"also the name of {seen[pname]}: two points would share one directory (give "
                "the points distinct values or a name)",
                source,
            )
        seen[pname] = d.where
        try:
            sim = _validate(cfg) if solver_checks else None
        except RbcflowError as exc:
            raise ConfigError(f"point {pname}", _describe(overrides), str(exc), source) from None
        if sim is not None:
            dt, sigma = sim.units.time_unit, float(sim.sigma())
        else:
            dt, sigma = _dt(cfg), cfg.load.strength * sigma_per_strength(cfg)[0]
        est, mx, est_s, max_s = estimate_cost(cfg, dt)
        points.append(
            Point(
                name=pname,
                overrides=overrides,
                config=cfg.to_dict(),
                base=base_path,
                sigma_Pa=sigma,
                est_steps=est,
                max_steps=mx,
                est_core_s=est_s,
                max_core_s=max_s,
                **info,
            )
        )
        del sim  # frees the lattice before the next point's
    return Sweep(name, source, tuple(points), cluster)


def _validate(cfg: RunConfig) -> Any:
    # The same derived-setting checks `rbcflow run` makes before it creates its directory
    # (geometry, mesh edges, Mach number, inertia, stiffness): about 0.1-0.2 s per point.
    from rbcflow.simulation import Simulation

    return Simulation(cfg)


def _dt(cfg: RunConfig) -> float:
    from rbcflow.units import LatticeUnits

    c, n, f = cfg.cell, cfg.numerics, cfg.fluid
    units = LatticeUnits.from_cell(
        c.radius, n.radius_lattice, f.mu_out, f.rho, n.tau, n.time_acceleration
    )
    return float(units.time_unit)


def _describe(overrides: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items()) or "(base)"


def _check_cluster(cluster: Any, source: str) -> dict[str, Any] | None:
    if cluster is None:
        return None
    if not isinstance(cluster, Mapping):
        raise ConfigError("cluster", cluster, "expected a table [cluster]", source)
    for key in cluster:
        if key not in CLUSTER_KEYS:
            raise ConfigError(
                f"cluster.{key}",
                cluster[key],
                f"unknown (allowed: {', '.join(CLUSTER_KEYS)})",
                source,
            )
    kind = cluster.get("kind")
    if kind not in CLUSTER_KINDS:
        raise ConfigError("cluster.kind", kind, f"one of {', '.join(CLUSTER_KINDS)}", source)
    for key in ("cores", "processes", "jobs"):
        v = cluster.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ConfigError(f"cluster.{key}", v, "must be an integer >= 1", source)
    if "cores" not in cluster or "memory" not in cluster:
        raise ConfigError(
            "cluster", dict(cluster), "needs cores and memory (dask-jobqueue)", source
        )
    return dict(cluster)


def format_points(sweep: Sweep, columns: Sequence[str] | None = None) -> list[str]:
    """One line per point for ``--dry-run``: name, load, sigma, conversion, cost."""
    lines = []
    for p in sweep.points:
        load = p.config["load"]["strength"]
        unit = LOAD_STRENGTH[p.setup][0]
        shown = f"{load * 1e12:.4g} pN" if unit == "N" else f"{load:.4g} 1/s"
        conv = f"  [{p.conversion}]" if p.conversion else ""
        lines.append(
            f"{p.name}: load {shown}, sigma {p.sigma_Pa:.4g} Pa, mu_m {p.config['cell']['mu_m']:g}"
            f" N s/m, ~{p.est_steps:,} steps (<= {p.max_steps:,}), "
            f"~{p.est_core_s / 3600:.3g} core-h{conv}"
        )
    return lines
