"""The experiment file of ``rbcflow calibrate``: the load, the data, what to estimate, how.

A TOML file (docs/calibration.md)::

    name = "healthy-cell"
    base = "../stretch.toml"          # a run configuration, relative to this file
    [set]                             # run-configuration overrides, as rbcflow run --set
    "numerics.radius_lattice" = 5
    [data]
    kind = "static_stretch"           # static_stretch | dynamics | times
    file = "curve.csv"                # relative to this file
    sd = "0.5 um"                     # when the CSV has no sd columns
    [estimate]
    "cell.kS" = ["2e-6 N/m", "2e-5 N/m"]
    [fixed]
    "cell.mu_m" = "0 N s/m"
    [method]
    levels = 3

Everything is checked when the file is read, before anything runs: the run configuration the
data's runs start from (with the estimated parameters at their start values and the first
load) is parsed and validated as ``rbcflow run`` would. A problem raises ConfigError naming the
file, the setting, the value and what is allowed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rbcflow.calibration.data import KINDS, Dataset, dynamics, static_stretch, times
from rbcflow.calibration.parameters import ESTIMABLE, Parameter, Space, check_parameter
from rbcflow.calibration.rest import REST_KEYS, Rest
from rbcflow.config import (
    LOAD_STRENGTH,
    QuantityError,
    RunConfig,
    all_keys,
    parse_config,
    parse_quantity,
    read_toml,
    set_dotted,
)
from rbcflow.errors import ConfigError
from rbcflow.study.spec import load_base

TOP_KEYS = ("name", "description", "base", "set", "data", "estimate", "fixed", "method")
DATA_KEYS = ("kind", "file", "sd", "load", "values", "diameters", *REST_KEYS)


@dataclass(frozen=True)
class Method:
    """How the estimate is made (``[method]``; defaults in the field values)."""

    levels: int = 3  # grid points per parameter of the design (corners and centre at 3)
    max_points: int = 25  # above this many grid points, a Sobol design of this size instead
    max_iterations: int = 6  # direct simulations at the optimum, at most
    bootstrap: int = 0  # resamples of the data's rows for a second interval (0: none)
    seed: int = 0  # the design's and the bootstrap's random numbers
    check_weakest: bool = True  # one direct simulation along the least constrained direction
    grid_check: int = 0  # the estimate repeated at radius_lattice = mesh_frequency = this (0: no)

    @classmethod
    def from_table(cls, table: Any, source: str) -> Method:
        if table is None:
            return cls()
        if not isinstance(table, Mapping):
            raise ConfigError("method", table, "expected a table [method]", source)
        lows = {"levels": 2, "max_points": 2, "max_iterations": 1, "bootstrap": 0, "seed": 0}
        lows["grid_check"] = 0
        values: dict[str, Any] = {}
        for key, value in table.items():
            if key == "check_weakest":
                if not isinstance(value, bool):
                    raise ConfigError(f"method.{key}", value, "true or false", source)
                values[key] = value
                continue
            if key not in lows:
                raise ConfigError(
                    f"method.{key}",
                    value,
                    f"unknown (allowed: {', '.join(lows)}, check_weakest)",
                    source,
                )
            if isinstance(value, bool) or not isinstance(value, int) or value < lows[key]:
                raise ConfigError(
                    f"method.{key}", value, f"must be an integer >= {lows[key]}", source
                )
            values[key] = value
        return cls(**values)


@dataclass(frozen=True)
class Experiment:
    """A resolved experiment file: the runs' configuration, the data, the parameter space."""

    name: str
    source: str
    root: Path  # the experiment file's directory
    base: str | None  # the base run configuration's path
    config: dict[str, Any]  # the raw run configuration (base + [set] + [fixed]), TOML-shaped
    setup: str
    data: Dataset
    space: Space
    fixed: dict[str, Any]
    method: Method
    resolved: dict[str, Any] = field(default_factory=dict)  # RunConfig.to_dict() at the start

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "source": self.source,
            "base": self.base,
            "setup": self.setup,
            "config": self.config,
            "fixed": self.fixed,
            "estimate": [p.to_dict() for p in self.space.params],
            "method": vars(self.method),
            "data": self.data.to_dict(),
            "resolved_config": self.resolved,
        }


