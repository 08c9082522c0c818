"""Map-constructor benchmark and ground-truth checks (``python -m tools.bench_map``).

Drives :class:`ecl_sim.env.HouseholdEnv` with a seeded random walk, tracks the pose
from odometry only, and feeds ground-truth depth and ground-truth segments (instance
masks with one-hot classes from ``info["privileged"]["instances"]``: privileged, used
here only as a stand-in for the depth and grounding models) into
:class:`ecl_agent.semantic_map.SemanticMap`. Prints one JSON object measured in this
run:

* ms per update (wall median, p95; CPU median) and map MB after N frames, for the default map
  (stride 2) and, on the same frames, the no-subsampling baseline (stride 1), plus
  a naive per-point Python fusion loop timed on the first few frames; ratios vs both;
* agreement of the BEV obstacle map (grown by the agent radius) with the simulator's
  navigable lattice on explored nodes, and the class map's precision / recall against
  the objects' true boxes (privileged; the world <-> episode-frame transform uses the
  true start pose).

``--depth-noise f`` multiplies depth by (1 + f N(0, 1)) per pixel and sets sigma = f
depth, mimicking a learned depth model (worst case for memory: noisy surfaces occupy
more voxels).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from ecl_agent.navigation import decide, plan, traversable_map
from ecl_agent.pose import PoseTracker, relative_pose, start_to_world
from ecl_agent.semantic_map import CLASSES, MapConfig, SemanticMap
from ecl_sim.camera import camera_to_world, intrinsics
from ecl_sim.env import HouseholdEnv
from ecl_sim.planner import heading, search


def gt_segments(instance: np.ndarray, table: dict) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth proposals: segments int [H, W] (-1 = room shell) and one-hot probs
    [N, C] over :data:`CLASSES` from the privileged instance -> (scene id, class) table."""
    ids = np.unique(instance)
    ids = ids[ids > 0]
    lut = np.full(int(instance.max()) + 1, -1, dtype=np.int64)
    lut[ids] = np.arange(len(ids))
    probs = np.zeros((len(ids), len(CLASSES)))
    probs[np.arange(len(ids)), [CLASSES.index(table[int(i)][1]) for i in ids]] = 1.0
    return lut[instance], probs


def walk_action(rng: np.random.Generator, last_failed: bool) -> str:
    """A seeded random walk on the lattice: mostly forward, turn after a bump."""
    if last_failed:
        return str(rng.choice(["RotateLeft", "RotateRight"]))
    return str(rng.choice(["MoveAhead"] * 5 + ["RotateLeft", "RotateRight", "LookUp",
                                               "LookDown"]))


def navgrid_agreement(smap: SemanticMap, navigable: dict, start: dict,
                      min_explored: float = 0.5) -> dict:
    """Compare the map's traversability with the simulator's navigable lattice.

    A lattice node counts when at least ``min_explored`` of the cells under the agent's
    body square are explored; it is map-free when its cell is traversable after growing
    the obstacles by the agent radius. Returns {"nodes", "agreement", "false_free",
    "false_blocked"} (fractions of the counted nodes)."""
    free_gt = navigable["free"]
    ii, jj = np.nonzero(np.ones_like(free_gt))
    world = np.stack([navigable["x0"] + ii * navigable["step"],
                      navigable["y0"] + jj * navigable["step"]], axis=1)
    rel = np.array([relative_pose(start, {"x": x, "y": y, "yaw": start["yaw"], "horizon": 0})[:2]
                    for x, y in world])
    cells = smap.grid.world_to_cells(rel)
    free_map = traversable_map(smap.obstacle(), smap.grid)
    explored = smap.explored()
    r = 3
    counted, agree, false_free, false_blocked = 0, 0, 0, 0
    for (i, j), gt in zip(cells, free_gt[ii, jj]):
        if not (r <= i < smap.grid.shape[0] - r and r <= j < smap.grid.shape[1] - r):
            continue
        if explored[i - r:i + r + 1, j - r:j + r + 1].mean() < min_explored:
            continue
        counted += 1
        mine = bool(free_map[i, j])
        agree += mine == bool(gt)
        false_free += mine and not gt
        false_blocked += gt and not mine
    n = max(counted, 1)
    return {"nodes": counted, "agreement": round(agree / n, 4),
            "false_free": round(false_free / n, 4), "false_blocked": round(false_blocked / n, 4)}


