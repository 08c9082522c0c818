"""The program executor and the ECL agent, closed loop with oracle perception."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent.agent import ECLAgent
from ecl_agent.executor import (
    approach_radii,
    horizon_toward,
    ring_mask,
    tilt_actions,
    turn_actions,
    yaw_toward,
)
from ecl_agent.perception import CLASS_INDEX, OraclePerception, Percept
from ecl_agent.semantic_map import BEVGrid
from ecl_sim.env import HouseholdEnv
from ecl_sim.evaluation import make_episode, run_episode
from ecl_sim.programs import build_program, program_to_text


class ProgramOf:
    """A parser double that returns the true task's program (isolates the executor)."""

    def __init__(self):
        self.task = None

    def parse(self, text):
        p = build_program(self.task)
        return {"program": p, "program_text": program_to_text(p),
                "task_type": self.task["task_type"], "confidence": 1.0}


def test_turn_and_tilt_geometry():
    assert turn_actions(0, 90) == ["RotateLeft"] and turn_actions(0, 270) == ["RotateRight"]
    assert turn_actions(90, 270) in (["RotateLeft"] * 2, ["RotateRight"] * 2)
    assert tilt_actions(30, 60) == ["LookDown"] * 2 and tilt_actions(30, 0) == ["LookUp"] * 2
    assert yaw_toward((0, 0, 0, 30), (0.1, 2.0)) == 90.0
    assert horizon_toward((0, 0, 0, 30), (1.0, 0, 0.5)) == 45.0  # atan(1.0 / 1.0)
    lo, hi = approach_radii(0.1, close=False)  # a thing on the floor: stand close
    assert hi < 0.6 and lo < hi
    assert approach_radii(0.9, close=False)[1] == pytest.approx(1.0)


def test_ring_mask_keeps_off_obstacles():
    obstacle = np.zeros((40, 40), bool)
    obstacle[:, 25:] = True
    ring = ring_mask(np.array([[20, 20]]), BEVGrid(-1.0, -1.0, 0.05, (40, 40)), (0.4, 0.6),
                     obstacle)
    ii, jj = np.nonzero(ring)
    d = np.hypot(ii - 20, jj - 20) * 0.05
    assert ring.any() and d.min() >= 0.4 - 1e-9 and d.max() <= 0.6 + 1e-9
    assert not (ring & obstacle).any()


def test_percept_candidates_rank_by_probability_and_reach():
    depth = np.full((8, 8), 3.0, np.float32)
    depth[:4] = 0.8
    masks = np.zeros((2, 8, 8), bool)
    masks[0, :4] = True  # near
    masks[1, 4:] = True  # far
    probs = np.zeros((2, len(CLASS_INDEX)), np.float32)
    probs[:, CLASS_INDEX["Apple"]] = [0.7, 0.9]
    probs[:, CLASS_INDEX["Tomato"]] = [0.3, 0.1]
    p = Percept(depth, np.full_like(depth, 0.1), masks, probs)
    assert [c[0] for c in p.candidates("Apple")] == [1, 0]
    assert [c[0] for c in p.candidates("Apple", max_distance=1.4)] == [0]
    assert p.candidates("Tomato") == []  # never the best class
    assert [c[0] for c in p.candidates("Apple", min_prob=0.8)] == [1]  # 0.7 is too unsure
    assert (p.segments()[:4] == 0).all() and (p.segments()[4:] == 1).all()
    p.hide(p.ranges() < 1.0)
    assert len(p.masks) == 1 and (p.depth_for_map()[:4] == 0).all()


@pytest.mark.parametrize("index", [1, 3])
def test_oracle_agent_completes_an_episode(index):
    env = HouseholdEnv(width=160, height=160)
    try:
        parser = ProgramOf()
        agent = ECLAgent(parser, OraclePerception(), access="oracle", name="ecl-oracle")
        ep = make_episode(env, "valid_unseen", index)
        parser.task = ep.task
        rec = run_episode(env, agent, ep)
    finally:
        env.close()
    assert rec["success"], (rec["agent_events"], [a["action"] for a in rec["actions"]])
    assert rec["agent_events"][0]["event"] == "parsed"
    assert all(a.get("intent") in (None, a.get("target_class")) for a in rec["actions"])


def test_held_region_keeps_a_near_door_apart_from_the_held_object():
    from ecl_agent.perception import held_region
    ranges = np.full((40, 40), 3.0, np.float32)
    ranges[:, 20:] = 0.55  # an open fridge door filling the right half, near
    ranges[24:34, 22:30] = 0.42  # the held object, at the hand
    near = ranges < 0.65
    region = held_region(ranges, near, (26, 29))
    assert region is not None
    assert region[28, 26] and not region[5, 35]  # the object, not the door
    assert region.sum() < 0.25 * region.size
    far = np.full((40, 40), 3.0, np.float32)
    assert not held_region(far, far < 0.65, (26, 29)).any()  # nothing held in view


