"""The one protocol every agent speaks to the benchmark: observation in, action out.

The evaluation harness (:mod:`ecl_sim.evaluation`) drives any object with::

    access: str                                  # what it may see, see ACCESS_LEVELS
    def reset(self, start: EpisodeStart) -> None
    def act(self, observation: dict) -> dict     # {"action": name, "mask": [H, W] bool}
    # optional:
    def events(self) -> list[dict]               # the agent's own log, e.g.
                                                 # {"step": 12, "event": "target_not_found",
                                                 #  "target": "Apple"}
    def debug_layers(self) -> dict               # recording layers (see recording.py)

``act`` returns ALFRED's actions (:data:`ecl_sim.actions.ACTIONS`); ``"Stop"`` ends the
episode. An interaction action may carry ``"intent"``: the class the agent means to
act on, which lets the harness tell grounding errors from other failures.

What an agent sees is fixed by its ``access`` level, and the harness filters the
observation accordingly; privileged ground truth never reaches an agent that did not
declare it:

* ``"sensors"`` -- ``rgb`` [H, W, 3] uint8, ``odometry`` [4] (forward m, left m, yaw
  rad, horizon rad of the last action), ``last_action_success`` bool. What a learning
  agent (ECL, ECL w. depth) may use.
* ``"oracle"`` -- plus ground-truth ``depth`` [H, W] metres, ``instance`` [H, W] ids and
  ``instance_classes`` {id: class}: the ECL-Oracle ablation (perfect depth and
  segmentation, everything else its own).
* ``"privileged"`` -- plus ``info`` (the env's full step info) and, in
  :attr:`EpisodeStart.privileged`, the simulator and task: the scripted expert.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from ecl_sim.camera import CAMERA_HEIGHT, FOV_DEG

ACCESS_LEVELS: tuple[str, ...] = ("sensors", "oracle", "privileged")
SENSOR_KEYS: tuple[str, ...] = ("rgb", "odometry", "last_action_success")


@dataclass
class EpisodeStart:
    """What an agent is told when an episode begins."""

    instruction: str  # the goal instruction
    step_instructions: list[str]  # step-by-step instructions (ALFRED's high_descs)
    width: int
    height: int
    fov_deg: float = FOV_DEG
    camera_height: float = CAMERA_HEIGHT  # metres above the floor
    horizon: float = 30.0  # the camera's starting tilt, degrees, positive = down
    seed: int = 0  # the episode's own seed: an agent's randomness must come from it alone,
    #                so an episode's actions never depend on which worker ran it or when
    privileged: dict | None = field(default=None, repr=False)  # "privileged" agents only


@runtime_checkable
class Agent(Protocol):
    access: str

    def reset(self, start: EpisodeStart) -> None: ...

    def act(self, observation: dict) -> dict: ...


def check_agent(agent) -> str:
    """The agent's access level; a clear error if it does not speak the protocol."""
    for name in ("reset", "act"):
        if not callable(getattr(agent, name, None)):
            raise TypeError(f"{type(agent).__name__} is not an agent: it lacks {name}()")
    access = getattr(agent, "access", None)
    if access not in ACCESS_LEVELS:
        raise TypeError(f"{type(agent).__name__}.access must be one of {ACCESS_LEVELS}, "
                        f"got {access!r}")
    return access


def agent_view(access: str, obs: dict, info: dict) -> dict:
    """The observation an agent of ``access`` level may see after a step."""
    view = {"rgb": obs["rgb"], "odometry": obs["odometry"],
            "last_action_success": bool(info.get("success", True))}
    if access in ("oracle", "privileged"):
        classes = {int(i): cls for i, (_, cls) in info["privileged"]["instances"].items()}
        view.update(depth=obs["depth"], instance=obs["instance"], instance_classes=classes)
    if access == "privileged":
        view["info"] = info
    return view
