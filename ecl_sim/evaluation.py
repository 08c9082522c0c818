"""The evaluation harness: any agent, any split, ALFRED's limits, one record per episode.

An evaluation *episode* is fixed by (split, index) (:func:`ecl_sim.episodes.make_episode`,
re-exported here): its scene is the split's ``index % n``-th scene and its task is
sampled from a seed derived from both, retried until the scripted expert solves it, so
every agent meets the same tasks and the expert's action count L* (for the
path-length-weighted metrics) is known. The instruction comes from the split's grammar
(unseen splits use unseen phrasings).

:func:`run_episode` drives an agent (see :mod:`ecl_sim.agent`) through one episode and
returns a plain record (the metric fields of :mod:`ecl_sim.metrics` plus the action
log, the agent's own events and the error mode). :func:`evaluate` runs a sweep in
crash-isolated worker processes (:mod:`ecl_sim.pool`), one JSON file per episode,
atomically written; a rerun skips what is done. Agents reach the worker processes as
a picklable *factory* (a top-level function, or a ``functools.partial`` of one), so
this module never imports an agent package.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ecl_sim import error_modes, metrics, pool
from ecl_sim.actions import INTERACTION, ActionError, action_name
from ecl_sim.error_modes import FAILED_RUNS
from ecl_sim.agent import EpisodeStart, agent_view, check_agent
from ecl_sim.episodes import (BENCHMARK_VERSION, MAX_TASK_ATTEMPTS, Episode,  # noqa: F401
                              EpisodeUnavailable, episode_seed, make_episode)
from ecl_sim.files import write_text_atomic

EVAL_SIZE = 160


def _step_entry(action: dict, info: dict) -> dict:
    priv = info["privileged"]
    target = priv.get("target")
    entry = {"action": info["action"], "success": bool(info["success"]),
             "error": info["error"]}
    if target is not None:
        entry["target_class"] = priv["state"]["objects"].get(target, {}).get("cls")
    if action.get("intent") is not None:
        entry["intent"] = str(action["intent"])
    return entry


def _checked_action(action, shape) -> dict:
    if isinstance(action, str):
        action = {"action": action}
    if not isinstance(action, dict):
        raise ActionError(f"an agent must return an action dict, got {type(action).__name__}")
    name = action_name(action.get("action"))
    out = {"action": name}
    if name in INTERACTION:
        mask = action.get("mask")
        if mask is None or np.shape(mask) != tuple(shape):
            raise ActionError(f"{name} needs a boolean mask of shape {tuple(shape)}, "
                              f"got {None if mask is None else np.shape(mask)}")
        out["mask"] = np.asarray(mask, dtype=bool)
    if "intent" in action:
        out["intent"] = action["intent"]
    return out


def run_episode(env, agent, episode: Episode, recorder=None,
                on_step: Callable | None = None) -> dict:
    """Drive ``agent`` through ``episode`` in ``env``; return the episode record."""
    from ecl_sim.tasks import strict_success

    access = check_agent(agent)
    obs, info = env.reset(seed=episode.seed, options={"scene": episode.scene_id,
                                                      "task": episode.task})
    shape = obs["rgb"].shape[:2]
    spec = env.sim.spec
    priv = {"simulator": env.sim, "task": dict(episode.task)} if access == "privileged" else None
    agent.reset(EpisodeStart(episode.instruction, list(episode.step_instructions),
                             width=shape[1], height=shape[0], horizon=spec.agent_start.horizon,
                             seed=episode.seed, privileged=priv))
    if recorder is not None:
        recorder.log_step(0, obs, info, agent_layers=_layers(agent, spec.agent_start))
    log: list[dict] = []
    t0 = time.perf_counter()
    end = "max_steps"
    while True:
        action = _checked_action(agent.act(agent_view(access, obs, info)), shape)
        obs, _, terminated, truncated, info = env.step(action)
        log.append(_step_entry(action, info))
        if recorder is not None:
            recorder.log_step(len(log), obs, info, action=action["action"],
                              agent_layers=_layers(agent, spec.agent_start))
        if on_step is not None:
            on_step(action, obs, info)
        if terminated:
            end = "stop"
            break
        if truncated:
            end = "max_failures" if info["failures"] >= env.max_failures else "max_steps"
            break
    met, total = info["privileged"]["goal_conditions"]
    success = total > 0 and met == total
    record = {
        "split": episode.split, "episode": episode.index, "scene_id": episode.scene_id,
        "seed": episode.seed, "task": dict(episode.task), "task_type": episode.task["task_type"],
        "instruction": episode.instruction, "goal_met": int(met), "goal_total": int(total),
        "success": bool(success),
        "strict_success": bool(success and strict_success(episode.task, env.start_state,
                                                          info["privileged"]["state"])),
        "agent_steps": len(log), "expert_steps": episode.expert_steps,
        "failures": int(info["failures"]), "end_reason": end,
        "seconds": round(time.perf_counter() - t0, 3),
        "actions": log,
        "agent_events": list(agent.events()) if hasattr(agent, "events") else [],
    }
    record["error_mode"] = error_modes.classify(record)
    return record


def _layers(agent, start) -> dict | None:
    """The agent's recording layers, moved from its episode-start frame into the scene's
    world frame with the privileged start pose (for the viewer only)."""
    fn = getattr(agent, "debug_layers", None)
    layers = fn() if callable(fn) else None
    return start_frame_to_world(layers, start) if layers else layers


def start_frame_to_world(layers: dict, start) -> dict:
    """Agents map in their episode-start frame (x ahead, y left at the start); rotate and
    shift a layer dict's ``nav_goal`` and BEV maps (rows = y, columns = x) into the world.
    ``start`` has ``x``, ``y``, ``yaw`` (a multiple of 90 degrees)."""
    out = dict(layers)
    yaw = math.radians(start.yaw)
    c, s = math.cos(yaw), math.sin(yaw)

    def to_world(x, y):
        return start.x + c * x - s * y, start.y + s * x + c * y

    if out.get("nav_goal") is not None:
        out["nav_goal"] = to_world(*out["nav_goal"])
    if out.get("bev_frame") is not None and out.get("bev_obstacle") is not None:
        k = int(round(start.yaw / 90.0)) % 4
        h, w = np.asarray(out["bev_obstacle"]).shape
        x0, y0, cell = out["bev_frame"]
        for key in ("bev_semantic", "bev_obstacle", "bev_explored"):
            if out.get(key) is not None:  # rows grow with y: rot90(-k) turns by +k * 90
                out[key] = np.ascontiguousarray(np.rot90(out[key], -k))
        corners = [to_world(x0 + a * cell, y0 + b * cell) for a in (0, w - 1) for b in (0, h - 1)]
        out["bev_frame"] = (min(p[0] for p in corners), min(p[1] for p in corners), cell)
    return out


# --------------------------------------------------------------------------------------
# Sweeps
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EvalJob:
    split: str
    index: int
    out: str  # the agent's directory: episodes go to out/<split>/<index>.json
    record: bool = False


@dataclass
class EvalWorker:
    """Pool worker: one env and one agent per process, one episode per job."""

    agent_factory: Callable
    width: int = EVAL_SIZE
    height: int = EVAL_SIZE

    def setup(self) -> None:
        from ecl_sim.env import HouseholdEnv
        try:
            import torch
            torch.set_num_threads(1)
        except ImportError:
            pass
        self.env = HouseholdEnv(width=self.width, height=self.height)
        self.agent = self.agent_factory()
        check_agent(self.agent)

    def close(self) -> None:
        env = getattr(self, "env", None)
        if env is not None:
            env.close()
            self.env = None

    def run(self, job: EvalJob) -> dict:
        try:
            episode = make_episode(self.env, job.split, job.index)
        except EpisodeUnavailable as e:
            return {"status": "unavailable", "error": str(e)}
        except Exception as e:
            return _crashed(e)
        recorder = None
        try:
            if job.record:
                from ecl_sim.recording import EpisodeRecorder
                path = Path(job.out) / "recordings" / f"{job.split}_{job.index:04d}.rrd"
                recorder = EpisodeRecorder(path, episode.instruction, self.width, self.height)
            record = run_episode(self.env, self.agent, episode, recorder)
        except Exception as e:
            return _crashed(e, episode=episode_fields(episode))
        finally:
            if recorder is not None:
                recorder.close()
        return {"status": "done", "record": record}


def _crashed(e: Exception, **extra) -> dict:
    """A worker's result for an exception raised while it ran a job (call in ``except``)."""
    import traceback
    return {"status": "crashed", "error": pool.error_text(e),
            "traceback": traceback.format_exc(), **extra}


