"""The on-disk demonstration format (version 2): ALFRED's layout and ``traj_data.json``.

Layout of a dataset root::

    <root>/dataset_card.json, DATASET_CARD.md    counts by split, task type, room type; format version
    <root>/splits.json                           ALFRED's splits file: {split: [{"repeat_idx", "task"}]}
    <root>/<split>/manifest.jsonl                one line per *completed* trajectory
    <root>/<split>/<task>/<trial>/traj_data.json ALFRED's schema exactly (ecl_sim.alfred_format)
    <root>/<split>/<task>/<trial>/raw_images/000000000.png   RGB (8-bit PNG, lossless)
    <root>/<split>/<task>/<trial>/ecl_meta.json   this suite's extras (below)
    <root>/<split>/<task>/<trial>/poses.json      per-frame pose / odometry, per-action success
    <root>/<split>/<task>/<trial>/ecl_depth/000000000.png     depth, millimetres, 16-bit PNG
    <root>/<split>/<task>/<trial>/ecl_instance/000000000.png  instance ids, 16-bit PNG

``<task>`` is ALFRED's ``{task_type}-{object}-{mrecep}-{parent}-{scene_num}`` and
``<trial>`` the ``task_id`` (``trial_<scene_id>_s<seed>``), so ALFRED's
``os.path.join(data, split, task, 'traj_data.json')`` with ``splits.json``'s ``task``
and E.T.'s ``glob('*/*/*/traj_data.json')`` find every trajectory. The ``ecl_*`` names
and ``poses.json`` are this suite's own: neither loader looks at them.

Frames: frame ``i`` is the observation after the first ``i`` low-level actions. With
``T`` low actions (ALFRED's convention: the final ``Stop`` is not one of them; the
expert did stop, and the frame after it equals frame ``T``) there are ``T + 1`` frames:
``images`` lists frames ``0 .. T-1`` (the input of each action) and frame ``T``, the
final view, is the file numbered one past the last listed, as E.T. reads it. Depth is
stored as ``round(depth_m * 1000)`` (uint16, so anything up to 65.535 m; the camera's
far plane is 12 m): exact to 0.5 mm, below what the renderer resolves. RGB is PNG by
default because self-supervised depth needs faithful pixels; ``rgb_format="jpg"``
(quality 95) writes ``.jpg`` files while ``images`` keeps ALFRED's ``.png`` names
(E.T.'s reader falls back to ``.jpg`` files of the same names).

``ecl_meta.json`` holds: ``format_version``, ``split``, ``episode``, ``attempt``,
``seed``, ``task`` (this suite's task dict), ``expert_steps`` (actions including the
final Stop, the expert's path length), ``stop`` (the Stop's success), ``goal_conditions``,
``frames``, ``image_size``, ``rgb_format``, ``depth_scale``, ``frame_files``,
``renderer``, the start / final world-state sha256s, ``final_state`` and
``instance_table`` (instance id -> [object id, class]; privileged, for evaluation and
oracles). :func:`load_trajectory` returns ``traj_data.json`` with these keys merged in,
plus ``"poses"`` and ``"dir"``.

Writing is atomic: :class:`TrajectoryWriter` fills ``<split>/.tmp-<trial>-<pid>``,
hashing every file as it is written, and :func:`commit_trajectory` renames the folder to
``<split>/<task>/<trial>`` and then appends its manifest line (flush + fsync). A
trajectory is *complete* only once its manifest line exists; :func:`prepare_split` (run
by generation on start) deletes ``.tmp-*`` leftovers, trial folders without a manifest
line, and a torn last manifest line, so an interrupted run resumes cleanly.

Reading: :func:`load_trajectory` (checks sha256s against the manifest and raises
:class:`DatasetError` naming the file at fault; a version-1 trajectory is refused with
the command that converts it), :func:`iter_trajectories`, :func:`load_frame`.

Interaction masks are ALFRED's run-length pairs at the frame's own size
(:func:`encode_mask` / :func:`decode_mask`).

The code lives in four modules, all re-exported here (``from ecl_sim import dataset as
ds`` reaches every name): :mod:`ecl_sim.dataset_format` (names, codecs, hashing),
:mod:`ecl_sim.dataset_writer` (writing and committing a trajectory),
:mod:`ecl_sim.dataset_split` (manifests, resuming, the split lock) and
:mod:`ecl_sim.dataset_reader` (verified reads); this module writes the dataset card.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

from ecl_sim.dataset_format import (CARD_JSON, CARD_MD, CONVERT_HINT, DEPTH_DIR,  # noqa: F401
                                    DEPTH_SCALE, DatasetError, FORMAT_VERSION,
                                    INSTANCE_DIR, JPEG_QUALITY, MANIFEST, MAX_INSTANCE,
                                    META_JSON, PNG_COMPRESSION, POSES_JSON, RGB_DIR,
                                    RGB_FORMATS, SPLITS_JSON, TMP_PREFIX, TRAJ_JSON,
                                    canonical_json, decode_mask, decode_rgb, decode_u16,
                                    encode_mask, encode_rgb, encode_u16, frame_names,
                                    quantize_depth, sha256_bytes, sha256_file,
                                    state_hash)
from ecl_sim.dataset_reader import (frame_high_idx, iter_trajectories, load_frame,  # noqa: F401
                                    load_frame_raw, load_trajectory, trajectory_dirs,
                                    verify_trajectory)
from ecl_sim.dataset_split import (SplitLock, prepare_split, read_manifest)  # noqa: F401
from ecl_sim.dataset_writer import (ALFRED_KEYS, FRAME_DIRS, TrajectoryWriter,  # noqa: F401
                                    append_manifest, commit_trajectory, write_trajectory)


# --------------------------------------------------------------------------------------
# Dataset card
# --------------------------------------------------------------------------------------

def dataset_card(root: str | Path) -> dict:
    """Counts by split, task type and room type, from the manifests alone."""
    root = Path(root)
    splits = {}
    for split_dir in sorted(p for p in root.iterdir() if (p / MANIFEST).exists()) \
            if root.exists() else []:
        entries = read_manifest(split_dir).values()
        frames = sum(int(e.get("frames", 0)) for e in entries)
        frame_bytes = sum(int(e.get("frame_bytes", 0)) for e in entries)
        splits[split_dir.name] = {
            "trajectories": len(entries),
            "frames": frames,
            "bytes": sum(int(e.get("bytes", 0)) for e in entries),
            "bytes_per_frame": round(frame_bytes / frames, 1) if frames else None,
            "by_task_type": dict(sorted(Counter(e.get("task_type") for e in entries).items())),
            "by_room_type": dict(sorted(Counter(e.get("room_type") for e in entries).items())),
            "scenes": len({e.get("scene_id") for e in entries}),
        }
    total = Counter()
    for s in splits.values():
        total.update(s["by_task_type"])
    return {"format_version": FORMAT_VERSION, "format": "alfred-traj_data", "splits": splits,
            "trajectories": sum(s["trajectories"] for s in splits.values()),
            "by_task_type": dict(sorted(total.items()))}


def alfred_splits(root: str | Path) -> dict:
    """ALFRED's splits file of a root: ``{split: [{"repeat_idx": 0, "task":
    "<task>/<trial>"}, ...]}`` (one annotation per trajectory), in episode order (so the
    file does not depend on which worker finished first)."""
    root = Path(root)
    out = {}
    for split_dir in sorted(p for p in root.iterdir() if (p / MANIFEST).exists()) \
            if root.exists() else []:
        entries = sorted(read_manifest(split_dir).items(),
                         key=lambda kv: (kv[1].get("episode", float("inf")),
                                         kv[1].get("path", kv[0])))
        out[split_dir.name] = [{"repeat_idx": 0, "task": e.get("path", tid)}
                               for tid, e in entries]
    return out


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.parent / f"{TMP_PREFIX}{path.name}-{os.getpid()}"
    tmp.write_text(text)
    os.replace(tmp, path)


def write_dataset_card(root: str | Path, extra: dict | None = None) -> dict:
    """Write ``dataset_card.json``, ``DATASET_CARD.md`` and ALFRED's ``splits.json``
    (atomically); returns the card."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    card = dataset_card(root)
    if extra:
        card.update(extra)
    md = ["# ECL-Sim demonstration dataset", "",
          f"Format version {card['format_version']}: scripted-expert demonstrations in "
          "ALFRED's layout (`<split>/<task>/<trial>/traj_data.json`, frames in "
          "`raw_images/000000000.png`, `splits.json` at the root) and ALFRED's "
          "`traj_data.json` schema, which ALFRED's and the Episodic Transformer's loaders "
          "read. Where this world has no THOR equivalent (`objectId`, `scene_num`, "
          "`floor_plan`, `init_action` / `object_poses` axes, `assignment_id`, `votes`, "
          "`planner_action`), the field's meaning here is given in "
          "`ecl_sim/alfred_format.py`. Depth (`ecl_depth/`, millimetres), instance ids "
          "(`ecl_instance/`), poses (`poses.json`) and this suite's metadata "
          "(`ecl_meta.json`) lie beside them; `ecl_sim/dataset.py` describes them. "
          "Masks are run-length pairs at the frame's size "
          "(ALFRED's decoder assumes 300 x 300, the default).", "",
          f"Trajectories: {card['trajectories']}", "",
          "| split | trajectories | frames | bytes/frame | scenes |",
          "|---|---|---|---|---|"]
    for name, s in card["splits"].items():
        md.append(f"| {name} | {s['trajectories']} | {s['frames']} | "
                  f"{s['bytes_per_frame']} | {s['scenes']} |")
    for key, title in (("by_task_type", "task type"), ("by_room_type", "room type")):
        md += ["", f"## By {title}", "", "| split | " + title + " | trajectories |", "|---|---|---|"]
        for name, s in card["splits"].items():
            md += [f"| {name} | {k} | {v} |" for k, v in s[key].items()]
    _write_atomic(root / SPLITS_JSON, json.dumps(alfred_splits(root), indent=1) + "\n")
    _write_atomic(root / CARD_JSON, json.dumps(card, indent=1, sort_keys=True) + "\n")
    _write_atomic(root / CARD_MD, "\n".join(md) + "\n")
    return card
