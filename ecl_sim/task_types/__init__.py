"""Task types as registered classes: one module per ALFRED task type.

Each module of this package that defines ``TASK_TYPE`` (a
:class:`~ecl_sim.task_types.base.TaskType`) is registered at import, in ``rank``
order; adding a task type is adding one such module. :mod:`ecl_sim.tasks`,
:mod:`ecl_sim.programs` and :mod:`ecl_sim.language` read everything per type from
the registry.

    >>> from ecl_sim.task_types import task_type
    >>> task_type("pick_heat_then_place_in_recep").state_change.appliance
    'Microwave'
"""

from __future__ import annotations

import importlib
import pkgutil

from ecl_sim.task_types.base import CLASS_PARAMS, GoalLanguage, StateChange, TaskType
from ecl_sim.task_types.registry import (FieldView, NameView, UnknownTaskType, names,
                                         register, task_type, unregister)

__all__ = ["CLASS_PARAMS", "FieldView", "GoalLanguage", "NameView", "StateChange",
           "TASK_TYPE_REGISTRY", "TaskType", "UnknownTaskType", "names", "register",
           "task_type", "unregister"]

# Every registered type by name, in rank order (a live, read-only view).
TASK_TYPE_REGISTRY = FieldView(lambda t: t)


def _register_builtin() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        if isinstance(getattr(module, "TASK_TYPE", None), TaskType):
            register(module.TASK_TYPE)


_register_builtin()
