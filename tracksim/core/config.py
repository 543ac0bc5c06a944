"""Configuration as declarative data: the base of every table of a scenario or vehicle file, and how a field
declares its type and range in one annotation.

A :class:`Table` is an immutable pydantic model that refuses unknown keys (the error lists the valid ones) and takes
its field docstrings as descriptions (``tracksim schema``, the generated reference). A field's range is one
annotation, ``real("(0, 0.01] s")``, an interval as in mathematics with a unit (the same
:class:`tracksim_controllers.params.Interval` the controllers' parameters use), checked once when a file is loaded;
runtime classes that take a table do not check it again. :func:`rule_error` reports a rule across fields at the key
that breaks it; :func:`tagged` makes a union of tables told apart by a ``kind``/``shape`` key.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Union

from pydantic import AllowInfNan, BaseModel, ConfigDict, Discriminator, Strict, Tag, model_validator
from pydantic_core import PydanticCustomError, core_schema

from tracksim_controllers.params import Interval

__all__ = ["NO_VALUE", "Boolean", "Table", "Text", "Within", "integer", "per_axis", "real", "rule_error", "tagged"]


class Within:
    """Annotation: the value must lie in an interval such as ``"(0, 0.01] s"`` (also its error message and its
    JSON Schema bounds)."""

    def __init__(self, interval: str | Interval) -> None:
        self.interval = interval if isinstance(interval, Interval) else Interval(interval)

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(self._check, handler(source))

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
            raise PydanticCustomError("out_of_range", "must be in {interval}", {"interval": self.interval.text})
        return value


def real(interval: str | Interval | None = None) -> Any:
    """A number (an integer is accepted) in ``interval``; ±inf only if the interval includes it, never NaN."""
    if interval is None:
        return Annotated[float, Strict(), AllowInfNan(False)]
    within = Within(interval)
    return Annotated[float, Strict(), AllowInfNan(within.interval.allows_infinity()), within]


def integer(interval: str) -> Any:
    """An integer (not a bool, not a float) in ``interval``."""
    return Annotated[int, Strict(), Within(interval)]


Boolean = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]


#: ``rule_error(..., value=NO_VALUE)``: the error has no value to show (a missing table).
NO_VALUE: Any = object()


def rule_error(key: str, value: Any, message: str) -> PydanticCustomError:
    """A rule across fields broken at ``key`` (relative to the table; "" = the table itself) by ``value``."""
    ctx = {"key": key, "message": message}
    if value is not NO_VALUE:
        ctx["value"] = value
    return PydanticCustomError("rule", "{message}", ctx)


class Table(BaseModel):
    """A TOML table: immutable, no unknown key (the error lists the valid ones), docstrings as descriptions."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)
    #: What an unknown key is called in the error ("unknown material" for [materials]).
    unknown_key: ClassVar[str] = "unknown key"

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            valid = [f.alias or name for name, f in cls.model_fields.items()]
            for key, value in data.items():
                if key not in valid:
                    selector = next((n for n in ("kind", "shape") if n in cls.model_fields), None)
                    where = f' (not used by {selector} = "{cls.model_fields[selector].default}")' if selector else ""
                    raise rule_error(key, value, f"{cls.unknown_key}{where}; valid keys: {', '.join(valid)}")
        return data


def tagged(*models: type[Table], selector: str) -> Any:
    """A union of ``models`` told apart by their ``selector`` key (each model's Literal default)."""
    return Annotated[Union[tuple(Annotated[m, Tag(m.model_fields[selector].default)] for m in models)],  # noqa: UP007
                     Discriminator(selector)]


def per_axis(item: Any) -> Any:
    """One value for both axes, or an [x, y] pair."""
    return Annotated[Union[Annotated[item, Tag("one")], Annotated[tuple[item, item], Tag("pair")]],  # noqa: UP007
                     Discriminator(lambda value: "pair" if isinstance(value, list | tuple) else "one")]
