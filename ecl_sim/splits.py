"""The frozen benchmark: which scenes make up each split, and the files in ``scenes/``.

* ``train``: 60 kitchen and 60 bathroom layouts (layout seeds 0-59), placement 0.
* ``valid_seen`` / ``test_seen``: train layouts with new object placements
  (placement seeds 1 and 2) — the rooms are known, the object arrangement is not.
* ``valid_unseen`` / ``test_unseen``: 10 + 10 layouts each from disjoint seed
  ranges (1000+, 2000+) never used for training.

Each scene is one canonical JSON file ``scenes/<split>/<scene_id>.json``;
``scenes/MANIFEST.json`` records their sha256 so any generator change that alters
the benchmark shows in review. :func:`regenerate` rewrites the files;
``tests/ecl_sim/test_splits.py`` proves the committed files equal the generator's.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from ecl_sim.spec import SceneSpec

SPLITS = ("train", "valid_seen", "valid_unseen", "test_seen", "test_unseen")
SEEN_SPLITS = ("train", "valid_seen", "test_seen")
UNSEEN_SPLITS = ("valid_unseen", "test_unseen")
ROOMS = ("kitchen", "bathroom")
SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"


@dataclass(frozen=True)
class SceneRef:
    split: str
    room_type: str
    layout_seed: int
    placement_seed: int

    @property
    def scene_id(self) -> str:
        return f"{self.room_type}_{self.layout_seed:04d}_p{self.placement_seed}"


def _refs(split: str, seeds, placement: int) -> list[SceneRef]:
    """Kitchens and bathrooms interleaved, so any prefix of a split mixes both."""
    return [SceneRef(split, room, s, placement) for s in seeds for room in ROOMS]


def split_refs(split: str) -> list[SceneRef]:
    """The scenes of a split, in a fixed order."""
    if split == "train":
        return _refs(split, range(60), 0)
    if split == "valid_seen":
        return _refs(split, range(0, 60, 6), 1)  # 10 + 10 train layouts
    if split == "test_seen":
        return _refs(split, range(3, 60, 6), 2)  # 10 + 10 other train layouts
    if split == "valid_unseen":
        return _refs(split, range(1000, 1010), 0)
    if split == "test_unseen":
        return _refs(split, range(2000, 2010), 0)
    raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")


def scene_path(split: str, scene_id: str, root: Path = SCENES_DIR) -> Path:
    return Path(root) / split / f"{scene_id}.json"


def list_scenes(split: str, root: Path = SCENES_DIR) -> list[str]:
    return [r.scene_id for r in split_refs(split)]


def find_scene(scene_id: str, root: Path = SCENES_DIR) -> Path:
    """The file of a scene id, searched over all splits."""
    for split in SPLITS:
        path = scene_path(split, scene_id, root)
        if path.exists():
            return path
    raise FileNotFoundError(f"no scene {scene_id!r} in {root} (try `ecl scenes list --split train`)")


def load_scene(scene_id: str, root: Path = SCENES_DIR) -> SceneSpec:
    return SceneSpec.load(find_scene(scene_id, root))


def generate_ref(ref: SceneRef, reasons: Counter | None = None) -> SceneSpec:
    from ecl_sim.scene_sampler import sample_scene
    return sample_scene(ref.room_type, ref.layout_seed, ref.placement_seed, reasons)


def _generate_one(ref: SceneRef) -> tuple[SceneRef, str, dict]:
    reasons: Counter = Counter()
    spec = generate_ref(ref, reasons)
    return ref, spec.to_json(), dict(reasons)


def regenerate(root: Path = SCENES_DIR, workers: int = 1, splits=SPLITS, progress=None) -> dict:
    """Generate every scene of ``splits`` into ``root``; returns rejection counts."""
    refs = [r for s in splits for r in split_refs(s)]
    reasons: Counter = Counter()
    results = []
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(workers) as pool:
            for out in pool.map(_generate_one, refs, chunksize=2):
                results.append(out)
                if progress:
                    progress(out[0])
    else:
        for ref in refs:
            results.append(_generate_one(ref))
            if progress:
                progress(ref)
    for ref, text, why in results:
        path = scene_path(ref.split, ref.scene_id, root)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        reasons.update(why)
    write_manifest(root)
    return dict(reasons)


def manifest(root: Path = SCENES_DIR) -> dict:
    files = {}
    for split in SPLITS:
        for path in sorted((Path(root) / split).glob("*.json")):
            files[f"{split}/{path.name}"] = hashlib.sha256(path.read_bytes()).hexdigest()
    return {"files": files}


def write_manifest(root: Path = SCENES_DIR) -> None:
    (Path(root) / "MANIFEST.json").write_text(json.dumps(manifest(root), indent=1, sort_keys=True) + "\n")