def test_split_long_cuts_a_row_of_drawers_into_stretches():
    from ecl_agent.executor import split_long
    g = BEVGrid(0.0, 0.0, 0.05, (60, 60))
    cells = np.array([[i, 10] for i in range(0, 36)])  # 1.8 m along x
    inst = {"cells": cells, "centroid": (0.9, 0.525, 0.4), "bbox": (0.0, 0.5, 0.0, 1.8, 0.55, 0.8)}
    parts = split_long(inst, g)
    assert len(parts) == 3
    assert sum(len(p["cells"]) for p in parts) == len(cells)
    xs = [p["centroid"][0] for p in parts]
    assert xs == sorted(xs) and xs[0] < 0.6 < xs[1] < 1.2 < xs[2]
    short = {**inst, "bbox": (0.0, 0.5, 0.0, 0.5, 0.55, 0.8)}
    assert split_long(short, g) == [short]


class Misreading(OraclePerception):
    """Oracle perception that reads every instance of some classes as another class
    (``{seen: read}``): a learned perception's confident false detections."""

    def __init__(self, misread: dict[str, str]):
        super().__init__()
        self.misread = misread

    def perceive(self, observation, horizon=None):
        p = super().perceive(observation, horizon)
        for seen, read in self.misread.items():
            rows = p.probs[:, CLASS_INDEX[seen]] > 0.5
            p.probs[rows] = 0.0
            p.probs[rows, CLASS_INDEX[read]] = 1.0
        return p


def run_oracle(scene: str, seed: int, task: dict, read_as: dict | None = None,
               perception=None) -> dict:
    """One oracle-agent episode of ``task`` in ``scene``, its program built from
    ``read_as`` (a misreading of the task) when given, else from the task itself;
    ``perception`` replaces the oracle's."""
    from ecl_sim.evaluation import Episode
    from ecl_sim.expert import run_expert

    env = HouseholdEnv(width=160, height=160)
    try:
        env.reset(seed=seed, options={"scene": scene, "task": task})
        expert = run_expert(env, task)
        ep = Episode("valid_seen", 0, scene, seed, task, "an instruction", (),
                     expert["steps"], expert["goal_total"])
        parser = ProgramOf()
        parser.task = read_as or task
        if hasattr(perception, "attach"):  # a double that reads the simulator's state
            perception.attach(env)
        agent = ECLAgent(parser, perception or OraclePerception(), access="oracle",
                         name="ecl-oracle")
        return run_episode(env, agent, ep)
    finally:
        env.close()


def _task(task_type: str, obj: str, parent=None, sliced=False, toggle=None) -> dict:
    return {"task_type": task_type, "object_target": obj, "parent_target": parent,
            "mrecep_target": None, "toggle_target": toggle, "object_sliced": sliced}


def test_oracle_agent_looks_inside_a_closed_drawer_and_closes_it_again():
    """The only fork of kitchen_0006_p1 starts in a closed drawer: mapping and exploring
    cannot find it; the executor must open drawers, take it, and close the drawer."""
    scene, task = "kitchen_0006_p1", _task("pick_and_place_simple", "Fork", "CounterTop")
    env = HouseholdEnv(width=160, height=160)
    try:
        env.reset(seed=1, options={"scene": scene, "task": task})
        objs = env.sim.snapshot()["objects"]
    finally:
        env.close()
    forks = [o for o in objs.values() if o["cls"] == "Fork"]
    assert len(forks) == 1 and objs[forks[0]["parent"]]["cls"] == "Drawer"
    assert not objs[forks[0]["parent"]]["open"]
    rec = run_oracle(scene, 1, task)
    events = [e["event"] for e in rec["agent_events"]]
    assert "look_inside" in events and "target_not_found" not in events
    assert rec["success"] and rec["strict_success"], rec["agent_events"]


def test_oracle_agent_takes_the_slices_beside_the_knife_it_put_down():
    """After slicing, the knife goes on the counter beside the slices: that counter must
    not hide the slices (only where a slice was delivered is excluded), and the slices
    must be mapped as slices although the map knew a whole potato there."""
    task = _task("pick_two_obj_and_place", "Potato", "SinkBasin", sliced=True)
    rec = run_oracle("kitchen_2002_p0", 1942895337, task)
    assert rec["success"] and rec["strict_success"], rec["agent_events"]
    picked = [a for a in rec["actions"] if a["action"] == "PickupObject" and a["success"]]
    assert [a["target_class"] for a in picked] == ["Knife", "PotatoSliced", "PotatoSliced"]


