"""The scripted expert behind the agent protocol: the privileged upper bound."""

from __future__ import annotations

from ecl_sim.agent import EpisodeStart
from ecl_sim.expert import Expert, ExpertFailure


class ExpertAgent:
    """Plays :class:`ecl_sim.expert.Expert` step by step through :mod:`ecl_sim.agent`."""

    access = "privileged"
    name = "expert"

    def __init__(self):
        self._gen = None
        self._log: list[dict] = []
        self._steps = 0

    def reset(self, start: EpisodeStart) -> None:
        priv = start.privileged or {}
        if "simulator" not in priv or "task" not in priv:
            raise ValueError("ExpertAgent needs privileged 'simulator' and 'task'")
        self._expert = Expert(priv["simulator"], priv["task"])
        self._gen = self._expert.actions()
        self._started = False
        self._log = []
        self._steps = 0

    def act(self, observation: dict) -> dict:
        try:
            if not self._started:
                self._started = True
                action = next(self._gen)
            else:
                action = self._gen.send(observation["info"])
        except StopIteration:
            action = {"action": "Stop"}
        except ExpertFailure as e:
            self._log.append({"step": self._steps, "event": "expert_failure",
                              "reason": e.reason})
            action = {"action": "Stop"}
        self._steps += 1
        return action

    def events(self) -> list[dict]:
        return list(self._log)
