"""Where a planner named in a batch comes from: a built-in name, an installed package's entry point,
or ``module:Class`` from the user's own code.

- built-in names (``pdm``, ``idm``, ...) are ``planner.registry``'s and always win;
- other names are looked up in the entry-point group ``conplan.planners`` of the installed packages
  (``[project.entry-points."conplan.planners"] my-planner = "my_pkg.planners:MyPlanner"``);
- ``my_pkg.planners:MyPlanner`` imports the module and takes the attribute: a class or any callable
  that returns a planner, called with the spec's keyword options.

A module that Python cannot import as it is is looked for in the current directory, as ``python -m``
would. The folder a module was imported from is kept with the spec (``import_path``), so that worker
processes, Ray workers and a later ``report`` or ``render`` import the same module from wherever they
run (a cluster needs the same path, as it needs the scenario cache).
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
from collections.abc import Callable
from importlib import metadata

ENTRY_POINT_GROUP = "conplan.planners"
_MODULE_REF = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


class PlannerNotFound(ValueError):
    """A planner name or reference that leads to nothing: what was looked for and why it failed."""


def is_module_reference(name: str) -> bool:
    """Whether ``name`` has the form ``package.module:Attribute``."""
    return bool(_MODULE_REF.match(name))


def entry_point_planners() -> dict[str, metadata.EntryPoint]:
    """The planners that installed packages register in the group ``conplan.planners``, by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _import_module(module_name: str, import_path: str):
    """The module, imported as it is, else from ``import_path``, else from the current directory."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        top = module_name.split(".")[0]
        if exc.name is None or exc.name.split(".")[0] != top:
            raise  # the module was found but something it imports was not
        for folder in dict.fromkeys(p for p in (import_path, os.getcwd()) if p):
            if folder not in sys.path:
                sys.path.insert(0, folder)
                importlib.invalidate_caches()
                try:
                    return importlib.import_module(module_name)
                except ModuleNotFoundError as again:
                    if again.name is None or again.name.split(".")[0] != top:
                        raise
                    sys.path.remove(folder)
        raise


def import_root(module) -> str:
    """The folder on sys.path that ``module`` was imported from ('' when it has no file)."""
    path = getattr(module, "__file__", None)
    if not path:
        return ""
    folder = os.path.dirname(os.path.abspath(path))
    depth = module.__name__.count(".") + (os.path.basename(path) == "__init__.py")
    for _ in range(depth):
        folder = os.path.dirname(folder)
    return folder


def resolve_reference(reference: str, import_path: str = "") -> tuple[Callable, str]:
    """The factory that ``module:Attribute`` names and the folder its module came from."""
    module_name, _, attribute = reference.partition(":")
    try:
        module = _import_module(module_name, import_path)
    except ImportError as exc:
        raise PlannerNotFound(f"cannot import module {module_name!r} (looked on sys.path"
                              f"{', in ' + import_path if import_path else ''} and in the current "
                              f"directory {os.getcwd()}): {exc}") from exc
    factory = module
    for part in attribute.split("."):
        if not hasattr(factory, part):
            raise PlannerNotFound(f"module {module_name!r} ({getattr(module, '__file__', '?')}) has no "
                                  f"attribute {attribute!r}")
        factory = getattr(factory, part)
    if not callable(factory):
        raise PlannerNotFound(f"{reference} is a {type(factory).__name__}, not a class or function that makes a planner")
    return factory, import_root(module)


def resolve_planner(name: str, import_path: str = "") -> tuple[Callable, str]:
    """The factory of a planner name (built-in, entry point or ``module:Attribute``) and the folder
    its module was imported from ('' for built-ins and installed packages)."""
    from planner.registry import PLANNERS

    if name in PLANNERS:
        return PLANNERS[name], ""
    if is_module_reference(name):
        return resolve_reference(name, import_path)
    found = entry_point_planners()
    if name not in found:
        known = ", ".join([*PLANNERS, *sorted(found)])
        raise PlannerNotFound(f"unknown planner {name!r}: not built in, not an entry point of "
                              f"{ENTRY_POINT_GROUP!r} ({known}), and not of the form module:Class")
    try:
        return found[name].load(), ""
    except (ImportError, AttributeError) as exc:
        raise PlannerNotFound(f"the entry point {name} = {found[name].value} of {ENTRY_POINT_GROUP!r} "
                              f"does not load: {exc}") from exc


DETERMINISTIC_BUILTINS = frozenset({"expert", "constant-velocity", "idm", "pdm", "learned"})
"""Built-in planners whose plans depend on the scene alone (the learned planner picks its most
probable candidate with one torch thread)."""


def is_deterministic(name: str, import_path: str = "") -> bool:
    """Whether a planner's plans depend on its scenes alone, not on the episode's seed: the built-in
    ones, and planners of one's own whose class (or factory) says ``deterministic = True``."""
    if name in DETERMINISTIC_BUILTINS:
        return True
    factory, _ = resolve_planner(name, import_path)
    return getattr(factory, "deterministic", False) is True


def make_planner(name: str, options: dict, import_path: str = ""):
    """A new planner: the factory of ``name`` called with ``options``, checked to be a planner
    (``reset(scenario, recording)`` and ``plan(scene)``); ValueError naming what is wrong."""
    from planner.registry import PLANNERS

    factory, _ = resolve_planner(name, import_path)
    if name in PLANNERS:
        return factory(**options)
    try:
        inspect.signature(factory).bind(**options)
    except TypeError as exc:
        raise ValueError(f"planner {name!r}: {exc}") from exc
    except ValueError:  # a builtin without a signature: let the call say what it takes
        pass
    planner = factory(**options)
    missing = [m for m in ("reset", "plan") if not callable(getattr(planner, m, None))]
    if missing:
        raise ValueError(f"planner {name!r} made a {type(planner).__name__} without "
                         f"{' and '.join(missing)}(): a planner needs reset(scenario, recording) and plan(scene) -> Plan")
    return planner
