"""Rerun recordings of episodes: one ``.rrd`` file per episode, watchable in the Rerun viewer.

Example (with an env from ``gym.make("ECLSim/Household-v0")``; not run as a doctest):

.. code-block:: python

    rec = EpisodeRecorder("runs/ep.rrd", "put a clean mug on the counter", 300, 300)
    obs, info = env.reset(options={"scene": "kitchen_0000_p0"})
    rec.log_step(0, obs, info)
    obs, _, _, _, info = env.step({"action": "MoveAhead"})
    rec.log_step(1, obs, info, action="MoveAhead", subgoal="GotoLocation countertop")
    rec.close()

Everything is logged on one sequence timeline, ``step`` (0 = the observation after
``reset``), through a :class:`rerun.RecordingStream` owned by the recorder (never
the global stream), so several recorders can write at once. Entity layout:

* ``/world`` — z-up world frame. ``/world/camera`` holds the camera pose
  (:class:`rerun.Transform3D` from :func:`ecl_sim.camera.camera_to_world`) and the
  pinhole (:func:`ecl_sim.camera.intrinsics`, OpenCV/RDF axes), so the images below
  it back-project into the 3D view: ``rgb`` (JPEG), ``depth`` (ground truth:
  uint16 millimetres, or float32 metres with ``depth_format="f32"``),
  ``depth_est`` / ``depth_sigma`` (an agent's estimate and its uncertainty),
  ``masks/gt`` (ground-truth instances mapped to class ids) and ``masks/concepts``
  (the agent's grounded concept masks).
  ``/world/trajectory`` is the agent's path, ``/world/nav_goal`` its current
  navigation goal, ``/world/navigable`` the free cells of the navigable grid.
* ``/bev/gt`` — a ground-truth bird's-eye map drawn from the navigable grid
  (static) with the past positions as small dots, the agent as an arrow and the
  navigation goal as a large dot (the paper's Fig. 5 style). ``/bev/agent`` —
  the agent's own semantic / obstacle / explored maps when it provides them (logged
  when they change, at most every ``BEV_EVERY`` steps).
* ``/log/{instruction,subgoal,action}`` — :class:`rerun.TextLog` lines.
* ``/metrics/*`` — :class:`rerun.Scalars`: goal conditions met, steps, failed actions.

Segmentation images use class ids, one :class:`rerun.AnnotationContext` for the
whole suite (:data:`CLASS_NAMES`, :func:`class_color`): id 0 is background,
id ``1 + k`` is the k-th class of :data:`ecl_sim.catalog.CATALOG`.

:mod:`ecl_sim.recording_layers` holds the entity paths, the class table, the BEV
pictures and the blueprint (re-exported here); :func:`read_recording`
(:mod:`ecl_sim.recording_reader`, re-exported here) reads a file back with
:class:`rerun.chunk.RrdReader` (no ``datafusion`` needed);
:func:`ecl_sim.recording_bench.bench_recording` measures what logging costs.
"""

from __future__ import annotations

import atexit
import functools
import math
from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ecl_sim.camera import CameraPose, camera_to_world, intrinsics
from ecl_sim.recording_layers import (  # noqa: F401  (the recording's vocabulary, here too)
    APPLICATION_ID, TIMELINE, CLASS_NAMES, CLASS_IDS, CAMERA, RGB, DEPTH, DEPTH_EST,
    DEPTH_SIGMA, MASK_GT, MASK_CONCEPTS, TRAJECTORY, NAV_GOAL, NAVIGABLE, BEV_GT,
    BEV_AGENT, LOG, METRICS, METRIC_GOALS, METRIC_STEPS, DEPTH_FORMATS, AGENT_LAYERS,
    HISTORY_3D, DEPTH_DISPLAY_MAX, _UNCHANGED, BEV_EVERY, BEV_PX_PER_CELL, class_id,
    class_color, CLASS_COLORS, annotation_context, class_lut, instance_classes,
    concept_class_map, as_grid, GridBev, agent_bev_image, _signature, quantize_mm,
    _png, _jpeg, default_blueprint)
from ecl_sim.recording_reader import read_recording  # noqa: F401

# --- the recorder -------------------------------------------------------------------------

