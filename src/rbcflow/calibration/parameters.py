"""The parameters a calibration estimates: their keys, units, bounds and the log-space cube.

A calibration estimates a few membrane constants of the run configuration (`ESTIMABLE`), each
between bounds given with a unit (as a run configuration writes them: "2e-6 N/m"). The design,
the surrogate and the fit all work in the unit cube of the parameters' logarithms, u = (log10 p -
log10 lo) / (log10 hi - log10 lo), where a factor of two weighs the same anywhere in the range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rbcflow.config import SCHEMA, QuantityError, parse_quantity
from rbcflow.errors import ConfigError

# key -> what it is; the unit and the configuration's own range come from the schema.
ESTIMABLE: dict[str, str] = {
    "cell.kS": "elastic shear modulus",
    "cell.mu_m": "membrane viscosity",
    "cell.kalpha": "area dilation modulus",
    "cell.kB": "bending modulus",
}


def unit_of(key: str) -> str:
    section, name = key.split(".", 1)
    return SCHEMA[section][name].unit


def quantity(value: Any, key: str, setting: str, source: str) -> float:
    """The SI float of a value given for parameter ``key`` (a number in SI, or with a unit)."""
    unit = unit_of(key)
    try:
        return parse_quantity(value, unit, f"{key} ({ESTIMABLE[key]})")
    except QuantityError as exc:
        raise ConfigError(setting, value, str(exc), source) from None


@dataclass(frozen=True)
class Parameter:
    """One estimated parameter: its key, SI bounds (both > 0) and the value it starts from."""

    key: str
    lo: float
    hi: float
    start: float

    @property
    def unit(self) -> str:
        return unit_of(self.key)

    @property
    def decades(self) -> float:
        return math.log10(self.hi / self.lo)

    def to_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "unit": self.unit,
            "lo": self.lo,
            "hi": self.hi,
            "start": self.start,
        }


def check_parameter(key: str, spec: Any, base_value: float | None, source: str) -> Parameter:
    """A Parameter from ``[estimate]``'s entry: ``[lo, hi]`` or ``{min, max, start}``.

    The bounds must be positive (the design is in log space), increasing, inside the
    configuration's own range for the key, and hold the start value (given, or the base
    configuration's value of the key)."""
    where = f"estimate.{key}"
    if key not in ESTIMABLE:
        allowed = ", ".join(ESTIMABLE)
        raise ConfigError(where, spec, f"not an estimable parameter (allowed: {allowed})", source)
    start_given: Any = None
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"min", "max", "start"}
        if unknown or "min" not in spec or "max" not in spec:
            raise ConfigError(
                where,
                dict(spec),
                "expected {min = ..., max = ..., start = ...} (start optional)",
                source,
            )
        lo_v, hi_v, start_given = spec["min"], spec["max"], spec.get("start")
    elif isinstance(spec, Sequence) and not isinstance(spec, str) and len(spec) == 2:
        lo_v, hi_v = spec
    else:
        raise ConfigError(
            where,
            spec,
            "expected bounds [min, max] with units, e.g. ['2e-6 N/m', '2e-5 N/m']",
            source,
        )
    lo = quantity(lo_v, key, f"{where}.min", source)
    hi = quantity(hi_v, key, f"{where}.max", source)
    section, name = key.split(".", 1)
    schema = SCHEMA[section][name]
    unit = schema.unit
    if not lo > 0:
        raise ConfigError(
            f"{where}.min", lo_v, f"must be > 0 {unit} (the design is in log space)", source
        )
    if not hi > lo:
        raise ConfigError(f"{where}.max", hi_v, f"must be above min = {lo:g} {unit}", source)
    if schema.hi is not None and hi > schema.hi:
        raise ConfigError(
            f"{where}.max",
            hi_v,
            f"must be <= {schema.hi:g} {unit} (the configuration's range of {key})",
            source,
        )
    if start_given is not None:
        start = quantity(start_given, key, f"{where}.start", source)
        what, shown = "start", start_given
    else:
        start = base_value if base_value is not None else math.sqrt(lo * hi)
        what, shown = "start (the base configuration's value)", start
    if not lo <= start <= hi:
        raise ConfigError(
            f"{where}.{'start' if start_given is not None else 'min'}",
            shown,
            f"the {what} {start:g} {unit} lies outside the bounds [{lo:g}, {hi:g}] {unit}: "
            "widen them or give start inside",
            source,
        )
    return Parameter(key, lo, hi, start)


@dataclass(frozen=True)
class Space:
    """The estimated parameters and the map between SI values and the unit cube of log10."""

    params: tuple[Parameter, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.params)

    @property
    def dim(self) -> int:
        return len(self.params)

    def _logs(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.log10([p.lo for p in self.params])
        hi = np.log10([p.hi for p in self.params])
        return lo, hi

    def to_unit(self, values: Mapping[str, float]) -> np.ndarray:
        lo, hi = self._logs()
        x = np.log10([float(values[k]) for k in self.keys])
        return (x - lo) / (hi - lo)

    def from_unit(self, u: Sequence[float] | np.ndarray) -> dict[str, float]:
        lo, hi = self._logs()
        x = lo + np.asarray(u, dtype=float) * (hi - lo)
        # 12 significant digits: the same point reads back as the same key (resume)
        return {k: float(f"{10.0**v:.12g}") for k, v in zip(self.keys, x, strict=True)}

    def start_unit(self) -> np.ndarray:
        return self.to_unit({p.key: p.start for p in self.params})

    def decades(self) -> np.ndarray:
        """log10(hi / lo) per parameter: one unit of the cube in decades."""
        lo, hi = self._logs()
        return hi - lo
