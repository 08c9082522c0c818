"""ALFRED's ``traj_data.json`` schema, and how this suite fills each field.

ALFRED's own loaders (askforalfred/alfred ``data/preprocess.py``,
``models/model/seq2seq_im_mask.py``) and the Episodic Transformer's
(alexpashevich/E.T. ``alfred/data/create_lmdb.py``, ``alfred/utils/data_util.py``) read
these fields; every one is written as they expect:

* ``task_id`` (the trial folder's name), ``task_type`` (ALFRED's seven names),
  ``pddl_params`` (``object_target``, ``parent_target``, ``mrecep_target``,
  ``toggle_target`` as strings, ``""`` when unused; ``object_sliced`` a bool).
* ``plan.low_actions``: the expert's actions *without* the final ``Stop`` (ALFRED's
  preprocessing appends ``<<stop>>`` itself). Each is ``{"api_action", "discrete_action",
  "high_idx"}``. Navigation: ``discrete_action`` ``{"action": "MoveAhead_25" |
  "RotateLeft_90" | "RotateRight_90" | "LookUp_15" | "LookDown_15", "args": {}}`` and
  ``api_action`` ``{"action": "MoveAhead", "forceAction": true[, "moveMagnitude": 0.25]}``.
  Interaction: ``discrete_action.args`` ``{"bbox": [x1, y1, x2, y2], "mask": [[start,
  length], ...], "point": [x, y]}`` and ``api_action`` ``{"action", "objectId"}`` (a
  ``PutObject`` names the held object in ``objectId`` and the receptacle in
  ``receptacleObjectId``, as ALFRED does).
* ``plan.high_pddl``: one entry per subgoal, ``discrete_action`` ``{"action", "args"}``
  with the classes lower-cased as ALFRED writes them (``["apple", "countertop"]``),
  then ALFRED's terminal ``{"discrete_action": {"action": "NoOp", "args": []},
  "planner_action": {"action": "End", "value": 1}}``.
* ``images``: one entry per low action, ``{"high_idx", "low_idx", "image_name":
  "%09d.png"}``; the frame after the last action is the file numbered one past the last
  listed (E.T.'s ``read_traj_images`` convention). Names always end in ``.png``, as
  ALFRED writes them; with ``rgb_format="jpg"`` the files are ``.jpg``, which E.T. looks
  for when no ``.png`` exists.
* ``scene``: ``scene_num``, ``floor_plan``, ``random_seed``, ``init_action``
  (``TeleportFull``), ``object_poses``, ``object_toggles``, ``dirty_and_empty``.
* ``turk_annotations.anns``: ``[{"assignment_id", "task_desc", "high_descs", "votes"}]``.

Where this suite's world has no THOR equivalent, the field carries this meaning:

* ``objectId`` is this suite's instance name (``Apple_1``), not THOR's
  ``Apple|+x|+y|+z``; the class is the part before the last ``_``.
* ``scene_num`` is ``100000 * room + 10 * layout_seed + placement_seed`` with ALFRED's
  room digits (kitchen 1, bathroom 4); ``floor_plan`` is the scene id
  (``kitchen_0003_p0``).
* ``init_action`` and ``object_poses`` are in THOR's axes (y up, metres): this suite's
  ground-plane (x, y) is THOR's (x, z), its height is THOR's y, and its yaw (degrees
  counter-clockwise from +x) is THOR's rotation ``(90 - yaw) mod 360`` (clockwise from
  +z). ``init_action.y`` is the camera height. ``object_poses`` lists the movable objects
  at the start (fixtures are part of the layout, as THOR's are part of the floor plan).
* ``object_toggles`` is ``[]`` and ``dirty_and_empty`` false: initial states come from
  the scene spec, named by ``scene.scene_id``.
* ``random_seed`` is the episode's seed (task sampling, language, env reset).
* ``assignment_id`` is ``"ecl-sim-<task_id>"`` and ``votes`` is ``[]``: the language
  comes from this suite's grammar, not from Turkers, and was never voted on.
* ``planner_action`` of a subgoal is this suite's program step (``{"action", "target"[,
  "receptacle"]}``), not THOR's planner output.

``scene`` also carries this suite's own keys (``scene_id``, ``room_type``,
``layout_id``, ``layout_seed``, ``placement_seed``, ``spec_sha256``, ``agent_start``);
ALFRED's loaders ignore them.

Masks are run-length pairs over the frame flattened row-major, at the frame's own size:
at the default 300 x 300 that is ALFRED's ``DETECTION_SCREEN_WIDTH/HEIGHT``, so ALFRED's
``decompress_mask`` puts them in place; at other sizes only this suite's
:func:`ecl_sim.dataset.decode_mask` does (``ecl_meta.json`` records the size).
"""

