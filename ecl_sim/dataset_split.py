"""A split folder's bookkeeping: its manifest (one line per completed trajectory),
clearing what an interrupted run left behind (:func:`prepare_split`), and the one-writer
lock (:class:`SplitLock`)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from ecl_sim.dataset_format import (DatasetError, MANIFEST, META_JSON, RGB_DIR, TMP_PREFIX,
                                    TRAJ_JSON, _fsync_dir)


# --------------------------------------------------------------------------------------
# Manifests
# --------------------------------------------------------------------------------------

def read_manifest(split_dir: str | Path, strict: bool = False) -> dict[str, dict]:
    """``{task_id: entry}`` of a split (later lines win). A torn last line (an append
    cut short by a crash) is ignored; ``strict`` raises on it instead. A malformed line
    elsewhere raises :class:`DatasetError`."""
    path = Path(split_dir) / MANIFEST
    if not path.exists():
        return {}
    text = path.read_text()
    lines = text.split("\n")
    out: dict[str, dict] = {}
    for n, line in enumerate(lines):
        if not line.strip():
            continue
        last = n == len(lines) - 1  # no trailing newline: the append was cut short
        try:
            entry = json.loads(line)
            if not isinstance(entry, dict) or not isinstance(entry.get("task_id"), str) \
                    or not isinstance(entry.get("files"), dict):
                raise ValueError("not a manifest entry")
        except ValueError as e:
            if last and not strict:
                continue
            raise DatasetError(path, f"line {n + 1}: malformed manifest entry ({e})") from None
        if last and not strict:
            continue  # complete JSON but no newline: treat as torn as well
        out[entry["task_id"]] = entry
    return out


def prepare_split(split_dir: str | Path) -> dict:
    """Make a split folder consistent before (re)generating into it.

    Deletes ``.tmp-*`` leftovers, rewrites the manifest without a torn last line, and
    deletes trial folders (``<task>/<trial>`` holding ``traj_data.json``,
    ``ecl_meta.json`` or ``raw_images/``) that have no manifest line (a crash between the
    rename and the append: such a trajectory was never complete), and task folders left
    empty; other folders are left alone and listed as ``ignored``. Returns
    what it did and the manifest ``{task_id: entry}``. Hold a :class:`SplitLock`.
    """
    split_dir = Path(split_dir)
    split_dir.mkdir(parents=True, exist_ok=True)
    removed_tmp, removed_orphans, repaired = [], [], False
    for child in sorted(split_dir.iterdir()):
        if child.name.startswith(TMP_PREFIX):
            shutil.rmtree(child, ignore_errors=True)
            removed_tmp.append(child.name)
    path = split_dir / MANIFEST
    entries = read_manifest(split_dir)
    if path.exists():
        expected = "".join(json.dumps(e, sort_keys=True, separators=(",", ":")) + "\n"
                           for e in entries.values())
        if path.read_text() != expected:
            tmp = split_dir / f"{TMP_PREFIX}manifest-{os.getpid()}"
            tmp.write_text(expected)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
            _fsync_dir(split_dir)
            repaired = True
    listed = {e.get("path", tid) for tid, e in entries.items()}
    ignored = []
    for child in sorted(split_dir.iterdir()):
        if not child.is_dir() or child.name.startswith("."):
            continue
        if not _is_task_folder(child):  # not ours (or a version-1 folder): leave it alone
            ignored.append(child.name)
            continue
        for trial in sorted(child.iterdir()):
            rel = f"{child.name}/{trial.name}"
            if rel not in listed:
                shutil.rmtree(trial)
                removed_orphans.append(rel)
        if not any(child.iterdir()):
            child.rmdir()
    return {"removed_tmp": removed_tmp, "removed_orphans": removed_orphans,
            "manifest_repaired": repaired, "ignored": ignored, "entries": entries}


def _is_trial_folder(path: Path) -> bool:
    return path.is_dir() and ((path / TRAJ_JSON).exists() or (path / META_JSON).exists()
                              or (path / RGB_DIR).is_dir())


def _is_task_folder(path: Path) -> bool:
    """A folder of trial folders (or an emptied one left by a crash: ``task-...-N`` with
    nothing else in it)."""
    children = list(path.iterdir())
    return all(_is_trial_folder(c) for c in children) if children else "-" in path.name


class SplitLock:
    """An exclusive ``flock`` on ``<split>/.lock`` for one writer at a time. The kernel
    drops it when the holder dies, so a ``kill -9`` never leaves a stale lock."""

    def __init__(self, split_dir: str | Path):
        self.path = Path(split_dir) / ".lock"
        self._fh = None

    def __enter__(self):
        import fcntl
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise RuntimeError(f"{self.path.parent}: another generation is writing this split "
                               f"(lock {self.path} is held)") from None
        self._fh = fh
        return self

    def __exit__(self, *exc):
        if self._fh is not None:
            self._fh.close()
            self._fh = None
