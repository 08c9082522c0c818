"""Replay recorded demonstrations and check they reproduce exactly.

:func:`replay` re-executes a trajectory's low-level actions in a *fresh* env built from
the recorded scene, task and seed, passing each interaction's run-length-encoded mask
(never the privileged ``objectId``), then the ``Stop`` that ALFRED's format leaves
implied, and compares every frame with the stored one (the view after the Stop with the
final frame):
RGB pixel for pixel (PNG; for JPEG the re-encoded bytes), depth in stored millimetres,
instance ids, the agent pose, each action's success, and at the end the world-state
snapshot (by its sha256). The first difference found is reported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ecl_sim import dataset as ds


def _diff(name: str, stored: np.ndarray, fresh: np.ndarray) -> str | None:
    if stored.shape != fresh.shape:
        return f"{name} shape {stored.shape} vs replayed {fresh.shape}"
    bad = stored != fresh
    if bad.ndim == 3:
        bad = bad.any(axis=2)
    n = int(bad.sum())
    if n == 0:
        return None
    r, c = np.argwhere(bad)[0]
    return (f"{name}: {n} pixel(s) differ, first at (row {r}, col {c}): stored "
            f"{stored[r, c].tolist()} vs replayed {fresh[r, c].tolist()}")


def _compare_frame(traj_dir: Path, i: int, fmt: str, obs: dict) -> tuple[str, str] | None:
    stored = ds.load_frame_raw(traj_dir, i, fmt)
    if fmt == "png":
        d = _diff("rgb", stored["rgb"], np.asarray(obs["rgb"]))
    else:
        rel = ds.frame_names(i, fmt)["rgb"]
        same = (traj_dir / rel).read_bytes() == ds.encode_rgb(obs["rgb"], fmt)
        d = None if same else "rgb: re-encoded JPEG bytes differ"
    if d:
        return "rgb", d
    d = _diff("depth (mm)", stored["depth"], ds.quantize_depth(obs["depth"]))
    if d:
        return "depth", d
    d = _diff("instance", stored["instance"].astype(np.int64),
              np.asarray(obs["instance"]).astype(np.int64))
    if d:
        return "instance", d
    return None


def _mismatch(frame, field, detail, checked):
    return {"matched": False, "first_mismatch": {"frame": frame, "field": field,
                                                 "detail": detail},
            "frames_checked": checked}


def replay(traj_dir: str | Path, scenes_root: str | Path | None = None,
           verify: bool = True, egl: bool = False) -> dict:
    """Replay one trajectory; ``{"matched", "first_mismatch", "frames_checked", "task_id"}``.

    ``first_mismatch`` is None or ``{"frame", "field", "detail"}`` with ``field`` one of
    ``rgb``, ``depth``, ``instance``, ``pose``, ``success``, ``final_state``,
    ``goal_conditions``, ``scene``, ``format``. Scenes load from ``scenes_root``
    (default: the benchmark's ``scenes/``).
    """
    from ecl_sim.env import HouseholdEnv
    from ecl_sim.splits import SCENES_DIR, load_scene

    traj_dir = Path(traj_dir)
    data = ds.load_trajectory(traj_dir, verify=verify)
    out = {"task_id": data["task_id"], "dir": str(traj_dir)}
    if data.get("synthetic"):
        return {**out, **_mismatch(None, "format", "a synthetic trajectory cannot be replayed", 0)}
    h, w = data["image_size"]["height"], data["image_size"]["width"]
    spec = load_scene(data["scene"]["scene_id"], Path(scenes_root) if scenes_root else SCENES_DIR)
    want = data["scene"].get("spec_sha256")
    if want and ds.sha256_bytes(spec.to_json().encode()) != want:
        return {**out, **_mismatch(None, "scene", f"scene {spec.scene_id} differs from the one "
                                   "recorded (spec sha256)", 0)}
    env = HouseholdEnv(width=w, height=h, egl=egl or data.get("renderer") == "egl")
    try:
        obs, info = env.reset(seed=int(data["seed"]), options={"spec": spec,
                                                               "task": data["task"]})
        return {**out, **_Replay(traj_dir, data).run(env, obs, info)}
    finally:
        env.close()


class _Replay:
    """One trajectory's actions re-executed, every frame compared as it comes."""

    def __init__(self, traj_dir: Path, data: dict):
        self.traj_dir, self.data = traj_dir, data
        self.fmt = data.get("rgb_format", "png")
        self.shape = (data["image_size"]["height"], data["image_size"]["width"])
        self.poses = data["poses"]

    def check(self, i: int, obs, info):
        """``(field, detail)`` of frame ``i``'s first difference, or None."""
        bad = _compare_frame(self.traj_dir, i, self.fmt, obs)
        if bad:
            return bad
        a = info["privileged"]["agent"]
        pose = [float(a["x"]), float(a["y"]), float(a["yaw"]), float(a["horizon"])]
        if pose != self.poses["pose"][i]:
            return "pose", f"stored {self.poses['pose'][i]} vs replayed {pose}"
        return None

    def run(self, env, obs, info) -> dict:
        data = self.data
        bad = self.check(0, obs, info)
        if bad:
            return _mismatch(0, *bad, 0)
        checked = 1
        lows = data["plan"]["low_actions"]
        for t, low in enumerate(lows + [None]):
            name = low["api_action"]["action"] if low is not None else "Stop"
            action = {"action": name}
            rle = low["discrete_action"]["args"].get("mask") if low is not None else None
            if rle is not None:
                action["mask"] = ds.decode_mask(rle, self.shape)
            obs, _, terminated, truncated, info = env.step(action)
            want = self.poses["success"][t] if low is not None else data["stop"]["success"]
            if bool(info["success"]) != bool(want):
                return _mismatch(min(t + 1, len(lows)), "success",
                                 f"action {t} ({name}) success stored {want} vs replayed "
                                 f"{info['success']} ({info['error']})", checked)
            frame = t + 1 if low is not None else len(lows)  # Stop: the view stays
            bad = self.check(frame, obs, info)
            if bad:
                return _mismatch(frame, *bad, checked)
            checked += int(low is not None)
        return self.end(info, checked)

    def end(self, info, checked: int) -> dict:
        """The final state and the goal conditions against the stored ones."""
        data = self.data
        state = info["privileged"]["state"]
        if "final_state_sha256" in data and ds.state_hash(state) != data["final_state_sha256"]:
            rec = data.get("final_state", {}).get("objects", {})
            diff = sorted(k for k in set(rec) | set(state["objects"])
                          if rec.get(k) != state["objects"].get(k))
            return _mismatch(checked - 1, "final_state",
                             f"state snapshot differs (objects {diff[:5]})", checked)
        met_total = list(info["privileged"]["goal_conditions"])
        if met_total != list(data["goal_conditions"]):
            return _mismatch(checked - 1, "goal_conditions",
                             f"stored {data['goal_conditions']} vs replayed {met_total}", checked)
        return {"matched": True, "first_mismatch": None, "frames_checked": checked}


def replay_many(dirs, scenes_root: str | Path | None = None, verify: bool = True) -> dict:
    """Replay several trajectories (each in a fresh env):
    ``{"checked", "matched", "mismatched": [{"dir", "first_mismatch"}], "errors": [...]}``.
    A trajectory that cannot be read, or whose scene file is missing or malformed, counts
    as checked and not matched (in ``errors``).
    """
    checked = matched = 0
    mismatched, errors = [], []
    for d in dirs:
        checked += 1
        try:
            r = replay(d, scenes_root=scenes_root, verify=verify)
        except (ds.DatasetError, FileNotFoundError, ValueError) as e:  # ValueError: SpecError
            errors.append({"dir": str(d), "error": f"{type(e).__name__}: {e}"})
            continue
        if r["matched"]:
            matched += 1
        else:
            mismatched.append({"dir": str(d), "first_mismatch": r["first_mismatch"]})
    return {"checked": checked, "matched": matched, "mismatched": mismatched, "errors": errors}


def expand_dirs(paths) -> list[Path]:
    """The trajectory folders ``paths`` name: each is a trajectory, a split folder (its
    manifest's trajectories) or a dataset root (every split's); anything else is kept
    as it is, for :func:`replay` to report."""
    out = []
    for p in map(Path, paths):
        if (p / ds.TRAJ_JSON).exists():
            out.append(p)
        elif (p / ds.MANIFEST).exists():
            out.extend(p / e.get("path", tid) for tid, e in ds.read_manifest(p).items())
        elif p.is_dir() and any((c / ds.MANIFEST).exists() for c in p.iterdir() if c.is_dir()):
            for c in sorted(p.iterdir()):
                if (c / ds.MANIFEST).exists():
                    out.extend(c / e.get("path", tid) for tid, e in ds.read_manifest(c).items())
        else:
            out.append(p)
    return out
