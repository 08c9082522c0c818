"""Watch an episode in the Rerun viewer (:func:`view`, behind ``ecl view``).

The target is one of

* an ``.rrd`` file (any Rerun recording, e.g. one written by
  :class:`ecl_sim.recording.EpisodeRecorder`);
* a demonstration folder written by :mod:`ecl_sim.dataset` (``traj_data.json``,
  ``poses.json``, ``frames/``), or its ``traj_data.json``: the recording is built from
  the files (:func:`record_trajectory`);
* an evaluation-episode JSON (:func:`record_episode`): either it names a recording
  (``"recording": "ep.rrd"``, relative to the JSON), or it holds what is needed to
  replay it in the environment::

      {"scene": "kitchen_0000_p0",            # or {"scene_id": ...}, or a spec .json
       "task": {...} | null, "seed": 0,        # optional
       "instruction": "...",                   # optional
       "image_size": {"height": 300, "width": 300},   # optional
       "actions": ["MoveAhead", {"action": "PickupObject", "object_id": "Apple_1"},
                   {"action": "PutObject", "mask": [start, length, ...]}, ...]}

  (``mask`` is :func:`ecl_sim.dataset.encode_mask`'s run-length encoding).

By default the native viewer is spawned on the recording; ``save`` writes the ``.rrd``
instead (no viewer); ``serve`` hosts the web viewer (``rerun --web-viewer``) and blocks.
The served viewer listens on two ports, the web page's (``web_port``, default 9090) and
the gRPC server's that streams the recording to it (``grpc_port``, default 9876), both
on ``bind`` (default ``127.0.0.1``: this machine only; ``0.0.0.0`` or ``::`` opens
them to every network interface).

Importing this module is cheap: Rerun, OpenCV and the simulator load only when a view
runs.
"""

from __future__ import annotations

import ipaddress
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

TRAJ_JSON = "traj_data.json"
DEFAULT_BIND = "127.0.0.1"
WEB_PORT = 9090
GRPC_PORT = 9876


class ViewError(RuntimeError):
    """A target that cannot be viewed; the message says why (one line)."""


# --- the rerun binary ---------------------------------------------------------------------

def rerun_binary() -> list[str] | None:
    """The ``rerun`` CLI: the binary rerun-sdk bundles (``rerun_cli/rerun``, not its
    Python wrapper, so stopping it stops the viewer), else ``rerun`` next to this
    interpreter or on PATH; None when there is none."""
    try:
        import rerun_cli
        bundled = Path(rerun_cli.__file__).parent / "rerun"
        if bundled.is_file() and os.access(bundled, os.X_OK):
            return [str(bundled)]
    except ImportError:
        pass
    for cand in (Path(sys.executable).parent / "rerun", shutil.which("rerun")):
        if cand and Path(cand).is_file() and os.access(cand, os.X_OK):
            return [str(cand)]
    return None


def _require_binary() -> list[str]:
    cmd = rerun_binary()
    if cmd is None:
        raise ViewError("the `rerun` viewer binary was not found (pip install rerun-sdk==0.41.0)")
    return cmd


# --- demonstrations -------------------------------------------------------------------------

def _instance_table(scene_id: str | None, root=None) -> tuple[list, object, object]:
    """(instance idx -> (scene id, cls) list, navigable grid, spec) from the scene file."""
    if not scene_id:
        return [], None, None
    try:
        from ecl_sim.navgrid import navgrid_of
        from ecl_sim.splits import SCENES_DIR, load_scene
        spec = load_scene(scene_id, Path(root) if root else SCENES_DIR)
    except (OSError, ValueError, KeyError):  # no (readable) scene file: no classes
        return [], None, None
    table = [None] + [(t.id, t.cls) for t in spec.things()]
    return table, navgrid_of(spec), spec


def _slices_of(spec, target: str, first: int) -> list:
    """The (scene id, cls) entries slicing ``target`` appends (ecl_sim.sim's rule)."""
    from ecl_sim import meshes
    t = spec.get(target)
    return [(f"{p['cls']}_{first + k}", p["cls"]) for k, p in
            enumerate(meshes.slice_layout(t.cls, t.size))]


