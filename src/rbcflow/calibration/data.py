"""The measured data of a calibration: a CSV (or summary numbers), read and checked.

Three kinds (docs/calibration.md):

- ``static_stretch``: a stretching curve, one row per force: ``force_pN, axial_um,
  transverse_um`` and optionally ``axial_sd_um, transverse_sd_um``; each force is one run, its
  diameters those at steady loading (summary.json's ``caliper_um``);
- ``dynamics``: a deformation against time, ``time_s, phase`` and ``D`` or ``axial_um,
  transverse_um``; loading rows timed from the switch-on of the load, relaxation rows from the
  release; one run at the data's load;
- ``times``: summary numbers of one run (``t_L``, ``t_R``, ``D_av``), each a value and its
  standard deviation, fitted by the run's own fits (docs/fitting.md).

With ``diameters = "change"`` the diameters are changes from the cell's rest diameters
(rbcflow.calibration.rest: a row at force 0 or time 0, or given in [data]).

Every observation becomes one entry of a `Dataset`: its value, its standard deviation (NaN where
none is given), the run it is read from and what of that run it is. Problems raise ConfigError
naming the setting (the file and row where it is the CSV) before anything runs.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow.config import LOAD_STRENGTH, QuantityError, parse_quantity
from rbcflow.errors import ConfigError

KINDS = ("static_stretch", "dynamics", "times")
PHASES = ("loading", "relaxation")
MAX_DIAMETER_UM = 100.0  # no cell of the configuration's radius range (<= 50 um) is wider
# a measured value may lie this many of its sds beyond what the load can produce (noise)
NOISE_SDS = 3.0
# summary numbers of `times`: their unit and the summary.json key they are compared with
TIME_VALUES: dict[str, str] = {"t_L": "s", "t_R": "s", "D_av": ""}


@dataclass(frozen=True)
class Observation:
    """One measured number: what it is, the run it is compared with, its value and sd."""

    quantity: str  # axial_um, transverse_um, D, t_L, t_R, D_av
    run: int  # index into Dataset.loads
    value: float
    sd: float  # NaN: not given
    group: int  # the CSV row (the bootstrap resamples rows)
    time_s: float = math.nan  # dynamics: from the switch-on (loading) or the release
    phase: str = ""

    @property
    def label(self) -> str:
        if self.phase:
            return f"{self.quantity}@{self.phase}:{self.time_s:.6g}s"
        return f"{self.quantity}@run{self.run}"


@dataclass(frozen=True)
class Dataset:
    """The observations and the runs (one load strength each, SI) they need."""

    kind: str
    loads: tuple[float, ...]
    observations: tuple[Observation, ...]
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    # diameters = "change": the data's rest diameters (axial, transverse) in um, each (value,
    # sd), subtracted from every row; the model's values are then changes from its own rest
    rest_um: tuple[tuple[float, float], tuple[float, float]] | None = None

    @property
    def change(self) -> bool:
        """Whether diameters are compared as changes from each cell's own rest diameters."""
        return self.rest_um is not None

    @property
    def values(self) -> np.ndarray:
        return np.array([o.value for o in self.observations])

    @property
    def sd(self) -> np.ndarray:
        return np.array([o.sd for o in self.observations])

    @property
    def sd_given(self) -> bool:
        return bool(np.all(np.isfinite(self.sd)))

    @property
    def groups(self) -> np.ndarray:
        return np.array([o.group for o in self.observations])

    @property
    def labels(self) -> list[str]:
        return [o.label for o in self.observations]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "loads": list(self.loads),
            "source": self.source,
            "diameters": "change" if self.change else "absolute",
            "rest_um": self.rest_um,
            "observations": [vars(o) for o in self.observations],
        }


