"""The Gymnasium environment ``ECLSim/Household-v0``.

Example:
    >>> import gymnasium as gym, ecl_sim
    >>> env = gym.make("ECLSim/Household-v0", width=224, height=224)
    >>> obs, info = env.reset(seed=0, options={"scene": "kitchen_0000_p0"})
    >>> obs, reward, terminated, truncated, info = env.step({"action": "MoveAhead"})

Actions are ALFRED's (:data:`ecl_sim.actions.ACTIONS`). ``step`` takes a dict
``{"action": index or name, "mask": [H, W] bool}``; the mask picks the
interaction target by ALFRED's rule (of the instances under it, ranked by IoU with
the mask, the first not held and within 1.5 m). The expert may pass ``"object_id"`` instead of a mask. A bare
index or name is accepted for navigation actions.

Observations hold only what a learning agent may use: ``rgb`` [H, W, 3] uint8,
``depth`` [H, W] float32 metres, ``instance`` [H, W] int32 stable instance ids
(class-free), ``odometry`` [4] float32 = (forward m, left m, yaw rad, horizon
rad) of the last action in the previous agent frame. Everything privileged —
the instance id -> scene id -> class table, object states, the agent's pose,
the navigable grid, goal conditions — sits in ``info["privileged"]``, a read-only
mapping (:class:`Privileged`) read like a dict: ``info["privileged"]["navigable"]["free"]``.
``privileged=False`` leaves it out of ``info``.

Reset options (all optional):

* ``scene``: a scene id of the env's split, or ``spec``: a :class:`SceneSpec`; else the
  constructor's ``scene``, else a scene of ``split`` drawn with the reset's RNG.
* ``task``: a task dict (:func:`ecl_sim.tasks.validate_task`); ``"sample"``; or
  ``None`` for an episode without a task (reward always 0). **Without a ``task`` key a
  task is sampled**, as ``"sample"`` does: :func:`ecl_sim.tasks.sample_task`'s rule
  with the env's RNG after ``reset(seed=...)``, so the same seed and scene give the
  same task. A scene with no feasible task gives an episode without one. The task in
  force is ``info["privileged"]["task"]``.

Episodes end on ``Stop`` (terminated) or at ALFRED's limits: 1000 steps or
10 failed actions (truncated). The reward is the change in the fraction of
goal conditions met when a task is set, else 0.

``render()`` follows ``render_mode``: ``None`` renders nothing (returns None),
``"rgb_array"`` returns the last observation's ``rgb``.

Vector envs: ``gym.make_vec("ECLSim/Household-v0", num_envs=N, vectorization_mode=
"sync" | "async")`` works. Gymnasium merges plain-dict infos key by key into batched
arrays, which cannot hold the navigable grid (its shape changes with the scene) nor
per-scene tables; :class:`Privileged` is not a dict, so a vector env keeps it whole:
``infos["privileged"]`` is an object array with each sub-env's record (``None`` and
``infos["_privileged"][i]`` False where sub-env ``i`` gave none).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ecl_sim.actions import ACTIONS, INTERACTION, ActionError, action_name
from ecl_sim.camera import FAR
from ecl_sim.navgrid import GRID
from ecl_sim.sim import Simulator
from ecl_sim.spec import SceneSpec
from ecl_sim.splits import SPLITS, list_scenes, load_scene
from ecl_sim import tasks as task_lib

MAX_STEPS = 1000
MAX_FAILURES = 10
MAX_INSTANCES = 1 << 15
RENDER_MODES = ("rgb_array",)


class Privileged(Mapping):
    """One step's privileged ground truth: a read-only mapping of plain data.

    Not a ``dict`` on purpose (see the module docstring): Gymnasium's vector envs keep
    it whole, one record per sub-env, instead of batching its fields. It pickles
    (async vector envs send it between processes); ``dict(record)`` copies it.
    """

    def __init__(self, fields: dict):
        self._fields = dict(fields)

    def __getitem__(self, key):
        return self._fields[key]

    def __iter__(self) -> Iterator:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __eq__(self, other) -> bool:
        """Field by field, arrays element-wise (the navigable grid is an array)."""
        if not isinstance(other, Mapping):
            return NotImplemented
        return _same(self._fields, dict(other))

    __hash__ = None

    def __repr__(self) -> str:
        return f"Privileged({sorted(self._fields)})"


def _same(a, b) -> bool:
    """Deep equality of plain data holding numpy arrays."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.shape == b.shape and bool(np.array_equal(a, b)))
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    return bool(a == b)


