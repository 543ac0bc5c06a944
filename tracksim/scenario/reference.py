"""The scenario-file reference in Markdown, generated from the schema (:mod:`.schema`), and its place in the docs.

Every table of a scenario file becomes one section with one row per key: type, range or choices, unit, default and
the field's docstring. The walk reads only the pydantic models (field annotations, their :class:`.schema.Within`
intervals, ``Literal`` choices, discriminated unions of tables, defaults and descriptions), so a key added to the
schema appears here without a change to this module. Sections follow the file: a union of tables selected by a
``kind``/``shape`` key gives one section per variant; a tuple of tables gives an array-of-tables section
(``[[terrain.features]]``); sibling keys of one and the same table type (the materials) give one
``[table.<name>]`` section listing the names.

``tracksim schema --markdown`` prints the reference; ``--readme docs/reference/scenario.md`` (``make
readme-reference``) rewrites the part of that page between :data:`BEGIN_MARKER` and :data:`END_MARKER`, and
``tests/test_schema_reference.py`` fails when the page and the schema disagree.
"""

from __future__ import annotations

import math
import re
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Discriminator, Tag
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from tracksim.scenario.schema import ScenarioFile, Within

__all__ = ["BEGIN_MARKER", "END_MARKER", "scenario_reference", "update_readme", "vehicle_reference",
           "with_reference"]

BEGIN_MARKER = ("<!-- scenario-reference: begin (generated from tracksim/scenario/schema.py by "
                "`make readme-reference`; edit the schema, not this part) -->")
END_MARKER = "<!-- scenario-reference: end -->"

#: Unit of a key without an interval unit, from its name's suffix (config keys carry their unit: ``_m``, ``_s``…).
_SUFFIX_UNITS = {"_m": "m", "_rad": "rad", "_s": "s", "_hz": "Hz", "_mps": "m/s", "_radps": "rad/s", "_pa": "Pa"}


@dataclass
class _Section:
    """One table of the file: its dotted key path, the variant it describes, its model and its rows."""

    header: str
    model: type[BaseModel]
    variant: str = ""
    names: tuple[str, ...] = ()
    array: bool = False
    rows: list[tuple[str, ...]] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------------------------
# Reading annotations


def _strip(annotation: Any) -> tuple[Any, list[Any]]:
    """The bare type under ``Annotated`` layers and the metadata collected from them."""
    metadata: list[Any] = []
    while typing.get_origin(annotation) is typing.Annotated:
        metadata.extend(annotation.__metadata__)
        annotation = annotation.__origin__
    return annotation, metadata


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def _without_none(annotation: Any) -> tuple[Any, bool]:
    """``X | None`` → (X, True); anything else → (it, False)."""
    bare, metadata = _strip(annotation)
    if _is_union(bare):
        args = [a for a in typing.get_args(bare) if a is not type(None)]
        if len(args) < len(typing.get_args(bare)):
            rest = args[0] if len(args) == 1 else typing.Union[tuple(args)]  # noqa: UP007
            return (typing.Annotated[rest, *metadata] if metadata else rest), True
    return annotation, False


def _is_table(annotation: Any) -> bool:
    bare, _ = _strip(annotation)
    return isinstance(bare, type) and issubclass(bare, BaseModel)


def _variants(annotation: Any) -> list[tuple[str, type[BaseModel]]] | None:
    """(tag, model) of each member of a union of tables (tags from the selector key or ``Tag``), else None."""
    bare, _ = _strip(annotation)
    if not _is_union(bare):
        return None
    out = []
    for member in typing.get_args(bare):
        model, metadata = _strip(member)
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        tag = next((m.tag for m in metadata if isinstance(m, Tag)), model.__name__)
        out.append((tag, model))
    return out


def _selector(annotation: Any, variants: list[tuple[str, type[BaseModel]]]) -> str | None:
    """The key that selects the variant (``kind``, ``shape``) when it is a field of every variant, else None."""
    _, metadata = _strip(annotation)
    discriminator = next((m.discriminator for m in metadata if isinstance(m, Discriminator)), None)
    if isinstance(discriminator, str) and all(discriminator in model.model_fields for _, model in variants):
        return discriminator
    return None


