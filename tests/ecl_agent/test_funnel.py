"""The failure funnel: per object, the stage at which a failed episode lost it."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ecl_agent import funnel as fn
from ecl_agent.perception import CLASS_INDEX, CLASSES, Percept
from ecl_sim.camera import CameraPose, pixel_rays

H = W = 20
RAYS = pixel_rays(W, H)
POSE = CameraPose(1.0, 2.0, 90.0, 0.0)
TABLE = {1: ("apple_0", "Apple"), 2: ("counter_0", "CounterTop"), 3: ("mug_0", "Mug"),
         4: ("fridge_0", "Fridge")}


class FakeMap:
    """Mapped instances as (class, score, bbox); ``instances`` keeps those at least
    ``min_prob`` likely, as SemanticMap's does."""

    def __init__(self, held=()):
        self.held = list(held)
        self.asked = []

    def instances(self, cls, min_prob=0.5):
        self.asked.append((cls, min_prob))
        return [{"score": s, "bbox": b} for c, s, b in self.held if c == cls and s >= min_prob]


def probs_row(**p) -> np.ndarray:
    row = np.zeros(len(CLASSES), np.float32)
    for c, v in p.items():
        row[CLASS_INDEX[c]] = v
    return row


def frame(apple_depth: float):
    """Apple top-left (4 x 4), counter bottom half, fridge one pixel; no mug in view."""
    inst = np.zeros((H, W), np.int32)
    inst[2:6, 2:6] = 1
    inst[10:, :] = 2
    inst[0, 19] = 4
    depth = np.full((H, W), 2.0, np.float32)
    depth[inst == 1] = apple_depth
    return {"instance": inst, "depth": depth}, {"privileged": {"instances": TABLE}}


def box_around(points: np.ndarray, grow: float = 0.0) -> tuple:
    lo, hi = points.min(0) - grow, points.max(0) + grow
    return (*lo, *hi)


def agent_with(masks, probs, held=()) -> SimpleNamespace:
    percept = Percept(np.zeros((H, W), np.float32), np.zeros((H, W), np.float32),
                      np.asarray(masks, bool).reshape(-1, H, W),
                      np.asarray(probs, np.float32).reshape(-1, len(CLASSES)))
    return SimpleNamespace(percept=percept, map=FakeMap(held), rays=RAYS,
                           tracker=SimpleNamespace(camera_pose=lambda: POSE))


def test_the_objects_a_program_names_and_their_roles():
    from ecl_sim.programs import build_program
    task = {"task_type": "pick_heat_then_place_in_recep", "object_target": "Apple",
            "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
            "object_sliced": True}
    objects = fn.program_objects(task, build_program(task))
    assert objects == {"Knife": "other", "Apple": "target", "CounterTop": "receptacle",
                       "AppleSliced": "slice", "Microwave": "other"}
    mrecep = {"task_type": "pick_and_place_with_movable_recep", "object_target": "Fork",
              "parent_target": "DiningTable", "mrecep_target": "Mug", "toggle_target": None,
              "object_sliced": False}
    assert fn.program_objects(mrecep, build_program(mrecep)) == {
        "Fork": "target", "Mug": "movable_receptacle", "DiningTable": "receptacle"}


def test_class_rank_breaks_ties_as_argmax_and_never_ranks_a_zero():
    row = probs_row(Tomato=0.5, Apple=0.3, Potato=0.2)
    assert fn.class_rank(row, "Tomato") == 0 and fn.class_rank(row, "Apple") == 1
    assert fn.class_rank(row, "Potato") == 2
    assert fn.class_rank(row, "Mug") is None      # probability 0: not ranked at all
    tie = probs_row(Apple=0.5, Tomato=0.5)
    first, second = sorted(("Apple", "Tomato"), key=CLASS_INDEX.get)
    assert CLASSES[int(tie.argmax())] == first
    assert fn.class_rank(tie, first) == 0 and fn.class_rank(tie, second) == 1


def test_geometry_of_true_points_and_boxes():
    mask = np.zeros((H, W), bool)
    mask[9:11, 9:11] = True                          # the image centre
    depth = np.full((H, W), 2.0, np.float32)
    assert fn.nearest_range(depth, mask, RAYS) == pytest.approx(2.0, abs=0.02)
    assert math.isinf(fn.nearest_range(np.zeros((H, W), np.float32), mask, RAYS))
    pts = fn.true_points(depth, mask, RAYS, CameraPose(0.0, 0.0, 0.0, 0.0))
    # yaw 0 looks along +x: the centre pixels lie about 2 m ahead, at camera height
    assert pts.shape == (4, 3) and np.allclose(pts[:, 0], 2.0, atol=1e-6)
    assert np.allclose(pts[:, 1], 0.0, atol=0.1) and np.allclose(pts[:, 2], POSE.height, atol=0.1)
    assert fn.box_distance(pts, (1.9, -1, 0, 2.1, 1, 2)) == 0.0
    assert fn.box_distance(pts, (2.5, -1, 0, 3.0, 1, 2)) == pytest.approx(0.5)
    assert fn.mapped_score(pts, [{"score": 0.6, "bbox": (2.5, -1, 0, 3, 1, 2)},
                                 {"score": 0.9, "bbox": (5, 5, 0, 6, 6, 1)}], 0.5) == 0.6
    assert fn.mapped_score(pts, [], 0.5) is None
    assert fn.map_gap(pts, [{"score": 0.9, "bbox": (5, -1, 0, 6, 1, 2)}]) == pytest.approx(3.0)
    assert math.isinf(fn.map_gap(pts, []))