def class_accuracy(smap: SemanticMap, env: HouseholdEnv, start: dict, seen: set,
                   grow: float = 0.1) -> dict:
    """Class map vs the true object boxes (privileged).

    precision: fraction of BEV cells labelled class c (semantic argmax) that lie inside
    the grown floor box of some object of class c; recall: fraction of ``seen`` scene ids
    with an instance of their class whose centroid lies in their grown 3-D box."""
    sim = env.sim
    boxes: dict[str, list] = {}
    for thing_id, state in sim.states.items():
        if thing_id in sim.world.bodies:
            boxes.setdefault(state.cls, []).append((thing_id, *sim.world.aabb(thing_id)))
    sem = smap.semantic()
    ci, cj = np.nonzero(sem >= 0)
    xs, ys = smap.grid.cell_to_world(ci, cj)
    world = start_to_world(start, np.stack([xs, ys], axis=1))
    hit = 0
    for (wx, wy), c in zip(world, sem[ci, cj]):
        hit += any(lo[0] - grow <= wx <= hi[0] + grow and lo[1] - grow <= wy <= hi[1] + grow
                   for _, lo, hi in boxes.get(CLASSES[c], []))
    found = 0
    for thing_id in seen:
        cls = sim.states[thing_id].cls
        lo, hi = sim.world.aabb(thing_id)
        for inst in smap.instances(cls, min_prob=0.5, min_cells=1):
            x, y, z = inst["centroid"]
            point = np.array([*start_to_world(start, np.array([[x, y]]))[0], z])
            if np.all(point >= lo - grow) and np.all(point <= hi + grow):
                found += 1
                break
    return {"labelled_cells": len(ci), "precision": round(hit / max(len(ci), 1), 4),
            "objects_seen": len(seen), "recall": round(found / max(len(seen), 1), 4)}


def naive_update(store: dict, pose, depth: np.ndarray, segments: np.ndarray,
                 probs: np.ndarray, voxel: float = 0.05, sigma_per_metre: float = 0.05) -> None:
    """The baseline: every pixel back-projected and fused one at a time into a dict."""
    h, w = depth.shape
    K = intrinsics(w, h)
    T = camera_to_world(pose)
    none = np.zeros(probs.shape[1] + 1)
    none[-1] = 1.0
    for v in range(h):
        for u in range(w):
            z = float(depth[v, u])
            if not 0 < z <= 6.0:
                continue
            pc = np.array([(u + 0.5 - K[0, 2]) / K[0, 0] * z, (v + 0.5 - K[1, 2]) / K[1, 1] * z, z])
            pw = T[:3, :3] @ pc + T[:3, 3]
            key = tuple(np.floor(pw / voxel).astype(int))
            s = segments[v, u]
            p_s = none if s < 0 else np.append(probs[s], 0.0)
            var_s = max(sigma_per_metre * z, 0.01) ** 2
            if key not in store:
                store[key] = (p_s, var_s)
                continue
            p_m, var_m = store[key]
            store[key] = ((var_s * p_m + var_m * p_s) / (var_s + var_m),
                          1.0 / (1.0 / var_s + 1.0 / var_m))


def bench_map(frames: int = 1000, size: int = 160, scene: str = "kitchen_0001_p0",
              seed: int = 0, depth_noise: float = 0.0, naive_frames: int = 3,
              fusion: str = "bayes") -> dict:
    """Run the benchmark; returns the figures as a dict (see the module docstring)."""
    rng = np.random.default_rng(seed)  # the walk
    noise_rng = np.random.default_rng(seed + 1)  # depth noise: same walk with and without
    env = HouseholdEnv(scene=scene, width=size, height=size)
    obs, info = env.reset(seed=seed, options={"task": None})
    start = dict(info["privileged"]["agent"])
    table = info["privileged"]["instances"]
    tracker = PoseTracker(horizon_deg=start["horizon"])
    maps = {"stride2": SemanticMap(config=MapConfig(stride=2, fusion=fusion)),
            "stride1": SemanticMap(config=MapConfig(stride=1, fusion=fusion))}
    times = {k: [] for k in maps}  # wall seconds per update
    cpu = {k: [] for k in maps}  # process CPU seconds per update (robust to shared cores)
    naive, naive_times = {}, []
    seen: set[str] = set()
    failed = False
    for t in range(frames):
        if t:
            obs, _, _, _, info = env.step(walk_action(rng, failed))
            failed = not info["success"]
            tracker.update(obs["odometry"])
        depth, sigma = obs["depth"], None
        if depth_noise:
            noise = depth_noise * noise_rng.standard_normal(depth.shape)
            depth = (depth * (1 + noise)).astype(np.float32)
            sigma = np.maximum(depth_noise * depth, 0.01)
        segments, probs = gt_segments(obs["instance"], table)
        ids, counts = np.unique(obs["instance"], return_counts=True)
        min_pixels = 20 * (size / 160) ** 2  # an object counts as seen from 20 px at 160 x 160
        seen |= {table[int(i)][0] for i, n in zip(ids, counts) if i > 0 and n >= min_pixels}
        pose = tracker.camera_pose()
        for name, smap in maps.items():
            t0, c0 = time.perf_counter(), time.process_time()
            smap.update(pose, depth, segments, probs, sigma)
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
        if t < naive_frames:
            t0 = time.perf_counter()
            naive_update(naive, pose, depth, segments, probs)
            naive_times.append(time.perf_counter() - t0)
    smap = maps["stride2"]
    out = {"scene": scene, "frames": frames, "size": size, "depth_noise": depth_noise,
           "fusion": fusion}
    for name, m in maps.items():
        ts = sorted(times[name])
        out[name] = {"ms_median": round(1000 * statistics.median(ts), 2),
                     "ms_p95": round(1000 * ts[int(0.95 * (len(ts) - 1))], 2),
                     "cpu_ms_median": round(1000 * statistics.median(cpu[name]), 2),
                     "voxels": m.n_voxels, "map_mb": round(m.nbytes / 2**20, 2)}
    naive_ms = 1000 * statistics.median(naive_times) if naive_times else float("nan")
    out["naive_per_point_ms"] = round(naive_ms, 1)
    out["speedup_vs_stride1"] = round(out["stride1"]["ms_median"] / out["stride2"]["ms_median"], 2)
    out["speedup_vs_naive"] = round(naive_ms / out["stride2"]["ms_median"], 1)
    out["navgrid"] = navgrid_agreement(smap, info["privileged"]["navigable"], start)
    out["classes"] = class_accuracy(smap, env, start, seen)
    env.close()
    return out