def test_oracle_agent_turns_on_the_other_lamp_when_the_one_read_is_not_there():
    """'the light' was read as a desk lamp; the room has a floor lamp only."""
    task = _task("look_at_obj_in_light", "Egg", toggle="FloorLamp")
    rec = run_oracle("kitchen_0027_p2", 341039779, task, read_as={**task, "toggle_target": "DeskLamp"})
    assert rec["success"], rec["agent_events"]
    assert {"event": "substituted", "target": "DeskLamp", "by": "FloorLamp"}.items() <= \
        next(e for e in rec["agent_events"] if e["event"] == "substituted").items()


def test_front_side_faces_the_free_floor():
    from ecl_agent.executor import front_band, front_side
    g = BEVGrid(0.0, 0.0, 0.05, (80, 80))
    free = np.ones((80, 80), bool)
    free[:12, :] = False  # a wall along x < 0.6
    bbox = (0.6, 1.5, 0.0, 1.2, 2.3, 1.8)  # a fridge, its back to that wall
    free[12:24, 30:46] = False  # the fridge itself
    assert front_side(bbox, g, free) == (1, 0)
    band = front_band(bbox, g, front_side(bbox, g, free))
    xs, ys = g.centres
    assert band.any() and (xs[band] > 1.2).all() and (np.abs(ys[band] - 1.9) <= 0.25).all()
    free[:, :] = True
    free[:, 70:] = False  # now a wall at +y, 1.1 m behind a table standing free
    assert front_side((2.0, 2.0, 0.0, 2.4, 2.4, 0.8), g, free) == (0, -1)


def test_a_fixture_mapped_as_a_thin_slab_faces_along_its_thin_axis():
    """Only a fridge's door face is mapped yet (5 cm deep), with free floor before it and
    to its left alike: its front is the face, not the side."""
    from ecl_agent.executor import clearance, front_side
    g = BEVGrid(0.0, 0.0, 0.05, (80, 80))
    free = np.ones((80, 80), bool)
    free[:, 41:] = False   # behind the face: the unseen fridge body, then a wall
    free[52:, 38:] = False  # right of it: a counter
    slab = (1.6, 2.0, 0.5, 2.6, 2.05, 1.6)
    assert clearance(slab, (-1, 0), g, free) == clearance(slab, (0, -1), g, free) == 1.5
    assert front_side(slab, g, free) == (0, -1)


def test_an_object_put_away_excludes_its_receptacle_only_for_its_class():
    from ecl_agent.executor import Executor
    ex = Executor(world=None, program=[])
    ex.memory.place("PotatoSliced", (0.0, 0.0, 0.0, 0.5, 0.5, 0.9))
    assert ex.memory.excluded((0.2, 0.2, 0.9), "PotatoSliced")
    assert not ex.memory.excluded((0.2, 0.2, 0.9), "Knife")
    assert not ex.memory.excluded((0.9, 0.2, 0.9), "PotatoSliced")


def test_a_failed_pickup_rejects_the_false_detection_and_the_search_goes_on():
    """The toaster is read as a fork (the only fork is in a closed drawer): picking the
    "fork" up fails, and the executor must pass over that spot and go on searching
    (until this rule, the episode ended there)."""
    task = _task("pick_and_place_simple", "Fork", "CounterTop")
    rec = run_oracle("kitchen_0006_p1", 1, task, perception=Misreading({"Toaster": "Fork"}))
    failed = [a for a in rec["actions"] if a["action"] == "PickupObject" and not a["success"]]
    assert [a["target_class"] for a in failed] == ["Toaster"]
    assert rec["success"], rec["agent_events"]


class UnrecognisedIn(OraclePerception):
    """Oracle perception that barely recognises objects of class ``cls`` lying in a
    receptacle of class ``recep`` (probability ``p``, the rest on ``read``): a learned
    perception's small object out of its usual context. Reads the simulator's state."""

    def __init__(self, cls: str, recep: str, read: str = "Cup", p: float = 0.05):
        super().__init__()
        self.cls, self.recep, self.read, self.p = cls, recep, read, p

    def attach(self, env):
        self.env = env

    def perceive(self, observation, horizon=None):
        out = super().perceive(observation, horizon)
        states = self.env.sim.states
        inside = any(s.cls == self.cls and s.parent is not None
                     and states[s.parent].cls == self.recep for s in states.values())
        if inside:
            rows = out.probs[:, CLASS_INDEX[self.cls]] > 0.5
            out.probs[rows] = 0.0
            out.probs[rows, CLASS_INDEX[self.cls]] = self.p
            out.probs[rows, CLASS_INDEX[self.read]] = 1.0 - self.p
        return out