def test_stages_of_a_scripted_episode_and_their_funnel():
    objects = {"Apple": "target", "CounterTop": "receptacle", "Mug": "movable_receptacle",
               "Fridge": "other"}
    watch = fn.FunnelWatch(objects)
    watch.parsed([{"action": "GotoLocation", "target": "Apple"},
                  {"action": "PutObject", "target": "Apple", "receptacle": "CounterTop"}])

    # frame 0: the apple 3 m away, proposed exactly but grounded Tomato first, Apple
    # second; the counter's only proposal covers a third of it; nothing mapped
    obs, info = frame(apple_depth=3.0)
    apple, counter = obs["instance"] == 1, obs["instance"] == 2
    part = counter.copy()
    part[:, 7:] = False
    agent = agent_with([apple, part], [probs_row(Tomato=0.6, Apple=0.4),
                                       probs_row(CounterTop=1.0)])
    watch.observe(obs, info, agent)

    # frame 1: the apple 1 m away, grounded Apple; the map holds an Apple near its true
    # points (score 0.6), a CounterTop only 0.3 likely (below the executor's 0.45), a
    # Fridge 1 m off the true one and a Mug (out of view) somewhere
    obs, info = frame(apple_depth=1.0)
    pts = fn.true_points(obs["depth"], apple, RAYS, POSE)
    cpts = fn.true_points(obs["depth"], counter, RAYS, POSE)
    fpts = fn.true_points(obs["depth"], obs["instance"] == 4, RAYS, POSE)
    agent = agent_with([apple], [probs_row(Apple=0.9, Tomato=0.1)],
                       held=[("Apple", 0.6, box_around(pts, 0.1)),
                             ("CounterTop", 0.3, box_around(cpts)),
                             ("Fridge", 0.9, box_around(fpts + [0.0, 0.0, 1.0])),
                             ("Mug", 0.8, (9, 9, 0, 9.1, 9.1, 0.1))])
    watch.observe(obs, info, agent)
    assert ("CounterTop", fn.MIN_INSTANCE_PROB) in agent.map.asked

    for cls, step in fn.acted_classes([
            {"action": "MoveAhead", "success": True},
            {"action": "PickupObject", "success": True, "target_class": "Apple"},
            {"action": "OpenObject", "success": False, "target_class": None}]).items():
        watch.traces[cls].passed("acted", step)

    t = {c: tr.to_dict() for c, tr in watch.traces.items()}
    assert t["Apple"]["first"] == {"parsed": 0, "seen": 0, "proposed": 0, "grounded_top3": 0,
                                   "grounded_top1": 1, "mapped": 1, "reached": 1, "acted": 1}
    assert t["Apple"]["max_area"] == pytest.approx(16 / 400)
    assert t["Apple"]["min_distance"] == pytest.approx(1.0, abs=0.2)
    assert t["Apple"]["best_rank"] == 0 and t["Apple"]["map_score"] == 0.6
    assert t["Apple"]["map_gap"] == 0.0 and t["Apple"]["mapped_anywhere"] == 1
    assert t["CounterTop"]["first"] == {"parsed": 0, "seen": 0}
    assert 0 < t["CounterTop"]["best_iou"] < fn.IOU and t["CounterTop"]["map_score"] is None
    assert t["CounterTop"]["map_gap"] is None and t["CounterTop"]["mapped_anywhere"] is None
    assert t["Mug"]["first"] == {} and t["Mug"]["min_distance"] is None
    assert t["Mug"]["mapped_anywhere"] == 1 and t["Mug"]["map_gap"] is None
    assert t["Fridge"]["first"] == {"seen": 0} and t["Fridge"]["max_pixels"] == 1
    assert t["Fridge"]["map_gap"] == pytest.approx(1.0) and t["Fridge"]["mapped_anywhere"] == 1

    counts = fn.count_stages(list(t.values()))
    assert counts["objects"] == 4
    assert counts["passed"] == {"parsed": 2, "seen": 3, "proposed": 1, "grounded_top3": 1,
                                "grounded_top1": 1, "mapped": 1, "reached": 1, "acted": 1}
    # the fridge was seen but never parsed: the funnel loses it at the first stage
    assert counts["funnel"]["parsed"] == 2 and counts["funnel"]["seen"] == 2
    assert counts["funnel"]["proposed"] == 1 == counts["funnel"]["acted"]

    lost = fn.lost_at(list(t.values()))
    assert lost["parsed"]["n"] == 2 and lost["proposed"]["n"] == 1 and lost["none"]["n"] == 1
    assert lost["parsed"]["median_max_area"] == pytest.approx(1 / 400)  # the fridge (seen)
    assert lost["proposed"]["median_max_area"] == pytest.approx(0.5)    # the counter
    assert lost["seen"]["n"] == 0 and lost["seen"]["median_min_distance"] is None

    episodes = [{"mismatch": None, "rerun_success": False, "objects": list(t.values())},
                {"mismatch": 7, "rerun_success": True, "objects": [t["Apple"]]}]
    s = fn.summarize(episodes)
    assert s["episodes"] == 2 and s["mismatched"] == 1 and s["rerun_succeeded"] == 1
    assert s["objects"] == 5 and s["by_role"]["target"]["funnel"]["acted"] == 2
    assert s["by_role"]["other"]["passed"]["seen"] == 1
    with pytest.raises(ValueError, match="unknown funnel stage"):
        watch.traces["Apple"].passed("grasped", 0)


def test_first_mismatch_of_two_action_logs():
    a = [{"action": "MoveAhead", "success": True}, {"action": "RotateLeft", "success": True}]
    assert fn.first_mismatch(a, list(a)) is None
    assert fn.first_mismatch(a, [a[0], {"action": "RotateLeft", "success": False}]) == 1
    assert fn.first_mismatch(a, a[:1]) == 1
    assert fn.first_mismatch([], a) == 0