from __future__ import annotations

import numpy as np

from ecl_sim.actions import INTERACTION, NAVIGATION
from ecl_sim.camera import CAMERA_HEIGHT
from ecl_sim.catalog import CATALOG

ALFRED_SIZE = 300  # ALFRED's DETECTION_SCREEN_WIDTH = DETECTION_SCREEN_HEIGHT
DISCRETE_NAMES = {"MoveAhead": "MoveAhead_25", "RotateLeft": "RotateLeft_90",
                  "RotateRight": "RotateRight_90", "LookUp": "LookUp_15",
                  "LookDown": "LookDown_15"}
ROOM_DIGIT = {"kitchen": 1, "bathroom": 4}  # ALFRED: kitchens 1-30, bathrooms 401-430
TOP_KEYS = ("images", "pddl_params", "plan", "scene", "task_id", "task_type",
            "turk_annotations")
PDDL_KEYS = ("mrecep_target", "object_sliced", "object_target", "parent_target",
             "toggle_target")
SCENE_KEYS = ("dirty_and_empty", "floor_plan", "init_action", "object_poses",
              "object_toggles", "random_seed", "scene_num")
_CLASS_OF_ARG = {c.lower(): c for c in CATALOG}


# --------------------------------------------------------------------------------------
# Names
# --------------------------------------------------------------------------------------

def image_name(i: int) -> str:
    """ALFRED's name of frame ``i`` (always ``.png``, whatever the file's codec)."""
    return f"{int(i):09d}.png"


def scene_num(room_type: str, layout_seed: int, placement_seed: int) -> int:
    if room_type not in ROOM_DIGIT:
        raise ValueError(f"room_type: expected one of {', '.join(ROOM_DIGIT)}, got {room_type!r}")
    return 100000 * ROOM_DIGIT[room_type] + 10 * int(layout_seed) + int(placement_seed)


def task_folder(task: dict, num: int) -> str:
    """ALFRED's task folder: ``{task_type}-{object}{Sliced}-{mrecep}-{parent or toggle}-{scene_num}``."""
    obj = task["object_target"] + ("Sliced" if task.get("object_sliced") else "")
    place = task.get("parent_target") or task.get("toggle_target")
    return f"{task['task_type']}-{obj}-{task.get('mrecep_target')}-{place}-{int(num)}"


def trial_name(scene_id: str, seed: int) -> str:
    """The trial folder and ``task_id``: ``trial_<scene_id>_s<seed>`` (unique per split:
    one seed is one attempt of one episode)."""
    return f"trial_{scene_id}_s{int(seed)}"


def discrete_name(action: str) -> str:
    """ALFRED's ``discrete_action.action`` of one of this suite's actions."""
    if action in DISCRETE_NAMES:
        return DISCRETE_NAMES[action]
    if action in INTERACTION:
        return action
    raise ValueError(f"action {action!r} has no ALFRED low action (Stop is implied)")


def arg_class(word: str) -> str:
    """The catalog class of a lower-cased ``high_pddl`` argument (``"countertop"`` ->
    ``"CounterTop"``)."""
    try:
        return _CLASS_OF_ARG[word.lower()]
    except KeyError:
        raise ValueError(f"high_pddl argument {word!r} is not a catalog class") from None


def subgoal(h: dict) -> tuple[str, list[str]]:
    """``(action, [catalog classes])`` of one ``high_pddl`` entry."""
    act = h["discrete_action"]
    return act["action"], [arg_class(w) for w in act["args"]]


def object_class(object_id: str) -> str:
    """The class of an ``objectId`` (``Apple_1`` -> ``Apple``)."""
    return object_id.rsplit("_", 1)[0]


# --------------------------------------------------------------------------------------
# Masks
# --------------------------------------------------------------------------------------

def mask_bbox(mask: np.ndarray) -> list[int]:
    """``[x1, y1, x2, y2]`` (column, row; inclusive) of a mask's True pixels; an empty
    mask (the expert never acts on one) gets ``[0, 0, 0, 0]``."""
    rows, cols = np.nonzero(np.asarray(mask, bool))
    if len(rows) == 0:
        return [0, 0, 0, 0]
    return [int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max())]


def mask_point(mask: np.ndarray) -> list[int]:
    """``[x, y]``: the mask pixel nearest its centroid (on the object, unlike a box
    centre)."""
    rows, cols = np.nonzero(np.asarray(mask, bool))
    if len(rows) == 0:
        return [0, 0]
    k = int(np.argmin((rows - rows.mean()) ** 2 + (cols - cols.mean()) ** 2))
    return [int(cols[k]), int(rows[k])]


# --------------------------------------------------------------------------------------
# Building the fields
# --------------------------------------------------------------------------------------

