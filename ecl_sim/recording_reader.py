"""Reading a recording of :mod:`ecl_sim.recording` back (:func:`read_recording`), with
:class:`rerun.chunk.RrdReader` (no ``datafusion`` needed): its entities, components,
steps and text, and any image or component value at a step."""

from __future__ import annotations

from collections import defaultdict

import cv2
import numpy as np

from ecl_sim.recording_layers import DEPTH, TIMELINE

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
    contents = _Contents()
    for chunk in reader.stream(store=recs[0]):
        contents.add(chunk)
    return {
        "application_id": recs[0].application_id,
        "recording_id": recs[0].recording_id,
        "has_blueprint": bool(reader.blueprints()),
        "entity_paths": sorted(contents.components),
        "components": {e: sorted(c) for e, c in sorted(contents.components.items())},
        "archetypes": {e: sorted(a) for e, a in sorted(contents.archetypes.items())},
        "steps": sorted(contents.steps),
        "frames": len(contents.steps),
        "rows": dict(contents.rows),
        "text": sorted(contents.text),
        "depth": contents.depth,
        "image": contents.image,
        "latest": contents.latest,
    }


def _entity(name: str) -> str:
    return name if name.startswith("/") else f"/{name}"


class _Contents:
    """What a recording holds, gathered chunk by chunk."""

    def __init__(self):
        self.components: dict[str, set] = defaultdict(set)
        self.archetypes: dict[str, set] = defaultdict(set)
        self.rows: dict[str, int] = defaultdict(int)
        self.steps: set[int] = set()
        self.images: dict[tuple[str, int], tuple[str, dict]] = {}
        self.static: dict[str, dict] = defaultdict(dict)
        self.text: list[tuple[int, str, str]] = []
        self.values: dict[tuple[str, str], list] = defaultdict(list)

    def add(self, chunk) -> None:
        ent = chunk.entity_path
        batch = chunk.to_record_batch()
        names = batch.schema.names
        for field in batch.schema:
            md = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
            if md.get("rerun:kind") == "data":
                self.components[ent].add(md.get("rerun:component", field.name))
                if md.get("rerun:archetype"):
                    self.archetypes[ent].add(md["rerun:archetype"].rsplit(".", 1)[-1])
        image_cols = [n for n in names if n.split(":")[0] in _IMAGE_ARCHETYPES]
        data_cols = [f.name for f in batch.schema if f.name not in image_cols
                     and (f.metadata or {}).get(b"rerun:kind") == b"data"]
        t_col = batch.column(TIMELINE).to_pylist() if TIMELINE in names else [None] * batch.num_rows
        for n in data_cols:
            for t, v in zip(t_col, batch.column(n).to_pylist()):
                if v is not None:
                    self.values[(ent, n)].append((t, v))
        if TIMELINE not in names:
            if chunk.is_static:
                self._add_static_images(ent, batch, image_cols)
            return
        self._add_timed(ent, batch, image_cols)

    def _add_static_images(self, ent: str, batch, image_cols: list) -> None:
        for n in image_cols:
            for i in range(batch.num_rows):
                v = _first(batch.column(n), i)
                if v is not None:
                    self.static[ent][n] = v
        for kind, (buf_name, _) in _IMAGE_ARCHETYPES.items():
            if buf_name in self.static[ent]:
                self.images[(ent, None)] = (kind, {})

    def _add_timed(self, ent: str, batch, image_cols: list) -> None:
        names = batch.schema.names
        step_col = batch.column(TIMELINE).to_pylist()
        self.rows[ent] += len(step_col)
        self.steps.update(step_col)
        for kind, (buf_name, _) in _IMAGE_ARCHETYPES.items():
            if buf_name not in names:
                continue
            cols = {n: batch.column(n) for n in image_cols if n.startswith(kind + ":")}
            for i, t in enumerate(step_col):
                if _first(cols[buf_name], i) is not None:
                    self.images[(ent, t)] = (kind, {n: _first(c, i) for n, c in cols.items()})
        if "TextLog:text" in names:
            for t, txt in zip(step_col, batch.column("TextLog:text").to_pylist()):
                if txt:
                    self.text.append((t, ent, txt[0]))

    def image(self, step: int | None, entity: str) -> np.ndarray:
        entity = _entity(entity)
        if (entity, step) not in self.images:
            if (entity, None) in self.images:  # a static image (e.g. the ground-truth BEV map)
                step = None
            else:
                raise KeyError(f"no image at {entity} for step {step}")
        kind, cells = self.images[(entity, step)]
        return _decode_image(kind, cells, self.static[entity])

    def depth(self, step: int, entity: str = f"/{DEPTH}") -> np.ndarray:
        return self.image(step, entity)

    def latest(self, entity: str, component: str, step: int | None = None):
        """Latest-at value (a list of instances) of a non-image component: the value
        logged at the greatest step <= ``step``, else the static one, else None."""
        rows = self.values.get((_entity(entity), component), [])
        timed = [(t, v) for t, v in rows if t is not None and (step is None or t <= step)]
        if timed:
            return max(timed, key=lambda tv: tv[0])[1]
        static_rows = [v for t, v in rows if t is None]
        return static_rows[-1] if static_rows else None