def _item_type(annotation: Any) -> Any | None:
    """X of ``tuple[X, ...]``, else None."""
    bare, _ = _strip(annotation)
    args = typing.get_args(bare)
    if typing.get_origin(bare) is tuple and len(args) == 2 and args[1] is Ellipsis:
        return args[0]
    return None


def _number(value: float) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:g}"


def _type_text(annotation: Any) -> str:
    """What a value looks like: ``number``, ``integer``, ``[number, number]``, ``array of table``, …"""
    annotation, optional = _without_none(annotation)
    bare, _ = _strip(annotation)
    if _variants(annotation) is not None or _is_table(annotation):
        return "table"
    if _is_union(bare):
        return " or ".join(dict.fromkeys(_type_text(a) for a in typing.get_args(bare)))
    if typing.get_origin(bare) is typing.Literal:
        kinds = {type(v) for v in typing.get_args(bare)}
        return _type_text(kinds.pop()) if len(kinds) == 1 else "value"
    item = _item_type(bare)
    if item is not None:
        return f"array of {_type_text(item)}"
    if typing.get_origin(bare) is tuple:
        return "[" + ", ".join(_type_text(a) for a in typing.get_args(bare)) + "]"
    if typing.get_origin(bare) is dict:
        return f"table of {_type_text(typing.get_args(bare)[1])}"
    names = {float: "number", int: "integer", bool: "boolean", str: "string"}
    return names.get(bare, getattr(bare, "__name__", str(bare)))


def _intervals(annotation: Any) -> Iterator[Within]:
    """Every :class:`Within` annotation inside ``annotation`` (through unions, tuples and ``Annotated``)."""
    bare, metadata = _strip(annotation)
    yield from (m for m in metadata if isinstance(m, Within))
    if not (isinstance(bare, type) and issubclass(bare, BaseModel)):
        for arg in typing.get_args(bare):
            if arg is not Ellipsis and typing.get_origin(bare) is not typing.Literal:
                yield from _intervals(arg)


def _choices(annotation: Any) -> tuple[Any, ...]:
    bare, _ = _strip(_without_none(annotation)[0])
    if typing.get_origin(bare) is typing.Literal:
        return typing.get_args(bare)
    if _is_union(bare):
        return tuple(c for a in typing.get_args(bare) for c in _choices(a))
    return ()