def test_an_object_put_in_the_fridge_is_taken_back_where_it_was_put():
    """Once in the fridge, the bread reads as a cup (bread 5 %): the executor takes back
    the object-sized proposal lying where it put the bread, likeliest bread first (until
    this rule, cooling ended in target_not_found)."""
    task = _task("pick_cool_then_place_in_recep", "Bread", "CounterTop")
    rec = run_oracle("kitchen_0012_p1", 277126970, task,
                     perception=UnrecognisedIn("Bread", "Fridge"))
    picked = [a["target_class"] for a in rec["actions"]
              if a["action"] == "PickupObject" and a["success"]]
    assert picked == ["Bread", "Bread"], rec["agent_events"]
    assert rec["success"], rec["agent_events"]


def test_an_interaction_mask_is_its_largest_part():
    """A thin knife's mask with a sliver of the counter's edge strayed into it: only the
    knife part is acted on (the simulator acts on the instance a mask overlaps most)."""
    from ecl_agent.executor import main_part
    mask = np.zeros((20, 20), bool)
    mask[5:8, 3:15] = True                    # the knife
    mask[15, :] = True                        # a stray sliver, apart from it
    part = main_part(mask)
    assert part.sum() == 36 and not part[15].any()
    single = np.zeros((4, 4), bool)
    single[1, 1] = True
    assert (main_part(single) == single).all() and not main_part(np.zeros((3, 3), bool)).any()


class ScoredMap:
    """A map stub holding instances of one class, each with its ``score``."""

    def __init__(self, insts):
        self.insts = insts

    def instances(self, cls, min_prob=0.5):
        return [i for i in self.insts if i["score"] >= min_prob]


def _drain(gen):
    """Run an executor generator to its end; its return value."""
    try:
        while True:
            next(gen)
    except StopIteration as stop:
        return stop.value


def test_weakly_mapped_targets_are_checked_up_close_one_by_one():
    """WeakInstances walks up to each instance mapped only weakly as the target (nearest
    first) and stops at the first one that is the target up close; those that are not
    are given up, and instances above the weak threshold only are considered."""
    from ecl_agent import executor as ex

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)

    def inst(x, score):
        return {"centroid": (x, 0.0, 0.9), "bbox": (x - .05, -.05, .85, x + .05, .05, .95),
                "score": score, "cells": np.zeros((1, 2), int)}

    world = World()
    world.map = ScoredMap([inst(1.0, 0.3), inst(2.0, 0.3), inst(3.0, 0.1)])
    e = ex.Executor(world=world, program=[])
    visited = []

    def approach(i, close=False, head_on=False):
        visited.append(i["centroid"][0])
        yield from ()
        return True
    e.approach = approach
    e.visible = lambda cls, avoid=False, inside=None: visited[-1:] == [2.0]
    weak = ex.search.WeakInstances()
    found = ex.search.Outcome.FOUND
    assert _drain(weak.run(e, ex.Target("Mug"))) is found and visited == [1.0, 2.0]
    assert [g[0] for g in e.memory.gone] == [1.0]          # the first one was not a mug
    visited.clear()
    e.visible = lambda *a, **k: False
    assert _drain(weak.run(e, ex.Target("Mug"))) is ex.search.Outcome.NEXT
    assert visited == [2.0]                                # 3.0 is below the weak threshold