def episode_fields(episode: Episode) -> dict:
    """What a failure record keeps of an episode that did not run to its end."""
    return {"scene_id": episode.scene_id, "seed": episode.seed, "task": dict(episode.task),
            "task_type": episode.task["task_type"], "instruction": episode.instruction,
            "goal_total": episode.goal_total, "expert_steps": episode.expert_steps}


def failure_record(job: EvalJob, result: dict) -> dict:
    """The record of an episode that crashed or was unavailable: a failure that stays in
    n (SR counts it; GC and the path-weighted metrics count it where its goal conditions
    and L* are known, i.e. when it crashed after the episode was sampled)."""
    known = result.get("episode") or {}
    return {"split": job.split, "episode": job.index, "status": result["status"],
            "error": result.get("error", "?"), "success": False, "strict_success": False,
            "goal_met": 0, "agent_steps": 0, "actions": [], "agent_events": [],
            "error_mode": result["status"], **known}


def episode_path(agent_dir: Path, split: str, index: int) -> Path:
    return Path(agent_dir) / split / f"{index:04d}.json"


def write_record(path: Path, record: dict) -> None:
    write_text_atomic(path, json.dumps(record, sort_keys=True) + "\n")


def load_records(agent_dir: Path, split: str) -> list[dict]:
    """Every episode record of ``split`` under ``agent_dir``, in episode order; a
    corrupt file raises ValueError naming it."""
    out = []
    for path in sorted((Path(agent_dir) / split).glob("[0-9]*.json")):
        try:
            out.append(json.loads(path.read_text()))
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not a valid episode record ({e})") from None
    return out


