"""The Embodied Concept Learner as an agent of the benchmark (``ecl_sim.agent`` protocol).

Per episode: the parser turns the goal instruction into a subtask program; per step,
odometry updates the pose (episode-start frame), perception gives depth, σ and
grounded proposals, the map constructor fuses them, and the program executor picks
the next action. The variants differ only in their parts:

* ``ecl`` -- self-supervised depth + learned concepts (``access="sensors"``);
* ``ecl-depth`` -- depth trained with depth labels, concepts still self-supervised;
* ``ecl-paper-recipe`` -- as ``ecl``, with concepts from the paper's recipe (frame-level
  matching of program words to predicted proposals; no instance-id tracking);
* ``ecl-geometric`` -- as ``ecl``, with concepts from the propagated recipe on predicted
  proposals tracked across frames by their 3-D points (no instance ids, no ground-truth
  masks at training);
* ``ecl-oracle`` -- ground-truth depth and segmentation (``access="oracle"``).
"""

from __future__ import annotations

import numpy as np

from ecl_agent import navigation
from ecl_agent.container_prior import ContainerPrior
from ecl_agent.executor import Executor, Unreachable
from ecl_agent.perception import CLASSES, held_proposal, held_region
from ecl_agent.pose import PoseTracker
from ecl_agent.search_prior import frontier_goal
from ecl_agent.semantic_map import MapConfig, SemanticMap
from ecl_sim.agent import EpisodeStart
from ecl_sim.camera import camera_to_world, hand_pixel, pixel_rays


HELD_RANGE = 0.65  # metres: while holding, nearer pixels are the held object
CHANGES_WHAT = ("SliceObject",)  # actions after which the target is another class


