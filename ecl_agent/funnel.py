"""Where a learned agent loses the objects of a failed episode (evaluation side only).

A failed episode is run again with the same agent and, frame by frame, what the agent
made of the frame is set beside the ground truth (privileged: the instance -> class
table and the true depth, read here only). For every object class the episode's
ground-truth program names (the task's target, receptacle, movable receptacle, lamp,
slice, and the tools and appliances its subgoals use) the stages are:

* ``parsed`` -- the agent's own (parsed) program names the class;
* ``seen`` -- an instance of the class is in view (its largest share of the image and
  its nearest distance are kept);
* ``proposed`` -- a class-agnostic proposal overlaps that instance with IoU >= 0.5;
* ``grounded_top3`` / ``grounded_top1`` -- that proposal's class probabilities rank the
  class among the first three / first;
* ``mapped`` -- the map holds an instance of the class at least
  :data:`ecl_agent.executor.MIN_INSTANCE_PROB` likely (what the executor goes to) within
  :data:`MAP_MARGIN` of the true instance's points (the true depth back-projected from
  the agent's pose); each trace also keeps how near the map came (``map_gap``) and when
  it first held the class anywhere (``mapped_anywhere``: a false or misplaced one);
* ``reached`` -- an instance was in view within the simulator's reach
  (:data:`ecl_sim.actions.INTERACT_DISTANCE`, camera to its nearest visible point);
* ``acted`` -- the recorded episode holds an interaction whose target was of the class.

The *funnel* counts, per stage, the objects that passed it and every stage before it;
``passed`` counts each stage on its own.

The agent's percept and map after ``act(observation)`` describe that observation, so the
frame is watched inside ``act`` (:class:`WatchedAgent`, with the env's last observation
from :class:`EnvTap`) rather than in ``run_episode``'s ``on_step`` callback, which comes
one frame later and misses the first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ecl_agent.executor import MIN_INSTANCE_PROB
from ecl_agent.grounding_eval import IOU, iou_matrix
from ecl_agent.perception import CLASS_INDEX
from ecl_sim.actions import INTERACT_DISTANCE, INTERACTION
from ecl_sim.camera import camera_to_world

STAGES: tuple[str, ...] = ("parsed", "seen", "proposed", "grounded_top3", "grounded_top1",
                           "mapped", "reached", "acted")
ROLES = {"object_target": "target", "parent_target": "receptacle",
         "mrecep_target": "movable_receptacle", "toggle_target": "toggle"}
OTHER = "other"  # a class only the program's subgoals name (knife, appliance, basin)
MAP_MARGIN = 0.25  # metres between a mapped instance's box and the true points it covers
MAX_POINTS = 256  # true points of an instance compared with the map (evenly subsampled)
TOP_K = 3


# --- which objects --------------------------------------------------------------------

def program_classes(program: list[dict]) -> list[str]:
    """The classes a subgoal program names (targets and receptacles), in order."""
    out: list[str] = []
    for sg in program:
        for key in ("target", "receptacle"):
            c = sg.get(key)
            if c is not None and c not in out:
                out.append(c)
    return out


def program_objects(task: dict, program: list[dict]) -> dict[str, str]:
    """``{class: role}`` for every class ``program`` names; the role comes from the
    task's parameter naming it (``target``, ``receptacle``, ``movable_receptacle``,
    ``toggle``, ``slice`` for the sliced target's class), else ``other``."""
    from ecl_sim.tasks import goal_class
    roles: dict[str, str] = {}
    for key, role in ROLES.items():
        if task.get(key):
            roles.setdefault(task[key], role)
    if task.get("object_sliced"):
        roles.setdefault(goal_class(task), "slice")
    return {c: roles.get(c, OTHER) for c in program_classes(program)}


# --- one frame against the ground truth ----------------------------------------------

def class_ids(table: dict, classes) -> dict[str, list[int]]:
    """``{class: [instance id]}`` from the privileged table ``{id: (thing id, class)}``."""
    out: dict[str, list[int]] = {c: [] for c in classes}
    for i, (_, cls) in table.items():
        if cls in out:
            out[cls].append(int(i))
    return out


def nearest_range(depth: np.ndarray, mask: np.ndarray, rays: np.ndarray) -> float:
    """Metres from the camera to the nearest pixel of ``mask`` (true z-depth times the
    length of the pixel's z = 1 ray); inf when no pixel has a reading."""
    d = depth[mask]
    r = d * np.linalg.norm(rays[mask], axis=-1)
    r = r[np.isfinite(r) & (d > 0)]
    return float(r.min()) if r.size else math.inf


