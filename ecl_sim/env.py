"""The Gymnasium environment ``ECLSim/Household-v0``.

Example:
    >>> import gymnasium as gym, ecl_sim
    >>> env = gym.make("ECLSim/Household-v0", width=224, height=224)
    >>> obs, info = env.reset(seed=0, options={"scene": "kitchen_0000_p0"})
    >>> obs, reward, terminated, truncated, info = env.step({"action": "MoveAhead"})

Actions are ALFRED's (:data:`ecl_sim.actions.ACTIONS`). ``step`` takes a dict
``{"action": index or name, "mask": [H, W] bool}``; the mask picks the
interaction target by ALFRED's rule (the visible instance within 1.5 m with the
largest overlap). The expert may pass ``"object_id"`` instead of a mask. A bare
index or name is accepted for navigation actions.

Observations hold only what a learning agent may use: ``rgb`` [H, W, 3] uint8,
``depth`` [H, W] float32 metres, ``instance`` [H, W] int32 stable instance ids
(class-free), ``odometry`` [4] float32 = (forward m, left m, yaw rad, horizon
rad) of the last action in the previous agent frame. Everything privileged —
the instance id -> scene id -> class table, object states, the agent's pose,
the navigable grid, goal conditions — sits in ``info["privileged"]``.

Episodes end on ``Stop`` (terminated) or at ALFRED's limits: 1000 steps or
10 failed actions (truncated). The reward is the change in the fraction of
goal conditions met when a task is set, else 0.
"""

from __future__ import annotations

import math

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


class HouseholdEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, scene: str | None = None, split: str = "train", width: int = 300,
                 height: int = 300, egl: bool = False, max_steps: int = MAX_STEPS,
                 max_failures: int = MAX_FAILURES, render_mode: str | None = None):
        if split not in SPLITS:
            raise ValueError(f"split: expected one of {SPLITS}, got {split!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        if width < 16 or height < 16:
            raise ValueError(f"image size must be at least 16x16, got {width}x{height}")
        self.scene, self.split = scene, split
        self.width, self.height = width, height
        self.max_steps, self.max_failures = max_steps, max_failures
        self.render_mode = render_mode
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
        task = options.get("task")
        if task == "sample":
            task = task_lib.sample_task(spec, self.np_random)
        self.task = task_lib.validate_task(task) if task else None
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
        return None if self._obs is None else self._obs["rgb"]

    def close(self):
        self.sim.close()

    # --- helpers ------------------------------------------------------------------------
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
            "privileged": {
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
            },
        }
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
