"""Reading the world-state snapshot the goal conditions are counted on.

The snapshot's format is documented in :mod:`ecl_sim.tasks`: ``objects`` maps every
thing's id to its ``cls``, direct ``parent`` and state flags.
"""

from __future__ import annotations


def live(objects: dict, cls: str) -> list[str]:
    """Ids of the objects of class ``cls`` that still exist (not sliced away)."""
    return sorted(i for i, o in objects.items() if o["cls"] == cls and not o.get("sliced"))


def parent_is(objects: dict, oid: str, cls: str) -> bool:
    """Whether ``oid``'s direct parent is a thing of class ``cls``."""
    parent = objects[oid].get("parent")
    return parent is not None and objects[parent]["cls"] == cls