def best_proposal(mask: np.ndarray, proposals: np.ndarray) -> tuple[int | None, float]:
    """The proposal (index into ``proposals`` [N, H, W]) with the best IoU with ``mask``,
    and that IoU; (None, 0.0) without proposals."""
    if not len(proposals):
        return None, 0.0
    iou = iou_matrix(mask[None], np.asarray(proposals, bool))[0]
    k = int(iou.argmax())
    return k, float(iou[k])


def class_rank(probs: np.ndarray, cls: str) -> int | None:
    """0-based rank of ``cls`` among a proposal's class probabilities (ties in column
    order, as argmax breaks them); None when its probability is 0."""
    c = CLASS_INDEX[cls]
    if not probs[c] > 0:
        return None
    order = np.argsort(-np.asarray(probs), kind="stable")
    return int(np.flatnonzero(order == c)[0])


def true_points(depth: np.ndarray, mask: np.ndarray, rays: np.ndarray, camera_pose,
                max_points: int = MAX_POINTS) -> np.ndarray:
    """float [P, 3]: ``mask``'s pixels back-projected with the true depth into the frame
    of ``camera_pose`` (the agent's own pose estimate: the map's frame), at most
    ``max_points`` of them, evenly spread."""
    ys, xs = np.nonzero(mask & np.isfinite(depth) & (depth > 0))
    if len(ys) > max_points:
        pick = np.linspace(0, len(ys) - 1, max_points).round().astype(int)
        ys, xs = ys[pick], xs[pick]
    cam = rays[ys, xs] * depth[ys, xs, None]
    T = camera_to_world(camera_pose)
    return cam @ T[:3, :3].T + T[:3, 3]


def box_distance(points: np.ndarray, bbox) -> float:
    """Metres from the nearest of ``points`` [P, 3] to the box (xmin, ymin, zmin, xmax,
    ymax, zmax); 0 inside; inf without points."""
    if not len(points):
        return math.inf
    lo, hi = np.asarray(bbox[:3], float), np.asarray(bbox[3:], float)
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return float(np.linalg.norm(gap, axis=1).min())


def mapped_score(points: np.ndarray, instances: list[dict],
                 margin: float = MAP_MARGIN) -> float | None:
    """The best score of the mapped ``instances`` (dicts with ``bbox`` and ``score``, as
    :meth:`SemanticMap.instances` gives them) lying within ``margin`` of ``points``;
    None when none does."""
    near = [i["score"] for i in instances if box_distance(points, i["bbox"]) <= margin]
    return max(near) if near else None


def map_gap(points: np.ndarray, instances: list[dict]) -> float:
    """Metres from ``points`` to the nearest of the mapped ``instances``' boxes (inf
    without instances): how far off the map holds the class when it holds it elsewhere."""
    return min((box_distance(points, i["bbox"]) for i in instances), default=math.inf)


# --- per-object traces ----------------------------------------------------------------

@dataclass
class ObjectTrace:
    """What happened to one object class of an episode, stage by stage."""

    cls: str
    role: str
    first: dict = field(default_factory=dict)  # stage -> first step (frame) it passed
    max_area: float = 0.0  # largest share of the image of an instance in view
    max_pixels: int = 0
    min_distance: float = math.inf  # metres, camera to the nearest visible point
    best_iou: float = 0.0  # best IoU of a proposal with an instance in view
    best_rank: int | None = None  # best rank of the class on a proposal with IoU >= 0.5
    map_score: float | None = None  # best score of a mapped instance over a true one
    map_gap: float = math.inf  # metres from a true instance in view to the nearest mapped one
    mapped_anywhere: int | None = None  # first step the map held the class anywhere
    acted_rerun: bool = False  # the re-run also acted on the class

    def passed(self, stage: str, step: int) -> None:
        if stage not in STAGES:
            raise ValueError(f"unknown funnel stage {stage!r}; expected one of {STAGES}")
        self.first.setdefault(stage, int(step))

    def to_dict(self) -> dict:
        return {"cls": self.cls, "role": self.role,
                "first": {s: self.first[s] for s in STAGES if s in self.first},
                "max_area": round(self.max_area, 6), "max_pixels": self.max_pixels,
                "min_distance": None if math.isinf(self.min_distance)
                else round(self.min_distance, 4),
                "best_iou": round(self.best_iou, 4), "best_rank": self.best_rank,
                "map_score": None if self.map_score is None else round(self.map_score, 4),
                "map_gap": None if math.isinf(self.map_gap) else round(self.map_gap, 4),
                "mapped_anywhere": self.mapped_anywhere,
                "acted_rerun": self.acted_rerun}


