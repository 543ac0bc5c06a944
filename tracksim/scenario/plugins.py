"""Plug-in controllers: a user's class named ``module:Class``, or an installed package's under an entry point.

A scenario table ``[controllers.<name>]`` that is not a built-in (``tracksim_controllers.CONTROLLER_NAMES``) names
a class, ``class = "my_pkg.pure_pursuit:PurePursuit"``, importable from the working directory or ``sys.path``; its
other keys are the constructor's keyword arguments. Without ``class``, ``<name>`` is looked up among the entry
points of group ``tracksim.controllers`` (``importlib.metadata``), which installed packages declare in their
``pyproject.toml``::

    [project.entry-points."tracksim.controllers"]
    pp = "my_pkg.pure_pursuit:PurePursuit"

A built-in name always means the built-in.

The class satisfies the controller protocol (``tracksim_controllers.types.Controller``): ``reset()`` and
``compute(observation, path, dt_s) -> Command``; ``diagnostics() -> dict[str, float]`` is optional (its values are
recorded like the built-ins'). Gauge: a constructor with a parameter named ``gauge_m`` receives the track gauge the
closed loop splits (v, ω) with [m] (the vehicle's, or the kinematic plant's ``gauge_m``); the scenario cannot set it.

Everything is checked once, when the scenario is loaded, before anything runs: the import, the class, the
protocol, each keyword argument against ``inspect.signature`` of the constructor, and one trial construction (a
constructor that raises is a bad value). Each problem is a :class:`PluginError` naming the key. A run builds its
controller from the ``"module:Class"`` text and the keyword arguments, so process-pool and Ray workers import the
class themselves, with the directory that was the working directory at load time on their ``sys.path``.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
from collections.abc import Mapping
from importlib import metadata
from typing import Any

__all__ = ["ENTRY_POINT_GROUP", "CLASS_REF", "PluginError", "checked_class", "construct", "installed_controllers",
           "search_path", "trial_construct"]

#: The entry-point group installed packages register controllers under.
ENTRY_POINT_GROUP = "tracksim.controllers"
#: ``module.path:Class`` (an attribute path such as ``Outer.Inner`` after the colon is allowed).
CLASS_REF = r"^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*$"
#: The constructor parameter through which a plug-in receives the track gauge [m].
GAUGE_PARAMETER = "gauge_m"


class PluginError(ValueError):
    """A plug-in controller that cannot be used.

    Attributes:
        key: Key of the controller's table at fault ("class", a keyword argument), or "" for the table.
        value: The offending value.
        message: What is wrong.
    """

    def __init__(self, key: str, value: Any, message: str) -> None:
        super().__init__(message)
        self.key, self.value, self.message = key, value, " ".join(message.split())


def installed_controllers() -> dict[str, str]:
    """``name → "module:Class"`` of every entry point in group :data:`ENTRY_POINT_GROUP`."""
    return {ep.name: ep.value.split("[")[0].strip() for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _on_path(directory: str | None) -> None:
    if directory and directory not in sys.path:
        sys.path.insert(0, directory)  # as `python -m` puts the working directory first


def _import(ref: str, search_path: str | None) -> Any:
    module_name, _, attribute = ref.partition(":")
    _on_path(search_path)
    try:
        target: Any = importlib.import_module(module_name)
    except Exception as exc:  # ImportError, SyntaxError, or whatever the module raised while importing
        where = f" (searched the working directory {search_path} and sys.path)" if isinstance(exc, ImportError) \
            else ""
        raise PluginError("class", ref, f"cannot import module {module_name}: {type(exc).__name__}: {exc}{where}") \
            from None
    for part in attribute.split("."):
        if not hasattr(target, part):
            file = getattr(importlib.import_module(module_name), "__file__", None) or module_name
            raise PluginError("class", ref, f"module {module_name} ({file}) has no {attribute}")
        target = getattr(target, part)
    return target


def _protocol_problem(cls: type[Any]) -> str | None:
    """What keeps ``cls`` from being a controller (``tracksim_controllers.types.Controller``), or None."""
    for method in ("reset", "compute"):
        if not callable(getattr(cls, method, None)):
            return f"{cls.__name__} is not a controller: it has no {method}() method (a controller has reset() " \
                   f"and compute(observation, path, dt_s) -> Command; see tracksim_controllers.types.Controller)"
    try:
        inspect.signature(cls.compute).bind(None, None, None, None)  # self, observation, path, dt_s
    except TypeError:
        return f"{cls.__name__}.compute{inspect.signature(cls.compute)} does not take (observation, path, dt_s)"
    except ValueError:  # no signature to inspect (a builtin): accepted, a wrong one fails in the run
        pass
    if hasattr(cls, "diagnostics") and not callable(cls.diagnostics):
        return f"{cls.__name__}.diagnostics is not a method"
    return None


def checked_class(ref: str, search_path: str | None) -> type:
    """The class that ``"module:Class"`` names, imported with ``search_path`` on ``sys.path``.

    Raises:
        PluginError: at key ``class`` for an import error, a missing attribute, a non-class or a class that does not
            satisfy the controller protocol.
    """
    if not re.fullmatch(CLASS_REF, ref):
        raise PluginError("class", ref, 'must be "module:Class" (e.g. "my_pkg.pure_pursuit:PurePursuit")')
    cls = _import(ref, search_path)
    if not isinstance(cls, type):
        raise PluginError("class", ref, f"{ref.partition(':')[2]} is a {type(cls).__name__}, not a class")
    problem = _protocol_problem(cls)
    if problem:
        raise PluginError("class", ref, problem)
    return cls


def _parameters(cls: type) -> tuple[dict[str, inspect.Parameter], bool]:
    """The constructor's keyword-capable parameters, and whether it also takes ``**kwargs``."""
    try:
        signature = inspect.signature(cls)
    except (TypeError, ValueError):  # no signature to inspect: anything goes, construction decides
        return {}, True
    keyword_kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    named = {n: p for n, p in signature.parameters.items() if p.kind in keyword_kinds}
    return named, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values())


