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

:func:`read_recording` reads a file back with :class:`rerun.chunk.RrdReader`
(no ``datafusion`` needed); :func:`bench_recording` measures what logging costs.
"""

from __future__ import annotations

import atexit
import colorsys
import functools
import hashlib
import math
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ecl_sim.camera import FAR, CameraPose, camera_to_world, intrinsics
from ecl_sim.catalog import CATALOG
from ecl_sim.navgrid import GRID

APPLICATION_ID = "ecl_sim"
TIMELINE = "step"

CLASS_NAMES: tuple[str, ...] = ("background",) + tuple(CATALOG)
CLASS_IDS: dict[str, int] = {name: i for i, name in enumerate(CLASS_NAMES)}

# Entity paths.
CAMERA = "world/camera"
RGB = f"{CAMERA}/rgb"
DEPTH = f"{CAMERA}/depth"
DEPTH_EST = f"{CAMERA}/depth_est"
DEPTH_SIGMA = f"{CAMERA}/depth_sigma"
MASK_GT = f"{CAMERA}/masks/gt"
MASK_CONCEPTS = f"{CAMERA}/masks/concepts"
TRAJECTORY = "world/trajectory"
NAV_GOAL = "world/nav_goal"
NAVIGABLE = "world/navigable"
BEV_GT = "bev/gt"
BEV_AGENT = "bev/agent"
LOG = "log"
METRICS = "metrics"
METRIC_GOALS = f"{METRICS}/goal_conditions"  # [met, total]
METRIC_STEPS = f"{METRICS}/steps"  # [steps, failed actions]

DEPTH_FORMATS = ("u16", "f32")
AGENT_LAYERS = ("depth", "depth_sigma", "concept_mask", "bev_semantic", "bev_obstacle",
                "bev_explored", "nav_goal", "bev_frame")
HISTORY_3D = 12  # steps of back-projected depth the 3D view keeps on screen
DEPTH_DISPLAY_MAX = FAR / 2  # metres at the top of the depth colormap (rooms are < 6 m)
_UNCHANGED = object()  # an agent layer left out of a step
BEV_EVERY = 5  # steps: the agent's BEV maps are logged at most this often
BEV_PX_PER_CELL = 12  # ground-truth BEV: pixels per 0.25 m navigable-grid cell


# --- classes and colours ------------------------------------------------------------------

def class_id(name: str) -> int:
    """Class id of a catalog class name (0 for anything unknown: background)."""
    return CLASS_IDS.get(name, 0)


def class_color(cid: int) -> tuple[int, int, int]:
    """Deterministic, well-spread RGB colour of a class id (golden-ratio hues)."""
    if cid == 0:
        return (0, 0, 0)
    hue = (cid * 0.618033988749895) % 1.0
    sat = 0.55 + 0.35 * ((cid // 3) % 2)
    val = 0.95 - 0.25 * ((cid // 2) % 2)
    r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
    return (int(round(r * 255)), int(round(g * 255)), int(round(b * 255)))


CLASS_COLORS = np.array([class_color(i) for i in range(len(CLASS_NAMES))], dtype=np.uint8)


def annotation_context() -> rr.AnnotationContext:
    """The suite's one class table: id, name and colour (background transparent)."""
    infos = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0, 0))]
    infos += [rr.AnnotationInfo(id=i, label=n, color=class_color(i))
              for i, n in enumerate(CLASS_NAMES) if i]
    return rr.AnnotationContext(infos)


def class_lut(instances: dict) -> np.ndarray:
    """instance idx -> class id lookup table from ``info["privileged"]["instances"]``
    ({instance idx: (scene id, cls)}); the last entry (background) catches unknown ids."""
    lut = np.zeros(max(instances, default=0) + 2, dtype=np.uint8)
    for idx, (_, cls) in instances.items():
        lut[int(idx)] = class_id(cls)
    return lut


def instance_classes(instance: np.ndarray, instances: dict, lut: np.ndarray | None = None
                     ) -> np.ndarray:
    """Map an instance-id image to class ids with the privileged ``instances`` table.

    Ids missing from the table (the room shell, 0) map to background.
    """
    lut = class_lut(instances) if lut is None else lut
    # mode="clip": ids past the table get its last entry, negative ids its first (both 0)
    return np.take(lut, np.asarray(instance), mode="clip")