def _table(data: Mapping[str, Any], key: str, source: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ConfigError(key, value, f"expected a table [{key}]", source)
    return _flat(value)


def _flat(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, Mapping) and f"{prefix}{k}" not in ESTIMABLE:
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _load(data: Mapping[str, Any], raw: Mapping[str, Any], setup: str, source: str) -> float:
    """``[data] load`` (or the configuration's load.strength), in the setup's unit."""
    unit, lo, hi, what = LOAD_STRENGTH[setup]
    value = data.get("load", raw.get("load", {}).get("strength"))
    setting = "data.load" if "load" in data else "load.strength"
    if value is None:
        raise ConfigError(
            "data.load", None, f"required: {what} of the measurement ({unit})", source
        )
    try:
        load = parse_quantity(value, unit, f"{what} ({'a force' if unit == 'N' else 'a rate'})")
    except QuantityError as exc:
        raise ConfigError(setting, value, f"{exc} for setup {setup!r}", source) from None
    if not lo < load <= hi:
        raise ConfigError(setting, value, f"{what} must be in ({lo:g}, {hi:g}] {unit}", source)
    return load


def read_data(table: Any, raw: Mapping[str, Any], setup: str, root: Path, source: str) -> Dataset:
    """The ``[data]`` table: its kind, file or values, checked against the setup."""
    if not isinstance(table, Mapping):
        raise ConfigError("data", table, "expected a table [data] with kind and file", source)
    for key in table:
        if key not in DATA_KEYS:
            raise ConfigError(
                f"data.{key}", table[key], f"unknown (allowed: {', '.join(DATA_KEYS)})", source
            )
    kind = table.get("kind")
    if kind not in KINDS:
        raise ConfigError("data.kind", kind, f"one of {', '.join(KINDS)}", source)
    if kind == "static_stretch" and setup != "stretch":
        raise ConfigError(
            "data.kind",
            kind,
            f"force data need setup = 'stretch' (the configuration's setup is {setup!r}, a flow)",
            source,
        )
    rest = Rest.from_table(table, kind, source)
    if kind == "times":
        return times(table.get("values"), _load(table, raw, setup, source), source)
    name = table.get("file")
    if not isinstance(name, str):
        raise ConfigError("data.file", name, "required: the path of the CSV", source)
    path = Path(name) if Path(name).is_absolute() else root / name
    if not path.is_file():
        raise ConfigError("data.file", name, f"no such file ({path})", source)
    if kind == "static_stretch":
        if "load" in table:
            raise ConfigError(
                "data.load",
                table["load"],
                "a stretching curve gives its forces in the CSV's force_pN column",
                source,
            )
        return static_stretch(path, table.get("sd"), source, rest)
    load = _load(table, raw, setup, source)
    return dynamics(path, load, table.get("sd"), setup == "stretch", source, rest)


def _check_keys(table: Mapping[str, Any], where: str, source: str) -> None:
    for key, value in table.items():
        if key not in all_keys():
            raise ConfigError(f"{where}.{key}", value, "unknown configuration key", source)


def start_config(exp_raw: dict, space: Space, load: float, source: str) -> RunConfig:
    """The run configuration at the parameters' start values and ``load``: validated."""
    raw = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in exp_raw.items()}
    for p in space.params:
        set_dotted(raw, p.key, p.start)
    set_dotted(raw, "load.strength", load)
    return parse_config(raw, source)


def load_experiment(path: str | os.PathLike) -> Experiment:
    """Read and check an experiment file; ConfigError on the first problem."""
    source = os.fspath(path)
    data = read_toml(path)
    root = Path(path).resolve().parent
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(key, data[key], f"unknown (allowed: {', '.join(TOP_KEYS)})", source)
    raw, base = load_base(data.get("base"), root, source, "")
    overrides, fixed = _table(data, "set", source), _table(data, "fixed", source)
    _check_keys(overrides, "set", source)
    _check_keys(fixed, "fixed", source)
    for key, value in {**overrides, **fixed}.items():
        set_dotted(raw, key, value)
    setup = raw.get("setup")
    if setup not in LOAD_STRENGTH:
        parse_config(raw, source)  # names the missing or unknown setup
    setup = str(setup)
    estimate = _table(data, "estimate", source)
    if not estimate:
        raise ConfigError(
            "estimate",
            None,
            f"name at least one parameter with bounds ({', '.join(ESTIMABLE)})",
            source,
        )
    first = parse_config(
        {**raw, "load": {**raw.get("load", {}), "strength": _any_load(setup)}}, source
    )  # the base's values of the estimated keys
    params: list[Parameter] = []
    for key, spec in estimate.items():
        if key in fixed:
            raise ConfigError(
                f"estimate.{key}", spec, "also held in [fixed]: estimate it or hold it", source
            )
        base_value = getattr(first.cell, key.split(".", 1)[1]) if key in ESTIMABLE else None
        params.append(check_parameter(key, spec, base_value, source))
    space = Space(tuple(params))
    dataset = read_data(data.get("data"), raw, setup, root, source)
    method = Method.from_table(data.get("method"), source)
    _check_count(dataset, space, source)
    cfg = start_config(raw, space, dataset.loads[0], source)
    if method.grid_check:
        _check_grid(raw, space, dataset.loads[0], method.grid_check, cfg, source)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ConfigError("name", name, "expected a string", source)
    return Experiment(
        name, source, root, base, raw, setup, dataset, space, fixed, method, cfg.to_dict()
    )


def grid_config(config: dict[str, Any], n: int) -> dict[str, Any]:
    """The run configuration (TOML-shaped) with radius_lattice = mesh_frequency = n."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in config.items()}
    out["numerics"] = {**out.get("numerics", {}), "radius_lattice": n, "mesh_frequency": n}
    return out


def _check_grid(raw: dict, space: Space, load: float, n: int, cfg: RunConfig, source: str) -> None:
    """``[method] grid_check``: a second resolution the runs accept, not the first one."""
    if n == cfg.numerics.radius_lattice and n == cfg.numerics.mesh_frequency:
        raise ConfigError(
            "method.grid_check", n, "is the runs' own resolution: name a second one", source
        )
    try:
        start_config(grid_config(raw, n), space, load, source)
    except ConfigError as exc:
        raise ConfigError(
            "method.grid_check",
            n,
            f"the runs at R = n = {n} are refused ({exc.setting} = {exc.value}: {exc.allowed})",
            source,
        ) from None


def _any_load(setup: str) -> float:
    return 0.5 * LOAD_STRENGTH[setup][2]


def _check_count(dataset: Dataset, space: Space, source: str) -> None:
    n, p = len(dataset.observations), space.dim
    if n < p or (not dataset.sd_given and n <= p):
        need = "more values than parameters" if not dataset.sd_given else "as many as"
        raise ConfigError(
            "data",
            f"{n} value(s)",
            f"{p} parameter(s) need {need} "
            "(without the data's sd its scatter is estimated from the residuals)",
            source,
        )
    if any(math.isnan(s) for s in dataset.sd) and not all(math.isnan(s) for s in dataset.sd):
        raise ConfigError(
            "data.sd",
            None,
            "some values have an sd and some not: give every "
            "value one (a column, or [data] sd) or none",
            source,
        )
