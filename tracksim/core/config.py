"""Configuration as declarative data: the base of every table of a scenario or vehicle file, and how a field
declares its type and range in one annotation.

A :class:`Table` is an immutable pydantic model that refuses unknown keys (the error lists the valid ones) and takes
its field docstrings as descriptions (``tracksim schema``, the generated reference). A field's range is one
annotation, :class:`~tracksim_controllers.params.Within` (``Annotated[float, Within("(0, 0.01] s")]``, written
``real("(0, 0.01] s")`` for short), an interval as in mathematics with a unit: the same annotation the controllers'
gains and tracksim's soils and materials carry on their frozen-dataclass fields, checked there by
:func:`tracksim_controllers.params.check_parameters`. A table's ranges are checked once when a file is loaded;
runtime classes that take a table do not check it again. :func:`rule_error` reports a rule across fields at the key
that breaks it; :func:`tagged` makes a union of tables told apart by a ``kind``/``shape`` key.
"""

from __future__ import annotations

import inspect
import re
import typing
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, TypeAlias, Union

from pydantic import AllowInfNan, BaseModel, ConfigDict, Discriminator, Strict, Tag, model_validator
from pydantic_core import PydanticCustomError

from tracksim_controllers.params import Interval, Within

__all__ = ["MAX_COORDINATE_M", "NO_VALUE", "XY", "Angle", "Boolean", "Coordinate", "Pose", "Table", "Text", "Within",
           "attribute_docs", "integer", "per_axis", "real", "rule_error", "tagged"]


def real(interval: str | Interval | None = None) -> Any:
    """``Annotated[float, Within(interval)]``: a number (an integer is accepted) in ``interval``; ±inf only if the
    interval includes it, never NaN. Without an interval: any finite number."""
    if interval is None:
        return Annotated[float, Strict(), AllowInfNan(False)]
    return Annotated[float, Within(interval)]


def integer(interval: str) -> Any:
    """``Annotated[int, Within(interval)]``: an integer (not a bool, not a float) in ``interval``."""
    return Annotated[int, Within(interval)]


Boolean = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]

#: Coordinates beyond this [m] are rejected (UTM northings are < 1e7 m); larger ones overflow the path maths.
MAX_COORDINATE_M = 1e7
#: A world coordinate x or y [m].
if TYPE_CHECKING:   # mypy cannot evaluate real(); a coordinate is a float
    Coordinate: TypeAlias = float
else:
    Coordinate = real("[-1e7, 1e7] m")
#: A point (x, y) [m].
XY = tuple[Coordinate, Coordinate]
#: An angle in the plane, a yaw or a direction [rad]; beyond ±2π it is almost certainly degrees written as radians.
Angle = real("[-2π, 2π] rad")
#: A pose [x_m, y_m, yaw_rad].
Pose = tuple[Coordinate, Coordinate, Angle]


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
                    # the key that selects this table in a union: a kind/shape with one literal value
                    selector = next((n for n in ("kind", "shape") if n in cls.model_fields
                                     and len(typing.get_args(cls.model_fields[n].annotation)) == 1), None)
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


def attribute_docs(cls: type) -> dict[str, str]:
    """``name: text`` of the "Attributes:" section of a class docstring (continuation lines joined): the
    descriptions of a table generated from a dataclass's fields."""
    docs: dict[str, str] = {}
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" not in doc:
        return docs
    name = None
    for line in doc.split("Attributes:", 1)[1].splitlines():
        match = re.match(r"\s{4}(\w+): (.*)", line)
        if match:
            name, docs[match.group(1)] = match.group(1), match.group(2)
        elif name and line.startswith(" " * 8):
            docs[name] += " " + line.strip()
        elif line.strip():
            break
    return docs