def concept_class_map(concepts, shape) -> np.ndarray:
    """An agent's concept masks as one class-id image.

    Accepts an integer [H, W] class-id image, or {class name: [H, W] bool mask}
    (later masks paint over earlier ones), or a list of (name, mask) pairs.
    """
    if isinstance(concepts, np.ndarray):
        if concepts.dtype == bool:
            raise ValueError("concept_mask: a bool array has no class; pass {class name: mask} "
                             "or an integer class-id image")
        return concepts.astype(np.uint8, copy=False)
    items = concepts.items() if isinstance(concepts, dict) else concepts
    out = np.zeros(shape, dtype=np.uint8)
    for name, mask in items:
        out[np.asarray(mask, dtype=bool)] = class_id(name)
    return out


# --- bird's-eye maps ----------------------------------------------------------------------

def as_grid(navigable) -> tuple[float, float, float, np.ndarray]:
    """``(x0, y0, cell, free[nx, ny])`` of ``info["privileged"]["navigable"]``: a
    :class:`ecl_sim.navgrid.NavGrid` or a mapping with ``x0``, ``y0``, ``free`` and
    optionally ``step`` (the cell size, default 0.25 m)."""
    if isinstance(navigable, dict):
        return (float(navigable["x0"]), float(navigable["y0"]),
                float(navigable.get("step", GRID)), np.asarray(navigable["free"], dtype=bool))
    return float(navigable.x0), float(navigable.y0), GRID, np.asarray(navigable.free, dtype=bool)


class GridBev:
    """The ground-truth BEV image of a navigable grid, displayed with +y up.

    Lattice point (i, j) is the centre of a ``px`` x ``px`` square: column ``i``,
    row ``ny - 1 - j``. Free cells are light, blocked cells dark.
    """

    def __init__(self, navigable, px: int = BEV_PX_PER_CELL):
        self.x0, self.y0, self.cell, free = as_grid(navigable)
        self.px = px
        self.shape = free.shape
        nx, ny = free.shape
        free = np.flipud(free.T)  # [ny, nx], row 0 = max y
        cells = np.where(free[..., None], np.uint8(242), np.uint8(96)).repeat(3, axis=2)
        img = cells.repeat(px, axis=0).repeat(px, axis=1)
        img[::px, :] = (img[::px, :] * 0.93).astype(np.uint8)  # faint cell borders
        img[:, ::px] = (img[:, ::px] * 0.93).astype(np.uint8)
        self.image = np.ascontiguousarray(img)
        self._free = as_grid(navigable)[3]

    def to_px(self, x, y):
        """World (x, y) metres -> BEV pixel (u, v); works on arrays too."""
        ny = self.shape[1]
        u = ((x - self.x0) / self.cell + 0.5) * self.px
        v = (ny - 0.5 - (y - self.y0) / self.cell) * self.px
        return u, v

    def room(self) -> tuple[float, float, float, float]:
        nx, ny = self.shape
        return (self.x0, self.y0, self.x0 + (nx - 1) * self.cell, self.y0 + (ny - 1) * self.cell)

    def cells(self) -> np.ndarray:
        """World (x, y) of the free lattice points, [n, 2]."""
        i, j = np.nonzero(self._free)
        return np.column_stack([self.x0 + i * self.cell, self.y0 + j * self.cell])


def agent_bev_image(semantic=None, obstacle=None, explored=None) -> np.ndarray:
    """Compose an agent's map layers into one RGB picture (Fig. 5 style), +y up.

    Layers are [h, w] arrays indexed ``[y, x]`` (row 0 = smallest y): white is
    unknown, light grey explored, dark grey obstacle, colours are classes.
    ``semantic`` may also be an [h, w, 3] uint8 picture, used as the base.
    """
    layers = [a for a in (semantic, obstacle, explored) if a is not None]
    shape = np.asarray(layers[0]).shape[:2]
    if semantic is not None and np.asarray(semantic).ndim == 3:
        img = np.array(semantic, dtype=np.uint8)
    else:
        img = np.full((*shape, 3), 255, np.uint8)
        if explored is not None:
            img[np.asarray(explored) > 0] = (225, 225, 225)
        if obstacle is not None:
            img[np.asarray(obstacle) > 0] = (120, 120, 120)
        if semantic is not None:
            sem = np.asarray(semantic).astype(np.intp)
            hit = sem > 0
            img[hit] = CLASS_COLORS[np.clip(sem[hit], 0, len(CLASS_COLORS) - 1)]
    return np.ascontiguousarray(np.flipud(img))


