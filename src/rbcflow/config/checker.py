"""Checking one value against its schema key: type, dimension, unit conversion and range.

Every failure names the source (the file, or ``--set`` for an overridden key), the dotted key, the
value as written and what is allowed.
"""

from __future__ import annotations

import difflib
from typing import Any, NoReturn

from rbcflow.config.quantities import QuantityError, parse_quantity
from rbcflow.config.schema import Key, all_keys
from rbcflow.errors import ConfigError


def unknown_key_text(key: str) -> str:
    close = difflib.get_close_matches(key, all_keys(), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"unknown key{hint} (valid keys: see docs/configuration.md)"


class Checker:
    """Validates values, naming the file (or --set) and the dotted key in every error."""

    def __init__(self, source: str, overridden: frozenset[str]):
        self.source = source
        self.overridden = overridden

    def fail(self, key: str, value: Any, reason: str) -> NoReturn:
        src = "--set" if key in self.overridden else self.source
        raise ConfigError(key, value, reason, source=src)

    def quantity(self, key: str, value: Any, unit: str, what: str = "") -> float:
        try:
            return parse_quantity(value, unit, what)
        except QuantityError as exc:
            self.fail(key, value, str(exc))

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
        if spec.kind == "acceleration":
            return self.acceleration(key, raw, spec)
        number = self.quantity(key, raw, spec.unit)
        self.bounds(key, number, spec, raw)
        return number

    def acceleration(self, key: str, raw: Any, spec: Key) -> float | str | tuple[float, float]:
        """A fixed number, "auto", or an adaptive range [lo, hi] (numerics.time_acceleration)."""
        if raw == "auto":
            return "auto"
        if isinstance(raw, (list, tuple)):
            if len(raw) != 2 or any(isinstance(v, (bool, str)) for v in raw):
                self.fail(key, raw, 'expected a number, "auto" or a range [lo, hi] of two numbers')
            lo, hi = (self.quantity(key, v, spec.unit) for v in raw)
            for v in (lo, hi):
                self.bounds(key, v, spec, raw)
            if not lo <= hi:
                self.fail(key, raw, "the range [lo, hi] needs lo <= hi")
            return (lo, hi)
        if isinstance(raw, str):
            try:
                number = parse_quantity(raw, spec.unit)
            except QuantityError:
                self.fail(key, raw, f'expected a number ({spec.range_text()}), "auto" or [lo, hi]')
        else:
            number = self.quantity(key, raw, spec.unit)
        self.bounds(key, number, spec, raw)
        return number
