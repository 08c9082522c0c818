"""Benchmarks behind `ecl bench ...`: each prints plain JSON figures measured in this run."""

from __future__ import annotations

import resource
import statistics
import time

from ecl_sim.builder import Builder
from ecl_sim.splits import SPLITS, list_scenes, load_scene


def _rss_mb() -> float:
    """Current resident set size in MB (Linux /proc; falls back to the peak)."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def bench_scenes(n_timed: int = 20, n_cycles: int = 200) -> dict:
    """Median build time, largest triangle count, RSS growth over repeated builds."""
    specs = [load_scene(s) for split in SPLITS for s in list_scenes(split)]
    builder = Builder()
    timed = specs[:: max(1, len(specs) // n_timed)][:n_timed]
    times, triangles = [], []
    for spec in timed:
        t = time.perf_counter()
        builder.build(spec)
        times.append(time.perf_counter() - t)
    for spec in specs:
        triangles.append(builder.build(spec, settle=False).triangles)
    cycle = specs[:10]
    for spec in cycle:  # warm caches first so growth measures leaks, not caches
        builder.build(spec)
    before = _rss_mb()
    for i in range(n_cycles):
        builder.build(cycle[i % len(cycle)])
    growth = _rss_mb() - before
    builder.close()
    return {
        "scenes": len(specs),
        "build_s_median": round(statistics.median(times), 4),
        "build_s_max": round(max(times), 4),
        "triangles_max": max(triangles),
        "triangles_median": int(statistics.median(triangles)),
        f"rss_growth_mb_{n_cycles}_builds": round(growth, 2),
    }


# --- env ------------------------------------------------------------------------------------

BENCH_SCENE = "kitchen_0001_p0"
_CYCLE = ("RotateLeft", "LookDown", "RotateLeft", "LookUp")


def _time_steps(env, n: int) -> float:
    t = time.perf_counter()
    for i in range(n):
        env.step(_CYCLE[i % len(_CYCLE)])
    return time.perf_counter() - t


def _time_raw_render(env, n: int) -> float:
    """Raw getCameraImage of the same scene and pose, nothing else."""
    import pybullet as p
    from ecl_sim.camera import projection_matrix, view_matrix
    sim = env.sim
    pose = sim.agent.camera()
    view, proj = view_matrix(pose), projection_matrix(sim.width, sim.height)
    t = time.perf_counter()
    for _ in range(n):
        p.getCameraImage(sim.width, sim.height, view, proj, renderer=p.ER_TINY_RENDERER,
                         physicsClientId=sim.world.client)
    return time.perf_counter() - t


def _make_env(size: int):
    from ecl_sim.env import HouseholdEnv
    env = HouseholdEnv(scene=BENCH_SCENE, width=size, height=size)
    env.reset(seed=0, options={"task": None})  # timing the env, not the task sampler
    return env


def _steps_worker(args) -> float:
    size, n = args
    env = _make_env(size)
    _time_steps(env, 5)
    dt = _time_steps(env, n)
    env.close()
    return dt


def bench_env(n: int = 200, resets: int = 1000) -> dict:
    """Env step cost against raw rendering, throughput, scaling and reset memory."""
    from concurrent.futures import ProcessPoolExecutor

    env = _make_env(300)
    _time_steps(env, 5)
    raw = min(_time_raw_render(env, n) for _ in range(2))
    step = min(_time_steps(env, n) for _ in range(2))
    env.close()
    env224 = _make_env(224)
    _time_steps(env224, 5)
    step224 = _time_steps(env224, n)
    env224.close()
    one = _steps_worker((300, n))
    with ProcessPoolExecutor(2) as pool:
        t = time.perf_counter()
        list(pool.map(_steps_worker, [(300, n), (300, n)]))
        two = time.perf_counter() - t
    return {
        "step_over_raw_render_300": round(step / raw, 3),
        "steps_per_s_300": round(n / step, 1),
        "steps_per_s_224": round(n / step224, 1),
        "raw_renders_per_s_300": round(n / raw, 1),
        "two_process_speedup": round(2 * n / two / (n / one), 2),
        f"rss_growth_mb_{resets}_resets": _reset_growth(resets),
    }


def _reset_growth(resets: int) -> float:
    from ecl_sim.env import HouseholdEnv
    scenes = [s for s in list_scenes("valid_unseen")][:6]
    env = HouseholdEnv(width=96, height=96)
    for scene in scenes:  # warm every cache once
        env.reset(seed=0, options={"scene": scene, "task": None})
    before = _rss_mb()
    for i in range(resets):
        env.reset(seed=i, options={"scene": scenes[i % len(scenes)], "task": None})
    growth = _rss_mb() - before
    env.close()
    return round(growth, 2)