def _signature(*arrays) -> str:
    h = hashlib.blake2b(digest_size=12)
    for a in arrays:
        if a is not None:
            a = np.ascontiguousarray(a)
            h.update(str(a.shape).encode())
            h.update(a.tobytes())
    return h.hexdigest()


def quantize_mm(depth: np.ndarray) -> np.ndarray:
    """Metres -> uint16 millimetres, rounded and saturated in one float32 pass.

    Within 0.5 mm (+ float32 rounding) of the input, and lossless for depth that is
    already whole millimetres (what :mod:`ecl_sim.dataset` stores). It may differ from
    :func:`ecl_sim.dataset.quantize_depth` (float64) by 1 mm on exact half-millimetre
    ties. NaN and infinities become 0, as there.
    """
    d = np.ascontiguousarray(depth, dtype=np.float32)
    out = cv2.multiply(d, 1000.0, dtype=cv2.CV_16U)  # saturate_cast: round, clamp
    if not np.isfinite(d).all():  # NaN / inf are rare (never in the env)
        out[~np.isfinite(d)] = 0
    return out


def _png(img: np.ndarray) -> rr.EncodedImage:
    if img.ndim == 3:
        img = img[:, :, ::-1]  # OpenCV writes BGR
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return rr.EncodedImage(contents=buf.tobytes(), media_type="image/png")


def _jpeg(rgb: np.ndarray, quality: int) -> rr.EncodedImage:
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg")


# --- the blueprint ------------------------------------------------------------------------

def default_blueprint(room: tuple[float, float, float, float] | None = None) -> rrb.Blueprint:
    """RGB | depth | masks | BEV map on top; the 3D view, text logs and metrics below.

    ``room`` (x0, y0, x1, y1) metres places the 3D view's eye above and behind the room.
    """
    cam = f"/{CAMERA}"
    top = rrb.Horizontal(
        rrb.Spatial2DView(name="RGB", origin=cam, contents=f"/{RGB}"),
        rrb.Tabs(
            rrb.Spatial2DView(name="Depth (ground truth)", origin=cam, contents=f"/{DEPTH}"),
            rrb.Spatial2DView(name="Depth (estimated)", origin=cam, contents=f"/{DEPTH_EST}"),
            rrb.Spatial2DView(name="Depth sigma", origin=cam, contents=f"/{DEPTH_SIGMA}"),
        ),
        rrb.Tabs(
            rrb.Spatial2DView(name="Masks (ground truth)", origin=cam,
                              contents=[f"/{RGB}", f"/{MASK_GT}"]),
            rrb.Spatial2DView(name="Concept masks", origin=cam,
                              contents=[f"/{RGB}", f"/{MASK_CONCEPTS}"]),
        ),
        rrb.Tabs(
            rrb.Spatial2DView(name="BEV (ground truth)", origin=f"/{BEV_GT}"),
            rrb.Spatial2DView(name="BEV (agent)", origin=f"/{BEV_AGENT}",
                              contents=["+ $origin/**", f"- /{BEV_AGENT}/layers/**"]),
        ),
    )
    eye = None
    if room is not None:
        x0, y0, x1, y1 = room
        cx, cy, span = (x0 + x1) / 2, (y0 + y1) / 2, max(x1 - x0, y1 - y0, 2.0)
        eye = rrb.EyeControls3D(position=[cx, y0 - 0.45 * span, 0.75 * span + 1.0],
                                look_target=[cx, cy, 0.3], eye_up=[0.0, 0.0, 1.0])
    bottom = rrb.Horizontal(
        rrb.Spatial3DView(name="3D", origin="/world", eye_controls=eye,
                          contents=["+ $origin/**", f"- /{DEPTH_EST}", f"- /{DEPTH_SIGMA}",
                                    f"- /{CAMERA}/masks/**", f"- /{RGB}"],
                          # the depth of the last steps, each where the camera then was
                          time_ranges=rrb.VisibleTimeRange(
                              TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(
                                  seq=-HISTORY_3D), end=rrb.TimeRangeBoundary.cursor_relative())),
        rrb.Vertical(
            rrb.TextLogView(name="Log", origin=f"/{LOG}"),
            rrb.TimeSeriesView(name="Metrics", origin=f"/{METRICS}"),
            row_shares=[2, 1],
        ),
        column_shares=[3, 2],
    )
    return rrb.Blueprint(rrb.Vertical(top, bottom, row_shares=[2, 3]),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE, fps=4.0))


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


