"""A sweep: one base configuration and the points to run from it, resolved and validated.

A sweep file (TOML, docs/study.md) names a base configuration (``base = "stretch.toml"``,
relative to the sweep file, and/or the configuration's own tables inline) and its points: product
grids (``[grid]`` or ``[[grid]]``: dotted key -> list of values) and/or explicit points
(``[[points]]``: dotted key -> value), in the keys and unit strings of ``rbcflow run --set``. A
point may give ``sigma`` (the load's characteristic stress, Pa) instead of ``load.strength``; it is
converted per setup with the solver's own definition of sigma (MODEL.md section 7).

`load_sweep` resolves every point into a full run configuration and checks it with the same
checks `rbcflow run` makes before it creates its directory (the configuration schema, then the
derived settings: geometry, mesh, Mach number, inertia, stiffness), so that one
bad point refuses the whole sweep before anything runs (rbcflow.driver.preflight). Points whose
resolved configurations are equal (a sweep file may list one point under several figures) run
once, under the first name given; the others are its `aliases`. Execution is in
rbcflow.study.coordinator.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from rbcflow.config import (
    DEFAULT_TOML,
    LOAD_STRENGTH,
    SCHEMA,
    TOP_KEYS,
    QuantityError,
    RunConfig,
    parse_config,
    parse_quantity,
    read_toml,
    set_dotted,
    tomllib,
)
from rbcflow.driver.preflight import preflight, strength_for_sigma
from rbcflow.errors import ConfigError, RbcflowError
from rbcflow.study.cluster import check_cluster
from rbcflow.study.drafts import Draft, grid_drafts, merge, point_drafts
from rbcflow.study.naming import point_name

# Top-level keys of a sweep file besides the configuration's own tables.
SWEEP_KEYS = ("name", "description", "base", "grid", "points", "cluster")
# Keys a grid or a point may carry besides configuration keys.
POINT_META = ("name", "base", "sigma")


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
    est_steps: int  # lattice steps expected (rbcflow.driver.cost)
    max_steps: int  # lattice steps if both phases run to their max time
    est_core_s: float
    max_core_s: float
    # other names the sweep file gave this same resolved configuration (it runs once)
    aliases: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Point:
        fields = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        fields["aliases"] = tuple(fields.get("aliases", ()))
        return cls(**fields)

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

    def wall_hours(self, workers: int, threads: int = 1, expected: bool = True) -> float:
        """The estimated wall time of the sweep on ``workers`` runs at a time of ``threads``
        each: the points taken in their order by the first free worker, each lasting its
        core-seconds over its threads (ideal scaling: an estimate from below for threads > 1).
        The longest point bounds it however many workers there are."""
        free = [0.0] * max(1, workers)
        for p in self.points:
            i = min(range(len(free)), key=free.__getitem__)
            free[i] += (p.est_core_s if expected else p.max_core_s) / max(1, threads)
        return max(free) / 3600.0


# --------------------------------------------------------------------------------------------
# Reading


def _sigma_value(value: Any, setting: str, source: str) -> float:
    """A stress in Pa from a number (SI) or a unit string ("0.01 Pa")."""
    try:
        number = parse_quantity(value, "Pa", "a stress (e.g. '0.01 Pa')")
    except QuantityError as exc:
        raise ConfigError(setting, value, str(exc), source) from None
    if not number > 0:
        raise ConfigError(setting, value, "must be a finite stress > 0 Pa", source)
    return number


def load_base(name: str | None, root: Path, source: str, where: str) -> tuple[dict, str | None]:
    """The base run configuration a file names (a path relative to ``root``), read; where:
    the setting's prefix in an error."""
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
    draft: Draft,
    sweep_base: tuple[dict, str | None],
    inline: Mapping[str, Any],
    root: Path,
    source: str,
) -> tuple[str | None, RunConfig, dict[str, Any]]:
    """The point's RunConfig (strength converted from sigma if given) and its conversion."""
    if draft.base is not None:
        raw_base, base_path = load_base(draft.base, root, source, f"{draft.where}: ")
    else:
        raw_base, base_path = sweep_base
    raw = merge(raw_base, inline)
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
        probe = merge(raw, {"load": {"strength": 0.5 * hi}})
        strength, text = strength_for_sigma(parse_config(probe, source), sigma)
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
    spec: str | os.PathLike | Mapping[str, Any], root: str | os.PathLike | None = None
) -> Sweep:
    """Read a sweep file (or an already-parsed mapping), resolve and validate every point.

    ``root`` is the directory relative ``base`` paths are read from (default: the sweep file's
    directory, or the current directory for a mapping). Any bad point raises ConfigError naming
    the point and the reason; nothing is run or written."""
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
    cluster = check_cluster(data.get("cluster"), source)

    drafts: list[Draft] = []
    if "grid" in data:
        drafts += grid_drafts(data["grid"], source)
    if "points" in data:
        drafts += point_drafts(data["points"], source)
    if not drafts:
        raise ConfigError("grid", None, "a sweep needs a [grid] and/or [[points]]", source)

    sweep_base = load_base(data.get("base"), root_dir, source, "")
    points: list[Point] = []
    seen: dict[str, str] = {}
    by_config: dict[str, int] = {}  # resolved configuration -> its point's index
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
        key = json.dumps(cfg.to_dict(), sort_keys=True, default=str)
        if key in by_config:
            i = by_config[key]
            points[i] = replace(points[i], aliases=(*points[i].aliases, pname))
            continue
        by_config[key] = len(points)
        try:
            checked = preflight(cfg)
        except RbcflowError as exc:
            raise ConfigError(f"point {pname}", _describe(overrides), str(exc), source) from None
        est = checked.estimate
        points.append(
            Point(
                name=pname,
                overrides=overrides,
                config=cfg.to_dict(),
                base=base_path,
                sigma_Pa=checked.sigma_Pa,
                est_steps=est.steps_expected,
                max_steps=est.steps_max,
                est_core_s=est.core_s_expected,
                max_core_s=est.core_s_max,
                **info,
            )
        )
    return Sweep(name, source, tuple(points), cluster)


def _describe(overrides: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items()) or "(base)"