def test_looking_on_visits_open_receptacles_that_accept_the_target_nearest_first():
    """LookOn walks up to the mapped open receptacles an object may lie on, nearest
    first, a long counter stretch by stretch; closed receptacles and those that do not
    accept the class are left to LookInside; what was looked over is not again."""
    from ecl_agent import executor as ex
    grid = BEVGrid(x0=0.0, y0=-1.0, resolution=0.05, shape=(120, 40))

    def fixture(cls, x0, x1, score=0.9):
        i0, i1 = (int(round(v / 0.05)) for v in (x0, x1))
        cells = np.array([[i, 20] for i in range(i0, i1)])
        return {"cls": cls, "cells": cells, "score": score,
                "centroid": ((x0 + x1) / 2, 0.0, 0.9), "bbox": (x0, -0.05, 0.0, x1, 0.05, 0.9)}

    class Map:
        def __init__(self, insts):
            self.insts, self.grid = insts, grid

        def instances(self, cls, min_prob=0.5):
            return [i for i in self.insts if i["cls"] == cls and i["score"] >= min_prob]

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)
        events: list = []

        def event(self, name, **fields):
            self.events.append((name, fields))

    world = World()
    world.map = Map([fixture("CounterTop", 2.0, 4.4), fixture("Shelf", 0.8, 1.2),
                     fixture("Fridge", 0.3, 0.7), fixture("Toilet", 0.2, 0.5),
                     fixture("DiningTable", 5.0, 5.6, score=0.2)])   # too weakly mapped
    e = ex.Executor(world=world, program=[])
    visited = []

    def approach(i, close=False, head_on=False):
        visited.append(round(i["centroid"][0], 2))
        yield from ()
        return True
    e.approach = approach

    def seek(cls, avoid_placed, around=None):
        yield from ()
        return cls == "Mug" and visited[-1] > 3.0            # the mug: the far stretch
    e.seek_in_view = seek
    def look_on(cls):
        return _drain(ex.search.LookOn().run(e, ex.Target(cls))) is ex.search.Outcome.FOUND
    assert look_on("Mug") is True
    assert visited == [1.0, 2.6, 3.8]                        # shelf, then counter stretches
    assert [f["receptacle"] for n, f in world.events] == ["Shelf", "CounterTop", "CounterTop"]
    visited.clear()
    assert look_on("Mug") is False and visited == []         # all looked over
    # per class, and a shelf takes no apples
    assert look_on("Apple") is False and visited == [2.6, 3.8]
    visited.clear()
    assert look_on("Fridge") is False and visited == []      # not an object


def test_a_target_read_beyond_reach_from_its_mapped_ring_is_walked_up_to():
    """Standing on the close ring of a mapped garbage can that the estimated depth reads
    too far to reach, the executor walks up to where it is seen rather than giving up;
    a proposal too unlikely to act on, or one where acting failed, is not walked to."""
    from ecl_agent import executor as ex
    grid = BEVGrid(x0=-2.0, y0=-2.0, resolution=0.05, shape=(80, 80))

    class Percept:
        def __init__(self, p):
            self.masks = np.ones((1, 4, 4), bool)
            self.p = p

        def candidates(self, cls, max_distance=float("inf"), min_prob=0.0, **kw):
            ok = cls == "GarbageCan" and self.p >= min_prob and max_distance > 1.8
            return [(0, self.p, 1.9)] if ok else []

    class Map:
        pass

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)

        def mask_point(self, mask):
            return np.array([1.2, 0.0, 0.3])

    world = World()
    world.map = Map()
    world.map.grid = grid
    e = ex.Executor(world=world, program=[])
    walked = []

    def approach(i, close=False, head_on=False):
        walked.append((tuple(round(float(v), 2) for v in i["centroid"]), close))
        world.pose = (0.6, 0.0, 0.0, 30.0)
        yield from ()
        return True
    e.approach = approach
    e.visible = lambda cls, avoid=False, inside=None: world.pose[0] > 0.5
    world.percept = Percept(0.8)
    assert _drain(e.close_in("GarbageCan", False)) is True
    assert walked == [((1.2, 0.0, 0.3), True)]
    walked.clear()
    world.pose = (0.0, 0.0, 0.0, 30.0)
    world.percept = Percept(0.3)                       # below min_act_prob
    assert _drain(e.close_in("GarbageCan", False)) is False and walked == []
    world.percept = Percept(0.8)
    e.memory.reject("GarbageCan", (1.2, 0.0, 0.3))   # acting on it failed there before
    assert _drain(e.close_in("GarbageCan", False)) is False and walked == []


def test_the_held_object_is_the_smallest_proposal_over_the_hand_pixel():
    """When the depth does not see the held object near, its pixels are the smallest
    proposal over the hand pixel (grown by two pixels); none when no proposal is there
    or the one there is too large to be held."""
    from ecl_agent.perception import held_proposal
    masks = np.zeros((3, 40, 40), bool)
    masks[0, 10:40, 0:40] = True          # the counter behind, over the hand pixel too
    masks[1, 25:35, 25:35] = True         # the held mug, over the hand pixel (30, 30)
    masks[2, 0:5, 0:5] = True             # something far from the hand
    region = held_proposal(masks, (30, 30))
    assert region[25:35, 25:35].all() and region.sum() == region[23:37, 23:37].sum() > 100
    assert held_proposal(masks[[0, 2]], (30, 30), max_share=0.25) is None   # too large
    assert held_proposal(masks[[2]], (30, 30)) is None                      # none there
    assert held_proposal(np.zeros((0, 40, 40), bool), (30, 30)) is None