# --- reading back -------------------------------------------------------------------------

_IMAGE_ARCHETYPES = {  # archetype -> (buffer component, format component)
    "DepthImage": ("DepthImage:buffer", "DepthImage:format"),
    "SegmentationImage": ("SegmentationImage:buffer", "SegmentationImage:format"),
    "EncodedImage": ("EncodedImage:blob", None),
    "EncodedDepthImage": ("EncodedDepthImage:blob", None),
}


def _first(col, i):
    """The first component instance of row ``i`` of a component column (a list column)."""
    cell = col[i]
    if not cell.is_valid or len(cell.values) == 0:
        return None
    return cell.values[0]


def _decode_image(kind: str, cells: dict, static: dict) -> np.ndarray:
    from rerun.encodings import ChannelDatatype

    def get(name):
        v = cells.get(name)
        return v if v is not None else static.get(name)

    if kind in ("EncodedImage", "EncodedDepthImage"):
        blob = np.asarray(get(f"{kind}:blob").values.to_numpy(zero_copy_only=False),
                          dtype=np.uint8)
        img = cv2.imdecode(blob, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"undecodable {kind} blob")
        if kind == "EncodedImage":
            return img[:, :, ::-1].copy() if img.ndim == 3 else img
        meter = get("EncodedDepthImage:meter")
        meter = 1000.0 if meter is None else float(meter.as_py())
        return img.astype(np.float32) / np.float32(meter)
    buf_name, fmt_name = _IMAGE_ARCHETYPES[kind]
    fmt = get(fmt_name).as_py()
    w, h = int(fmt["width"]), int(fmt["height"])
    dtype = ChannelDatatype.auto(int(fmt["channel_datatype"])).to_np_dtype()
    raw = get(buf_name).values.to_numpy(zero_copy_only=False)
    img = np.frombuffer(np.asarray(raw, dtype=np.uint8).tobytes(), dtype=dtype).reshape(h, w)
    if kind == "SegmentationImage":
        return img.copy()
    meter = get("DepthImage:meter")
    meter = None if meter is None else meter.as_py()
    if meter is None:  # Rerun's default: 1 for float depth, 1000 (mm) for integers
        meter = 1.0 if np.issubdtype(dtype, np.floating) else 1000.0
    if img.dtype == np.float32 and meter == 1.0:
        return img.copy()
    # float32 arithmetic, as ecl_sim.dataset.load_frame decodes its millimetre PNGs
    return img.astype(np.float32) / np.float32(meter)


