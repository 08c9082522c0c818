"""What a recording of :mod:`ecl_sim.recording` holds and how it looks: the entity
paths, the suite's one class table (ids and colours), bird's-eye pictures of the
navigable grid and of an agent's maps, image encodings, and the viewer's default layout
(blueprint)."""

from __future__ import annotations

import colorsys
import hashlib

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ecl_sim.camera import FAR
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
