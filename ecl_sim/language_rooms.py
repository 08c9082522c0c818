"""What a room lets the instruction grammar say.

People name things after the room they stand in: the counter of a bathroom is "the
vanity", never "the kitchen island"; "the drawer next to the stove" needs a stove. This
module holds that knowledge as plain data and one small type, :class:`Room`, which the
grammar (:mod:`ecl_sim.language`) asks whether a phrase fits.

A room is known to different degrees:

* from a scene (a :class:`~ecl_sim.spec.SceneSpec`, or :func:`scene_summary`'s plain
  dict ``{"room_type", "classes", "island"}``): the room type, every class it holds, and
  whether one of its counters is a free-standing island;
* from the task alone (no scene): the room type when the task's classes imply one (soap
  bars only exist in bathrooms, apples only in kitchens); what else the room holds is
  then unknown, so anything possible in that room type is allowed;
* not at all (a candle put on a counter, no scene): only phrases that fit every room.

Rules, all by whole words of a phrase:

* a room word (:data:`ROOM_WORDS`: "kitchen", "bathroom", "island", "vanity") needs that
  room type;
* "island" also needs an island where the scene is known;
* a fixture named as a relation ("cabinet under the sink", :data:`RELATION_FIXTURES`)
  needs that fixture in the room.

Example:
    >>> room = room_from({"room_type": "bathroom", "classes": ["CounterTop", "Toilet"]}, ())
    >>> room.fits("kitchen island"), room.fits("counter"), room.has("StoveBurner")
    (False, True, False)
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable

from ecl_sim.catalog import CATALOG, ROOM_TYPES

# Words that place a phrase in one room type.
ROOM_WORDS = {"kitchen": "kitchen", "island": "kitchen", "bathroom": "bathroom",
              "vanity": "bathroom"}
# Fixtures a phrase may use as a reference point, by the word that names them there.
RELATION_FIXTURES = {"sink": "SinkBasin", "counter": "CounterTop", "stove": "StoveBurner"}
_RELATION = re.compile(r"\b(?:under|below|beneath|above|next to|by|beside) the (\w+)\b")
ISLAND_CLEARANCE = 0.5  # metres of floor all round a counter that make it an island


@dataclass(frozen=True)
class Room:
    """What is known of the room a description is for.

    ``room_type`` None: unknown. ``classes`` None: unknown beyond what the room type
    allows. ``island`` None: unknown (allowed wherever the room type is a kitchen)."""

    room_type: str | None = None
    classes: frozenset[str] | None = None
    island: bool | None = None

    def has(self, cls: str) -> bool:
        """Whether ``cls`` is (when the scene is known) or may be in this room."""
        if self.room_type is not None and self.room_type not in CATALOG[cls].room_types:
            return False
        if self.classes is not None:
            return cls in self.classes
        return self.room_type is not None or set(CATALOG[cls].room_types) == set(ROOM_TYPES)

    def fits(self, phrase: str) -> bool:
        """Whether a person in this room could say ``phrase``."""
        words = phrase.lower().split()
        for w in words:
            if w in ROOM_WORDS and ROOM_WORDS[w] != self.room_type:
                return False
        if "island" in words and self.island is False:
            return False
        return all(self.has(cls) for cls in relation_classes(phrase))


def relation_classes(phrase: str) -> list[str]:
    """The fixtures ``phrase`` uses as reference points ("drawer under the sink" ->
    SinkBasin). Raises ValueError for a reference word :data:`RELATION_FIXTURES` lacks."""
    out = []
    for word in _RELATION.findall(phrase.lower()):
        if word not in RELATION_FIXTURES:
            raise ValueError(f"phrase {phrase!r}: reference point {word!r} is not in "
                             f"RELATION_FIXTURES")
        out.append(RELATION_FIXTURES[word])
    return out


def infer_room_type(classes: Iterable[str]) -> str | None:
    """The one room type that can hold all ``classes``, or None when several (or none) can."""
    possible = set(ROOM_TYPES)
    for cls in classes:
        possible &= set(CATALOG[cls].room_types)
    return possible.pop() if len(possible) == 1 else None


# --------------------------------------------------------------------------------------
# Scenes -> plain summaries -> Room
# --------------------------------------------------------------------------------------

def scene_summary(spec) -> dict:
    """``{"room_type", "classes", "island"}`` of a :class:`~ecl_sim.spec.SceneSpec`:
    every class among its fixtures and objects (sorted), and whether a counter stands
    free of the walls by :data:`ISLAND_CLEARANCE` all round."""
    from ecl_sim.geometry import footprint, rect_in_polygon
    classes = sorted({t.cls for t in (*spec.fixtures, *spec.objects)})
    island = any(f.cls == "CounterTop" and rect_in_polygon(
        footprint(f.pose, f.size, margin=ISLAND_CLEARANCE), spec.footprint)
        for f in spec.fixtures)
    return {"room_type": spec.room_type, "classes": classes, "island": island}


def room_from(scene, task_classes: Iterable[str]) -> Room:
    """The :class:`Room` of a description: from ``scene`` (a SceneSpec, a
    :func:`scene_summary` dict, or None) and the classes the task and plan name (which
    the room holds, slices aside, by construction).

    Raises:
        ValueError: naming the field (``scene.room_type``, ``scene.classes[2]``,
            ``scene.island``), or ``scene.room_type`` when it cannot hold a task class.
    """
    task_classes = [c for c in task_classes if c is not None]
    if scene is None:
        return Room(room_type=infer_room_type(task_classes))
    if isinstance(scene, dict):
        summary = scene
    elif all(hasattr(scene, a) for a in ("room_type", "fixtures", "objects", "footprint")):
        summary = scene_summary(scene)
    else:
        raise ValueError(f"scene: expected a SceneSpec or a scene_summary dict, "
                         f"got {type(scene).__name__}")
    room_type, classes, island = _check_summary(summary)
    for cls in task_classes:
        if room_type not in CATALOG[cls].room_types:
            raise ValueError(f"scene.room_type: a {room_type} cannot hold {cls}, which the "
                             f"task names")
    if classes is not None:
        classes = classes | {c for c in task_classes if CATALOG[c].kind != "slice"}
    return Room(room_type, classes, island)


def _check_summary(summary: dict) -> tuple[str, frozenset[str] | None, bool | None]:
    room_type = summary.get("room_type")
    if room_type not in ROOM_TYPES:
        raise ValueError(f"scene.room_type: expected one of {list(ROOM_TYPES)}, "
                         f"got {room_type!r}")
    classes = summary.get("classes")
    if classes is not None:
        if not isinstance(classes, (list, tuple, set, frozenset)):
            raise ValueError(f"scene.classes: expected a list of class names, "
                             f"got {type(classes).__name__}")
        for i, cls in enumerate(classes):
            if not isinstance(cls, str) or cls not in CATALOG:
                raise ValueError(f"scene.classes[{i}]: unknown object class {cls!r}")
        classes = frozenset(classes)
    island = summary.get("island")
    if island is not None and not isinstance(island, bool):
        raise ValueError(f"scene.island: expected true or false, got {island!r}")
    unknown = set(summary) - {"room_type", "classes", "island"}
    if unknown:
        raise ValueError(f"scene.{sorted(unknown)[0]}: unknown field; expected room_type, "
                         f"classes, island")
    return room_type, classes, island