def read_recording(path) -> dict:
    """Read an ``.rrd`` back (with :class:`rerun.chunk.RrdReader`; no ``datafusion``).

    Returns a dict: ``application_id``, ``recording_id``, ``has_blueprint``,
    ``entity_paths`` (sorted), ``components`` {entity: sorted component names, e.g.
    ``"DepthImage:buffer"``}, ``archetypes`` {entity: sorted archetype names},
    ``steps`` (sorted distinct ``step`` values), ``frames`` (their count),
    ``rows`` {entity: rows on the ``step`` timeline}, ``text`` [(step, entity, text)],
    ``depth(step, entity="/world/camera/depth") -> [H, W] float32`` metres, and
    ``image(step, entity) -> array`` decoding any depth, segmentation or encoded
    (JPEG/PNG, returned RGB) image logged at that step (or logged static), and
    ``latest(entity, component, step=None)`` giving any other component's latest-at
    value (e.g. ``latest("/world/camera", "Transform3D:translation", 3)``).
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    recs = reader.recordings()
    if not recs:
        raise ValueError(f"{path}: no recording in file")
    components: dict[str, set] = defaultdict(set)
    archetypes: dict[str, set] = defaultdict(set)
    rows: dict[str, int] = defaultdict(int)
    steps: set[int] = set()
    images: dict[tuple[str, int], tuple[str, dict]] = {}
    static: dict[str, dict] = defaultdict(dict)
    text: list[tuple[int, str, str]] = []
    values: dict[tuple[str, str], list] = defaultdict(list)
    for chunk in reader.stream(store=recs[0]):
        ent = chunk.entity_path
        batch = chunk.to_record_batch()
        names = batch.schema.names
        for field in batch.schema:
            md = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
            if md.get("rerun:kind") == "data":
                components[ent].add(md.get("rerun:component", field.name))
                if md.get("rerun:archetype"):
                    archetypes[ent].add(md["rerun:archetype"].rsplit(".", 1)[-1])
        image_cols = [n for n in names if n.split(":")[0] in _IMAGE_ARCHETYPES]
        data_cols = [f.name for f in batch.schema if f.name not in image_cols
                     and (f.metadata or {}).get(b"rerun:kind") == b"data"]
        t_col = batch.column(TIMELINE).to_pylist() if TIMELINE in names else [None] * batch.num_rows
        for n in data_cols:
            for t, v in zip(t_col, batch.column(n).to_pylist()):
                if v is not None:
                    values[(ent, n)].append((t, v))
        if TIMELINE not in names:
            if chunk.is_static:
                for n in image_cols:
                    for i in range(batch.num_rows):
                        v = _first(batch.column(n), i)
                        if v is not None:
                            static[ent][n] = v
                for kind, (buf_name, _) in _IMAGE_ARCHETYPES.items():
                    if buf_name in static[ent]:
                        images[(ent, None)] = (kind, {})
            continue
        step_col = batch.column(TIMELINE).to_pylist()
        rows[ent] += len(step_col)
        steps.update(step_col)
        for kind, (buf_name, _) in _IMAGE_ARCHETYPES.items():
            if buf_name not in names:
                continue
            cols = {n: batch.column(n) for n in image_cols if n.startswith(kind + ":")}
            for i, t in enumerate(step_col):
                if _first(cols[buf_name], i) is not None:
                    images[(ent, t)] = (kind, {n: _first(c, i) for n, c in cols.items()})
        if "TextLog:text" in names:
            for t, txt in zip(step_col, batch.column("TextLog:text").to_pylist()):
                if txt:
                    text.append((t, ent, txt[0]))

    def image(step: int | None, entity: str) -> np.ndarray:
        entity = entity if entity.startswith("/") else f"/{entity}"
        if (entity, step) not in images:
            if (entity, None) in images:  # a static image (e.g. the ground-truth BEV map)
                step = None
            else:
                raise KeyError(f"no image at {entity} for step {step}")
        kind, cells = images[(entity, step)]
        return _decode_image(kind, cells, static[entity])

    def depth(step: int, entity: str = f"/{DEPTH}") -> np.ndarray:
        return image(step, entity)

    def latest(entity: str, component: str, step: int | None = None):
        """Latest-at value (a list of instances) of a non-image component: the value
        logged at the greatest step <= ``step``, else the static one, else None."""
        entity = entity if entity.startswith("/") else f"/{entity}"
        rows = values.get((entity, component), [])
        timed = [(t, v) for t, v in rows if t is not None and (step is None or t <= step)]
        if timed:
            return max(timed, key=lambda tv: tv[0])[1]
        static_rows = [v for t, v in rows if t is None]
        return static_rows[-1] if static_rows else None

    return {
        "application_id": recs[0].application_id,
        "recording_id": recs[0].recording_id,
        "has_blueprint": bool(reader.blueprints()),
        "entity_paths": sorted(components),
        "components": {e: sorted(c) for e, c in sorted(components.items())},
        "archetypes": {e: sorted(a) for e, a in sorted(archetypes.items())},
        "steps": sorted(steps),
        "frames": len(steps),
        "rows": dict(rows),
        "text": sorted(text),
        "depth": depth,
        "image": image,
        "latest": latest,
    }


# --- benchmark ----------------------------------------------------------------------------

def _scene_spec(scene_id: str):
    """The scene's spec from ``scenes/``, else generated from its id (same generator)."""
    from ecl_sim.splits import SceneRef, generate_ref, load_scene
    try:
        return load_scene(scene_id)
    except FileNotFoundError:
        room, layout, placement = scene_id.split("_")
        return generate_ref(SceneRef("train", room, int(layout), int(placement.lstrip("p"))))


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
        cycle = ["MoveAhead", "MoveAhead", "RotateLeft", "MoveAhead", "LookDown", "RotateRight",
                 "MoveAhead", "LookUp", "RotateRight", "MoveAhead"]
        t_env, t_log, c_env, c_log = [], [], [], []
        cpu = time.thread_time  # this thread's CPU: robust to other load on the machine
        for k in range(1, steps + 1):
            a = cycle[(k - 1) % len(cycle)]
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