def summarize_records(records: list[dict]) -> dict:
    """SR / GC / PLWSR / PLWGC (fractions), per task type and error modes.

    Crashed and unavailable episodes (:data:`FAILED_RUNS`) are failures: every one is in
    ``episodes`` and in SR's denominator, and is listed under ``failed_runs``; one whose
    task is known (it crashed after sampling) also adds its goal conditions to GC's and
    its L* to the path-weighted metrics' denominators."""
    failed = [r for r in records if r.get("status") in FAILED_RUNS]
    failed_runs = [{"episode": r["episode"], "status": r["status"], "error": r.get("error")}
                   for r in failed]
    scored = [r for r in records if r.get("status") not in FAILED_RUNS or "task_type" in r]
    if not scored:
        return {"episodes": len(records), "SR": 0.0 if records else None, "GC": None,
                "PLWSR": None, "PLWGC": None, "strict_SR": 0.0 if records else None,
                "by_task_type": {}, "error_modes": error_modes.count_modes([]),
                "failed_runs": failed_runs}
    out = metrics.summarize(scored)
    unscored = len(records) - len(scored)  # failures of unknown task: SR's n only
    for key in ("SR", "strict_SR"):
        out[key] = out[key] * len(scored) / len(records)
    out["episodes"] = len(records)
    out["by_task_type"] = metrics.by_task_type(scored)
    out["error_modes"] = error_modes.count_modes([r for r in records
                                                  if r.get("status") not in FAILED_RUNS])
    for r in failed:
        out["error_modes"][r["status"]] = out["error_modes"].get(r["status"], 0) + 1
    out["failed_runs"] = failed_runs
    out["unscored_failures"] = unscored
    steps = sum(r["agent_steps"] for r in records)
    out["seconds_per_step"] = round(sum(r.get("seconds", 0.0) for r in records) / max(steps, 1), 4)
    return out