def record_trajectory(traj_dir, out, *, verify: bool = False, jpeg_quality: int = 85,
                      scenes_root=None) -> Path:
    """Build a recording of a demonstration folder written by :mod:`ecl_sim.dataset`.

    Frame ``i`` (the observation after ``i`` actions) becomes step ``i``. Instance ids
    are mapped to classes with the trajectory's ``instance_table`` when it has one, else
    with the scene's spec (spec order, then the slices each successful ``SliceObject``
    made); the ground-truth BEV is drawn from the spec's navigable grid. The spec comes
    from ``scenes_root`` (default ``scenes/``) and is not used when its sha256 differs
    from the trajectory's ``scene.spec_sha256``; without table or spec, masks show
    background only.
    Each interaction's mask (``discrete_action.args.mask``) is shown as the concept
    mask of the frame it was chosen on.
    """
    from ecl_sim import dataset as ds
    from ecl_sim.recording import EpisodeRecorder
    traj_dir = Path(traj_dir)
    if traj_dir.name == TRAJ_JSON:
        traj_dir = traj_dir.parent
    try:
        data = ds.load_trajectory(traj_dir, verify=verify)
    except ds.DatasetError as e:
        raise ViewError(str(e)) from None
    size = data["image_size"]
    h, w = int(size["height"]), int(size["width"])
    anns = data["turk_annotations"]["anns"]
    instruction = anns[0]["task_desc"] if anns else ""
    steps = _DemoSteps(data, scenes_root, anns[0].get("high_descs", []) if anns else [])
    rgb_format = data.get("rgb_format", "png")
    with EpisodeRecorder(out, instruction, w, h, jpeg_quality=jpeg_quality,
                         depth_format="u16",  # the files hold millimetres: lossless
                         name=data.get("task_id")) as rec:
        for i in range(int(data["frames"])):
            frame = ds.load_frame(traj_dir, i, rgb_format)
            info, action, subgoal = steps.info(i)
            rec.log_step(i, frame, info, action=action, subgoal=subgoal,
                         agent_layers=steps.layers(i, (h, w)))
    return Path(out)


def _instances_of(data: dict, scenes_root) -> tuple[list, object, object, bool]:
    """``(instance table, navigable grid, spec, slices from the spec)`` of a demonstration:
    the stored table when it has one (exact, slices too), else the scene's spec order
    (then slices are appended as they are made); a spec whose sha256 differs from the
    recorded one is not used."""
    scene_id = data["scene"].get("scene_id") if isinstance(data["scene"], dict) else data["scene"]
    table, grid, spec = _instance_table(scene_id, scenes_root)
    sha = data["scene"].get("spec_sha256") if isinstance(data["scene"], dict) else None
    if spec is not None and sha:
        from ecl_sim.dataset import sha256_bytes
        if sha256_bytes(spec.to_json().encode()) != sha:  # scenes/ changed since: unusable
            table, grid, spec = [], None, None
    stored = data.get("instance_table")  # written by ecl_sim.generate: exact, slices too
    if not stored:
        return table, grid, spec, spec is not None
    table = [None] * (max(int(k) for k in stored) + 1)
    for k, v in stored.items():
        table[int(k)] = tuple(v)
    return table, grid, spec, False


class _DemoSteps:
    """A demonstration's steps as the recorder takes them: the privileged info, action
    and subgoal of each frame, and the interaction mask chosen on it."""

    def __init__(self, data: dict, scenes_root, high_descs: list):
        self.data, self.high_descs = data, high_descs
        self.high_pddl = data["plan"].get("high_pddl", [])
        self.lows = data["plan"]["low_actions"]
        self.poses = data["poses"]
        self.table, self.grid, self.spec, self.spec_slices = _instances_of(data, scenes_root)
        self.n_slices = 0
        self.failures = 0

    def info(self, i: int) -> tuple[dict, str | None, str | None]:
        data, lows, poses = self.data, self.lows, self.poses
        x, y, yaw, hor = (float(v) for v in poses["pose"][i])
        info = {"steps": i, "failures": self.failures,
                "privileged": {"agent": {"x": x, "y": y, "yaw": yaw, "horizon": hor}}}
        goal = data.get("goal_conditions")
        if goal and i == int(data["frames"]) - 1:  # only the final count is stored
            info["privileged"]["goal_conditions"] = list(goal)
        action = subgoal = None
        if i > 0:
            action = self._acted(i - 1, info)
        if lows:  # the subgoal of the action just taken (of the first one at step 0)
            hi = int(lows[max(i - 1, 0)]["high_idx"])
            subgoal = _subgoal_text(hi, self.high_pddl, self.high_descs)
        info["privileged"]["instances"] = ({k: v for k, v in enumerate(self.table) if v}
                                           if self.table else {})
        if self.grid is not None:
            info["privileged"]["navigable"] = self.grid
        return info, action, subgoal

    def _acted(self, t: int, info: dict) -> str:
        """Low action ``t``'s outcome into ``info``; a slice extends the table."""
        low = self.lows[t]
        action = low["api_action"]["action"]
        ok = bool(self.poses.get("success", [True] * len(self.lows))[t])
        self.failures += 0 if ok else 1
        info["failures"] = self.failures
        info["success"] = ok
        info["error"] = (self.poses.get("error") or [None] * len(self.lows))[t]
        target = acted_on(low["api_action"])
        info["privileged"]["target"] = target
        if ok and action == "SliceObject" and self.spec_slices and target:
            pieces = _slices_of(self.spec, target, self.n_slices)
            self.table.extend(pieces)
            self.n_slices += len(pieces)
        return action

    def layers(self, i: int, shape) -> dict:
        """The interaction mask the next action used, on frame ``i``."""
        from ecl_sim import dataset as ds
        if i >= len(self.lows):
            return {}
        low = self.lows[i]
        rle = (low.get("discrete_action", {}).get("args") or {}).get("mask")
        cls = {sid: c for sid, c in filter(None, self.table)}.get(acted_on(low["api_action"]))
        if not (rle and cls):
            return {}
        return {"concept_mask": {cls: ds.decode_mask(rle, shape)}}