def test_a_failed_subgoal_is_tried_again_elsewhere_up_to_the_retry_limit():
    """A goto that fails gives up the mapped instances of its class around the agent and
    runs again (each failure logged for the error analysis); after MAX_RETRIES the
    episode stops. A macro that fails (a heat) ends the episode at once."""
    from ecl_agent import executor as ex

    class Map:
        def instances(self, cls, min_prob=0.5):
            return [{"centroid": (0.5, 0.0, 0.4)}, {"centroid": (4.0, 0.0, 0.4)}]

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)
        map = Map()

        def __init__(self):
            self.events = []

        def event(self, name, **fields):
            self.events.append((name, fields))

    def run(program, fail):
        world = World()
        e = ex.Executor(world=world, program=program)
        calls = []

        def failing(sg):
            calls.append(sg["action"])
            if len(calls) <= fail:
                raise ex.SubgoalFailed("target_not_found", sg["target"])
            yield {"action": "MoveAhead"}
        for name in ("GotoLocation", "HeatObject", "PickupObject"):
            e.handlers[name] = lambda ex_, sg: failing(sg)
        actions = [a["action"] for a in e.run()]
        return world, e, calls, actions

    program = [{"action": "GotoLocation", "target": "Mug"},
               {"action": "PickupObject", "target": "Mug"}]
    world, e, calls, actions = run(program, fail=1)
    assert calls == ["GotoLocation", "GotoLocation", "PickupObject"]
    assert actions[-3:] == ["MoveAhead", "MoveAhead", "Stop"]
    assert [n for n, _ in world.events] == ["target_not_found", "retry"]
    assert e.memory.gone == [(0.5, 0.0, 0.4)]  # the one near, not the one 4 m away

    world, e, calls, actions = run(program, fail=10)
    retries = ex.ExecutorConfig().max_retries
    assert calls == ["GotoLocation"] * (1 + retries) and actions[-1] == "Stop"
    assert [n for n, _ in world.events].count("target_not_found") == 1 + retries

    world, e, calls, actions = run([{"action": "HeatObject", "target": "Mug"},
                                    *program], fail=1)
    assert calls == ["HeatObject"] and actions[-1] == "Stop" and e.memory.gone == []


def test_failed_opens_while_looking_inside_are_capped_per_episode():
    """Each failed open (no door there, or one already open) counts toward a cap per
    episode; once it is reached nothing more is opened, and LookInside gives up at
    once, so that the search never spends the episode's allowance of failed actions."""
    from ecl_agent import executor as ex

    class Percept:
        masks = np.eye(4, dtype=bool).reshape(4, 2, 2)  # mask k: pixel k

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)
        last_success = False  # every open fails
        percept = Percept()

    def nothing(*a, **k):
        yield from ()
        return True

    def run(views, spent=0):
        e = ex.Executor(world=World(), program=[])
        e.memory.search_failures = spent
        e.navigate = e.face = e.approach = nothing
        e.goal_disc = lambda xy, radius=0.5: None
        views = iter(views)
        e.parts_in_view = lambda recep: next(views, [])
        opened = [int(np.argmax(a["mask"].ravel())) for a in
                  ex.search.open_each(e, {"centroid": (1.0, 0.0, 0.5)}, "Cabinet", "Mug", False)
                  if a["action"] == "OpenObject"]
        return e, opened

    door, other = (1.0, 0.0, 0.5), (1.0, 0.9, 0.5)
    e, opened = run([[(0, door)], [(0, door), (2, other)]])
    assert opened == [0, 2]                 # the door that failed is not tried again
    assert e.memory.search_failures == 2
    e, opened = run([[(0, door)], [(2, other)]], spent=ex.ExecutorConfig().search_failures - 1)
    assert opened == [0]                    # the cap is reached: no second open
    e.world.event = lambda *a, **k: pytest.fail("looked inside after the cap")
    assert _drain(ex.search.LookInside().run(e, ex.Target("Mug"))) is ex.search.Outcome.NEXT


@pytest.mark.slow
def test_an_episode_acts_the_same_after_another_one():
    """The executor's seed comes from the episode (EpisodeStart.seed), never from how
    many episodes the agent ran before: episode 2 alone and episode 2 after episode 1
    give the same actions."""
    env = HouseholdEnv(width=96, height=96)
    try:
        def run(agent, parser, index):
            ep = make_episode(env, "valid_seen", index)
            parser.task = ep.task
            return [(a["action"], a["success"]) for a in run_episode(env, agent, ep)["actions"]]
        parsers = ProgramOf(), ProgramOf()
        busy, fresh = (ECLAgent(p, OraclePerception(), access="oracle") for p in parsers)
        run(busy, parsers[0], 1)
        assert run(busy, parsers[0], 2) == run(fresh, parsers[1], 2)
    finally:
        env.close()