_FEASIBLE: dict[str, dict[str, list[dict]]] = {}  # spec JSON -> feasible tasks by type
FEASIBLE_CACHE_SIZE = 256  # scenes; the benchmark has fewer


def _feasible_by_type(spec: SceneSpec) -> dict[str, list[dict]]:
    """:func:`ecl_sim.tasks.feasible_tasks` of each type, a pure function of the spec,
    cached by the spec's JSON (the oldest entry goes first when full)."""
    key = spec.to_json()
    if key not in _FEASIBLE:
        if len(_FEASIBLE) >= FEASIBLE_CACHE_SIZE:
            del _FEASIBLE[next(iter(_FEASIBLE))]
        _FEASIBLE[key] = {t: task_lib.feasible_tasks(spec, t) for t in task_lib.TASK_TYPES}
    return _FEASIBLE[key]


class HouseholdEnv(gym.Env):
    """``ECLSim/Household-v0`` (see the module docstring). ``scene`` / ``split``: where
    episodes happen when reset names no scene; ``width`` x ``height``: image size;
    ``egl``: GPU rendering; ``max_steps`` / ``max_failures``: the truncation limits;
    ``render_mode``: None or ``"rgb_array"``; ``privileged``: whether ``info`` carries
    ``"privileged"`` (learning code that never reads it may switch it off)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(self, scene: str | None = None, split: str = "train", width: int = 300,
                 height: int = 300, egl: bool = False, max_steps: int = MAX_STEPS,
                 max_failures: int = MAX_FAILURES, render_mode: str | None = None,
                 privileged: bool = True):
        if split not in SPLITS:
            raise ValueError(f"split: expected one of {SPLITS}, got {split!r}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode: expected None or one of {RENDER_MODES}, "
                             f"got {render_mode!r}")
        if not isinstance(privileged, bool):
            raise TypeError(f"privileged: expected a bool, got {privileged!r}")
        if width < 16 or height < 16:
            raise ValueError(f"image size must be at least 16x16, got {width}x{height}")
        self.scene, self.split = scene, split
        self.width, self.height = width, height
        self.max_steps, self.max_failures = max_steps, max_failures
        self.render_mode = render_mode
        self.privileged = privileged
        self.sim = Simulator(width, height, egl=egl)
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "depth": spaces.Box(0.0, FAR, (height, width), np.float32),
            "instance": spaces.Box(0, MAX_INSTANCES, (height, width), np.int32),
            "odometry": spaces.Box(-2 * np.pi, 2 * np.pi, (4,), np.float32),
        })
        self.action_space = spaces.Dict({
            "action": spaces.Discrete(len(ACTIONS)),
            "mask": spaces.MultiBinary([height, width]),
        })
        self._spec_cache: dict[str, SceneSpec] = {}
        self._obs = None
        self._done = True

    # --- episode ------------------------------------------------------------------------
    def _spec(self, options: dict) -> SceneSpec:
        if isinstance(options.get("spec"), SceneSpec):
            return options["spec"]
        scene = options.get("scene") or self.scene
        if scene is None:
            ids = list_scenes(self.split)
            scene = ids[int(self.np_random.integers(len(ids)))]
        if scene not in self._spec_cache:
            self._spec_cache[scene] = load_scene(scene)
        return self._spec_cache[scene]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        spec = self._spec(options)
        self.sim.load(spec)
        self.task = self._task(options.get("task", "sample"), spec)
        self.steps = 0
        self.failures = 0
        self._done = False
        self._start_state = self.sim.snapshot()
        self._goal = self._goal_conditions(self._start_state)
        self._obs = self._observation(np.zeros(4, np.float32))
        return self._obs, self._info(None, self.sim.snapshot())

    def step(self, action):
        name, mask, object_id = _parse_action(action)
        if self._done:
            info = self._info(None, self.sim.snapshot())
            info.update(action=name, success=False, error="episode over: call reset()")
            return self._obs, 0.0, True, False, info
        before = self.sim.agent_pose()
        result = self.sim.act(name, mask=mask if _is_interaction(name) else None,
                              object_id=object_id)
        self.steps += 1
        self.failures += 0 if result.success else 1
        odom = _odometry(before, self.sim.agent_pose()) if result.success else np.zeros(4)
        self._obs = self._observation(odom.astype(np.float32))
        state = self.sim.snapshot()
        met, total = self._goal_conditions(state)
        reward = (met - self._goal[0]) / total if total else 0.0
        self._goal = (met, total)
        terminated = name == "Stop"
        truncated = not terminated and (self.steps >= self.max_steps
                                        or self.failures >= self.max_failures)
        self._done = terminated or truncated
        info = self._info(result, state)
        return self._obs, float(reward), terminated, truncated, info

    def render(self):
        """The last frame (``rgb``) with ``render_mode="rgb_array"``; None without a
        render mode or before the first reset."""
        if self.render_mode is None or self._obs is None:
            return None
        return self._obs["rgb"]

    def close(self):
        self.sim.close()

    # --- helpers ------------------------------------------------------------------------
    def _task(self, task, spec: SceneSpec) -> dict | None:
        """The episode's task from the ``task`` reset option (see the module docstring)."""
        if task is None:
            return None
        if isinstance(task, str):
            if task != "sample":
                raise ValueError(f"options['task']: expected a task dict, 'sample' or None, "
                                 f"got {task!r}")
            return self._sample_task(spec)
        if not isinstance(task, Mapping):
            raise TypeError(f"options['task']: expected a task dict, 'sample' or None, "
                            f"got {type(task).__name__}")
        return task_lib.validate_task(dict(task))

    def _sample_task(self, spec: SceneSpec) -> dict | None:
        """:func:`ecl_sim.tasks.sample_task`'s rule with the env's RNG, over the scene's
        feasible tasks computed once per scene and process (they take about a second)."""
        by_type = _feasible_by_type(spec)
        types = [t for t in task_lib.TASK_TYPES if by_type[t]]
        if not types:
            return None
        combos = by_type[types[int(self.np_random.integers(len(types)))]]
        return dict(combos[int(self.np_random.integers(len(combos)))])

    def _goal_conditions(self, state: dict) -> tuple[int, int]:
        return task_lib.goal_conditions(self.task, state) if self.task else (0, 0)

    def _observation(self, odometry: np.ndarray) -> dict:
        o = self.sim.observe()
        return {"rgb": o.rgb, "depth": np.clip(o.depth, 0.0, FAR), "instance": o.instance,
                "odometry": odometry}

    @property
    def start_state(self) -> dict:
        """The privileged world state at reset (for strict success and evaluation)."""
        return self._start_state

    def _info(self, result, state: dict) -> dict:
        met, total = self._goal
        info = {
            "action": result.action if result else None,
            "success": result.success if result else True,
            "error": result.error if result else None,
            "steps": self.steps,
            "failures": self.failures,
        }
        if self.privileged:
            info["privileged"] = Privileged({
                "scene_id": self.sim.spec.scene_id,
                "agent": self.sim.agent_pose(),
                "target": result.target if result else None,
                "instances": {i: (t, self.sim.states[t].cls)
                              for i, t in enumerate(self.sim.instance_ids) if t is not None},
                "state": state,
                "task": dict(self.task) if self.task else None,
                "goal_conditions": [met, total],
                "navigable": {"x0": self.sim.grid.x0, "y0": self.sim.grid.y0,
                              "step": GRID, "free": self.sim.grid.free.copy()},
            })
        return info


def _is_interaction(name: str) -> bool:
    return name in INTERACTION


def _parse_action(action):
    if isinstance(action, dict):
        if "action" not in action:
            raise ActionError(f"action dict needs an 'action' key, got keys {sorted(action)}")
        return action_name(action["action"]), action.get("mask"), action.get("object_id")
    return action_name(action), None, None


def _odometry(before: dict, after: dict) -> np.ndarray:
    """Pose change expressed in the previous agent frame: forward, left, dyaw, dhorizon."""
    dx, dy = after["x"] - before["x"], after["y"] - before["y"]
    yaw = math.radians(before["yaw"])
    fwd = math.cos(yaw) * dx + math.sin(yaw) * dy
    left = -math.sin(yaw) * dx + math.cos(yaw) * dy
    dyaw = (after["yaw"] - before["yaw"] + 180.0) % 360.0 - 180.0
    return np.array([fwd, left, math.radians(dyaw),
                     math.radians(after["horizon"] - before["horizon"])])