def _number(text: str, where: str, column: str, source: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {column}", text, "expected a number", source) from None
    if not math.isfinite(v):
        raise ConfigError(f"{where}: {column}", text, "must be finite", source)
    return v


def read_csv(path: Path, required: tuple[str, ...], setting: str, source: str) -> list[dict]:
    """The rows of a CSV with a header (lines starting with # are comments)."""
    try:
        lines = [
            ln
            for ln in path.read_text(encoding="utf-8").splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")
        ]
    except OSError as exc:
        raise ConfigError(
            setting, os.fspath(path), f"cannot be read ({exc.strerror})", source
        ) from None
    except UnicodeDecodeError:
        raise ConfigError(setting, os.fspath(path), "is not UTF-8 text", source) from None
    if not lines:
        raise ConfigError(setting, os.fspath(path), "has no header and no rows", source)
    reader = csv.DictReader(lines)
    header = [h.strip() for h in reader.fieldnames or []]
    missing = [c for c in required if c not in header]
    if missing:
        raise ConfigError(
            setting,
            os.fspath(path),
            f"missing column(s) {', '.join(missing)} "
            f"(this kind needs {', '.join(required)}; it has "
            f"{', '.join(header) or 'none'})",
            source,
        )
    rows = [{(k or "").strip(): (v or "").strip() for k, v in r.items()} for r in reader]
    if not rows:
        raise ConfigError(setting, os.fspath(path), "has a header but no data rows", source)
    return rows


def global_sd(value: Any, unit: str, source: str) -> float:
    """``[data] sd``: one standard deviation for every value (NaN when not given)."""
    if value is None:
        return math.nan
    try:
        sd = parse_quantity(value, unit, "the data's sd")
    except QuantityError as exc:
        raise ConfigError("data.sd", value, str(exc), source) from None
    if not sd > 0:
        raise ConfigError("data.sd", value, f"must be > 0 {unit or '(dimensionless)'}", source)
    return sd


def _sd(row: dict, column: str, fallback: float, where: str, source: str) -> float:
    if column in row and row[column] != "":
        sd = _number(row[column], where, column, source)
        if not sd > 0:
            raise ConfigError(f"{where}: {column}", row[column], "must be > 0", source)
        return sd
    return fallback


def _noise(*sds: float) -> float:
    """The combined sd of a difference of values with these sds (NaN, not given: 0)."""
    return math.sqrt(sum(0.0 if math.isnan(s) else s * s for s in sds))


def _diameters(
    row: dict, where: str, source: str, ordered: bool, sds: tuple[float, float]
) -> tuple[float, float]:
    """The row's diameters; under stretching the axial one may lie below the transverse one only
    within the noise, NOISE_SDS sds of their difference (near rest, or at a small force, a
    measured pair can come out reversed)."""
    a = _number(row["axial_um"], where, "axial_um", source)
    b = _number(row["transverse_um"], where, "transverse_um", source)
    for col, v in (("axial_um", a), ("transverse_um", b)):
        if not 0 < v <= MAX_DIAMETER_UM:
            raise ConfigError(
                f"{where}: {col}", v, f"a diameter must be in (0, {MAX_DIAMETER_UM:g}] um", source
            )
    slack = NOISE_SDS * _noise(*sds)
    if ordered and a < b - slack:
        within = f" by more than {NOISE_SDS:g} sd of their difference" if slack else ""
        raise ConfigError(
            f"{where}: axial_um",
            a,
            f"below transverse_um = {b:g}{within}: stretching makes the axial diameter the "
            "larger one",
            source,
        )
    return a, b


def _row_sds(row: dict, fallback: float, where: str, source: str) -> tuple[float, float]:
    """The sds of a row's axial and transverse diameters (its columns, or the fallback)."""
    return (
        _sd(row, "axial_sd_um", fallback, where, source),
        _sd(row, "transverse_sd_um", fallback, where, source),
    )


def static_stretch(path: Path, sd: Any, source: str, rest: Any = None) -> Dataset:
    """A stretching curve: one run per distinct force, its steady diameters. With ``rest``
    (`Rest`), diameters = "change": a row at force 0 may give the rest diameters."""
    req = ("force_pN", "axial_um", "transverse_um")
    rows = read_csv(path, req, "data.file", source)
    fallback = global_sd(sd, "um", source)
    hi = LOAD_STRENGTH["stretch"][2] * 1e12
    loads: list[float] = []
    obs: list[Observation] = []
    for i, row in enumerate(rows):
        where = f"{path.name} row {i + 1}"
        f = _number(row["force_pN"], where, "force_pN", source)
        if f == 0 and rest is not None:
            rest.from_row(row, _row_sds(row, fallback, where, source), where)
            continue
        if not 0 < f <= hi:
            raise ConfigError(
                f"{where}: force_pN",
                f,
                f"must be in (0, {hi:g}] pN (the range of load.strength for stretch; "
                '0, the rest diameters, only with diameters = "change")',
                source,
            )
        sds = _row_sds(row, fallback, where, source)
        a, b = _diameters(row, where, source, True, sds)
        if f * 1e-12 not in loads:
            loads.append(f * 1e-12)
        run = loads.index(f * 1e-12)
        for q, v, s in (("axial_um", a, sds[0]), ("transverse_um", b, sds[1])):
            obs.append(Observation(q, run, v, s, i))
    data = Dataset("static_stretch", tuple(loads), tuple(obs), os.fspath(path))
    return rest.apply(data) if rest is not None else data


def dynamics(
    path: Path, load: float, sd: Any, ordered: bool, source: str, rest: Any = None
) -> Dataset:
    """D(t) (or the diameters) of one loading and relaxation at ``load`` (SI). With ``rest``
    (`Rest`, diameters only), a loading row at time 0 may give the rest diameters."""
    head = read_csv(path, ("time_s", "phase"), "data.file", source)[0]
    use_d = "D" in head
    req = ("time_s", "phase", "D") if use_d else ("time_s", "phase", "axial_um", "transverse_um")
    rows = read_csv(path, req, "data.file", source)
    if use_d and rest is not None:
        raise ConfigError(
            "data.diameters",
            "change",
            "D is a ratio of diameters: the data need axial_um, transverse_um",
            source,
        )
    fallback = global_sd(sd, "" if use_d else "um", source)
    obs: list[Observation] = []
    last: dict[str, float] = {}
    for i, row in enumerate(rows):
        where = f"{path.name} row {i + 1}"
        phase = row["phase"]
        if phase not in PHASES:
            raise ConfigError(f"{where}: phase", phase, "one of loading, relaxation", source)
        t = _number(row["time_s"], where, "time_s", source)
        if t < 0 or (phase in last and not t > last[phase]):
            raise ConfigError(
                f"{where}: time_s",
                t,
                f"must be >= 0 and increase within the {phase} (previous {last.get(phase, 0):g} s)",
                source,
            )
        last[phase] = t
        if use_d:
            d_sd = _sd(row, "D_sd", fallback, where, source)
            d = _number(row["D"], where, "D", source)
            if not -NOISE_SDS * _noise(d_sd) <= d < 1:
                raise ConfigError(
                    f"{where}: D",
                    d,
                    f"a Taylor deformation is in [0, 1) (below 0 only within {NOISE_SDS:g} sd)",
                    source,
                )
            obs.append(Observation("D", 0, d, d_sd, i, t, phase))
            continue
        sds = _row_sds(row, fallback, where, source)
        if rest is not None and phase == "loading" and t == 0:
            rest.from_row(row, sds, where)
            continue
        a, b = _diameters(row, where, source, ordered, sds)
        for q, v, s in (("axial_um", a, sds[0]), ("transverse_um", b, sds[1])):
            obs.append(Observation(q, 0, v, s, i, t, phase))
    data = Dataset("dynamics", (load,), tuple(obs), os.fspath(path))
    return rest.apply(data) if rest is not None else data


def _value_sd(name: str, spec: Any, source: str) -> tuple[float, float]:
    unit = TIME_VALUES[name]
    setting = f"data.values.{name}"
    if isinstance(spec, Mapping):
        value, sd = spec.get("value"), spec.get("sd")
    elif isinstance(spec, list) and len(spec) == 2:
        value, sd = spec
    else:
        value, sd = spec, None
    try:
        v = parse_quantity(value, unit, name)
        s = math.nan if sd is None else parse_quantity(sd, unit, f"the sd of {name}")
    except QuantityError as exc:
        raise ConfigError(setting, spec, str(exc), source) from None
    if unit == "s" and not v > 0:
        raise ConfigError(setting, spec, f"{name} must be > 0 s", source)
    if unit == "" and not 0 <= v < 1:
        raise ConfigError(setting, spec, f"{name} is a Taylor deformation in [0, 1)", source)
    if not (math.isnan(s) or s > 0):
        raise ConfigError(setting, spec, f"the sd of {name} must be > 0", source)
    return v, s


def times(values: Any, load: float, source: str) -> Dataset:
    """Summary numbers of one run at ``load``: ``{t_R = ["4 ms", "0.4 ms"], ...}``."""
    if not isinstance(values, Mapping) or not values:
        raise ConfigError(
            "data.values",
            values,
            "expected a table of t_L, t_R, D_av: name = [value, sd] with units",
            source,
        )
    obs = []
    for i, (name, spec) in enumerate(values.items()):
        if name not in TIME_VALUES:
            raise ConfigError(
                f"data.values.{name}", spec, f"unknown (allowed: {', '.join(TIME_VALUES)})", source
            )
        v, s = _value_sd(name, spec, source)
        obs.append(Observation(name, 0, v, s, i))
    return Dataset("times", (load,), tuple(obs), source)