class FunnelWatch:
    """Traces of ``objects`` (``{class: role}``) built from frames: :meth:`observe` one
    frame with the agent's view of it (``agent.percept``, ``agent.map``, ``agent.rays``,
    ``agent.tracker.camera_pose()``), the ground truth in ``obs`` and ``info``."""

    def __init__(self, objects: dict[str, str], min_prob: float = MIN_INSTANCE_PROB,
                 margin: float = MAP_MARGIN):
        self.traces = {c: ObjectTrace(c, r) for c, r in objects.items()}
        self.min_prob = min_prob
        self.margin = margin
        self.step = 0

    def parsed(self, program: list[dict]) -> None:
        for c in program_classes(program):
            if c in self.traces:
                self.traces[c].passed("parsed", 0)

    def observe(self, obs: dict, info: dict, agent) -> None:
        inst = obs["instance"]
        present = set(np.unique(inst).tolist())
        ids = class_ids(info["privileged"]["instances"], self.traces)
        for cls, trace in self.traces.items():
            for i in ids[cls]:
                if i in present:
                    self._instance(trace, inst == i, obs["depth"], agent)
            if trace.mapped_anywhere is None and self._mapped(agent, cls):
                trace.mapped_anywhere = self.step
        self.step += 1

    def _mapped(self, agent, cls: str) -> list[dict]:
        return agent.map.instances(cls, min_prob=self.min_prob)

    def _instance(self, trace: ObjectTrace, mask: np.ndarray, depth: np.ndarray,
                  agent) -> None:
        s = self.step
        trace.passed("seen", s)
        n = int(mask.sum())
        trace.max_pixels = max(trace.max_pixels, n)
        trace.max_area = max(trace.max_area, n / mask.size)
        trace.min_distance = min(trace.min_distance, nearest_range(depth, mask, agent.rays))
        if trace.min_distance <= INTERACT_DISTANCE:
            trace.passed("reached", s)
        self._grounding(trace, mask, agent.percept)
        if "mapped" not in trace.first:
            self._mapping(trace, mask, depth, agent)

    def _grounding(self, trace: ObjectTrace, mask: np.ndarray, percept) -> None:
        k, iou = best_proposal(mask, percept.masks)
        trace.best_iou = max(trace.best_iou, iou)
        if k is None or iou < IOU:
            return
        trace.passed("proposed", self.step)
        rank = class_rank(percept.probs[k], trace.cls)
        if rank is None:
            return
        trace.best_rank = rank if trace.best_rank is None else min(trace.best_rank, rank)
        if rank < TOP_K:
            trace.passed("grounded_top3", self.step)
        if rank == 0:
            trace.passed("grounded_top1", self.step)

    def _mapping(self, trace: ObjectTrace, mask: np.ndarray, depth: np.ndarray,
                 agent) -> None:
        points = true_points(depth, mask, agent.rays, agent.tracker.camera_pose())
        mapped = self._mapped(agent, trace.cls)
        trace.map_gap = min(trace.map_gap, map_gap(points, mapped))
        score = mapped_score(points, mapped, self.margin)
        if score is None:
            return
        trace.map_score = score if trace.map_score is None else max(trace.map_score, score)
        trace.passed("mapped", self.step)


def acted_classes(actions: list[dict]) -> dict[str, int]:
    """``{class: first step}`` of the interactions in an action log whose target (the
    record's ``target_class``) was of that class."""
    out: dict[str, int] = {}
    for step, a in enumerate(actions):
        cls = a.get("target_class")
        if a.get("action") in INTERACTION and cls is not None:
            out.setdefault(cls, step)
    return out


def first_mismatch(recorded: list[dict], rerun: list[dict]) -> int | None:
    """The first step at which two action logs differ (action or success), or where the
    shorter ends; None when they are the same."""
    for step, (a, b) in enumerate(zip(recorded, rerun)):
        if (a.get("action"), a.get("success")) != (b.get("action"), b.get("success")):
            return step
    return None if len(recorded) == len(rerun) else min(len(recorded), len(rerun))


# --- counting -------------------------------------------------------------------------

def count_stages(traces: list[dict]) -> dict:
    """``{"objects", "passed": {stage: n}, "funnel": {stage: n}}`` over trace dicts
    (:meth:`ObjectTrace.to_dict`): ``passed`` counts each stage on its own, ``funnel``
    the objects that passed it and every stage before."""
    passed = {s: sum(s in t["first"] for t in traces) for s in STAGES}
    funnel, alive = {}, list(traces)
    for s in STAGES:
        alive = [t for t in alive if s in t["first"]]
        funnel[s] = len(alive)
    return {"objects": len(traces), "passed": passed, "funnel": funnel}


def lost_at(traces: list[dict]) -> dict:
    """Per stage, the objects the funnel lost there (passed every stage before it, not
    it): ``{stage: {"n", "median_max_area", "median_min_distance"}}`` (medians over those
    ever seen; None when none was), the objects that passed every stage under ``"none"``."""
    groups: dict[str, list[dict]] = {s: [] for s in (*STAGES, "none")}
    for t in traces:
        groups[next((s for s in STAGES if s not in t["first"]), "none")].append(t)

    def median(values):
        values = [v for v in values if v is not None]
        return float(np.median(values)) if values else None

    return {s: {"n": len(g),
                "median_max_area": median([t["max_area"] for t in g if "seen" in t["first"]]),
                "median_min_distance": median([t["min_distance"] for t in g])}
            for s, g in groups.items()}


