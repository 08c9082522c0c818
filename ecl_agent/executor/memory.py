"""What the executor remembers of its search within one episode, as one dataclass.

Points are world ``(x, y, z)`` in metres (instance centroids, proposal points, door and
drawer points); boxes are ``(xmin, ymin, zmin, xmax, ymax, zmax)``. The strategies and
skills ask named questions (:meth:`SearchMemory.is_gone`, :meth:`~SearchMemory.excluded`,
...) instead of reading the lists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from ecl_agent.executor.config import DEFAULT, ExecutorConfig
from ecl_agent.executor.geometry import in_box, same_part


@dataclass
class SearchMemory:
    """The search memory of one episode; every list is in the order things happened."""

    config: ExecutorConfig = DEFAULT
    placed_on: list[tuple] = field(default_factory=list)
    """(class, box of the receptacle an object of that class was put in)."""
    used_at: dict[str, tuple] = field(default_factory=dict)
    """Class -> (x, y) where a receptacle of it was used last (or a sliced object's slices lie)."""
    visited: list[tuple] = field(default_factory=list)
    """Exploration goals already reached or tried (the world's search prior skips them)."""
    searched: list[tuple] = field(default_factory=list)
    """Centroids of the closed receptacle stretches walked up to, to look inside."""
    surveyed: list[tuple] = field(default_factory=list)
    """(class, centroid) of the open receptacle stretches looked over for that class."""
    opened: list[tuple] = field(default_factory=list)
    """Points of the doors and drawers opened to look inside."""
    search_failures: int = 0
    """Failed opens spent looking inside (capped by ``config.search_failures``)."""
    left_open: list[tuple] = field(default_factory=list)
    """(receptacle class, part point) the next pickup comes out of: closed after it."""
    gone: list[tuple] = field(default_factory=list)
    """Centroids of mapped instances given up (missing up close, or out of every reach)."""
    misses: dict[tuple, int] = field(default_factory=dict)
    """Centroid of a mapped instance -> approaches to it that did not arrive."""
    fronts: dict[tuple, tuple] = field(default_factory=dict)
    """Fixture centroid (x, y rounded to 0.1 m) -> the side it faces, judged once."""
    rejected: list[tuple] = field(default_factory=list)
    """(class, point) where acting on that class failed on a proposal in reach."""
    last_target: tuple | None = None
    """Where the last successful interaction aimed (a proposal's point), or None."""
    turned_at: tuple | None = None
    """(x, y) where the last full turn of an exploration leg was made, or None."""

    def turned_near(self, xy, radius: float) -> bool:
        """Whether the last exploration turn was made within ``radius`` m of ``xy``."""
        return self.turned_at is not None and math.dist(self.turned_at, xy) < radius

    # --- receptacles things were put in ------------------------------------------------
    def place(self, cls: str, box: tuple) -> None:
        """An object of ``cls`` was put in the receptacle with ``box``."""
        self.placed_on.append((cls, box))

    def excluded(self, xyz, cls: str) -> bool:
        """Whether ``xyz`` lies in a receptacle an object of ``cls`` was put in (the
        knife put on the counter does not exclude the slices beside it)."""
        return any(c == cls and in_box(xyz, b, 0.05) for c, b in self.placed_on)

    def use(self, cls: str, xy) -> None:
        """Instances of ``cls`` are to be looked for near ``xy`` first from now on."""
        self.used_at[cls] = xy

    def where_used(self, cls: str, default):
        """Where ``cls`` was used last (see :meth:`use`), else ``default``."""
        return self.used_at.get(cls, default)

    # --- failed actions ----------------------------------------------------------------
    def reject(self, cls: str, xyz) -> None:
        """Acting on ``cls`` failed at ``xyz``: no ``cls`` there."""
        self.rejected.append((cls, tuple(float(v) for v in xyz)))

    def rejected_at(self, xyz, cls: str) -> bool:
        """Whether acting on ``cls`` failed near ``xyz`` before."""
        r = self.config.reject_radius
        return any(c == cls and math.dist(xyz, p) < r for c, p in self.rejected)

    def rejected_instance(self, inst: dict, cls: str) -> bool:
        """Whether a mapped instance of ``cls`` covers a spot where acting on it failed."""
        r = self.config.reject_radius
        return any(c == cls and (in_box(p, inst["bbox"], 0.05)
                                 or math.dist(inst["centroid"][:3], p) < r)
                   for c, p in self.rejected)

    # --- mapped instances given up -----------------------------------------------------
    def give_up(self, centroid) -> None:
        """Forget the mapped instance at ``centroid`` (and any mapped later at that spot)."""
        self.gone.append(tuple(centroid))

    def is_gone(self, centroid) -> bool:
        """Whether a mapped instance at ``centroid`` was given up."""
        return not all(math.dist(centroid, g) > self.config.gone_radius for g in self.gone)

    def miss(self, centroid: tuple) -> int:
        """An approach to the instance at ``centroid`` did not arrive; returns how many
        have not so far."""
        self.misses[centroid] = self.misses.get(centroid, 0) + 1
        return self.misses[centroid]

    # --- looking inside closed receptacles ---------------------------------------------
    def mark_searched(self, centroid) -> None:
        self.searched.append(tuple(centroid))

    def unmark_searched(self) -> None:
        """The last receptacle searched held the target: another one may wait in there."""
        self.searched.pop()

    def was_searched(self, centroid) -> bool:
        return any(math.dist(centroid, s) <= self.config.same_instance for s in self.searched)

    def mark_opened(self, xyz) -> None:
        self.opened.append(xyz)

    def unmark_opened(self, xyz) -> None:
        """The part opened at ``xyz`` held the target: another one may wait in there."""
        self.opened.remove(xyz)

    def was_opened(self, xyz) -> bool:
        """Whether the door or drawer at ``xyz`` was opened to look inside before."""
        return any(same_part(xyz, o) for o in self.opened)

    def fail_open(self) -> None:
        self.search_failures += 1

    def may_look_inside(self) -> bool:
        """Whether the episode's allowances for looking inside are not spent yet."""
        c = self.config
        return (len(self.opened) < c.max_look_inside and self.search_failures < c.search_failures
                and len(self.searched) < c.max_inside_visits)

    def may_open(self) -> bool:
        """Whether more doors and drawers may be opened to look inside this episode."""
        return len(self.opened) < self.config.max_look_inside

    # --- looking over open receptacles -------------------------------------------------
    def mark_surveyed(self, cls: str, centroid) -> None:
        self.surveyed.append((cls, tuple(centroid)))

    def was_surveyed(self, cls: str, centroid) -> bool:
        """Whether the stretch at ``centroid`` was looked over for ``cls`` before."""
        return any(c == cls and math.dist(centroid, s) <= self.config.same_instance
                   for c, s in self.surveyed)

    # --- a fixture's front -------------------------------------------------------------
    def front(self, centroid, judge: Callable[[], tuple]) -> tuple:
        """The side the fixture at ``centroid`` faces: ``judge()`` the first time, the
        same answer after (an open door sticking out changes the free floor around a
        fixture, not its front)."""
        key = tuple(round(float(v), 1) for v in centroid[:2])
        if key not in self.fronts:
            self.fronts[key] = judge()
        return self.fronts[key]
