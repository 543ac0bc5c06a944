"""Declared ranges and choices of parameters: written once, beside the default, read by every checker.

A parameter dataclass declares each field's valid set in its metadata (:func:`within`, :func:`one_of`). Two
checkers read it: :func:`check_parameters` (the one check of this package, run by
``tracksim_controllers.make_params``) and tracksim's scenario schema, which turns the same metadata into typed,
range-constrained fields and JSON Schema. So a range is written only here.

An interval is written as in mathematics, optionally followed by a unit: ``"(0, inf)"``, ``"[0, 1)"``,
``"(0, 0.01] s"``, ``"[-2π, 2π] rad"``, ``"[0, 2^63)"``. A bound may name another field of the same dataclass
(``"(alpha_min, 1000]"``); such a bound is checked once the whole parameter set is known.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
from collections.abc import Iterable, Mapping
from typing import Any

from tracksim_controllers.types import InvalidParameter

__all__ = ["Interval", "check_parameters", "choices_of", "interval_of", "one_of", "within"]

_INTERVAL = re.compile(r"([\[(])\s*([^,]+?)\s*,\s*([^\]\)]+?)\s*([\])])\s*(.*)")
_NAME = re.compile(r"[A-Za-z_]\w*")


def _bound(text: str) -> float | str:
    """``"1e5"``, ``"2^63"``, ``"-π"``, ``"20π"``, ``"π/2"``, ``"inf"`` as a number; a field name as itself."""
    if _NAME.fullmatch(text) and text != "inf":
        return text
    if "/" in text:
        numerator, denominator = text.split("/")
        return float(_bound(numerator)) / float(denominator)
    if "^" in text:
        base, exponent = text.split("^")
        return float(base) ** float(exponent)
    if text.endswith("π"):
        factor = text[:-1]
        return (-1.0 if factor == "-" else float(factor or 1.0)) * math.pi
    return float(text)


class Interval:
    """An interval such as ``(0, 1e5] m``: its text (shown in messages) and its bounds.

    Attributes:
        text: The interval as written, with its unit.
        low, high: Bounds (±inf when unbounded), or the name of the field they refer to.
        low_closed, high_closed: Whether the bound itself is allowed.
        unit: The unit after the interval ("" if none).
    """

    def __init__(self, text: str) -> None:
        match = _INTERVAL.fullmatch(text)
        if match is None:
            raise ValueError(f"bad interval {text!r}")  # a typo in a declaration, caught at import
        opening, low, high, closing, unit = match.groups()
        self.text = text
        self.low, self.high = _bound(low), _bound(high)
        self.low_closed, self.high_closed = opening == "[", closing == "]"
        self.unit = unit

    def __repr__(self) -> str:
        return f"Interval({self.text!r})"

    def allows_infinity(self) -> bool:
        """Whether ±inf is a valid value (a closed infinite bound, e.g. ``(0, inf]``)."""
        return (self.high == math.inf and self.high_closed) or (self.low == -math.inf and self.low_closed)

    def contains(self, value: float, others: Mapping[str, Any] | None = None) -> bool:
        """Whether ``value`` lies inside; a bound naming a field is looked up in ``others`` (skipped if absent)."""
        low, high = self.low, self.high
        if isinstance(low, str):
            low = (others or {}).get(low, -math.inf)
        if isinstance(high, str):
            high = (others or {}).get(high, math.inf)
        if math.isnan(value):
            return False
        above = value >= low if self.low_closed else value > low
        below = value <= high if self.high_closed else value < high
        return bool(above and below)


def within(default: Any, interval: str) -> Any:
    """A dataclass field whose value must lie in ``interval`` (``None`` is not checked)."""
    return dataclasses.field(default=default, metadata={"interval": Interval(interval)})


def one_of(default: str, choices: Iterable[str]) -> Any:
    """A dataclass field whose value must be one of ``choices``."""
    return dataclasses.field(default=default, metadata={"choices": tuple(choices)})


def interval_of(f: dataclasses.Field) -> Interval | None:
    """The declared interval of a dataclass field, or None."""
    return f.metadata.get("interval")


def choices_of(f: dataclasses.Field) -> tuple[str, ...] | None:
    """The declared choices of a dataclass field, or None."""
    return f.metadata.get("choices")


def check_parameters(params: Any, prefix: str = "") -> None:
    """Raise :class:`InvalidParameter` for the first field of ``params`` outside its declared range or choices.

    Nested parameter dataclasses (the ``ekf`` field) are checked with their flat-key prefix (``ekf_``).
    """
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    for f in dataclasses.fields(params):
        value, key = values[f.name], prefix + f.name
        if dataclasses.is_dataclass(value):
            check_parameters(value, prefix=f"{prefix}{f.name}_")
            continue
        interval, choices = interval_of(f), choices_of(f)
        if interval is not None and value is not None:
            if not isinstance(value, numbers.Real) or isinstance(value, bool):
                raise InvalidParameter(f"{key}={value!r} is not a number; valid range is {interval.text}", key=key,
                                       value=value, rule=f"must be a number in {interval.text}")
            finite = math.isfinite(value) or (math.isinf(value) and interval.allows_infinity())
            if not (finite and interval.contains(float(value), values)):
                rule = f"must be in {interval.text}"
                for name in (interval.low, interval.high):
                    if isinstance(name, str):
                        rule += f" ({prefix}{name} = {values[name]!r})"
                raise InvalidParameter(f"{key}={value!r} is out of range; valid range is {interval.text}", key=key,
                                       value=value, rule=rule)
        if choices is not None and value not in choices:
            raise InvalidParameter(f"{key}={value!r} is not a valid choice; valid choices are {', '.join(choices)}",
                                   key=key, value=value, rule=f"must be one of {', '.join(choices)}")
