"""``ecl bench perception`` and ``ecl bench agent``: what the ECL agent costs per frame.

Both measure on real rendered frames with one torch thread, and print the environment's
own step cost (render + simulate) measured in the same run as the baseline ratio.

* perception: depth + proposals + grounding per frame at ``--size`` (default 300x300,
  the issue's budget: <= 30 ms), each part separately (wall and process-CPU medians);
* agent: a whole ``ECLAgent.act`` (perception, map update, executor, planning; the
  env step excluded) over a closed-loop episode at the evaluation size.
"""

from __future__ import annotations

import json
import time

import numpy as np

HORIZON = 30.0  # camera tilt handed to the metric cues (it changes their values, not their cost)


def _timed(fn, *args):
    t, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, (time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000


def _stats(wall: list, cpu: list) -> dict:
    return {"ms_median": round(float(np.median(wall)), 2),
            "ms_p90": round(float(np.percentile(wall, 90)), 2),
            "cpu_ms_median": round(float(np.median(cpu)), 2)}


def _frames(size: int, n: int, scene: str) -> tuple[list, dict]:
    """``n`` frames of a short walk and the env step cost measured while taking them."""
    from ecl_sim.env import HouseholdEnv
    env = HouseholdEnv(scene=scene, width=size, height=size)
    obs, _ = env.reset(seed=0, options={"task": None})
    frames, wall, cpu = [], [], []
    walk = ["RotateLeft", "MoveAhead", "LookDown", "RotateRight", "MoveAhead", "LookUp"]
    for k in range(n):
        frames.append(obs["rgb"])
        (obs, *_), w, c = _timed(env.step, {"action": walk[k % len(walk)]})
        wall.append(w)
        cpu.append(c)
    env.close()
    return frames, _stats(wall, cpu)


def bench_perception(models: str, size: int = 300, frames: int = 40,
                     scene: str = "kitchen_0001_p0") -> dict:
    import torch
    from ecl_agent.registry import load_perception
    torch.set_num_threads(1)
    perception = load_perception("ecl", models)
    imgs, env_step = _frames(size, frames, scene)
    parts = {k: ([], []) for k in ("depth", "proposals", "grounding", "total")}
    for i, rgb in enumerate(imgs):
        (depth, _), dw, dc = _timed(perception.depth_model.predict, rgb)
        props, pw, pc = _timed(perception.proposal_model.propose, rgb)
        # grounding includes the metric cues of a model trained with them
        _, gw, gc = _timed(perception.ground, np.asarray(props.masks),
                           np.asarray(props.features), depth, HORIZON)
        if i < 3:
            continue  # warm-up
        for k, (w, c) in (("depth", (dw, dc)), ("proposals", (pw, pc)), ("grounding", (gw, gc)),
                          ("total", (dw + pw + gw, dc + pc + gc))):
            parts[k][0].append(w)
            parts[k][1].append(c)
    out = {f"{k}_{m}": v for k, (w, c) in parts.items() for m, v in _stats(w, c).items()}
    out.update(size=size, frames=len(parts["total"][0]), env_step_ms_median=env_step["ms_median"],
               total_over_env_step=round(out["total_ms_median"] / env_step["ms_median"], 3),
               goal_total_ms=30.0)
    return out


def bench_agent(models: str, agent: str = "ecl", split: str = "valid_unseen",
                episodes: int = 1, size: int = 160, max_steps: int = 200) -> dict:
    import torch
    from ecl_agent.registry import make_agent
    from ecl_sim.agent import EpisodeStart, agent_view
    from ecl_sim.env import HouseholdEnv
    from ecl_sim.evaluation import make_episode
    torch.set_num_threads(1)
    env = HouseholdEnv(width=size, height=size, max_steps=max_steps)
    ag = make_agent(agent, models)
    act_w, act_c, env_w, env_c = [], [], [], []
    for index in range(episodes):
        ep = make_episode(env, split, index)
        obs, info = env.reset(seed=ep.seed, options={"scene": ep.scene_id, "task": ep.task})
        ag.reset(EpisodeStart(ep.instruction, list(ep.step_instructions), size, size,
                              seed=ep.seed))
        done = False
        while not done:
            action, w, c = _timed(ag.act, agent_view(ag.access, obs, info))
            act_w.append(w)
            act_c.append(c)
            (obs, _, term, trunc, info), w, c = _timed(env.step, action)
            env_w.append(w)
            env_c.append(c)
            done = term or trunc
    env.close()
    a, e = _stats(act_w, act_c), _stats(env_w, env_c)
    return {"agent": agent, "size": size, "steps": len(act_w),
            **{f"agent_step_{k}": v for k, v in a.items()},
            **{f"env_step_{k}": v for k, v in e.items()},
            "agent_over_env_step": round(a["ms_median"] / e["ms_median"], 3),
            "goal_agent_step_ms": 50.0}


def add_perception_arguments(p) -> None:
    p.add_argument("--models", required=True, help="models directory (ecl train all --out)")
    p.add_argument("--size", type=int, default=300)
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--json", action="store_true")


def add_agent_arguments(p) -> None:
    p.add_argument("--models", required=True)
    p.add_argument("--agent", default="ecl",
                   choices=["ecl", "ecl-depth", "ecl-oracle", "bc-et", "bc-seq2seq"])
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--size", type=int, default=160)
    p.add_argument("--max-steps", type=int, default=200)
    p.add_argument("--json", action="store_true")


def _print(result: dict, as_json: bool) -> dict:
    print(json.dumps(result, sort_keys=True) if as_json else
          "\n".join(f"{k:32s} {v}" for k, v in result.items()))
    return result


def run_perception(args) -> dict:
    return _print(bench_perception(args.models, args.size, args.frames), args.json)


def run_agent(args) -> dict:
    return _print(bench_agent(args.models, args.agent, episodes=args.episodes, size=args.size,
                              max_steps=args.max_steps), args.json)