class ECLAgent:
    def __init__(self, parser, perception, access: str = "sensors", prior=None,
                 fusion: str = "bayes", name: str = "ecl", seed: int = 0,
                 containers: ContainerPrior | None = None, floor_ratio: float = 1.0):
        self.parser = parser
        self.container_prior = containers or ContainerPrior()
        self.perception = perception
        self.access = access
        self.prior = prior
        self.fusion = fusion
        self.floor_ratio = floor_ratio  # the map's obstacle rule (see MapConfig)
        self.name = name
        self.seed = seed

    # --- protocol ----------------------------------------------------------------------
    def reset(self, start: EpisodeStart) -> None:
        self.tracker = PoseTracker(horizon_deg=start.horizon)
        config = MapConfig(fusion=self.fusion, floor_ratio=self.floor_ratio)
        self.map = SemanticMap(len(CLASSES), config, class_names=CLASSES)
        self.rays = pixel_rays(start.width, start.height, start.fov_deg)
        self.hand_uv = hand_pixel(start.width, start.height, start.fov_deg)
        self.percept = None
        self.last_success = True
        self.nav_goal = None
        self._events: list[dict] = []
        self._steps = 0
        self._last_action = None
        self._acted_at = None  # world point of the last state-changing interaction's mask
        self._plan = None  # (map version and position, goal mask, plan) of the last plan
        self.holding = False
        self.silhouettes: dict[int, np.ndarray] = {}  # held object's pixels by camera tilt
        parsed = self.parser.parse(start.instruction)
        self.program = parsed["program"]
        self.event("parsed", task_type=parsed.get("task_type"),
                   confidence=round(float(parsed.get("confidence", 0.0)), 4),
                   program=parsed.get("program_text"))
        # the episode's seed alone (never a per-process counter): the same episode gives
        # the same actions whatever worker runs it, in whatever order
        self._gen = Executor(self, self.program, seed=[self.seed, start.seed],
                             alternatives=parsed.get("alternatives")).run()

    def act(self, observation: dict) -> dict:
        self.last_success = bool(observation["last_action_success"])
        if self.last_success and self._last_action in ("PickupObject", "PutObject"):
            self.holding = self._last_action == "PickupObject"
        if self.last_success and self._acted_at is not None:
            self.map.forget(self._acted_at)  # e.g. a tomato is slices now: map them anew
        self.tracker.update(observation["odometry"])
        self.percept = self.perception.perceive(observation, horizon=self.tracker.pose[3])
        p = self.percept
        if self.holding:  # the carried object fills the view close up: not part of the room
            p.hide(self._held_silhouette(p))
        else:
            self.silhouettes = {}
        self.map.update(self.tracker.camera_pose(), p.depth_for_map(), p.segments(), p.probs,
                        p.sigma)
        try:
            action = next(self._gen)
        except StopIteration:
            action = {"action": "Stop"}
        self._last_action = action["action"]
        changes = "mask" in action and action["action"] in CHANGES_WHAT
        self._acted_at = self.mask_point(action["mask"]) if changes else None
        self._steps += 1
        return action

    def _held_silhouette(self, p) -> np.ndarray:
        """The held object's pixels in this frame: what lies nearer than ``HELD_RANGE``
        at the hand pixel, or, when the depth sees nothing near there (a self-supervised
        depth reads an object moving with the camera far away), the proposal over the
        hand pixel. It rides at a fixed offset from the camera, so its silhouette depends
        on the camera tilt only: one seen before at this tilt stands in when this frame's
        near surfaces cannot be told apart."""
        region = held_region(p.ranges(), p.ranges() < HELD_RANGE, self.hand_uv)
        if region is not None and not region.any():  # the depth does not see it near
            region = held_proposal(p.masks, self.hand_uv)
        horizon = round(self.pose[3])
        if region is not None:
            self.silhouettes[horizon] = region
            return region
        if self.silhouettes:
            return self.silhouettes[min(self.silhouettes, key=lambda h: abs(h - horizon))]
        return np.zeros(p.depth.shape, bool)

    def events(self) -> list[dict]:
        return list(self._events)

    # --- the executor's world ------------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float, float]:
        return self.tracker.pose

    def event(self, name: str, **fields) -> None:
        self._events.append({"step": self._steps, "event": name, **fields})

    def plan_step(self, goal_mask: np.ndarray) -> str | None:
        """The next lattice move toward ``goal_mask`` by fast marching on the current map
        (re-planned every step); None once arrived; raises Unreachable. Asked twice for
        the same goal on the same map and pose (the executor checks a goal is reachable
        before walking to it), the plan is computed once."""
        key = (self.map.version, tuple(self.pose[:2]))
        if self._plan is not None and self._plan[0] == key and \
                np.array_equal(self._plan[1], goal_mask):
            plan = self._plan[2]
        else:
            plan = navigation.plan(self.map.obstacle(), self.map.explored(), self.pose[:2],
                                   goal_mask, self.map.grid)
            self._plan = (key, goal_mask.copy(), plan)
        if plan is None:
            raise Unreachable("no path to the goal cells")
        return navigation.next_action(self.pose, plan)

    def set_nav_goal(self, xy) -> None:
        self.nav_goal = None if xy is None else (float(xy[0]), float(xy[1]))

    def search_goal(self, cls: str, rng: np.random.Generator, visited=()):
        """Where to look for ``cls``: the search prior over unexplored cells, else the
        nearest frontier away from the goals already ``visited``."""
        explored = self.map.explored()
        if self.prior is not None:
            # a learned search policy also reads the map's classes
            extra = {"semantic": self.map.semantic()} if getattr(self.prior, "reads_map",
                                                                 False) else {}
            goal = self.prior.sample(cls, self.map.grid, explored, self.map.obstacle(), rng,
                                     **extra)
            if goal is not None and all(np.hypot(goal[0] - v[0], goal[1] - v[1]) > 0.75
                                        for v in visited):
                return goal
        return frontier_goal(self.pose, self.map.grid, explored, self.map.obstacle(), visited)

    def containers(self, cls: str) -> dict[str, float]:
        return self.container_prior.weights(cls)

    def mask_point(self, mask: np.ndarray):
        """World (episode-frame) xyz of a mask's median-depth pixel."""
        d = self.percept.depth
        ys, xs = np.nonzero(mask & np.isfinite(d) & (d > 0))
        if not len(ys):
            return None
        k = np.argsort(d[ys, xs])[len(ys) // 2]
        cam = self.rays[ys[k], xs[k]] * d[ys[k], xs[k]]
        T = camera_to_world(self.tracker.camera_pose())
        return T[:3, :3] @ cam + T[:3, 3]

    # --- recordings -----------------------------------------------------------------------
    def debug_layers(self) -> dict:
        """Layers in the episode-start frame (the harness places them in the world)."""
        if self.percept is None:
            return {}
        p = self.percept
        seg = p.segments()
        concept = np.zeros(seg.shape, np.int32)
        if len(p.masks):
            best = p.probs.argmax(1)
            concept[seg >= 0] = best[seg[seg >= 0]] + 1
        g = self.map.grid
        return {"depth": p.depth, "depth_sigma": p.sigma, "concept_mask": concept,
                "bev_semantic": (self.map.semantic() + 1).astype(np.int32).T,
                "bev_obstacle": self.map.obstacle().T, "bev_explored": self.map.explored().T,
                "bev_frame": (g.x0 + g.resolution / 2, g.y0 + g.resolution / 2, g.resolution),
                "nav_goal": self.nav_goal}

