"""Which code, models, data and scenes made a result, as plain data.

A *provenance* is a JSON-serialisable dict::

    {"code":      {"commit": "<40 hex>" | None, "dirty": bool, "diff": "<sha256>" | None},
     "benchmark": <int: the episode definition's version, ecl_sim.evaluation>,
     "scenes":    {"<split>": "<sha256 of that split's entries in scenes/MANIFEST.json>"},
     "models":    {"<module>": "<sha256 of the model directory's files>"},
     "data":      {"<sha256 of a train manifest.jsonl>": ["<module>", ...]},
     "run":       {...the settings that change an episode's actions: agent, fusion, size}}

``dirty`` says the working tree differs from the commit (tracked edits or untracked,
not ignored files); ``diff`` then hashes that difference, so two dirty trees with
different edits never pass for one another.
``models`` hashes each model directory used (every file's path and bytes, cache files
excluded: :data:`SKIP_SUFFIXES`); ``data`` is read from the ``provenance.json`` that
``ecl train`` writes into each module's directory (:func:`write_training_record`).

:func:`differences` names every leaf where two provenances disagree; the evaluation
harness refuses to add records to a directory whose records differ
(:class:`ProvenanceError`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
from pathlib import Path

from ecl_sim.dataset import sha256_file
from ecl_sim.files import write_text_atomic

REPO = Path(__file__).resolve().parents[1]
TRAINING_RECORD = "provenance.json"  # in a trained module's directory
SKIP_SUFFIXES = (".partial.pt", ".tmp", ".lock")  # caches and in-flight files
SKIP_DIRS = ("cache", "feature_cache", "logs")  # derived files a model directory gains later
EMPTY_SHA256 = hashlib.sha256(b"").hexdigest()


class ProvenanceError(ValueError):
    """Results of different provenance would be mixed."""


def _git(*args: str, root: Path = REPO) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.decode() if out.returncode == 0 else None


@functools.lru_cache(maxsize=None)
def code_identity(root: Path = REPO) -> dict:
    """The commit the code was checked out at, whether tracked files differ from it, and
    a hash of that difference (None outside a git checkout)."""
    commit = _git("rev-parse", "HEAD", root=root)
    if commit is None:
        return {"commit": None, "dirty": None, "diff": None}
    h = hashlib.sha256((_git("diff", "HEAD", "--binary", root=root) or "").encode())
    untracked = (_git("ls-files", "--others", "--exclude-standard", "-z", root=root) or "")
    for name in sorted(n for n in untracked.split("\0") if n):
        h.update(name.encode() + b"\0" + sha256_file(Path(root) / name).encode())
    dirty = h.hexdigest() != EMPTY_SHA256
    return {"commit": commit.strip(), "dirty": dirty, "diff": h.hexdigest() if dirty else None}


def directory_hash(path: Path) -> str:
    """sha256 over every file under ``path``: relative name and content, in sorted order
    (cache and in-flight files of :data:`SKIP_SUFFIXES`, the folders of :data:`SKIP_DIRS`
    and the training record left out, so a hash does not change when a cache is written
    or the record is rewritten)."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such model directory")
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        rel = f.relative_to(path).as_posix()
        if rel == TRAINING_RECORD or rel.endswith(SKIP_SUFFIXES) or \
                rel.split("/")[0] in SKIP_DIRS:
            continue
        h.update(rel.encode() + b"\0" + sha256_file(f).encode() + b"\n")
    return h.hexdigest()


def scenes_identity(splits, root: Path | None = None) -> dict[str, str]:
    """Per split, a hash of that split's scene files (their names and sha256s, as
    ``scenes/MANIFEST.json`` lists them, read from the files themselves)."""
    from ecl_sim.splits import SCENES_DIR, manifest
    files = manifest(Path(root or SCENES_DIR))["files"]
    out = {}
    for split in splits:
        entries = {k: v for k, v in files.items() if k.split("/")[0] == split}
        if not entries:
            raise ValueError(f"{root or SCENES_DIR}: no scenes of split {split!r}")
        out[split] = hashlib.sha256(json.dumps(entries, sort_keys=True).encode()).hexdigest()
    return out


def data_identity(data_root: Path, split: str = "train") -> dict:
    """The demonstrations a module trains on: the sha256 of the split's manifest (every
    trajectory's id and file checksums) and its number of trajectories."""
    manifest = Path(data_root) / split / "manifest.jsonl"
    if not manifest.exists():
        raise FileNotFoundError(f"{manifest}: no manifest (not an `ecl generate` dataset?)")
    n = sum(1 for line in manifest.read_text().splitlines() if line.strip())
    return {"manifest": sha256_file(manifest), "trajectories": n, "split": split}


def write_training_record(module_dir: Path, data: dict | None, settings: dict) -> None:
    """Write ``module_dir/provenance.json``: which code trained the module, on which
    demonstrations (:func:`data_identity`, or None for a module that reads none) and with
    which settings."""
    record = {"code": code_identity(), "data": data, "settings": settings}
    write_text_atomic(Path(module_dir) / TRAINING_RECORD,
                      json.dumps(record, indent=1, sort_keys=True, default=str) + "\n")


def read_training_record(module_dir: Path) -> dict | None:
    path = Path(module_dir) / TRAINING_RECORD
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None


def check_training_data(module_dir: Path, data: dict | None) -> None:
    """Refuse to resume a module in ``module_dir`` on other demonstrations than the ones
    it was started on."""
    record = read_training_record(module_dir)
    if record is None or data is None or record.get("data") is None:
        return
    before, now = record["data"]["manifest"], data["manifest"]
    if before != now:
        raise ProvenanceError(
            f"{module_dir}: was trained on demonstrations with manifest {before[:12]} "
            f"({record['data'].get('trajectories')} trajectories), not on these "
            f"({now[:12]}, {data['trajectories']}); train into a new --out directory")


def models_identity(module_dirs: dict[str, Path]) -> tuple[dict, dict]:
    """``(models, data)`` of a provenance for the named module directories."""
    models, data = {}, {}
    for name, path in sorted(module_dirs.items()):
        models[name] = directory_hash(path)
        record = read_training_record(path) or {}
        digest = (record.get("data") or {}).get("manifest")
        if digest is not None:
            data.setdefault(digest, []).append(name)
    return models, data


def provenance(splits, module_dirs: dict[str, Path] | None = None, run: dict | None = None,
               benchmark: int | None = None) -> dict:
    """The provenance of a result on ``splits`` made with ``module_dirs``."""
    if benchmark is None:
        from ecl_sim.episodes import BENCHMARK_VERSION as benchmark
    models, data = models_identity(module_dirs or {})
    return {"code": code_identity(), "benchmark": int(benchmark),
            "scenes": scenes_identity(splits), "models": models, "data": data,
            "run": dict(run or {})}


def differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Every dotted key where ``a`` and ``b`` differ, as ``key: a-value != b-value``."""
    out = []
    for k in sorted(set(a) | set(b)):
        x, y, key = a.get(k), b.get(k), f"{prefix}{k}"
        if isinstance(x, dict) and isinstance(y, dict):
            out += differences(x, y, key + ".")
        elif x != y:
            out.append(f"{key}: {_short(x)} != {_short(y)}")
    return out


def _short(v) -> str:
    text = json.dumps(v, sort_keys=True)
    return text if len(text) <= 48 else text[:45] + "..."


def restrict(prov: dict, splits) -> dict:
    """``prov`` with only ``splits``'s scene hashes (records of one split are compared on
    their own split's scenes)."""
    return {**prov, "scenes": {s: prov["scenes"][s] for s in splits if s in prov["scenes"]}}