def _constraints(info: FieldInfo) -> list[str]:
    """Constraints pydantic keeps on the field (``pattern``, item counts, bounds)."""
    out = []
    for m in info.metadata:
        for name, text in (("pattern", "pattern `{}`"), ("min_length", "at least {} item(s)"),
                           ("max_length", "at most {} item(s)"), ("ge", "≥ {}"), ("gt", "> {}"), ("le", "≤ {}"),
                           ("lt", "< {}")):
            value = getattr(m, name, None)
            if value is not None:
                out.append(text.format(value))
    return out


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float | int):
        return _number(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    return str(value)


def _default(info: FieldInfo) -> str:
    if info.default_factory is not None:
        if _is_table(info.annotation):
            return "(table defaults)"
        return _literal(info.get_default(call_default_factory=True))
    if info.default is PydanticUndefined:
        return "required"
    if info.default is None:
        return "unset"
    return _literal(info.default)


def _unit(key: str, intervals: list[Within]) -> str:
    units = list(dict.fromkeys(w.interval.unit for w in intervals if w.interval.unit))
    if units:
        return ", ".join(units)
    return next((unit for suffix, unit in _SUFFIX_UNITS.items() if key.endswith(suffix)), "")


def _range(annotation: Any, info: FieldInfo) -> str:
    choices = _choices(annotation)
    if choices:
        return ", ".join(f"`{_literal(c)}`" for c in choices)
    texts = list(dict.fromkeys(w.interval.text[: len(w.interval.text) - len(w.interval.unit)].strip()
                               for w in _intervals(annotation)))
    return "; ".join([" × ".join(texts), *_constraints(info)] if texts else _constraints(info))


def _cell(text: str) -> str:
    """Text for one table cell: one line, ``|`` escaped, ``<`` outside code spans escaped (not an HTML tag)."""
    parts = re.split(r"(`+[^`]*`+)", " ".join(text.split()).replace("|", "\\|"))
    return "".join(p if p.startswith("`") else p.replace("<", "&lt;") for p in parts)


# ---------------------------------------------------------------------------------------------------------------
# Walking the models


def _key(name: str, info: FieldInfo) -> str:
    return info.alias or name


def _annotation(info: FieldInfo) -> Any:
    """The field's type with the metadata pydantic moved off it (intervals, discriminators) put back."""
    return typing.Annotated[info.annotation, *info.metadata] if info.metadata else info.annotation


def _fields(model: type[BaseModel], selector: str | None) -> list[tuple[str, FieldInfo]]:
    """The fields in declaration order, the variant's selector key first."""
    items = list(model.model_fields.items())
    return sorted(items, key=lambda item: item[0] != selector) if selector else items


@dataclass(frozen=True)
class _Child:
    """A table below the current one, walked after its parent's section."""

    model: type[BaseModel]
    path: str
    variant: str = ""
    selector: str | None = None
    array: bool = False
    names: tuple[str, ...] = ()


def _sections(root: _Child, seen: set[tuple[str, type]]) -> Iterator[_Section]:
    """The section of ``root`` (its path a dotted key, "" for the file), then those of the tables below it."""
    if (root.path, root.model) in seen:  # a table shared by several variants (the features of every terrain kind)
        return
    seen.add((root.path, root.model))
    section = _Section(root.path, root.model, root.variant, root.names, root.array)
    children: list[_Child] = []
    grouped = _same_table_groups(root.model)
    for name, info in _fields(root.model, root.selector):
        key = _key(name, info)
        if name in grouped:
            group = grouped[name]
            if group is not None:  # the group's first key stands for all of them
                names, table = group
                path = _join(root.path, "<name>")
                section.rows.append(("`<name>`", "table", ", ".join(f"`{n}`" for n in names), "", "unset",
                                     _cell(f"One [{path}] table per name; see below.")))
                children.append(_Child(table, path, names=names))
            continue
        annotation, _ = _without_none(_annotation(info))
        path = _join(root.path, key)
        item = _item_type(annotation)
        array = item is not None and (_is_table(item) or _variants(item) is not None)
        target = item if array else annotation
        variants = _variants(target)
        if variants is None and not _is_table(target):
            default = _default(info)
            section.rows.append((f"`{key}`", _type_text(annotation), _cell(_range(annotation, info)),
                                 _unit(key, list(_intervals(annotation))),
                                 default if default in ("required", "unset") else f"`{default}`",
                                 _cell(info.description or "")))
            continue
        choices = ""
        if variants is None:
            children.append(_Child(_strip(target)[0], path, array=array))
        else:
            selector = _selector(target, variants)
            tags = ", ".join(f"`{_literal(tag)}`" for tag, _ in variants)
            choices = f"by `{selector}`: {tags}" if selector else tags
            for tag, model in variants:
                variant = f'{selector} = "{tag}"' if selector else f"({tag})"
                children.append(_Child(model, path, variant, selector, array))
        section.rows.append((f"`{key}`", "array of tables" if array else "table", choices, "", _default(info),
                             _cell(info.description or "")))
    extra = _extra_table(root.model)
    if extra is not None:  # a table that also takes keys of any other name (the plug-in controllers)
        path = _join(root.path, "<name>")
        section.rows.append(("`<name>`", "table", "any other name", "", "unset",
                             _cell(f"One [{path}] table per name; see below.")))
        children.append(_Child(extra, path))
    yield section
    for child in children:
        yield from _sections(child, seen)


def _same_table_groups(model: type[BaseModel]) -> dict[str, tuple[tuple[str, ...], type[BaseModel]] | None]:
    """Fields of one and the same table type, when more than one key has it (one [table.<name>] section for all).
    The first field of a group maps to (its keys, the table); the others to None."""
    by_table: dict[type, list[str]] = {}
    for name, info in model.model_fields.items():
        annotation, _ = _without_none(info.annotation)
        if _is_table(annotation):
            by_table.setdefault(_strip(annotation)[0], []).append(name)
    out: dict[str, Any] = {}
    for table, names in by_table.items():
        if len(names) > 1:
            out[names[0]] = (tuple(_key(n, model.model_fields[n]) for n in names), table)
            out.update(dict.fromkeys(names[1:]))
    return out


def _extra_table(model: type[BaseModel]) -> type[BaseModel] | None:
    """The table type of the keys a model takes besides its fields (``__pydantic_extra__: dict[str, Table]``)."""
    for cls in model.__mro__:
        annotation = getattr(cls, "__annotations__", {}).get("__pydantic_extra__")
        if annotation is not None:
            value = typing.get_args(annotation)[1] if typing.get_origin(annotation) is dict else None
            return value if _is_table(value) else None
    return None


def _join(header: str, key: str) -> str:
    return f"{header}.{key}" if header else key


def _model_doc(model: type[BaseModel]) -> str:
    return " ".join((model.__doc__ or "").split("\n\n")[0].split())


def _render(section: _Section) -> str:
    if not section.header:
        title = "Top level"
    else:
        title = f"`[[{section.header}]]`" if section.array else f"`[{section.header}]`"
        if section.variant:
            title += f" {section.variant}"
    lines = [f"#### {title}", ""]
    doc = _model_doc(section.model)
    if doc:
        lines += [_cell(doc), ""]
    if section.names:
        lines += ["Names: " + ", ".join(f"`{n}`" for n in section.names) + ".", ""]
    lines += ["| key | type | range or choices | unit | default | description |", "|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in section.rows]
    return "\n".join(lines)


def scenario_reference(root: type[BaseModel] = ScenarioFile) -> str:
    """The Markdown reference of every key of a scenario file (or of another ``root`` table), one section per table
    (see the module docstring); the scenario file's is followed by the vehicle parameter file's."""
    text = "\n\n".join(_render(s) for s in _sections(_Child(root, ""), set())) + "\n"
    return text + "\n" + vehicle_reference() if root is ScenarioFile else text


def vehicle_reference() -> str:
    """The Markdown reference of the vehicle parameter file (``tracksim.physics.vehicle_file``), under a heading."""
    from tracksim.physics.vehicle_file import VehicleFile

    return ("#### The vehicle parameter file\n\n`[plant] vehicle = \"FILE\"` (layout of `models/themis/params.toml`; "
            "also `tracksim validate --vehicle FILE`, `tracksim characterize --vehicle FILE`):\n\n"
            + scenario_reference(VehicleFile).replace("#### ", "#### vehicle file: "))


# ---------------------------------------------------------------------------------------------------------------
# The README section


def with_reference(readme_text: str, reference: str | None = None) -> str:
    """``readme_text`` with the part between the markers replaced by the generated reference.

    Raises:
        ValueError: the markers are missing or out of order.
    """
    begin, end = readme_text.find(BEGIN_MARKER), readme_text.find(END_MARKER)
    if begin < 0 or end < begin:
        raise ValueError(f"the README has no scenario-reference markers ({BEGIN_MARKER!r} … {END_MARKER!r})")
    body = scenario_reference() if reference is None else reference
    return readme_text[: begin + len(BEGIN_MARKER)] + "\n\n" + body + "\n" + readme_text[end:]


def update_readme(path: str | Path) -> bool:
    """Rewrite the generated section of the README at ``path``; whether it changed."""
    from tracksim.output.files import write_text_atomic

    text = Path(path).read_text(encoding="utf-8")
    new = with_reference(text)
    if new != text:
        write_text_atomic(path, new)
    return new != text