def acted_on(api_action: dict) -> str | None:
    """The instance an ALFRED ``api_action`` acted on: a ``PutObject``'s receptacle
    (``receptacleObjectId``), else ``objectId``; None for navigation (``""`` or absent)."""
    return api_action.get("receptacleObjectId") or api_action.get("objectId") or None


def _subgoal_text(hi: int, high_pddl: list, high_descs: list) -> str:
    parts = []
    if hi < len(high_pddl):
        da = high_pddl[hi].get("discrete_action", {})
        parts.append(" ".join([str(da.get("action", ""))] + [str(a) for a in da.get("args", [])]))
    if hi < len(high_descs):
        parts.append(f"— {high_descs[hi]}")
    return f"[{hi}] " + " ".join(p for p in parts if p)


# --- evaluation episodes --------------------------------------------------------------------

def record_episode(episode: dict | str | Path, out, *, base: Path | None = None) -> Path:
    """Replay an evaluation-episode record in the environment and record it.

    ``episode`` is the dict (or a path to its JSON); see the module docstring.
    """
    if not isinstance(episode, dict):
        path = Path(episode)
        base = path.parent
        episode = json.loads(path.read_text())
    if episode.get("recording"):
        src = Path(episode["recording"])
        src = src if src.is_absolute() else (base or Path.cwd()) / src
        if not src.exists():
            raise ViewError(f"{src}: the episode's recording does not exist")
        if Path(out).resolve() != src.resolve():
            shutil.copyfile(src, out)
        return Path(out)
    if "actions" not in episode or "scene" not in episode:
        raise ViewError("episode JSON: expected a 'recording' or 'scene' + 'actions' keys, got "
                        f"{sorted(episode)}")
    import gymnasium as gym

    import ecl_sim  # noqa: F401  (registers the env)
    from ecl_sim.dataset import decode_mask
    from ecl_sim.recording import EpisodeRecorder

    scene = episode["scene"]
    scene_id = scene.get("scene_id") if isinstance(scene, dict) else scene
    options: dict = {"scene": scene_id}
    if str(scene_id).endswith(".json"):  # a scene spec file, relative to the episode JSON
        from ecl_sim.spec import SceneSpec
        spec_path = Path(scene_id)
        spec_path = spec_path if spec_path.is_absolute() else (base or Path.cwd()) / spec_path
        options = {"spec": SceneSpec.load(spec_path)}
        scene_id = options["spec"].scene_id
    size = episode.get("image_size") or {}
    h, w = int(size.get("height", 300)), int(size.get("width", 300))
    env = gym.make("ECLSim/Household-v0", width=w, height=h).unwrapped
    try:
        options["task"] = episode.get("task")  # null or absent: replayed without a task
        obs, info = env.reset(seed=episode.get("seed"), options=options)
        instruction = episode.get("instruction") or _task_text(episode.get("task"))
        with EpisodeRecorder(out, instruction, w, h, name=episode.get("name") or scene_id) as rec:
            rec.log_step(0, obs, info)
            for k, a in enumerate(episode["actions"], start=1):
                act = dict(a) if isinstance(a, dict) else {"action": a}
                if isinstance(act.get("mask"), list):
                    act["mask"] = decode_mask(act["mask"], (h, w))
                obs, _, term, trunc, info = env.step(act)
                rec.log_step(k, obs, info, action=act, subgoal=act.get("subgoal"))
                if term or trunc:
                    break
    finally:
        env.close()
    return Path(out)