def summarize(episodes: list[dict]) -> dict:
    """A split's funnel over its diagnosed episodes (:func:`diagnose_episode` results):
    all objects, and per role; how many re-runs differed from their record."""
    traces = [t for e in episodes for t in e["objects"]]
    roles = sorted({t["role"] for t in traces})
    return {"episodes": len(episodes),
            "mismatched": sum(e["mismatch"] is not None for e in episodes),
            "rerun_succeeded": sum(bool(e["rerun_success"]) for e in episodes),
            **count_stages(traces), "lost_at": lost_at(traces),
            "by_role": {r: count_stages([t for t in traces if t["role"] == r]) for r in roles}}


# --- re-running an episode ------------------------------------------------------------

class EnvTap:
    """The env, unchanged, keeping its last observation and info (privileged included)
    for the watch."""

    def __init__(self, env):
        self._env = env
        self.obs = self.info = None

    def reset(self, *args, **kwargs):
        self.obs, self.info = self._env.reset(*args, **kwargs)
        return self.obs, self.info

    def step(self, action):
        out = self._env.step(action)
        self.obs, self.info = out[0], out[4]
        return out

    def __getattr__(self, name):
        return getattr(self._env, name)


class WatchedAgent:
    """``agent`` behind the same protocol; after each of its actions, ``watch`` observes
    the frame it acted on (from ``tap``) with the agent's percept and map of it."""

    def __init__(self, agent, tap: EnvTap, watch: FunnelWatch):
        self.agent, self.tap, self.watch = agent, tap, watch
        self.access = agent.access

    def reset(self, start) -> None:
        self.agent.reset(start)
        self.watch.parsed(self.agent.program)

    def act(self, observation: dict) -> dict:
        action = self.agent.act(observation)
        self.watch.observe(self.tap.obs, self.tap.info, self.agent)
        return action

    def events(self) -> list[dict]:
        return self.agent.events()


def diagnose_episode(env, agent, record: dict) -> dict:
    """Run ``record``'s episode again with ``agent`` (an ECL agent) in ``env`` and trace
    every object its ground-truth program names; ``acted`` comes from the record."""
    from ecl_sim.evaluation import make_episode, run_episode
    from ecl_sim.programs import build_program
    from ecl_sim.tasks import knife_class
    episode = make_episode(env, record["split"], int(record["episode"]))
    if episode.seed != record["seed"] or episode.task != record["task"]:
        raise ValueError(f"{record['split']} episode {record['episode']}: the benchmark "
                         f"samples another task now (seed {episode.seed} vs the record's "
                         f"{record['seed']}); the record is from another version")
    program = build_program(episode.task, knife=knife_class(env.sim.spec) or "Knife")
    watch = FunnelWatch(program_objects(episode.task, program))
    tap = EnvTap(env)
    rerun = run_episode(tap, WatchedAgent(agent, tap, watch), episode)
    for cls, step in acted_classes(record["actions"]).items():
        if cls in watch.traces:
            watch.traces[cls].passed("acted", step)
    for cls in acted_classes(rerun["actions"]):
        if cls in watch.traces:
            watch.traces[cls].acted_rerun = True
    return {"split": record["split"], "episode": int(record["episode"]),
            "task_type": record["task_type"], "error_mode": record.get("error_mode"),
            "mismatch": first_mismatch(record["actions"], rerun["actions"]),
            "rerun_success": bool(rerun["success"]),
            "objects": [t.to_dict() for t in watch.traces.values()]}


@dataclass(frozen=True)
class FunnelJob:
    record: str  # path of the episode record (JSON)


@dataclass
class FunnelWorker:
    """Pool worker (:mod:`ecl_sim.pool`): one env and one agent per process."""

    agent_factory: Callable
    width: int = 160
    height: int = 160

    def setup(self) -> None:
        import torch

        from ecl_sim.env import HouseholdEnv
        torch.set_num_threads(1)
        self.env = HouseholdEnv(width=self.width, height=self.height)
        self.agent = self.agent_factory()

    def close(self) -> None:
        if getattr(self, "env", None) is not None:
            self.env.close()
            self.env = None

    def run(self, job: FunnelJob) -> dict:
        import json
        from ecl_sim import pool
        try:
            record = json.loads(Path(job.record).read_text())
            return {"status": "done", "result": diagnose_episode(self.env, self.agent, record)}
        except Exception as e:  # reported per episode; the sweep goes on
            return {"status": "crashed", "error": pool.error_text(e)}