@functools.lru_cache(maxsize=4096)
def _camera_to_world(pose: CameraPose) -> np.ndarray:
    """:func:`ecl_sim.camera.camera_to_world`, cached: poses sit on a lattice and recur."""
    T = camera_to_world(pose)
    T.setflags(write=False)
    return T


def _pose_of(agent: dict) -> CameraPose:
    return CameraPose(float(agent["x"]), float(agent["y"]), float(agent["yaw"]),
                      float(agent["horizon"]))


def _action_text(action) -> str | None:
    if action is None:
        return None
    if isinstance(action, dict):
        a = action.get("action")
        name = a if isinstance(a, str) else _index_name(a)
        return name
    return action if isinstance(action, str) else _index_name(action)


def _index_name(a) -> str:
    from ecl_sim.actions import ACTIONS
    try:
        return ACTIONS[int(a)]
    except (TypeError, ValueError, IndexError):
        return str(a)


class EpisodeRecorder:
    """Writes one episode to one ``.rrd`` file.

    Args:
        path: the ``.rrd`` file to write (parent folders are created).
        instruction: the episode's language instruction (logged at step 0).
        width, height: the camera image size (for the pinhole).
        application_id: Rerun application id; recordings of one id share viewer
            blueprints.
        jpeg_quality: RGB JPEG quality.
        depth_format: ``"u16"`` (default) logs depth as uint16 millimetres
            (``meter=1000``): within 0.5 mm of the env's float depth, the precision
            :mod:`ecl_sim.dataset` stores. ``"f32"`` logs the float32 metres exactly
            (``meter=1.0``) but its files are larger: measured at 300x300, 27 vs 33 KB
            a step on a navigation benchmark and 39 vs 61 KB a step on an expert episode
            with agent layers (where f32 breaks the 50 KB a step budget).
        name: recording name shown in the viewer (default: the file stem).
        blueprint: the layout sent with the recording (default :func:`default_blueprint`,
            sent with the first step that has a navigable grid so the 3D eye fits the room).

    Call :meth:`log_step` once per step (step 0 after ``reset``), then :meth:`close`.
    Also a context manager.
    """

    def __init__(self, path, instruction: str = "", width: int = 300, height: int = 300,
                 application_id: str = APPLICATION_ID, *, jpeg_quality: int = 85,
                 depth_format: str = "u16", name: str | None = None,
                 blueprint: rrb.Blueprint | None = None):
        if depth_format not in DEPTH_FORMATS:
            raise ValueError(f"depth_format: expected one of {DEPTH_FORMATS}, got {depth_format!r}")
        self.depth_format = depth_format
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.instruction = instruction
        self.width, self.height = int(width), int(height)
        self.jpeg_quality = jpeg_quality
        self.stream = rr.RecordingStream(application_id, send_properties=True)
        self.stream.set_log_time_enabled(False)  # only the `step` timeline
        # The default layout goes out with the first step that has a navigable grid (its
        # room bounds place the 3D eye), or at close; a given blueprint goes out now.
        self.stream.save(self.path, default_blueprint=blueprint)
        self._blueprint_sent = blueprint is not None
        self.stream.send_recording_name(name or self.path.stem)
        self._closed = False
        self._grid = None
        self._bev: GridBev | None = None
        self._path: list[tuple[float, float]] = []
        self._subgoal = None
        self.frames = 0
        s = self.stream
        s.log("/", annotation_context(), static=True)
        s.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        s.log(CAMERA, rr.Pinhole(image_from_camera=intrinsics(self.width, self.height),
                                 resolution=[self.width, self.height],
                                 camera_xyz=rr.ViewCoordinates.RDF,
                                 image_plane_distance=0.6), static=True)
        self._styled: set[str] = set()
        self._lut_key, self._lut_table = None, None
        self._pose: CameraPose | None = None
        self._goal = None
        self._bev_logged = None
        self._agent_bev_at: tuple | None = None  # (step, signature) of the last agent BEV
        s.log(METRIC_GOALS, rr.SeriesLines(names=["goal conditions met", "goal conditions"],
                                           colors=[(40, 170, 60), (150, 150, 150)]), static=True)
        s.log(METRIC_STEPS, rr.SeriesLines(names=["steps", "failed actions"],
                                           colors=[(40, 110, 240), (230, 30, 30)]), static=True)
        if instruction:
            s.set_time(TIMELINE, sequence=0)
            s.log(f"{LOG}/instruction", rr.TextLog(instruction, level="INFO"))
        atexit.register(self.close)  # a recorder left open still gets a complete file

    # --- per step -------------------------------------------------------------------------
    def log_step(self, step: int, obs: dict, info: dict, action=None, subgoal: str | None = None,
                 agent_layers: dict | None = None) -> None:
        """Log one step: the observation and privileged info after ``action``.

        ``obs`` / ``info`` are what ``env.reset`` / ``env.step`` returned (``info`` may
        lack ``privileged``: then masks, pose and maps are left out). ``agent_layers``
        (all optional): ``depth`` / ``depth_sigma`` [H, W] metres, ``concept_mask``
        (see :func:`concept_class_map`), ``bev_semantic`` (class ids or RGB),
        ``bev_obstacle`` / ``bev_explored`` [h, w], ``nav_goal`` (x, y) world metres
        (kept until changed; ``None`` clears it), ``bev_frame`` (x0, y0, cell metres)
        placing the agent's maps in the world (map[r, c] is at x = x0 + c * cell,
        y = y0 + r * cell).

        Logging is synchronous; Rerun batches, compresses and writes the file on its
        own threads. (A writer thread of ours was tried and was no faster: the GIL
        serialised it with ``env.step``.)
        """
        if self._closed:
            raise RuntimeError("log_step after close()")
        agent_layers = agent_layers or {}
        unknown = set(agent_layers) - set(AGENT_LAYERS)
        if unknown:
            raise ValueError(f"unknown agent layers {sorted(unknown)}; expected {AGENT_LAYERS}")
        priv = info.get("privileged") or {}
        agent = priv.get("agent")
        gc = priv.get("goal_conditions")
        item = {
            "step": int(step),
            "rgb": obs["rgb"],
            "depth": obs["depth"],
            "instance": obs.get("instance"),
            "pose": None if agent is None else _pose_of(agent),
            "instances": priv.get("instances"),
            "grid": priv.get("navigable"),
            "goal_conditions": None if gc is None else (int(gc[0]), int(gc[1])),
            "action": _action_text(action),
            "success": bool(info.get("success", True)),
            "error": info.get("error"),
            "target": priv.get("target"),
            "steps": int(info.get("steps", step)),
            "failures": int(info.get("failures", 0)),
            "subgoal": None if subgoal is None else str(subgoal),
            "layers": agent_layers,
        }
        self._write(item)
        self.frames += 1

    def _write(self, it: dict) -> None:
        s = self.stream
        s.set_time(TIMELINE, sequence=it["step"])
        layers = it["layers"]

        # Camera pose and images.
        pose = it["pose"]
        if pose is not None and pose != self._pose:  # latest-at: log only on change
            T = _camera_to_world(pose)
            s.log(CAMERA, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        s.log(RGB, _jpeg(it["rgb"], self.jpeg_quality))
        self._depth(DEPTH, it["depth"])
        if it["instances"] is not None and it["instance"] is not None:
            lut = self._lut(it["instances"])
            s.log(MASK_GT, rr.SegmentationImage(
                instance_classes(it["instance"], it["instances"], lut), opacity=0.7))
        self._log_agent_images(layers, it["rgb"].shape[:2])

        # Trajectory, BEV maps, navigation goal.
        grid = it["grid"]
        if grid is not None:
            x0, y0, cell, free = as_grid(grid)
            key = (x0, y0, cell, free.shape, free.tobytes())
        if grid is not None and key != self._grid:  # by value: the env may copy it per step
            self._grid, self._bev = key, GridBev(grid)
            s.log(f"{BEV_GT}/map", _png(self._bev.image), static=True)
            cells = self._bev.cells()
            pts = np.column_stack([cells, np.zeros(len(cells))]).astype(np.float32)
            s.log(NAVIGABLE, rr.Points3D(pts, radii=[0.025], colors=[(120, 200, 120)]),
                  static=True)
            if not self._blueprint_sent:
                self._send_blueprint(self._bev.room())
        goal = layers.get("nav_goal", _UNCHANGED)
        if pose is not None:
            self._log_trajectory(pose, goal)
            self._pose = pose
        self._log_agent_bev(layers, it["step"])

        # Text and scalars.
        if it["subgoal"] is not None and it["subgoal"] != self._subgoal:
            s.log(f"{LOG}/subgoal", rr.TextLog(it["subgoal"], level="INFO"))
            self._subgoal = it["subgoal"]
        if it["action"] is not None:
            ok = it["success"]
            text = it["action"] + (f" {it['target']}" if it["target"] else "")
            text += ": ok" if ok else f": failed ({it['error'] or 'unknown'})"
            s.log(f"{LOG}/action", rr.TextLog(text, level="INFO" if ok else "WARN"))
        if it["goal_conditions"] is not None:
            met, total = it["goal_conditions"]
            s.log(METRIC_GOALS, rr.Scalars([float(met), float(total)]))
        s.log(METRIC_STEPS, rr.Scalars([float(it["steps"]), float(it["failures"])]))

    def _send_blueprint(self, room=None) -> None:
        self._blueprint_sent = True
        self.stream.send_blueprint(default_blueprint(room), make_active=True, make_default=True)

    def _lut(self, instances: dict) -> np.ndarray:
        # Instance ids are stable within an episode and only ever appended (slicing),
        # so the table is rebuilt only when its size or last entry changes.
        key = (len(instances), max(instances, default=0),
               instances[max(instances)] if instances else None)
        if key != self._lut_key:
            self._lut_key, self._lut_table = key, class_lut(instances)
        return self._lut_table

    def _depth(self, entity: str, depth, colormap: str = "turbo",
               max_depth: float = DEPTH_DISPLAY_MAX, encoded: bool = False) -> None:
        """Log a depth image; ``encoded``: as a 16-bit millimetre PNG (an agent's
        estimates: a third of the raw size, at the dataset's precision)."""
        encoded = encoded and self.depth_format == "u16"
        kind = rr.EncodedDepthImage if encoded else rr.DepthImage
        if entity not in self._styled:  # colormap and range once, static
            self._styled.add(entity)
            native = 1.0 if self.depth_format == "f32" else 1000.0  # depth_range is in
            self.stream.log(entity, kind.from_fields(               # the image's own units
                colormap=colormap, depth_range=(0.0, max_depth * native)), static=True)
        if encoded:
            ok, png = cv2.imencode(".png", quantize_mm(np.asarray(depth, dtype=np.float32)))
            self.stream.log(entity, rr.EncodedDepthImage(png.tobytes(), media_type="image/png",
                                                         meter=1000.0))
        else:
            self.stream.log(entity, self._depth_image(depth))

    def _depth_image(self, depth) -> rr.DepthImage:
        depth = np.asarray(depth, dtype=np.float32)
        if self.depth_format == "f32":
            return rr.DepthImage(depth, meter=1.0)
        return rr.DepthImage(quantize_mm(depth), meter=1000.0)

    def _log_agent_images(self, layers: dict, shape) -> None:
        s = self.stream
        if layers.get("depth") is not None:
            self._depth(DEPTH_EST, layers["depth"], encoded=True)
        if layers.get("depth_sigma") is not None:
            sigma = np.asarray(layers["depth_sigma"], dtype=np.float32)
            self._depth(DEPTH_SIGMA, sigma, colormap="viridis", encoded=True,
                        max_depth=max(float(np.nanmax(sigma, initial=0.0)), 0.05))
        if layers.get("concept_mask") is not None:
            s.log(MASK_CONCEPTS, rr.SegmentationImage(
                concept_class_map(layers["concept_mask"], shape), opacity=0.7))

    def _log_trajectory(self, pose: CameraPose, goal) -> None:
        s = self.stream
        xy = (pose.x, pose.y)
        moved = not self._path or self._path[-1] != xy
        turned = self._pose is None or self._pose.yaw != pose.yaw
        if moved:
            self._path.append(xy)
            path = np.asarray(self._path, dtype=np.float32)
            pts3 = np.column_stack([path, np.full(len(path), 0.02, np.float32)])
            s.log(f"{TRAJECTORY}/path", rr.LineStrips3D([pts3], colors=[(40, 110, 240)],
                                                        radii=[0.02]))
        yaw = math.radians(pose.yaw)
        fresh_bev = self._bev is not None and self._bev_logged is not self._bev
        if self._bev is not None and (moved or turned or fresh_bev):
            self._bev_logged = self._bev
            if moved or fresh_bev:
                path = np.asarray(self._path, dtype=np.float64)
                px = np.column_stack(self._bev.to_px(path[:, 0], path[:, 1])).astype(np.float32)
                s.log(f"{BEV_GT}/path", rr.Points2D(px, radii=[2.5], colors=[(40, 110, 240)],
                                                    draw_order=20.0))
            u, v = self._bev.to_px(*xy)
            r = 1.2 * self._bev.px
            s.log(f"{BEV_GT}/agent", rr.Arrows2D(origins=[[u, v]],
                                                 vectors=[[r * math.cos(yaw), -r * math.sin(yaw)]],
                                                 colors=[(20, 30, 160)], radii=[3.0],
                                                 draw_order=50.0))
        if goal is _UNCHANGED:
            goal = self._goal
        goal = None if goal is None else (float(goal[0]), float(goal[1]))
        if goal != self._goal or (fresh_bev and goal is not None):
            self._goal = goal
            self._log_goal(goal)

    def _log_goal(self, goal) -> None:
        s = self.stream
        if goal is None:  # no goal (any more): clear the markers
            s.log(NAV_GOAL, rr.Clear(recursive=False))
            if self._bev is not None:
                s.log(f"{BEV_GT}/goal", rr.Clear(recursive=False))
            return
        gx, gy = goal
        s.log(NAV_GOAL, rr.Points3D([[gx, gy, 0.05]], colors=[(230, 30, 30)], radii=[0.12]))
        if self._bev is not None:
            s.log(f"{BEV_GT}/goal", rr.Points2D([self._bev.to_px(gx, gy)], radii=[8.0],
                                                colors=[(230, 30, 30)], draw_order=40.0))

    def _log_agent_bev(self, layers: dict, step: int) -> None:
        """The agent's BEV maps: latest-at, so logged only when they changed, and at most
        every ``BEV_EVERY`` steps (they grow slowly; full maps every step would dominate
        the file)."""
        sem, obst, expl = (layers.get(k) for k in ("bev_semantic", "bev_obstacle", "bev_explored"))
        if sem is None and obst is None and expl is None:
            return
        last = self._agent_bev_at
        if last is not None and step - last[0] < BEV_EVERY:
            return
        sig = _signature(sem, obst, expl)
        if last is not None and sig == last[1]:
            return
        self._agent_bev_at = (step, sig)
        s = self.stream
        img = agent_bev_image(sem, obst, expl)
        s.log(f"{BEV_AGENT}/map", _png(img))
        if sem is not None and np.asarray(sem).ndim == 2:
            s.log(f"{BEV_AGENT}/layers/semantic",
                  rr.SegmentationImage(np.flipud(np.asarray(sem)).astype(np.uint8)))
        for key, arr in (("obstacle", obst), ("explored", expl)):
            if arr is not None:
                s.log(f"{BEV_AGENT}/layers/{key}",
                      _png(np.flipud((np.asarray(arr) > 0).astype(np.uint8) * 255)))
        frame = layers.get("bev_frame")
        if frame is None:
            return
        x0, y0, cell = (float(v) for v in frame)
        h = img.shape[0]

        def to_px(x, y):
            return (x - x0) / cell + 0.5, h - 0.5 - (y - y0) / cell

        if self._path:
            px = np.array([to_px(x, y) for x, y in self._path], dtype=np.float32)
            s.log(f"{BEV_AGENT}/path", rr.Points2D(px, radii=[1.5], colors=[(40, 110, 240)],
                                                   draw_order=20.0))
        goal = self._goal
        if goal is not None:
            s.log(f"{BEV_AGENT}/goal", rr.Points2D([to_px(float(goal[0]), float(goal[1]))],
                                                   radii=[6.0], colors=[(230, 30, 30)],
                                                   draw_order=40.0))

    # --- lifetime -------------------------------------------------------------------------
    def close(self) -> Path:
        """Flush and close the file (with Rerun's footer); returns its path."""
        if not self._closed:
            self._closed = True
            atexit.unregister(self.close)
            if not self._blueprint_sent:
                self._send_blueprint()
            self.stream.flush()
            self.stream.disconnect()
        return self.path

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