def _task_text(task) -> str:
    if not task:
        return ""
    return ", ".join(f"{k}={v}" for k, v in sorted(task.items()) if v not in (None, False))


# --- the command ----------------------------------------------------------------------------

def target_kind(target) -> str:
    """``"rrd"``, ``"trajectory"`` or ``"episode"``; raises :class:`ViewError`."""
    path = Path(target)
    if not path.exists():
        raise ViewError(f"{path}: no such file or folder")
    if path.is_dir():
        if (path / TRAJ_JSON).exists():
            return "trajectory"
        raise ViewError(f"{path}: a folder without {TRAJ_JSON} (not a demonstration)")
    if path.suffix == ".rrd":
        return "rrd"
    if path.name == TRAJ_JSON:
        return "trajectory"
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ViewError(f"{path}: not valid JSON ({e})") from None
        if isinstance(data, dict) and "plan" in data and "images" in data:
            return "trajectory"
        return "episode"
    raise ViewError(f"{path}: expected an .rrd file, a trajectory folder or an episode .json")


def build_recording(target, out) -> Path:
    """Write the recording of ``target`` to ``out`` (copy an ``.rrd``)."""
    kind = target_kind(target)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if kind == "rrd":
        if out.resolve() != Path(target).resolve():
            shutil.copyfile(target, out)
        return out
    if kind == "trajectory":
        return record_trajectory(target, out)
    return record_episode(target, out)


def view(target, save=None, serve: bool = False, *, web_port: int = WEB_PORT,
         grpc_port: int = GRPC_PORT, bind: str = DEFAULT_BIND, block: bool = True):
    """Open ``target`` in Rerun (see the module docstring).

    * ``save``: write the recording there and return its path (no viewer unless
      ``serve``).
    * ``serve``: host the web viewer on ``http://<bind>:web_port`` and its gRPC server
      on ``grpc_port``, both bound to ``bind`` (blocks until interrupted when ``block``;
      else returns the :class:`subprocess.Popen`).
    * neither: spawn the native viewer (detached) and return the recording's path.

    Raises :class:`ViewError` for a bad target, ``bind`` address or port.
    """
    if serve:
        bind = check_bind(bind)
        check_port("web_port", web_port)
        check_port("grpc_port", grpc_port)
    kind = target_kind(target)
    if kind == "rrd" and save is None:
        path = Path(target)
    else:
        path = Path(save) if save else Path(tempfile.mkdtemp(prefix="ecl-view-")) / "episode.rrd"
        build_recording(target, path)
    if save and not serve:
        return path
    cmd = _require_binary()
    if serve:
        args = cmd + ["--web-viewer", "--bind", bind, "--web-viewer-port", str(web_port),
                      "--port", str(grpc_port), str(path)]
        host = _host(bind)
        if ipaddress.ip_address(bind).is_unspecified:
            print(f"warning: --bind {bind} serves the recording to every network interface",
                  file=sys.stderr)
        print(f"serving {path}: open http://{host}:{web_port}/?url=rerun%2Bhttp%3A%2F%2F"
              f"{host}%3A{grpc_port}%2Fproxy (Ctrl-C to stop)", file=sys.stderr)
        proc = subprocess.Popen(args, start_new_session=True)  # own group: stopped as one
        if not block:
            return proc
        _wait(proc)
        return path
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) \
            and sys.platform.startswith("linux"):
        raise ViewError("no display for the native viewer: use --serve (web viewer) or "
                        f"--save OUT.rrd (recording at {path})")
    subprocess.Popen(cmd + [str(path)], start_new_session=True, stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return path


def _wait(proc: subprocess.Popen) -> None:
    """Wait for the server; Ctrl-C or SIGTERM stops it too."""
    import signal
    import threading
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        proc.wait()
    except KeyboardInterrupt:
        pass
    finally:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def check_bind(bind) -> str:
    """``bind`` as a normalised IP address string; raises :class:`ViewError` naming it."""
    try:
        return str(ipaddress.ip_address(str(bind).strip("[]")))
    except ValueError:
        raise ViewError(f"--bind: expected an IP address such as 127.0.0.1, ::1 or 0.0.0.0, "
                        f"got {bind!r}") from None


def check_port(name: str, port) -> int:
    """A TCP port 1..65535; raises :class:`ViewError` naming ``name``."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ViewError(f"{name}: expected a TCP port 1..65535, got {port!r}")
    return port


def _host(bind: str) -> str:
    """The address a browser on this machine uses to reach a server bound to ``bind``."""
    if ipaddress.ip_address(bind).is_unspecified:
        return "localhost"
    return f"[{bind}]" if ":" in bind else bind
