"""Diameters as changes from the cell's own rest diameters (``[data] diameters = "change"``).

Cells differ in size, and so do the solver's meshes: the rest caliper of the mesh at
mesh_frequency 5 is 7.717 um across the load, at 6 7.82 um. Compared as absolute values, such an
offset is absorbed into the fitted parameters (kS, which sets how far the cell stretches). As
changes from rest, ``value - rest``, it cancels: the data's rest diameters come from a row at
force 0 (a stretching curve) or at time 0 of the loading (dynamics), or from ``[data]``
``rest_axial_um`` / ``rest_transverse_um`` (a number or ``[value, sd]``, um); the model's are
each run's own, its first timeseries.csv sample (t = 0, before the load acts).

A measured rest diameter's sd adds to every row's in quadrature; the error it shares between
rows (an offset common to the whole curve) is treated as independent per row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from rbcflow.calibration.data import MAX_DIAMETER_UM, Dataset, Observation, _noise, _number
from rbcflow.errors import ConfigError

MODES = ("change", "absolute")
AXES = ("axial_um", "transverse_um")
REST_KEYS = ("rest_axial_um", "rest_transverse_um")
CALIPER = {"axial_um": "caliper_axial_um", "transverse_um": "caliper_transverse_um"}


def _rest_value(key: str, spec: Any, source: str) -> tuple[float, float]:
    setting = f"data.{key}"
    value, sd = spec if isinstance(spec, list) and len(spec) == 2 else (spec, None)
    ok = all(
        v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in (value, sd)
    )
    if not ok or value is None:
        raise ConfigError(setting, spec, "expected a diameter in um or [value, sd] in um", source)
    if not 0 < value <= MAX_DIAMETER_UM:
        raise ConfigError(
            setting, spec, f"a diameter must be in (0, {MAX_DIAMETER_UM:g}] um", source
        )
    if sd is not None and not sd > 0:
        raise ConfigError(setting, spec, "its sd must be > 0 um", source)
    return float(value), math.nan if sd is None else float(sd)


@dataclass
class Rest:
    """The data's rest diameters, from [data] or from the file's rest row (one of the two)."""

    source: str
    given: dict[str, tuple[float, float]] = field(default_factory=dict)
    where: str = "data"

    @classmethod
    def from_table(cls, table: Any, kind: str, source: str) -> Rest | None:
        """None for diameters = "absolute" (the default); rest_* only with "change"."""
        mode = table.get("diameters", "absolute")
        if mode not in MODES:
            raise ConfigError("data.diameters", mode, f"one of {', '.join(MODES)}", source)
        keys = [k for k in REST_KEYS if k in table]
        if mode == "absolute":
            if keys:
                raise ConfigError(
                    f"data.{keys[0]}", table[keys[0]], 'only with diameters = "change"', source
                )
            return None
        if kind == "times":
            raise ConfigError("data.diameters", mode, "times have no diameters", source)
        if len(keys) == 1:  # both or neither
            missing = next(k for k in REST_KEYS if k not in table)
            raise ConfigError(f"data.{missing}", None, f"required with data.{keys[0]}", source)
        if not keys:  # from the data file's rest row
            return cls(source)
        pairs = zip(AXES, REST_KEYS, strict=True)
        return cls(source, {a: _rest_value(k, table[k], source) for a, k in pairs})

    def from_row(self, row: dict, sds: tuple[float, float], where: str) -> None:
        """The rest diameters from the data file's rest row."""
        if self.given:
            what = "also given in [data]" if self.where == "data" else f"also in {self.where}"
            raise ConfigError(
                f"{where}: axial_um",
                row["axial_um"],
                f"a second rest row: the rest diameters are {what}",
                self.source,
            )
        for axis, sd in zip(AXES, sds, strict=True):
            v = _number(row[axis], where, axis, self.source)
            if not 0 < v <= MAX_DIAMETER_UM:
                raise ConfigError(
                    f"{where}: {axis}",
                    v,
                    f"a diameter must be in (0, {MAX_DIAMETER_UM:g}] um",
                    self.source,
                )
            self.given[axis] = (v, sd)
        self.where = where

    def apply(self, data: Dataset) -> Dataset:
        """The observations as changes from rest, their sds combined with the rest's."""
        if not self.given:
            raise ConfigError(
                "data.diameters",
                "change",
                "no rest diameters: give a row at force 0 (time 0 of the loading "
                "for dynamics) or rest_axial_um and rest_transverse_um",
                self.source,
            )
        obs: list[Observation] = []
        for o in data.observations:
            value, sd = self.given[o.quantity]
            total = math.nan if math.isnan(o.sd) else _noise(o.sd, sd)
            obs.append(replace(o, value=o.value - value, sd=total))
        rest = (self.given["axial_um"], self.given["transverse_um"])
        return replace(data, observations=tuple(obs), rest_um=rest)


def model_rest(run: Path) -> dict[str, float]:
    """A run's rest diameters (um): its first timeseries.csv sample; NaN where unreadable."""
    import pandas as pd

    try:
        first = pd.read_csv(run / "timeseries.csv", nrows=1)
        return {axis: float(first[col].iloc[0]) for axis, col in CALIPER.items()}
    except (OSError, ValueError, KeyError, IndexError):
        return dict.fromkeys(CALIPER, math.nan)
