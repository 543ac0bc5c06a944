"""Declared ranges and choices of parameters: written once, as the field's type, read by every checker.

A range is one annotation, :class:`Within`, on the field's type: ``k2: Annotated[float, Within("(0, inf) 1/m²")]
= 5.0``; a choice is a ``Literal["commanded", "measured"]``. The same declaration serves frozen dataclasses (the
controllers' gains and estimator tuning, tracksim's soils and materials) and pydantic tables (tracksim's scenario
schema, which is built on ``tracksim.core.config``): pydantic reads :class:`Within` as a strict number in the
interval with its JSON Schema bounds, and :func:`check_parameters` reads the same annotations of a dataclass
instance. So a range is written once, beside its default.

An interval is written as in mathematics, optionally followed by a unit: ``"(0, inf)"``, ``"[0, 1)"``,
``"(0, 0.01] s"``, ``"[-2π, 2π] rad"``, ``"[0, 2^63)"``. A bound may name another field of the same dataclass
(``"(alpha_min, 1000]"``); such a bound is checked once the whole parameter set is known.

This module imports no third-party package at import time (pydantic only when a pydantic model uses
:class:`Within`), so the controllers stay free of tracksim, MuJoCo and Rerun.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re
import types
import typing
from collections.abc import Mapping
from typing import Any

from tracksim_controllers.types import InvalidParameter

__all__ = ["Interval", "Within", "check_parameters", "choices_of", "declared_types", "interval_of"]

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


class Within:
    """Annotation: the value must lie in an interval such as ``"(0, 0.01] s"``.

    On a pydantic field it makes the number strict (an integer is accepted for a float, a bool or a string is not;
    ±inf only if the interval includes it, never NaN) and gives the interval as the error message and as JSON Schema
    bounds; on a dataclass field :func:`check_parameters` checks it.
    """

    def __init__(self, interval: str | Interval) -> None:
        self.interval = interval if isinstance(interval, Interval) else Interval(interval)

    def __repr__(self) -> str:
        return f"Within({self.interval.text!r})"

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> Any:
        from pydantic_core import core_schema

        schema = dict(handler(source))
        if schema.get("type") in ("float", "int"):
            schema["strict"] = True
        if schema.get("type") == "float":
            schema["allow_inf_nan"] = self.interval.allows_infinity()
        return core_schema.no_info_after_validator_function(self._check, schema)

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> dict[str, Any]:
        json_schema = handler(schema)
        iv = self.interval
        if isinstance(iv.low, float) and math.isfinite(iv.low):
            json_schema["minimum" if iv.low_closed else "exclusiveMinimum"] = iv.low
        if isinstance(iv.high, float) and math.isfinite(iv.high):
            json_schema["maximum" if iv.high_closed else "exclusiveMaximum"] = iv.high
        return json_schema

    def _check(self, value: float) -> float:
        if not self.interval.contains(value):
            from pydantic_core import PydanticCustomError

            raise PydanticCustomError("out_of_range", "must be in {interval}", {"interval": self.interval.text})
        return value


def _parts(annotation: Any) -> tuple[Interval | None, tuple[Any, ...] | None]:
    """The interval (a :class:`Within`) and the choices (a ``Literal``) declared by a field's type, through
    ``Annotated`` and ``X | None``."""
    interval, choices = None, None
    while typing.get_origin(annotation) is typing.Annotated:
        interval = next((m.interval for m in annotation.__metadata__ if isinstance(m, Within)), interval)
        annotation = annotation.__origin__
    if typing.get_origin(annotation) is typing.Literal:
        choices = typing.get_args(annotation)
    elif typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            if arg is not type(None):
                inner_interval, inner_choices = _parts(arg)
                interval, choices = inner_interval or interval, inner_choices or choices
    return interval, choices


@functools.cache
def declared_types(cls: type) -> Mapping[str, Any]:
    """The type of each field of dataclass ``cls``, ``Annotated`` metadata kept (the declared ranges)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def interval_of(cls: type, name: str) -> Interval | None:
    """The declared interval of field ``name`` of dataclass ``cls``, or None."""
    return _parts(declared_types(cls)[name])[0]


def choices_of(cls: type, name: str) -> tuple[Any, ...] | None:
    """The declared choices (a ``Literal``) of field ``name`` of dataclass ``cls``, or None."""
    return _parts(declared_types(cls)[name])[1]


def check_parameters(params: Any, prefix: str = "") -> None:
    """Raise :class:`InvalidParameter` for the first field of dataclass ``params`` outside its declared range or
    choices (``None`` is not checked against a range).

    Nested dataclasses (the ``ekf`` field) are checked with their flat-key prefix (``ekf_``).
    """
    cls: type = type(params)
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    for name, annotation in declared_types(cls).items():
        value, key = values[name], prefix + name
        if dataclasses.is_dataclass(value):
            check_parameters(value, prefix=f"{prefix}{name}_")
            continue
        interval, choices = _parts(annotation)
        if interval is not None and value is not None:
            if not isinstance(value, numbers.Real) or isinstance(value, bool):
                raise InvalidParameter(f"{key}={value!r} is not a number; valid range is {interval.text}", key=key,
                                       value=value, rule=f"must be a number in {interval.text}")
            finite = math.isfinite(value) or (math.isinf(value) and interval.allows_infinity())
            if not (finite and interval.contains(float(value), values)):
                rule = f"must be in {interval.text}"
                for bound in (interval.low, interval.high):
                    if isinstance(bound, str):
                        rule += f" ({prefix}{bound} = {values[bound]!r})"
                raise InvalidParameter(f"{key}={value!r} is out of range; valid range is {interval.text}", key=key,
                                       value=value, rule=rule)
        if choices is not None and value not in choices:
            listed = ", ".join(map(str, choices))
            raise InvalidParameter(f"{key}={value!r} is not a valid choice; valid choices are {listed}",
                                   key=key, value=value, rule=f"must be one of {listed}")
