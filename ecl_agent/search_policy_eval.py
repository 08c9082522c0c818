"""Where search goals land, measured offline (evaluation side: reads the scenes' ground truth).

For each scene of a split, the oracle agent's map after the start view and one full turn
(ground-truth depth and segmentation, as ``ecl-oracle`` sees it) is the partial map; for
every class the scene holds that the map does not show, ``draws`` goals are sampled from
each goal sampler (the averaged prior, the learned policy, uniform over the same
unexplored free cells) and scored by their distance to the class's nearest instance
footprint. It isolates the goal choice from the executor's closed loop.

    python -m ecl_agent.search_policy_eval --models M --split valid_unseen
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from ecl_agent.perception import CLASS_INDEX, CLASSES

NEAR = 1.0  # metres: a goal this close to an instance counts as near it


class Uniform:
    """Goals uniform over the unexplored, not-obstacle cells (the floor of the comparison)."""

    def sample(self, cls, grid, explored, obstacle, rng, semantic=None):
        free = np.flatnonzero(~explored & ~obstacle)
        if not len(free):
            return None
        i, j = np.unravel_index(rng.choice(free), explored.shape)
        return tuple(float(v) for v in grid.cell_to_world(i, j))


def start_map(env, scene_id: str):
    """The oracle's map after the start view and a full turn (4 x RotateLeft)."""
    from ecl_agent.pose import PoseTracker
    from ecl_agent.perception import OraclePerception
    from ecl_agent.semantic_map import SemanticMap
    from ecl_sim.agent import agent_view
    from ecl_sim.splits import load_scene
    obs, info = env.reset(seed=0, options={"scene": scene_id})
    perception = OraclePerception()
    tracker = PoseTracker(horizon_deg=float(load_scene(scene_id).agent_start.horizon))
    smap = SemanticMap(len(CLASSES))
    for k in range(5):
        if k:
            obs, _, _, _, info = env.step({"action": "RotateLeft"})
        view = agent_view("oracle", obs, info)
        tracker.update(view["odometry"])
        p = perception.perceive(view, horizon=tracker.pose[3])
        smap.update(tracker.camera_pose(), p.depth_for_map(), p.segments(), p.probs, p.sigma)
    return smap


def instance_points(spec) -> dict[str, np.ndarray]:
    """Start-frame footprint points [N, 2] of every class the scene holds."""
    from ecl_agent.search_policy_data import footprint_points, to_start_frame
    out: dict[str, list] = {}
    for thing in list(spec.fixtures) + list(spec.objects):
        if thing.cls in CLASS_INDEX:
            out.setdefault(thing.cls, []).append(
                to_start_frame(spec, footprint_points(thing.pose, thing.size)))
    return {c: np.concatenate(v) for c, v in out.items()}


def score(samplers: dict, split: str, draws: int = 50, seed: int = 0,
          scenes: int = 0) -> dict[str, dict]:
    """Per sampler: the share of goals within :data:`NEAR` of an instance of the sought
    class and their mean distance to it, over (scene, unshown class) pairs."""
    from ecl_sim.env import HouseholdEnv
    from ecl_sim.splits import list_scenes, load_scene
    ids = list_scenes(split)
    ids = ids[:scenes] if scenes else ids
    found = {name: [] for name in samplers}
    env = HouseholdEnv(split=split, width=160, height=160)
    try:
        for scene_id in ids:
            smap = start_map(env, scene_id)
            explored, obstacle, semantic = smap.explored(), smap.obstacle(), smap.semantic()
            shown = set(np.unique(semantic[semantic >= 0]).tolist())
            for cls, pts in instance_points(load_scene(scene_id)).items():
                if CLASS_INDEX[cls] in shown:
                    continue
                for name, sampler in samplers.items():
                    rng = np.random.default_rng([seed, CLASS_INDEX[cls]])
                    for _ in range(draws):
                        g = sampler.sample(cls, smap.grid, explored, obstacle, rng,
                                           semantic=semantic)
                        d = np.inf if g is None else float(np.hypot(*(pts - g).T).min())
                        found[name].append(d)
    finally:
        env.close()
    out = {}
    for name, d in found.items():
        d = np.asarray(d)
        ok = np.isfinite(d)
        out[name] = {"near": round(float((d <= NEAR).mean()), 4) if len(d) else None,
                     "mean_distance": round(float(d[ok].mean()), 3) if ok.any() else None,
                     "no_goal": round(float((~ok).mean()), 4) if len(d) else None,
                     "goals": int(len(d))}
    return out


class _PriorWithMap:
    """The averaged prior, ignoring the map's classes it does not read."""

    def __init__(self, prior):
        self.prior = prior

    def sample(self, cls, grid, explored, obstacle, rng, semantic=None):
        return self.prior.sample(cls, grid, explored, obstacle, rng)


def main(argv=None) -> int:
    from pathlib import Path

    import torch

    from ecl_agent.registry import load_prior, load_search_policy
    p = argparse.ArgumentParser(prog="python -m ecl_agent.search_policy_eval")
    p.add_argument("--models", required=True, help="models directory with prior/ and "
                   "search_policy/")
    p.add_argument("--split", default="valid_unseen")
    p.add_argument("--draws", type=int, default=50, help="goals per sampler and class")
    p.add_argument("--scenes", type=int, default=0, help="first N scenes (0: all)")
    args = p.parse_args(argv)
    if args.split.startswith("test"):
        raise SystemExit("search_policy_eval: measure on train or valid splits only")
    torch.set_num_threads(1)
    prior = load_prior(Path(args.models))
    samplers = {"uniform": Uniform(), "policy": load_search_policy(Path(args.models))}
    if prior is not None:
        samplers["prior"] = _PriorWithMap(prior)
    result = score(samplers, args.split, args.draws, scenes=args.scenes)
    print(json.dumps({"split": args.split, **result}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
