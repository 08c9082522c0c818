"""ALFRED's evaluation metrics (Shridhar et al. 2020, Sec. 5), computed exactly.

An episode record is a plain dict::

    {"task_type": str, "goal_met": int, "goal_total": int, "success": bool,
     "strict_success": bool, "agent_steps": int, "expert_steps": int}

``agent_steps`` (L) counts every action the agent issued, failed ones included;
``expert_steps`` (L*) is the expert demonstration's length. :func:`summarize` returns
fractions in [0, 1]:

* ``SR`` -- mean of ``success``; ``strict_SR`` -- mean of ``strict_success``;
* ``GC`` -- goal-condition success, *pooled*: sum(met) / sum(total) (ALFRED's
  ``completed_goal_conditions / total_goal_conditions``, not a mean of ratios);
* ``PLWSR`` -- sum(S * w * L*) / sum(L*), ``PLWGC`` -- sum((met/total) * w * L*) / sum(L*),
  with the path weight ``w = min(1, L*/L) = L* / max(L*, L)``. An episode with L = 0
  gets w = 1, as ALFRED's ``t + sys.float_info.min`` guard gives;
* ``episodes`` -- the number of records.

Records are checked first; a malformed one raises ValueError naming the episode index
and the key (missing key, wrong type, goal_met outside [0, goal_total], L* < 1,
``success`` disagreeing with met == total, strict_success without success).
"""

from __future__ import annotations

from numbers import Integral

import numpy as np

from ecl_sim.tasks import TASK_TYPES

EPISODE_KEYS: tuple[str, ...] = ("task_type", "goal_met", "goal_total", "success",
                                 "strict_success", "agent_steps", "expert_steps")
METRIC_KEYS: tuple[str, ...] = ("SR", "strict_SR", "GC", "PLWSR", "PLWGC", "episodes")


def _bad(i: int, key: str, msg: str) -> ValueError:
    return ValueError(f"episodes[{i}].{key}: {msg}")


def _int(ep: dict, i: int, key: str, low: int) -> int:
    v = ep[key]
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, Integral):
        raise _bad(i, key, f"expected an integer, got {v!r}")
    if v < low:
        raise _bad(i, key, f"expected at least {low}, got {v}")
    return int(v)


def _bool(ep: dict, i: int, key: str) -> bool:
    v = ep[key]
    if not isinstance(v, (bool, np.bool_)):
        raise _bad(i, key, f"expected true or false, got {v!r}")
    return bool(v)


def _check_episode(ep: object, i: int) -> dict:
    if not isinstance(ep, dict):
        raise ValueError(f"episodes[{i}]: expected a dict, got {type(ep).__name__}")
    for key in EPISODE_KEYS:
        if key not in ep:
            raise _bad(i, key, "missing key")
    if ep["task_type"] not in TASK_TYPES:
        raise _bad(i, "task_type", f"unknown task type {ep['task_type']!r}")
    rec = {"task_type": ep["task_type"],
           "goal_total": _int(ep, i, "goal_total", 1),
           "goal_met": _int(ep, i, "goal_met", 0),
           "success": _bool(ep, i, "success"),
           "strict_success": _bool(ep, i, "strict_success"),
           "agent_steps": _int(ep, i, "agent_steps", 0),
           "expert_steps": _int(ep, i, "expert_steps", 1)}
    if rec["goal_met"] > rec["goal_total"]:
        raise _bad(i, "goal_met", f"{rec['goal_met']} exceeds goal_total {rec['goal_total']}")
    if rec["success"] != (rec["goal_met"] == rec["goal_total"]):
        raise _bad(i, "success", f"{rec['success']} disagrees with goal_met/goal_total "
                                 f"{rec['goal_met']}/{rec['goal_total']}")
    if rec["strict_success"] and not rec["success"]:
        raise _bad(i, "strict_success", "true while success is false")
    return rec


def _check_episodes(episodes: object) -> list[dict]:
    if not isinstance(episodes, (list, tuple)):
        raise ValueError("episodes: expected a list of episode records, "
                         f"got {type(episodes).__name__}")
    if not episodes:
        raise ValueError("episodes: empty list; metrics need at least one episode")
    return [_check_episode(ep, i) for i, ep in enumerate(episodes)]


def path_weight(agent_steps: int, expert_steps: int) -> float:
    """``min(1, L*/L)``, written ``L* / max(L*, L)`` so that L = 0 gives 1."""
    return expert_steps / max(expert_steps, agent_steps)


def _summarize(recs: list[dict]) -> dict:
    n = len(recs)
    sum_expert = sum(r["expert_steps"] for r in recs)
    plw_s = plw_gc = 0.0
    for r in recs:
        w = path_weight(r["agent_steps"], r["expert_steps"]) * r["expert_steps"]
        plw_s += float(r["success"]) * w
        plw_gc += r["goal_met"] / r["goal_total"] * w
    return {"SR": sum(r["success"] for r in recs) / n,
            "strict_SR": sum(r["strict_success"] for r in recs) / n,
            "GC": sum(r["goal_met"] for r in recs) / sum(r["goal_total"] for r in recs),
            "PLWSR": plw_s / sum_expert,
            "PLWGC": plw_gc / sum_expert,
            "episodes": n}


def summarize(episodes: list[dict]) -> dict:
    """SR, strict_SR, GC (pooled), PLWSR, PLWGC and the episode count over ``episodes``."""
    return _summarize(_check_episodes(episodes))


def by_task_type(episodes: list[dict]) -> dict[str, dict]:
    """:func:`summarize` per task type present, in :data:`~ecl_sim.tasks.TASK_TYPES` order."""
    recs = _check_episodes(episodes)
    return {t: _summarize([r for r in recs if r["task_type"] == t])
            for t in TASK_TYPES if any(r["task_type"] == t for r in recs)}
