"""What logging a Rerun recording costs beside ``env.step``, and its bytes per step
(``python -m tools.bench_recording_cmd``)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ecl_sim.recording import EpisodeRecorder

# --- benchmark ----------------------------------------------------------------------------

def _scene_spec(scene_id: str):
    """The scene's spec from ``scenes/``, else generated from its id (same generator)."""
    from ecl_sim.splits import SceneRef, generate_ref, load_scene
    try:
        return load_scene(scene_id)
    except FileNotFoundError:
        room, layout, placement = scene_id.split("_")
        return generate_ref(SceneRef("train", room, int(layout), int(placement.lstrip("p"))))


_CYCLE = ("MoveAhead", "MoveAhead", "RotateLeft", "MoveAhead", "LookDown", "RotateRight",
          "MoveAhead", "LookUp", "RotateRight", "MoveAhead")


def _timed_steps(env, rec: EpisodeRecorder, steps: int) -> tuple[list, list, list, list]:
    """Up to ``steps`` navigation steps, each timed: wall and CPU time of ``env.step``
    and of ``log_step``."""
    t_env, t_log, c_env, c_log = [], [], [], []
    cpu = time.thread_time  # this thread's CPU: robust to other load on the machine
    for k in range(1, steps + 1):
        a = _CYCLE[(k - 1) % len(_CYCLE)]
        t0, c0 = time.perf_counter(), cpu()
        obs, _, term, trunc, info = env.step({"action": a})
        t1, c1 = time.perf_counter(), cpu()
        rec.log_step(k, obs, info, action=a)
        t2, c2 = time.perf_counter(), cpu()
        t_env.append(t1 - t0)
        t_log.append(t2 - t1)
        c_env.append(c1 - c0)
        c_log.append(c2 - c1)
        if term or trunc:
            break
    return t_env, t_log, c_env, c_log


def bench_recording(scene: str = "kitchen_0000_p0", steps: int = 60, width: int = 300,
                    height: int = 300, out: str | Path = "/tmp/ecl_bench_recording.rrd",
                    spec=None, depth_format: str = "u16", verbose: bool = True) -> dict:
    """Time ``env.step`` against ``log_step`` in the same run; report size per step.

    The agent cycles through navigation actions. Returns mean ``env.step`` and
    ``log_step`` wall times (ms), ``ratio`` (sum of log_step / sum of env.step wall time),
    ``ratio_median``, ``ratio_cpu`` (the same with the calling thread's CPU time), the
    file size and ``kb_per_step``.
    Command line: ``python -m tools.bench_recording_cmd [--steps N] [--size 300]
    [--depth-format f32]``.
    """
    import gymnasium as gym

    import ecl_sim  # noqa: F401  (registers the environment)

    env = gym.make("ECLSim/Household-v0", width=width, height=height)
    try:
        obs, info = env.reset(seed=0, options={"spec": spec if spec is not None
                                               else _scene_spec(scene)})
        rec = EpisodeRecorder(out, "benchmark episode", width, height,
                              depth_format=depth_format)
        rec.log_step(0, obs, info)
        t_env, t_log, c_env, c_log = _timed_steps(env, rec, steps)
        t3 = time.perf_counter()
        rec.close()
        t_close = time.perf_counter() - t3
    finally:
        env.close()
    size = Path(out).stat().st_size
    result = {
        "width": width, "height": height, "depth_format": depth_format,
        "steps": len(t_env), "frames": rec.frames,
        "env_step_ms": 1000 * float(np.mean(t_env)),
        "log_step_ms": 1000 * float(np.mean(t_log)),
        "close_ms": 1000 * t_close,
        "ratio": float(np.sum(t_log) / np.sum(t_env)),  # wall time in the caller, whole run
        "ratio_median": float(np.median(t_log) / np.median(t_env)),
        # CPU time of the calling thread (robust to other load on the machine); Rerun's
        # own batching / compression / file threads are not in it.
        "ratio_cpu": float(np.sum(c_log) / np.sum(c_env)),
        "file_bytes": size,
        "kb_per_step": size / 1024 / rec.frames,
        "path": str(out),
    }
    if verbose:
        print(f"{width}x{height}, {len(t_env)} steps: env.step {result['env_step_ms']:.1f} ms, "
              f"log_step {result['log_step_ms']:.2f} ms, ratio {result['ratio']:.3f} "
              f"(median {result['ratio_median']:.3f}, CPU {result['ratio_cpu']:.3f}); "
              f"{size / 1024:.0f} KB / {rec.frames} frames = "
              f"{result['kb_per_step']:.1f} KB per step")
    return result