def test_the_search_runs_its_strategies_in_order_until_one_finds_or_stops(monkeypatch):
    """goto tries search.STRATEGIES in their order: a strategy that finds ends the
    search (True), one that says stop ends it (False), and the rest are not run."""
    from ecl_agent.executor import search

    assert [type(s).__name__ for s in search.STRATEGIES] == [
        "MapAndExplore", "InViewOrMapped", "WeakInstances", "LookInside", "LookOn"]
    ran = []

    class Says:
        def __init__(self, name, outcome):
            self.name, self.outcome = name, outcome

        def run(self, ex, t):
            ran.append((self.name, t.cls, t.head_on))
            yield {"action": "LookDown"}
            return self.outcome

    def goto(*outcomes, cls="Mug"):
        ran.clear()
        monkeypatch.setattr(search, "STRATEGIES", tuple(
            Says(f"s{k}", o) for k, o in enumerate(outcomes)))
        gen = search.goto(None, cls)
        actions = []
        try:
            while True:
                actions.append(next(gen))
        except StopIteration as stop:
            return stop.value, [r[0] for r in ran], len(actions)

    O = search.Outcome
    assert goto(O.NEXT, O.FOUND, O.NEXT) == (True, ["s0", "s1"], 2)
    assert goto(O.NEXT, O.STOP, O.FOUND) == (False, ["s0", "s1"], 2)
    assert goto(O.NEXT, O.NEXT) == (False, ["s0", "s1"], 2)
    goto(O.NEXT, cls="Fridge")
    assert ran == [("s0", "Fridge", True)]      # what opens is approached head on


def test_the_executor_spends_what_its_config_allows():
    """ExecutorConfig is frozen, and the executor reads it: with no retries allowed, a
    failed goto ends the episode at once."""
    import dataclasses

    from ecl_agent import executor as ex

    with pytest.raises(dataclasses.FrozenInstanceError):
        ex.DEFAULT.max_retries = 5

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)

        def __init__(self):
            self.events = []

        def event(self, name, **fields):
            self.events.append(name)

    def failing(executor, sg):
        raise ex.SubgoalFailed("target_not_found", sg["target"])
        yield

    for retries, events in ((0, ["target_not_found"]),
                            (1, ["target_not_found", "retry", "target_not_found"])):
        world = World()
        world.map = type("Map", (), {"instances": lambda self, cls, min_prob: []})()
        e = ex.Executor(world, [{"action": "GotoLocation", "target": "Mug"}],
                        config=ex.ExecutorConfig(max_retries=retries))
        e.handlers["GotoLocation"] = failing
        assert [a["action"] for a in e.run()][-1] == "Stop"
        assert world.events == events


def test_search_memory_answers_by_place_and_class():
    """The memory's queries: given up within gone_radius, rejected only for the class it
    failed on, a part opened before is the same door, a fixture's front judged once."""
    from ecl_agent.executor import ExecutorConfig, SearchMemory

    m = SearchMemory(ExecutorConfig(gone_radius=0.3))
    m.give_up((1.0, 1.0, 0.5))
    assert m.is_gone((1.2, 1.0, 0.5)) and not m.is_gone((1.4, 1.0, 0.5))
    m.reject("Knife", (2.0, 0.0, 0.9))
    assert m.rejected_at((2.1, 0.0, 0.9), "Knife") and not m.rejected_at((2.1, 0.0, 0.9), "Fork")
    assert m.rejected_instance({"bbox": (1.5, -0.5, 0.0, 2.5, 0.5, 1.0),
                                "centroid": (2.4, 0.4, 0.5)}, "Knife")
    m.mark_opened((0.0, 0.0, 0.5))
    assert m.was_opened((0.1, 0.1, 0.6)) and not m.was_opened((0.0, 0.0, 0.8))
    judged = []
    side = m.front((3.02, 4.0, 1.0), lambda: judged.append(1) or (1, 0))
    assert side == (1, 0) and m.front((2.98, 4.01, 0.2), lambda: (0, 1)) == (1, 0)
    assert judged == [1]
    assert m.miss((1.0, 2.0, 0.0)) == 1 and m.miss((1.0, 2.0, 0.0)) == 2


