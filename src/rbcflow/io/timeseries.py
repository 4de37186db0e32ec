"""The time series of a run (timeseries.csv): one row per sample of the cell's observables.

Choice: the rows are kept in memory and the whole file is rewritten atomically (io.atomic) at each
flush, rather than appended with fsync. A run holds at most some 10^4 samples (~2 MB of text), so
a rewrite costs milliseconds against seconds of simulation between flushes, and the file on disk
is always complete and parseable: no torn last line to detect, and on resume the rows are simply
cut back to the checkpoint (``truncate_after``), so the resumed file is identical to the file of an
uninterrupted run. Floats are written with repr(), the shortest text that reads back to the same
bits.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow.io.atomic import atomic_write_text

# (name, type) of each column; units are in the names.
COLUMNS: tuple[tuple[str, type], ...] = (
    ("time_s", float),
    ("step", int),
    ("phase", str),
    ("D", float),
    ("a1_um", float),
    ("a2_um", float),
    ("a3_um", float),
    ("caliper_axial_um", float),
    ("caliper_transverse_um", float),
    ("area_um2", float),
    ("volume_um3", float),
    ("centroid_x_um", float),
    ("centroid_y_um", float),
    ("centroid_z_um", float),
    ("phi_rad", float),
    ("time_acceleration", float),  # a during the block that ended at this sample
)
NAMES = tuple(name for name, _ in COLUMNS)
PHASES = ("loading", "relaxation")


def _text(value: Any, kind: type) -> str:
    if kind is float:
        v = float(value)
        return "nan" if math.isnan(v) else repr(v)
    if kind is int:
        return str(int(value))
    return str(value)


class TimeSeries:
    """Rows of COLUMNS held in memory; ``flush()`` writes them to ``path`` atomically."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._rows: list[tuple[Any, ...]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def append(self, row: Mapping[str, Any]) -> None:
        """Add one sample; every column must be given, times must not go backwards."""
        missing = [n for n in NAMES if n not in row]
        extra = [n for n in row if n not in NAMES]
        if missing or extra:
            raise ValueError(f"time-series row: missing {missing}, unknown {extra}")
        if row["phase"] not in PHASES:
            raise ValueError(f"time-series phase {row['phase']!r} not in {PHASES}")
        values = tuple(kind(row[name]) for name, kind in COLUMNS)
        if self._rows and values[0] < self._rows[-1][0]:
            raise ValueError(f"time {values[0]} before the last sample {self._rows[-1][0]}")
        self._rows.append(values)

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(NAMES)
        for values in self._rows:
            writer.writerow([_text(v, k) for v, (_, k) in zip(values, COLUMNS, strict=True)])
        return buf.getvalue()

    def flush(self) -> None:
        atomic_write_text(self.path, self.to_csv())

    def truncate_after(self, time_s: float) -> None:
        """Drop the samples later than ``time_s`` (resume from a checkpoint taken then)."""
        self._rows = [r for r in self._rows if r[0] <= time_s]

    def column(self, name: str, phase: str | None = None) -> np.ndarray:
        """One column as an array (float, int or str), optionally for one phase only."""
        i = NAMES.index(name)
        rows = self._rows if phase is None else [r for r in self._rows if r[2] == phase]
        kind = COLUMNS[i][1]
        dtype = object if kind is str else kind
        return np.array([r[i] for r in rows], dtype=dtype)

    def rows(self) -> Sequence[dict[str, Any]]:
        return [dict(zip(NAMES, r, strict=True)) for r in self._rows]

    @classmethod
    def load(cls, path: str | os.PathLike) -> TimeSeries:
        """Read a file written by ``flush`` (to resume a run); a foreign header is an error."""
        ts = cls(path)
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None or tuple(header) != NAMES:
                raise ValueError(f"{path}: not an rbcflow time series (header {header})")
            for fields in reader:
                ts.append({n: kind(f) for (n, kind), f in zip(COLUMNS, fields, strict=True)})
        return ts
