"""``BCAgent``: the trained policy (either architecture) behind the benchmark's agent
protocol (:mod:`ecl_sim.agent`), access ``sensors`` (it reads ``rgb`` only).

On ``reset`` it encodes the instruction (goal, then the steps) once; on each ``act`` it
encodes the new frame (resized to the policy's side), runs E.T.'s causal transformer
over the last ``max_frames`` time steps, or steps Seq2Seq's decoder once, and takes the
most likely action (greedy: its actions depend on nothing but the episode). For an
interaction, the pointer's best cell becomes a pixel mask of the full frame
(:func:`ecl_baselines.bc.masks.cell_mask`).

As E.T.'s evaluation does ("obstruction detection"), a ``MoveAhead`` chosen right after
a failed action becomes whichever of ``RotateLeft`` / ``RotateRight`` the policy rates
higher (``turn_when_blocked``): the demonstrations hold no failed actions, so without
it a blocked policy walks into the wall until the episode's failure limit. The action
taken is the one the policy sees as its previous action.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ecl_baselines.bc.checkpoint import CheckpointError, checkpoint_path, load_policy
from ecl_baselines.bc.frames import resize_frame, to_tensor
from ecl_baselines.bc.language import InstructionTokens, instruction_text
from ecl_baselines.bc.masks import cell_mask
from ecl_baselines.bc.model import START
from ecl_sim.actions import ACTION_INDEX, ACTIONS, INTERACTION

SUPPORT_SHARE = 0.2  # the mask keeps pixels whose cell has this share of the best's probability
MOVE_AHEAD, TURN_LEFT, TURN_RIGHT = (ACTION_INDEX[a] for a in
                                     ("MoveAhead", "RotateLeft", "RotateRight"))


class BCAgent:
    access = "sensors"

    def __init__(self, model, cfg, tokens: InstructionTokens, name: str = "bc-et",
                 turn_when_blocked: bool = True, support_share: float = SUPPORT_SHARE):
        self.model, self.cfg, self.tokens, self.name = model.eval(), cfg, tokens, name
        self.turn_when_blocked = turn_when_blocked
        self.support_share = support_share
        self._lang = None
        self._vecs: list[torch.Tensor] = []
        self._prev: list[int] = []
        self._state = None  # a recurrent policy's state (seq2seq)

    def reset(self, start) -> None:
        text = instruction_text(start.instruction, start.step_instructions)
        self._lang = torch.from_numpy(self.tokens.states([text])[0]).unsqueeze(0)
        self._vecs, self._prev = [], [START]
        self._state = None

    @torch.no_grad()
    def act(self, observation: dict) -> dict:
        if self._lang is None:
            raise RuntimeError("BCAgent.act before reset")
        rgb = np.asarray(observation["rgb"])
        x = to_tensor(resize_frame(rgb, self.cfg.image_size)).unsqueeze(0)
        vec, skips = self.model.frames(x)
        hidden = self._hidden(vec[0])
        logits = self.model.action_logits(hidden)
        index = int(logits.argmax())
        if (self.turn_when_blocked and index == MOVE_AHEAD
                and not observation.get("last_action_success", True)):
            index = TURN_LEFT if logits[TURN_LEFT] >= logits[TURN_RIGHT] else TURN_RIGHT
        name = ACTIONS[index]
        self._prev.append(index)
        if name not in INTERACTION:
            return {"action": name}
        ptr = self.model.pointer_logits(hidden.unsqueeze(0),
                                        self.model.frames.pointer_features(skips))
        prob = ptr[0].softmax(-1)
        cell = int(prob.argmax())
        support = None
        if self.support_share > 0:
            support = (prob >= self.support_share * prob[cell]).view(
                self.cfg.grid, self.cfg.grid).numpy()
        return {"action": name, "mask": cell_mask(rgb, cell, self.cfg.grid, support)}

    def _hidden(self, vec: torch.Tensor) -> torch.Tensor:
        """The policy's output [d] for the newest frame: a recurrent policy steps its
        state; the transformer reruns over the last ``max_frames`` steps."""
        if hasattr(self.model, "step"):
            if self._state is None:
                pad = torch.zeros(1, self._lang.shape[1], dtype=torch.bool)
                self._state = self.model.start(self._lang, pad)
            out, self._state = self.model.step(self._state, vec.unsqueeze(0),
                                               torch.tensor([self._prev[-1]]))
            return out[0]
        self._vecs.append(vec)
        keep = self.cfg.max_frames
        vecs = torch.stack(self._vecs[-keep:]).unsqueeze(0)
        prev = torch.tensor(self._prev[-keep:]).unsqueeze(0)
        n_lang, n_time = self._lang.shape[1], vecs.shape[1]
        return self.model(self._lang, torch.zeros(1, n_lang, dtype=torch.bool), vecs, prev,
                          torch.zeros(1, n_time, dtype=torch.bool))[0, -1]


def load_agent(model_dir: str | Path, name: str = "bc-et") -> BCAgent:
    """The agent of the policy in ``model_dir`` (``policy.pt``); agent ``bc-<arch>``
    refuses a policy of another architecture (:class:`CheckpointError`)."""
    model, cfg, _ = load_policy(model_dir)
    want = name.split("-", 1)[1] if name.startswith("bc-") else cfg.arch
    if want != cfg.arch:
        raise CheckpointError(checkpoint_path(model_dir),
                              f"holds a policy of arch {cfg.arch!r}, but agent {name!r} "
                              f"runs {want!r} policies; train one with `ecl train bc "
                              f"--arch {want}`")
    return BCAgent(model, cfg, InstructionTokens(cfg.max_tokens), name=name)