def pddl_params(task: dict) -> dict:
    return {"mrecep_target": task.get("mrecep_target") or "",
            "object_sliced": bool(task.get("object_sliced")),
            "object_target": task.get("object_target") or "",
            "parent_target": task.get("parent_target") or "",
            "toggle_target": task.get("toggle_target") or ""}


def low_action(action: str, high_idx: int, rle: list | None = None,
               mask: np.ndarray | None = None, object_id: str | None = None,
               held: str | None = None) -> dict:
    """One ``plan.low_actions`` entry. Interactions need ``rle`` (run-length pairs) and
    the decoded ``mask`` (for ``bbox`` and ``point``); ``held`` is the object in hand
    before a ``PutObject``."""
    if action in NAVIGATION:
        api = {"action": action, "forceAction": True}
        if action == "MoveAhead":
            api["moveMagnitude"] = 0.25
        return {"api_action": api,
                "discrete_action": {"action": DISCRETE_NAMES[action], "args": {}},
                "high_idx": int(high_idx)}
    if action not in INTERACTION:
        raise ValueError(f"action {action!r} has no ALFRED low action (Stop is implied)")
    if rle is None or mask is None:
        raise ValueError(f"{action}: an interaction needs its mask")
    if action == "PutObject":
        api = {"action": action, "forceAction": True, "objectId": held or "",
               "placeStationary": True, "receptacleObjectId": object_id or ""}
    else:
        api = {"action": action, "objectId": object_id or ""}
    return {"api_action": api,
            "discrete_action": {"action": action, "args": {
                "bbox": mask_bbox(mask), "mask": rle, "point": mask_point(mask)}},
            "high_idx": int(high_idx)}


def high_pddl(program: list[dict]) -> list[dict]:
    out = []
    for k, sg in enumerate(program):
        args = [sg["target"]] + ([sg["receptacle"]] if "receptacle" in sg else [])
        out.append({"discrete_action": {"action": sg["action"],
                                        "args": [a.lower() for a in args]},
                    "high_idx": k, "planner_action": dict(sg)})
    out.append({"discrete_action": {"action": "NoOp", "args": []},
                "high_idx": len(program), "planner_action": {"action": "End", "value": 1}})
    return out


def images(low_actions: list[dict]) -> list[dict]:
    return [{"high_idx": int(a["high_idx"]), "image_name": image_name(i), "low_idx": i}
            for i, a in enumerate(low_actions)]


def thor_rotation(yaw_deg: float) -> float:
    """THOR's y rotation (clockwise from +z) of this suite's yaw (counter-clockwise from +x)."""
    return float((90.0 - float(yaw_deg)) % 360.0)


def scene_block(scene: dict, seed: int, objects: list[dict] | None = None) -> dict:
    """ALFRED's ``scene`` from this suite's ``scene`` keys (``scene_id``, ``room_type``,
    ``layout_seed``, ``placement_seed``, ``agent_start``) and the movable objects'
    start poses ``[{"id", "x", "y", "z", "yaw"}]`` (this suite's axes)."""
    a = scene["agent_start"]
    poses = [{"objectName": o["id"],
              "position": {"x": float(o["x"]), "y": float(o["z"]), "z": float(o["y"])},
              "rotation": {"x": 0.0, "y": thor_rotation(o["yaw"]), "z": 0.0}}
             for o in (objects or [])]
    return {"dirty_and_empty": False, "floor_plan": scene["scene_id"],
            "init_action": {"action": "TeleportFull", "horizon": float(a["horizon"]),
                            "rotateOnTeleport": True, "rotation": thor_rotation(a["yaw"]),
                            "x": float(a["x"]), "y": float(CAMERA_HEIGHT), "z": float(a["y"])},
            "object_poses": poses, "object_toggles": [], "random_seed": int(seed),
            "scene_num": scene_num(scene["room_type"], scene["layout_seed"],
                                   scene["placement_seed"]),
            **scene}


def annotations(task_id: str, task_desc: str, high_descs: list[str]) -> dict:
    return {"anns": [{"assignment_id": f"ecl-sim-{task_id}", "high_descs": list(high_descs),
                      "task_desc": task_desc, "votes": []}]}


def traj_data(*, task_id: str, task: dict, scene: dict, program: list[dict],
              low_actions: list[dict], task_desc: str, high_descs: list[str]) -> dict:
    """The whole ``traj_data.json`` (``scene`` already built by :func:`scene_block`)."""
    return {"images": images(low_actions), "pddl_params": pddl_params(task),
            "plan": {"high_pddl": high_pddl(program), "low_actions": low_actions},
            "scene": scene, "task_id": task_id, "task_type": task["task_type"],
            "turk_annotations": annotations(task_id, task_desc, high_descs)}


