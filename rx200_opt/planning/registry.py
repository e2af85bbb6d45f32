"""Planners by name: the project's, OMPL's, registered ones, installed plugins and ``module:Class`` names.

:func:`make_planner` turns the ``planner`` argument of :func:`~rx200_opt.planning.plan` (and a sweep
file's ``name``) into a :class:`~rx200_opt.planning.base.Planner`. A name is, in this order:

- ``"ompl:NAME"``: OMPL's geometric planner ``NAME`` (:class:`~rx200_opt.planning.ompl_planners.OMPLPlanner`);
- a registered name: the project's ``"rrt"``, ``"rrt_connect"`` and their compiled ``"rrt_compiled"``
  and ``"rrt_connect_compiled"``, and any class given to
  :func:`register_planner` in this process;
- an installed plugin: an entry point of the group :data:`ENTRY_POINT_GROUP` (``rx200_opt.planners``)
  whose name is the planner's and whose value is ``"module:Class"``, declared by a package in its
  ``pyproject.toml``::

      [project.entry-points."rx200_opt.planners"]
      greedy_connect = "my_planners.greedy:GreedyConnect"

- ``"module:Class"``: the class ``Class`` (a dotted path inside the module is fine) of the importable
  module ``module``, imported on first use.

Whatever the name, the class must subclass :class:`~rx200_opt.planning.base.Planner`; its constructor's
keyword arguments are the planner's options.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import threading
from importlib import metadata

from rx200_opt.errors import InputError, PlannerPluginError, RX200Error
from rx200_opt.planning.base import Planner
from rx200_opt.planning.compiled import CompiledRRT, CompiledRRTConnect
from rx200_opt.planning.ompl_planners import OMPLPlanner, available_ompl_planners
from rx200_opt.planning.options import PLAN_OPTIONS
from rx200_opt.planning.rrt import RRT, RRTConnect

#: The entry-point group installed packages declare their planners in.
ENTRY_POINT_GROUP = "rx200_opt.planners"

_BUILTIN: dict[str, type[Planner]] = {p.name: p for p in (RRT, RRTConnect, CompiledRRT, CompiledRRTConnect)}
_registered: dict[str, type[Planner]] = dict(_BUILTIN)
_lock = threading.Lock()


def _check_class(cls: object, planner: str) -> type[Planner]:
    """``cls`` if it is a Planner subclass with a ``solve``; PlannerPluginError naming ``planner`` otherwise."""
    if not (isinstance(cls, type) and issubclass(cls, Planner)):
        raise PlannerPluginError(
            f"planner {planner!r} is {cls!r}, not a subclass of rx200_opt.planning.Planner; subclass Planner "
            "(or RRT / RRTConnect) and implement solve(problem, motion, rng, budget)",
            planner,
        )
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise PlannerPluginError(f"planner {planner!r} ({cls.__qualname__}) does not implement {missing}", planner)
    return cls


def register_planner(name: str, cls: type[Planner], *, replace: bool = False) -> None:
    """Make ``cls`` available to ``plan()`` and sweeps as ``name`` (in this process).

    Args:
        name: The planner's name: letters, digits, ``_``, ``-`` and ``.``, not an ``ompl:`` name.
        cls: A subclass of :class:`~rx200_opt.planning.base.Planner`.
        replace: Replace a class registered under ``name`` before (never one of the project's).

    Raises:
        InputError: A bad name, or one taken (by the project's planners, or by another class
            without ``replace``).
        PlannerPluginError: ``cls`` is not a Planner subclass (or leaves ``solve`` abstract).
    """
    if not isinstance(name, str) or not name or ":" in name or not all(c.isalnum() or c in "_-." for c in name):
        raise InputError(
            f"planner name must be a non-empty string of letters, digits, '_', '-' and '.', got {name!r} "
            "(':' marks 'ompl:NAME' and 'module:Class' names)"
        )
    cls = _check_class(cls, name)
    with _lock:
        if name in _BUILTIN and _BUILTIN[name] is not cls:
            raise InputError(f"planner name {name!r} is the project's; register yours under another name")
        if name in _registered and _registered[name] is not cls and not replace:
            raise InputError(
                f"planner name {name!r} is registered to {_registered[name].__qualname__} already; "
                "pass replace=True to replace it"
            )
        _registered[name] = cls


def _entry_point(name: str) -> type[Planner] | None:
    """The class of the installed plugin ``name`` (None when no package declares one)."""
    found = [ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        return None
    try:
        cls = found[0].load()
    except Exception as exc:
        raise PlannerPluginError(
            f"planner {name!r}: its entry point {found[0].value!r} (group {ENTRY_POINT_GROUP}) does not load: "
            f"{type(exc).__name__}: {exc}",
            name,
        ) from exc
    return _check_class(cls, name)


def _import_class(spec: str) -> type[Planner]:
    """The class a ``"module:Class"`` name points to."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise PlannerPluginError(f"planner {spec!r} must be 'module:Class' (both parts non-empty)", spec)
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise PlannerPluginError(
            f"planner {spec!r}: no module named {exc.name!r} (is it installed, or its directory on sys.path?)", spec
        ) from exc
    except Exception as exc:
        raise PlannerPluginError(f"planner {spec!r}: importing {module_name!r} raised {type(exc).__name__}: {exc}",
                                 spec) from exc  # fmt: skip
    obj: object = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PlannerPluginError(f"planner {spec!r}: module {module_name!r} has no {attr!r}", spec)
        obj = getattr(obj, part)
    return _check_class(obj, spec)


def planner_class(planner: str) -> type[Planner]:
    """The Planner class a name (not an ``ompl:`` one) stands for; see the module docstring.

    Raises:
        InputError: Not a string, or an unknown plain name (the message lists the valid ones).
        PlannerPluginError: A plugin that does not load or is not a Planner.
    """
    if not isinstance(planner, str):
        raise InputError(f"planner must be a name such as 'rrt_connect' or 'ompl:RRTConnect', got {planner!r}")
    cls = _registered.get(planner)
    if cls is not None:
        return cls
    if ":" in planner:
        return _import_class(planner)
    cls = _entry_point(planner)
    if cls is None:
        raise InputError(f"unknown planner {planner!r}; valid: {', '.join(planner_names())}, or 'module:Class'")
    return cls


def planner_names() -> list[str]:
    """Names ``plan()`` accepts: registered ones, installed plugins and ``ompl:NAME`` for OMPL's."""
    plugins = sorted({ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)} - set(_registered))
    return [*_registered, *plugins, *(f"ompl:{n}" for n in available_ompl_planners())]


