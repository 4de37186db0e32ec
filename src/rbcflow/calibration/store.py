"""The simulations a calibration has made, kept in OUT/evaluations.json (resume).

Every evaluation of the model (one parameter set: its observables, and for the real model the
runs it made and their cost) is appended and the file rewritten atomically after each batch. A
rerun with the same OUT finds its parameter sets here and asks the model for none of them
again; the design and the fits are deterministic, so a rerun asks for the same sets.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow.errors import ConfigError
from rbcflow.io.atomic import atomic_write_json

STORE_FILE = "evaluations.json"
# two parameter sets are the same one when every value agrees to this relative tolerance
SAME = 1e-9


@dataclass
class Evaluation:
    """The model's observables at one parameter set (NaN where a run failed)."""

    params: dict[str, float]
    values: list[float]
    stage: str = ""
    runs: list[dict[str, Any]] = field(default_factory=list)  # name, path, status, core_h

    @property
    def core_h(self) -> float:
        return float(sum(r.get("core_h") or 0.0 for r in self.runs))


def _same(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    return a.keys() == b.keys() and all(
        math.isclose(a[k], b[k], rel_tol=SAME, abs_tol=0.0) for k in a
    )


class Store:
    """The evaluations of one calibration directory, and the model that makes new ones."""

    def __init__(self, out: Path | None, model: Callable[..., Any], n_values: int):
        self.path = None if out is None else Path(out) / STORE_FILE
        self.model, self.n_values = model, n_values
        self.evaluations: list[Evaluation] = []
        self.model_calls = 0  # parameter sets handed to the model in this session
        if self.path is not None and self.path.is_file():
            try:
                raw = json.loads(self.path.read_text(encoding="utf-8"))
                self.evaluations = [Evaluation(**e) for e in raw["evaluations"]]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise ConfigError(
                    "--out", os.fspath(self.path.parent), f"unreadable {STORE_FILE} ({exc})"
                ) from None
            if any(len(e.values) != n_values for e in self.evaluations):
                raise ConfigError(
                    "--out",
                    os.fspath(self.path.parent),
                    f"its {STORE_FILE} holds another experiment's data: use a new --out",
                )

    def find(self, params: Mapping[str, float]) -> Evaluation | None:
        return next((e for e in self.evaluations if _same(e.params, params)), None)

    def evaluate(self, sets: Sequence[dict[str, float]], stage: str) -> list[Evaluation]:
        """The evaluations of ``sets``: from the store, the missing ones from the model."""
        missing: list[dict[str, float]] = []
        for p in sets:
            if self.find(p) is None and not any(_same(p, q) for q in missing):
                missing.append(p)
        if missing:
            self.model_calls += len(missing)
            for e in self._call(missing, stage):
                self.evaluations.append(e)
            self.save()
        found = [self.find(p) for p in sets]
        return [e for e in found if e is not None]

    def _call(self, sets: list[dict[str, float]], stage: str) -> list[Evaluation]:
        batch = getattr(self.model, "batch", None)
        results = batch(sets, stage) if callable(batch) else [self.model(p) for p in sets]
        out = []
        for p, r in zip(sets, results, strict=True):
            if isinstance(r, Evaluation):
                out.append(r)
                continue
            values = np.asarray(r, dtype=float).ravel()
            if values.size != self.n_values:
                raise ValueError(f"the model gave {values.size} values for {self.n_values} data")
            out.append(Evaluation(dict(p), [float(v) for v in values], stage))
        return out

    def save(self) -> None:
        if self.path is not None:
            atomic_write_json(self.path, {"evaluations": [asdict(e) for e in self.evaluations]})