# --------------------------------------------------------------------------------------
# Checking
# --------------------------------------------------------------------------------------

def schema_problems(traj: dict, size: tuple[int, int] | None = None) -> list[str]:
    """What in ``traj`` differs from ALFRED's schema (empty when it conforms): the keys
    and types ALFRED's and E.T.'s loaders read, the low / high action conventions and
    the image list. ``size`` (H, W) also bounds the masks' runs."""
    out: list[str] = []
    for k in TOP_KEYS:
        if k not in traj:
            out.append(f"missing key {k!r}")
    if out:
        return out
    p = traj["pddl_params"]
    for k in PDDL_KEYS:
        if k not in p:
            out.append(f"pddl_params: missing {k!r}")
        elif k == "object_sliced":
            if not isinstance(p[k], bool):
                out.append("pddl_params.object_sliced: expected a bool")
        elif not isinstance(p[k], str):
            out.append(f"pddl_params.{k}: expected a string ('' when unused), got {p[k]!r}")
    high = traj["plan"]["high_pddl"]
    lows = traj["plan"]["low_actions"]
    if not high or high[-1].get("planner_action", {}).get("action") != "End" \
            or high[-1]["discrete_action"] != {"action": "NoOp", "args": []}:
        out.append("plan.high_pddl: the last entry must be NoOp / End")
    for k, h in enumerate(high):
        if h.get("high_idx") != k:
            out.append(f"plan.high_pddl[{k}].high_idx: expected {k}")
        args = h.get("discrete_action", {}).get("args")
        if not isinstance(args, list) or any(a != a.lower() for a in args):
            out.append(f"plan.high_pddl[{k}].discrete_action.args: expected lower-case words")
    last_high = len(high) - 1
    for j, a in enumerate(lows):
        out += _low_problems(j, a, last_high, size)
    ims = traj["images"]
    if len(ims) != len(lows):
        out.append(f"images: {len(ims)} entries for {len(lows)} low actions")
    for i, im in enumerate(ims):
        want = {"high_idx": lows[i]["high_idx"] if i < len(lows) else None,
                "image_name": image_name(i), "low_idx": i}
        if im != want:
            out.append(f"images[{i}]: expected {want}, got {im}")
            break
    sc = traj["scene"]
    for k in SCENE_KEYS:
        if k not in sc:
            out.append(f"scene: missing {k!r}")
    if not isinstance(sc.get("scene_num"), int):
        out.append("scene.scene_num: expected an int")
    anns = traj["turk_annotations"].get("anns") or []
    if not anns:
        out.append("turk_annotations.anns: empty")
    for r, ann in enumerate(anns):
        for k in ("assignment_id", "high_descs", "task_desc", "votes"):
            if k not in ann:
                out.append(f"turk_annotations.anns[{r}]: missing {k!r}")
        if len(ann.get("high_descs", [])) != len(high) - 1:
            out.append(f"turk_annotations.anns[{r}].high_descs: {len(ann.get('high_descs', []))}"
                       f" for {len(high) - 1} subgoals")
    return out


def _low_problems(j: int, a: dict, last_high: int, size) -> list[str]:
    where = f"plan.low_actions[{j}]"
    out = []
    api, disc = a.get("api_action", {}), a.get("discrete_action", {})
    name = api.get("action")
    if not isinstance(a.get("high_idx"), int) or not 0 <= a["high_idx"] < last_high:
        out.append(f"{where}.high_idx: expected 0..{last_high - 1} (the NoOp gets only <<stop>>)")
    if name in NAVIGATION:
        if disc != {"action": DISCRETE_NAMES[name], "args": {}}:
            out.append(f"{where}.discrete_action: expected {DISCRETE_NAMES[name]} with args {{}}")
        return out
    if name not in INTERACTION:
        return out + [f"{where}.api_action.action: {name!r} is no ALFRED low action"]
    args = disc.get("args", {})
    if disc.get("action") != name or set(args) != {"bbox", "mask", "point"}:
        out.append(f"{where}.discrete_action: expected {name} with args bbox, mask, point")
        return out
    if "objectId" not in api:
        out.append(f"{where}.api_action: missing objectId")
    rle = args["mask"]
    if not isinstance(rle, list) or any(not isinstance(r, list) or len(r) != 2 for r in rle):
        out.append(f"{where}.discrete_action.args.mask: expected [[start, length], ...]")
    elif size is not None and any(s + n > size[0] * size[1] for s, n in rle):
        out.append(f"{where}.discrete_action.args.mask: a run ends past {size[0]}x{size[1]}")
    if len(args["bbox"]) != 4 or len(args["point"]) != 2:
        out.append(f"{where}.discrete_action.args: bbox [x1, y1, x2, y2], point [x, y]")
    return out