@functools.lru_cache(maxsize=64)
def _options_of(cls: type) -> tuple[str, ...] | None:
    """The keyword options ``cls``'s constructor takes (None: any, it has ``**kwargs``)."""
    params = inspect.signature(getattr(cls, "__init__")).parameters  # noqa: B009  (mypy: __init__ of a type)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return None
    return tuple(p for p in params if p not in ("self", "name"))


def make_planner(planner: str, **options) -> Planner:
    """Construct a planner by name with its options.

    Raises:
        InputError: Unknown planner name (the message lists the valid ones) or option.
        PlannerPluginError: A plugin that does not load, is not a Planner, or whose constructor
            raised something other than a library error.
    """
    cls: type[Planner]
    args: tuple[str, ...]
    if isinstance(planner, str) and planner.startswith("ompl:"):
        cls, args = OMPLPlanner, (planner[5:],)
    else:
        cls, args = planner_class(planner), ()
    accepted = _options_of(cls)
    if accepted is not None:
        unknown = sorted(set(options) - set(accepted))
        if unknown:
            raise InputError(
                f"planner {planner!r} has no option {', '.join(unknown)}; its options: {', '.join(accepted)}; "
                f"plan() options: {', '.join(PLAN_OPTIONS)}"
            )
    try:
        return cls(*args, **options)
    except RX200Error:
        raise
    except Exception as exc:
        raise PlannerPluginError(
            f"planner {planner!r}: its constructor raised {type(exc).__name__}: {exc}", str(planner)
        ) from exc


def worker_registrations() -> tuple[tuple[str, str], ...]:
    """The planners registered in this process beyond the project's, as ``(name, "module:Class")`` pairs.

    For the workers of a sweep: each registers them again (:func:`register_from`), so a name
    registered here plans there too, provided the class's module is importable there.
    """
    return tuple(
        (name, f"{cls.__module__}:{cls.__qualname__}") for name, cls in _registered.items() if name not in _BUILTIN
    )


def register_from(registrations: tuple[tuple[str, str], ...]) -> None:
    """Register ``(name, "module:Class")`` pairs (from :func:`worker_registrations`) in this process.

    A class that does not import here is left out: the cells that name it fail, each on its own.
    """
    for name, spec in registrations:
        try:
            register_planner(name, _import_class(spec), replace=True)
        except PlannerPluginError:
            continue  # not importable here: its cells fail alone, as an unknown planner