def _goal_disk(smap: SemanticMap, xy, radius: float = 0.1) -> np.ndarray:
    xs, ys = smap.grid.cell_to_world(*np.indices(smap.grid.shape))
    return np.hypot(xs - xy[0], ys - xy[1]) <= radius


def bench_nav(trials: int = 10, size: int = 128, scene: str = "kitchen_0001_p0",
              seed: int = 0, max_steps: int = 150) -> dict:
    """Point-goal navigation in the simulator with the agent's own stack: GT depth into
    the map, fast-marching plans, lattice actions, mark_blocked after a failed move.
    Goals are random navigable lattice nodes (privileged, converted to the episode
    frame); the optimum is the expert's BFS action count on the true grid.
    Returns success rate, mean actions, failed moves, SPL and ms per plan / decide."""
    rng = np.random.default_rng(seed)
    env = HouseholdEnv(scene=scene, width=size, height=size)
    successes, actions, failures, spl, t_plan, t_decide = 0, [], [], [], [], []
    for trial in range(trials):
        obs, info = env.reset(seed=seed + trial, options={"task": None})
        start = dict(info["privileged"]["agent"])
        nav = info["privileged"]["navigable"]
        free = nav["free"]
        si = round((start["x"] - nav["x0"]) / nav["step"])
        sj = round((start["y"] - nav["y0"]) / nav["step"])
        dist, _ = search((si, sj, heading(start["yaw"])), free)
        best: dict = {}
        for (i, j, _k), d in dist.items():
            best[(i, j)] = min(best.get((i, j), d), d)
        far = [ij for ij, d in best.items() if d >= 6]
        gi, gj = far[int(rng.integers(len(far)))]
        goal_world = {"x": nav["x0"] + gi * nav["step"], "y": nav["y0"] + gj * nav["step"],
                      "yaw": 0.0, "horizon": 0.0}
        tracker = PoseTracker(horizon_deg=start["horizon"])
        smap = SemanticMap(num_classes=1)
        goal = _goal_disk(smap, relative_pose(start, goal_world)[:2])
        n_fail, n_act, done = 0, 0, False
        for _ in range(max_steps):
            smap.update(tracker.camera_pose(), obs["depth"])
            t0 = time.perf_counter()
            p = plan(smap.obstacle(), smap.explored(), tracker.pose, goal, smap.grid)
            t_plan.append(time.perf_counter() - t0)
            if p is None:
                break
            t0 = time.perf_counter()
            choice = decide(tracker.pose, p)
            t_decide.append(time.perf_counter() - t0)
            if choice.action is None:
                done = True
                break
            obs, _, _, _, info = env.step(choice.action)
            n_act += 1
            if not info["success"]:
                n_fail += 1
                smap.mark_blocked(tracker.pose)
            tracker.update(obs["odometry"])
        successes += done
        actions.append(n_act)
        failures.append(n_fail)
        optimum = best[(gi, gj)]
        spl.append(optimum / max(optimum, n_act) if done else 0.0)
    env.close()
    return {"trials": trials, "success": round(successes / trials, 3),
            "mean_actions": round(float(np.mean(actions)), 1),
            "mean_failed_moves": round(float(np.mean(failures)), 2),
            "spl": round(float(np.mean(spl)), 3),
            "plan_ms_median": round(1000 * statistics.median(t_plan), 1),
            "decide_ms_median": round(1000 * statistics.median(t_decide), 1)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--scene", default="kitchen_0001_p0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--depth-noise", type=float, default=0.0)
    ap.add_argument("--naive-frames", type=int, default=3)
    ap.add_argument("--fusion", choices=("bayes", "max"), default="bayes")
    ap.add_argument("--nav-trials", type=int, default=0,
                    help="run point-goal navigation trials instead of the map benchmark")
    args = ap.parse_args(argv)
    if args.nav_trials:
        out = bench_nav(args.nav_trials, args.size, args.scene, args.seed)
    else:
        out = bench_map(args.frames, args.size, args.scene, args.seed, args.depth_noise,
                        args.naive_frames, args.fusion)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