def check_provenance(where: Path, records: list[dict], prov: dict | None) -> None:
    """Refuse to add episodes of provenance ``prov`` to the directory ``where`` whose
    ``records`` were made with other code, models, data, scenes or settings
    (:class:`ecl_sim.provenance.ProvenanceError`, naming every difference). The first
    record stands for all: each was checked against it when it was added."""
    from ecl_sim.provenance import ProvenanceError, differences
    if prov is None or not records:
        return
    before = records[0].get("provenance")
    if before is None:
        raise ProvenanceError(
            f"{where}: holds episode records without provenance (made before it was "
            f"recorded, e.g. episode {records[0].get('episode')}); evaluate into a new "
            "--out directory")
    diff = differences(before, prov)
    if diff:
        raise ProvenanceError(
            f"{where}: its records were made with another provenance than this run; "
            f"evaluate into a new --out directory. Differences (records there != this "
            f"run): {'; '.join(diff)}")


def evaluate(agent_factory: Callable, split: str, episodes: int, agent_dir: str | Path,
             workers: int = 1, executor: str = "local", record: bool = False,
             progress: bool = True, width: int = EVAL_SIZE, height: int = EVAL_SIZE,
             provenance: dict | None = None) -> dict:
    """Evaluate on episodes 0..N-1 of ``split``; resumes (crashed episodes run again);
    every record carries ``provenance`` (the run's, restricted to ``split``'s scenes),
    and records of another provenance are never mixed in (:func:`check_provenance`).
    Returns the summary."""
    from ecl_sim.provenance import restrict
    agent_dir = Path(agent_dir)
    prov = restrict(provenance, [split]) if provenance is not None else None
    existing = {r["episode"]: r for r in load_records(agent_dir, split)}
    check_provenance(agent_dir / split, list(existing.values()), prov)
    # a crashed episode runs again (a worker killed from outside, say); an unavailable
    # one does not (that is the benchmark's)
    todo = [i for i in range(episodes)
            if i not in existing or existing[i].get("status") == "crashed"]
    jobs = [EvalJob(split, i, str(agent_dir), record) for i in todo]
    bar = None
    if progress and jobs:
        from tqdm import tqdm
        bar = tqdm(total=len(jobs), unit="ep", desc=f"evaluate {split}", dynamic_ncols=True)
    done = {"success": 0, "n": 0, "failed": 0}

    def on_result(job: EvalJob, result: dict) -> None:
        rec = result["record"] if result["status"] == "done" else failure_record(job, result)
        if prov is not None:
            rec["provenance"] = prov
        write_record(episode_path(agent_dir, split, job.index), rec)
        done["n"] += 1
        done["success"] += int(rec["success"])
        done["failed"] += int(result["status"] != "done")
        if bar is not None:
            bar.update(1)
            bar.set_postfix(SR=f"{done['success'] / max(done['n'], 1):.2f}",
                            crashed=done["failed"])

    worker = EvalWorker(agent_factory, width, height)
    try:
        if executor == "ray":
            pool.run_ray(jobs, worker, max(workers, 1), on_result)
        else:
            pool.run_local(jobs, worker, workers, on_result)
    finally:
        if bar is not None:
            bar.close()
    records = [r for r in load_records(agent_dir, split) if r["episode"] < episodes]
    summary = summarize_records(records)
    summary.update(split=split, crashed=sum(r.get("status") == "crashed" for r in records),
                   unavailable=sum(r.get("status") == "unavailable" for r in records),
                   complete=len(records) == episodes)
    if prov is not None:
        summary["provenance"] = prov
    write_record(agent_dir / f"summary_{split}.json", summary)
    return summary