def _arguments(cls: type, kwargs: Mapping[str, Any], gauge_m: float) -> dict[str, Any]:
    named, var_keyword = _parameters(cls)
    for key, value in kwargs.items():
        if key == GAUGE_PARAMETER:
            raise PluginError(key, value, "the track gauge is the plant's (the vehicle's, or plant.gauge_m); a "
                                          "plug-in receives it when its constructor has a gauge_m parameter")
        if key not in named and not var_keyword:
            valid = ", ".join(n for n in named if n != GAUGE_PARAMETER) or "none"
            raise PluginError(key, value, f"{cls.__name__}() takes no keyword argument {key!r}; it takes: {valid}")
    arguments = dict(kwargs)
    if GAUGE_PARAMETER in named:
        arguments[GAUGE_PARAMETER] = gauge_m
    return arguments


def construct(ref: str, kwargs: Mapping[str, Any], gauge_m: float, search_path: str | None = None) -> Any:
    """A fresh controller: the class ``ref`` built with ``kwargs`` (and ``gauge_m`` [m] if it takes one)."""
    cls = checked_class(ref, search_path)
    return cls(**_arguments(cls, kwargs, gauge_m))


def trial_construct(ref: str, kwargs: Mapping[str, Any], gauge_m: float, search_path: str | None) -> None:
    """Check a plug-in completely by building it once (see the module docstring).

    Raises:
        PluginError: naming the key at fault; a constructor that raises names the keyword argument its message
            names (or ``InvalidParameter.key``), else the table.
    """
    cls = checked_class(ref, search_path)
    arguments = _arguments(cls, kwargs, gauge_m)
    try:
        cls(**arguments)
    except Exception as exc:
        key = getattr(exc, "key", "") if getattr(exc, "key", "") in kwargs else ""
        if not key:
            named = [k for k in kwargs if re.search(rf"\b{re.escape(k)}\b", str(exc))]
            key = named[0] if len(named) == 1 else ""
        value = kwargs[key] if key else dict(kwargs)
        raise PluginError(key, value, f"{cls.__name__}() raised {type(exc).__name__}: {exc}") from None


def search_path() -> str:
    """The directory plug-in modules are imported from besides ``sys.path``: the working directory."""
    return os.getcwd()
