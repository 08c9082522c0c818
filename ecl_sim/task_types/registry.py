"""The registry of task types, and live views of it as the old per-field tables.

:func:`register` adds a :class:`~ecl_sim.task_types.base.TaskType`; the registry keeps
the types in ``rank`` order. :func:`task_type` looks one up by name. The views
(:class:`NameView`, :class:`FieldView`) read the registry on every use, so a type
registered later (a test's toy type) shows up in ``tasks.TASK_TYPES`` and the other
tables at once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Callable, Iterator

from ecl_sim.task_types.base import CLASS_PARAMS, GOAL_SHAPES, TaskType

_REGISTRY: dict[str, TaskType] = {}  # name -> type, in rank order


class UnknownTaskType(ValueError):
    """A name no registered task type has; the message lists the known ones."""


def names() -> tuple[str, ...]:
    """The registered type names, in rank order."""
    return tuple(_REGISTRY)


def task_type(name: str) -> TaskType:
    """The registered type called ``name``; :class:`UnknownTaskType` names it otherwise."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownTaskType(f"unknown task type {name!r} "
                              f"(known: {', '.join(_REGISTRY) or 'none'})") from None


def _check(t: TaskType) -> None:
    where = f"task type {getattr(t, 'name', t)!r}"
    if not isinstance(t, TaskType):
        raise TypeError(f"register: expected a TaskType, got {type(t).__name__}")
    if not isinstance(t.name, str) or not t.name.isidentifier():
        raise ValueError(f"{where}: name must be an identifier-like string")
    if not isinstance(t.label, str) or not t.label:
        raise ValueError(f"{where}: label must be a non-empty string")
    if t.name in _REGISTRY:
        raise ValueError(f"{where}: already registered")
    clash = [o.name for o in _REGISTRY.values() if o.rank == t.rank]
    if isinstance(t.rank, bool) or not isinstance(t.rank, int) or clash:
        raise ValueError(f"{where}: rank {t.rank!r} must be an integer no other type has"
                         + (f" ({clash[0]} has it)" if clash else ""))
    bad = [p for p in t.required_params if p not in CLASS_PARAMS]
    if bad or not isinstance(t.required_params, tuple):
        raise ValueError(f"{where}: required_params must be a tuple drawn from "
                         f"{', '.join(CLASS_PARAMS)}, got {t.required_params!r}")
    for field in ("count", "program"):
        if not callable(getattr(t, field)):
            raise ValueError(f"{where}: {field} must be callable")
    missing = [s for s in GOAL_SHAPES if s not in t.language.templates]
    if missing or not callable(t.language.clauses):
        raise ValueError(f"{where}: language needs templates for {', '.join(GOAL_SHAPES)} "
                         f"and callable clauses (missing: {', '.join(missing) or 'none'})")
    if t.objects < 1 or t.free_needed < 0:
        raise ValueError(f"{where}: objects must be >= 1 and free_needed >= 0")


def register(t: TaskType) -> TaskType:
    """Add ``t`` (checked: a new name and rank, known parameters, callable hooks, every
    goal shape worded); return it."""
    _check(t)
    _REGISTRY[t.name] = t
    ordered = sorted(_REGISTRY.values(), key=lambda o: o.rank)
    _REGISTRY.clear()
    _REGISTRY.update((o.name, o) for o in ordered)
    return t


def unregister(name: str) -> TaskType:
    """Remove and return the type called ``name`` (:class:`UnknownTaskType` if none)."""
    t = task_type(name)
    del _REGISTRY[name]
    return t


class NameView(Sequence):
    """The registered names as a read-only tuple-like sequence, always current."""

    def __getitem__(self, i):
        return names()[i]

    def __len__(self) -> int:
        return len(_REGISTRY)

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and tuple(self) == tuple(other)

    __hash__ = None

    def __repr__(self) -> str:
        return repr(names())


class FieldView(Mapping):
    """``{name: value(type)}`` over the registered types that ``keep`` admits, always
    current (e.g. ``REQUIRED_PARAMS``, ``STATE_CHANGES``)."""

    def __init__(self, value: Callable[[TaskType], object],
                 keep: Callable[[TaskType], bool] = lambda t: True):
        self._value, self._keep = value, keep

    def __getitem__(self, name):
        t = _REGISTRY.get(name) if isinstance(name, str) else None
        if t is None or not self._keep(t):
            raise KeyError(name)
        return self._value(t)

    def __iter__(self) -> Iterator[str]:
        return (n for n, t in list(_REGISTRY.items()) if self._keep(t))

    def __len__(self) -> int:
        return sum(1 for t in _REGISTRY.values() if self._keep(t))

    def __repr__(self) -> str:
        return repr(dict(self))