def test_a_weakly_grounded_proposal_is_acted_on_where_the_map_vouches_for_the_target():
    """One frame grounds a small mug at 0.3 (below min_act_prob): it is a candidate when
    its point lies in a mapped mug instance, not when the map holds no mug there, the
    instance was given up, or the frame grounds it weaker than vouched_act_prob."""
    from ecl_agent import executor as ex

    class Percept:
        masks = np.ones((1, 4, 4), bool)

        def __init__(self, p):
            self.p = p

        def candidates(self, cls, max_distance=float("inf"), min_prob=0.0, **kw):
            return [(0, self.p, 0.9)] if cls == "Mug" and self.p >= min_prob else []

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)

        def mask_point(self, mask):
            return np.array([1.0, 0.0, 0.9])

    mug = {"centroid": (1.02, 0.0, 0.9), "bbox": (0.95, -0.05, 0.85, 1.08, 0.05, 0.95),
           "score": 0.9, "cells": np.zeros((1, 2), int)}
    elsewhere = dict(mug, centroid=(2.0, 0.0, 0.9), bbox=(1.95, -0.05, 0.85, 2.05, 0.05, 0.95))
    world = World()
    e = ex.Executor(world=world, program=[])
    world.percept, world.map = Percept(0.3), ScoredMap([mug])
    assert [c[0] for c in e.visible("Mug")] == [0]
    world.map = ScoredMap([elsewhere])
    assert e.visible("Mug") == []
    world.percept = Percept(0.2)                        # below vouched_act_prob
    world.map = ScoredMap([mug])
    assert e.visible("Mug") == []
    world.percept = Percept(0.3)
    e.memory.give_up(mug["centroid"])
    assert e.visible("Mug") == []
    strict = ex.Executor(world=world, program=[],
                         config=ex.ExecutorConfig(vouched_act_prob=0.5))
    world.map = ScoredMap([mug])
    assert strict.visible("Mug") == []                  # switched off: the frame alone


def test_an_exploration_leg_levels_the_camera_and_turns_once_per_spot():
    """An exploration leg first tilts back to explore_horizon (a look down at a counter
    left it at 60); a leg that ends where the last full turn was made does not turn
    again, one that ends elsewhere does."""
    from ecl_agent import executor as ex

    class Map:
        def instances(self, cls, min_prob=0.5):
            return []

    class World:
        pose = (0.0, 0.0, 0.0, 60.0)
        map = Map()

        def set_nav_goal(self, xy):
            pass

    world = World()
    e = ex.Executor(world=world, program=[])
    e.goal_disc = lambda xy, radius=0.5: None

    def navigate(goal, stop_when=None):
        yield from ()
        return False
    e.navigate = navigate
    explore = ex.search.MapAndExplore.explore
    actions = [a["action"] for a in explore(e, ex.Target("Mug"), (3.0, 0.0))]
    assert actions == ["LookUp", "LookUp"] + ["RotateLeft"] * 4
    world.pose = (0.1, 0.0, 0.0, 30.0)                 # the next goal could not be walked to
    assert [a["action"] for a in explore(e, ex.Target("Mug"), (0.0, 3.0))] == []
    world.pose = (1.0, 0.0, 0.0, 30.0)                 # this one could
    assert [a["action"] for a in explore(e, ex.Target("Mug"), (0.0, -3.0))] == ["RotateLeft"] * 4


def test_a_family_word_lets_the_executor_go_for_the_other_member():
    """"The knife" read as Knife: when no knife is found, the parser's alternatives
    (ButterKnife) are looked for and the rest of the program reads the one found; without
    alternatives the subgoal fails, and a lamp still falls back on the other lamp."""
    from ecl_agent import executor as ex
    from ecl_agent.executor.world import SubgoalFailed
    from ecl_agent.executor.subgoals import goto_location

    class World:
        pose = (0.0, 0.0, 0.0, 30.0)
        events = []

        def event(self, name, **fields):
            self.events.append((name, fields))

    program = [{"action": "GotoLocation", "target": "Knife"},
               {"action": "PickupObject", "target": "Knife"}]

    def executor(alternatives, present):
        e = ex.Executor(world=World(), program=list(program), alternatives=alternatives)
        sought = []

        def goto(cls, avoid_placed=False, close=False, head_on=False):
            sought.append(cls)
            yield from ()
            return cls in present
        e.goto = goto
        return e, sought

    e, sought = executor({"Knife": ["ButterKnife"]}, {"ButterKnife"})
    _drain(goto_location(e, e.program[0]))
    assert sought == ["Knife", "ButterKnife"] and e.program[1]["target"] == "ButterKnife"
    e, sought = executor(None, {"ButterKnife"})
    with pytest.raises(SubgoalFailed):
        _drain(goto_location(e, e.program[0]))
    assert sought == ["Knife"]
    e, sought = executor(None, {"DeskLamp"})
    _drain(goto_location(e, {"action": "GotoLocation", "target": "FloorLamp"}))
    assert sought == ["FloorLamp", "DeskLamp"]
