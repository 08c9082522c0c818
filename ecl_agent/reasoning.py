"""Concept reasoning from the semantic map (the ECL paper's Table 3): "is there a X?"
and "how many X?" answered from a map built over a fixed exploration's frames.

The map is the agent's own :class:`~ecl_agent.semantic_map.SemanticMap`, fed frame by
frame as the ECL agent feeds it: the pose dead-reckoned from odometry
(:class:`~ecl_agent.pose.PoseTracker`), the perception's depth, σ and grounded proposals
(learned for ``ecl``, ground truth for ``ecl-oracle``).

* **exist**: the class's best probability over the map's instances of it (components of
  voxels whose fused probability reaches :data:`EXIST_FLOOR`, at least ``min_cells`` BEV
  cells) is compared with a threshold ``t_exist``;
* **count**: the number of the map's instances of the class at ``min_prob = t_count``,
  binned 0 / 1 / 2 / 3+. Instances are kept apart as the map keeps them: 3-D connected
  components of the class's voxels, voxels joining across gaps up to ``merge`` metres
  (:meth:`SemanticMap.instances`; ``merge`` is one of :data:`MERGE_GRID`, chosen with
  the thresholds), so two objects less than that apart count once, and one object's
  surfaces seen apart (its top and side) may count twice.

:func:`evidence` computes, once per (map, class), the exist score and the count at every
threshold of :data:`COUNT_GRID` and merge radius of :data:`MERGE_GRID`, so thresholds
can be chosen afterwards (:func:`calibrate`, on a validation split) without rebuilding
the maps.

Example (a scripted map: two apples far apart, then a third near the first):
    >>> import numpy as np
    >>> m = SemanticMap(2, class_names=("Apple", "Mug"))
    >>> m._alloc(16)
    >>> _ = m._rows(np.array([[100, 100, 20], [101, 100, 20], [140, 100, 20], [140, 101, 20]]))
    >>> m._p[:4] = [0.9, 0.0, 0.1]
    >>> evidence(m, "Apple")["counts"]["0.5@0.15"], answer("count", evidence(m, "Apple"))
    (2, '2')
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ecl_agent.semantic_map import MapConfig, SemanticMap

EXIST_FLOOR = 0.05  # voxels below this probability of the class are not evidence at all
MIN_CELLS = 2  # an instance covers at least this many BEV cells (as the executor's)
MERGE_GRID = (0.15, 0.3, 0.5)  # metres: voxels this far apart join one instance
EXIST_GRID = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
COUNT_GRID = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
COUNT_BINS = ("0", "1", "2", "3+")


@dataclass(frozen=True)
class Thresholds:
    """The decision thresholds: ``exist`` on the best instance probability, ``count``
    the probability an instance's voxels need to be counted."""

    exist: float = 0.5
    count: float = 0.5
    merge: float = 0.15
    source: str = "default"  # "default", or where they were chosen (e.g. "valid_seen")

    def __post_init__(self):
        if float(self.count) not in COUNT_GRID:
            raise ValueError(f"count threshold {self.count!r}: expected one of {COUNT_GRID}")
        if float(self.merge) not in MERGE_GRID:
            raise ValueError(f"merge radius {self.merge!r}: expected one of {MERGE_GRID}")
        if not 0.0 <= float(self.exist) <= 1.0:
            raise ValueError(f"exist threshold {self.exist!r}: expected 0..1")

    def to_dict(self) -> dict:
        return asdict(self)


def build_map(exploration, perception, oracle: bool = False, fusion: str = "bayes",
              floor_ratio: float = MapConfig.floor_ratio,
              classes: tuple[str, ...] | None = None) -> SemanticMap:
    """The semantic map of every frame of ``exploration``
    (:class:`ecl_sim.exploration.Exploration`) under ``perception`` (``oracle``: it reads
    the ground-truth views)."""
    from ecl_agent.perception import CLASSES
    from ecl_agent.pose import PoseTracker
    classes = classes or CLASSES
    tracker = PoseTracker(horizon_deg=exploration.horizon)
    m = SemanticMap(len(classes), MapConfig(fusion=fusion, floor_ratio=floor_ratio),
                    class_names=classes)
    for t in range(exploration.frames):
        view = exploration.view(t, oracle=oracle)
        tracker.update(view["odometry"])
        p = perception.perceive(view, horizon=tracker.pose[3])
        m.update(tracker.camera_pose(), p.depth_for_map(), p.segments(), p.probs, p.sigma)
    return m


def evidence(semantic_map: SemanticMap, cls: str) -> dict:
    """What the map says about ``cls``: ``exist_score`` (best instance probability, 0
    when none) and ``counts`` (instances at each :data:`COUNT_GRID` threshold and
    :data:`MERGE_GRID` radius, keyed ``"<threshold>@<merge>"``); plain data, JSON-ready."""
    found = semantic_map.instances(cls, min_prob=EXIST_FLOOR, min_cells=MIN_CELLS,
                                   merge=MERGE_GRID[0])
    score = max((d["score"] for d in found), default=0.0)
    counts = {_key(t, r): len(semantic_map.instances(cls, min_prob=t, min_cells=MIN_CELLS,
                                                     merge=r))
              for t in COUNT_GRID for r in MERGE_GRID}
    return {"exist_score": round(float(score), 6), "counts": counts}


def answer(kind: str, ev: dict, thresholds: Thresholds = Thresholds()) -> str:
    """The answer to a question of ``kind`` ("exist" or "count") from :func:`evidence`."""
    if kind == "exist":
        return "yes" if ev["exist_score"] >= thresholds.exist else "no"
    if kind == "count":
        return COUNT_BINS[min(int(ev["counts"][_key(thresholds.count, thresholds.merge)]), 3)]
    raise ValueError(f"question kind {kind!r}: expected 'exist' or 'count'")


def _key(threshold: float, merge: float) -> str:
    return f"{float(threshold)}@{float(merge)}"


def accuracy(records: list[dict], kind: str, thresholds: Thresholds) -> float | None:
    """Share of ``records`` (dicts with kind, answer, evidence) of ``kind`` answered
    right under ``thresholds``; None when there are none."""
    mine = [r for r in records if r["kind"] == kind]
    if not mine:
        return None
    return sum(answer(kind, r["evidence"], thresholds) == r["answer"] for r in mine) / len(mine)


def calibrate(records: list[dict], source: str) -> tuple[Thresholds, dict]:
    """The exist threshold of :data:`EXIST_GRID`, and the count threshold and merge
    radius of :data:`COUNT_GRID` x :data:`MERGE_GRID`, that answer ``records`` best
    (ties: the first in grid order, lower thresholds and radii first), and the grid's
    accuracies (to print and store)."""
    grid = {"exist": {str(t): accuracy(records, "exist", Thresholds(exist=t))
                      for t in EXIST_GRID},
            "count": {_key(t, r): accuracy(records, "count", Thresholds(count=t, merge=r))
                      for t in COUNT_GRID for r in MERGE_GRID}}

    def best(table):
        scored = [(v, -k) for k, v in enumerate(table.values()) if v is not None]
        return list(table)[-max(scored)[1]] if scored else None
    exist, count = best(grid["exist"]), best(grid["count"])
    t_count, merge = (0.5, 0.15) if count is None else (float(x) for x in count.split("@"))
    chosen = Thresholds(exist=0.5 if exist is None else float(exist), count=t_count,
                        merge=merge, source=source)
    return chosen, grid
