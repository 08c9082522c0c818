"""Examples for the instruction parser: generated goal instructions, and the human set.

An *example* is plain data::

    {"text": "Put a clean mug in the cabinet.",
     "task": {"task_type": ..., "object_target": "Mug", "parent_target": "Cabinet",
              "mrecep_target": None, "toggle_target": None, "object_sliced": False},
     "scene_id": "kitchen_0003_p0" | None, "source": "train" | "test_unseen" | "human" ...}

``task`` is a normalised :func:`ecl_sim.tasks.validate_task` dict (catalog class names).

* Training and held-out examples come only from the grammar
  (:func:`ecl_sim.language.describe`): example ``i`` of a split draws a task type
  (uniform over the seven, so types are balanced although bathrooms cannot heat or
  cool), a scene of the split where that type is feasible, one of that scene's feasible
  tasks of the type (uniform, as :func:`ecl_sim.tasks.sample_task` does), its program
  (:func:`ecl_sim.programs.build_program` with the scene's knife, as
  :mod:`ecl_sim.generate` does) and a goal sentence phrased for ``language_split`` in
  that scene's room (its :func:`~ecl_sim.language_rooms.scene_summary`, as the
  benchmark's instructions are: no "kitchen island" where there is none) -- all from ``numpy.random.default_rng([seed, i])``, so example ``i`` never depends on
  how many others are generated. :func:`cached_examples` stores them as JSON, keyed by
  the arguments and a hash of the grammar's sources (:func:`grammar_sources`), so an
  edited grammar regenerates.
* Out-of-domain examples (:func:`negative_texts`) teach the parser's in-domain head
  what is *not* a household goal: catalog nouns replaced by objects the catalog lacks,
  random word salad in other languages, random characters.
* The human ALFRED set (:func:`load_human_set`) is used **only for measuring**: each
  entry's ground-truth task is rebuilt from its expert action sequence
  (:func:`ecl_sim.language_coverage.parse_human_task`, which maps ALFRED's lower-case
  names to catalog classes) and checked with ``validate_task``; entries the catalog
  cannot express are skipped and counted by reason.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
from collections import Counter
from pathlib import Path

import numpy as np

from ecl_sim.files import write_text_atomic
from ecl_sim.tasks import (
    TASK_KEYS,
    TASK_TYPES,
    TaskError,
    feasible_tasks,
    validate_task,
)

ARG_FIELDS: tuple[str, ...] = ("object_target", "parent_target", "mrecep_target",
                               "toggle_target")
HUMAN_SOURCES: tuple[str, ...] = ("human", "refined", "paraphrase")
DEFAULT_TRAIN_EXAMPLES = 20000
DEFAULT_HELDOUT_EXAMPLES = 2000
TRAIN_CATALOG_SHARE = 0.25  # share of training examples drawn from catalog_tasks()
TRAIN_CONVENTIONS = True    # training text takes the human conventions (language_conventions)
GENERATOR_VERSION = "4"  # part of the cache key of generated examples


# --------------------------------------------------------------------------------------
# Generated examples
# --------------------------------------------------------------------------------------

class _SceneTasks:
    """Feasible tasks of each scene of a split, by type, computed once per scene."""

    def __init__(self, split: str):
        from ecl_sim.splits import list_scenes
        self.scene_ids = list_scenes(split)
        if not self.scene_ids:
            raise ValueError(f"split {split!r}: no scenes")
        self._cache: dict[str, tuple[dict[str, list[dict]], str]] = {}
        self._with: dict[str, list[str]] = {}
        self._where: dict[str, dict[str, list[str]]] = {}
        self._summary: dict[str, dict] = {}

    def locations(self, scene_id: str) -> dict[str, list[str]]:
        """{object class: classes of the receptacles its instances start in} of a scene."""
        if scene_id not in self._where:
            from ecl_sim.splits import load_scene
            spec = load_scene(scene_id)
            cls_of = {t.id: t.cls for t in spec.things()}
            where: dict[str, list[str]] = {}
            for o in spec.objects:
                rec = cls_of.get(o.receptacle)
                if rec is not None and rec not in where.get(o.cls, []):
                    where.setdefault(o.cls, []).append(rec)
            self._where[scene_id] = where
        return self._where[scene_id]

    def scenes_with(self, task_type: str) -> list[str]:
        """The scenes with at least one feasible task of ``task_type``."""
        if task_type not in self._with:
            self._with[task_type] = [s for s in self.scene_ids if self.get(s)[0].get(task_type)]
        return self._with[task_type]

    def get(self, scene_id: str) -> tuple[dict[str, list[dict]], str]:
        """({task_type: [feasible tasks]}, knife class) of one scene."""
        if scene_id not in self._cache:
            from ecl_sim.language_rooms import scene_summary
            from ecl_sim.splits import load_scene
            from ecl_sim.tasks import knife_class
            spec = load_scene(scene_id)
            by_type: dict[str, list[dict]] = {}
            for task in feasible_tasks(spec):
                by_type.setdefault(task["task_type"], []).append(task)
            self._cache[scene_id] = (by_type, knife_class(spec) or "Knife")
            self._summary[scene_id] = scene_summary(spec)
        return self._cache[scene_id]

    def summary(self, scene_id: str) -> dict:
        """The scene's :func:`~ecl_sim.language_rooms.scene_summary` (what the room lets
        the grammar say), as the benchmark's own instructions are phrased."""
        self.get(scene_id)
        return self._summary[scene_id]


@functools.cache
def _scene_tasks(split: str) -> _SceneTasks:
    """One :class:`_SceneTasks` per split per process (feasibility is the slow part)."""
    return _SceneTasks(split)


@functools.cache
def catalog_tasks() -> dict[str, list[dict]]:
    """Every task the catalog's rules allow (:func:`ecl_sim.tasks.validate_task`), by
    type, in a fixed order -- also those no scene of a split makes feasible (a Fork in a
    Mug, a roll on the toilet paper holder), which a parser must still read."""
    from itertools import product

    from ecl_sim.catalog import CATALOG, LAMPS
    objs = sorted(c for c in CATALOG if CATALOG[c].kind == "small")
    parents = sorted(c for c in CATALOG if CATALOG[c].kind == "fixture" and CATALOG[c].receptacle)
    mreceps = sorted(c for c in CATALOG if CATALOG[c].movable_receptacle)
    options = {"parent_target": parents, "mrecep_target": mreceps, "toggle_target": list(LAMPS)}
    needs = {"look_at_obj_in_light": ("toggle_target",),
             "pick_and_place_with_movable_recep": ("parent_target", "mrecep_target")}
    out: dict[str, list[dict]] = {}
    for tt in TASK_TYPES:
        need = needs.get(tt, ("parent_target",))
        choices = [options[f] if f in need else [None] for f in ARG_FIELDS[1:]]
        for obj, sliced, (parent, mrecep, lamp) in product(objs, (False, True), product(*choices)):
            task = {"task_type": tt, "object_target": obj, "parent_target": parent,
                    "mrecep_target": mrecep, "toggle_target": lamp, "object_sliced": sliced}
            try:
                out.setdefault(tt, []).append(validate_task(task))
            except TaskError:
                pass
    return out


@functools.cache
def _catalog_groups(task_type: str) -> list[list[dict]]:
    """:func:`catalog_tasks` of one type grouped by destination (parent, movable
    receptacle, lamp), in a fixed order."""
    groups: dict[tuple, list[dict]] = {}
    for task in catalog_tasks()[task_type]:
        key = (task["parent_target"], task["mrecep_target"], task["toggle_target"])
        groups.setdefault(key, []).append(task)
    return [groups[k] for k in sorted(groups, key=str)]


def _catalog_example(i: int, seed: int, language_split: str, conventions: bool = False) -> dict:
    """Example ``i`` drawn from :func:`catalog_tasks` (no scene; a destination uniform
    over those the type allows, so a toilet paper holder that accepts one class is as
    common as a counter; a random knife, a random start receptacle that accepts the
    object, random referring attributes)."""
    from ecl_sim.catalog import CATALOG, KNIVES
    from ecl_sim.language import describe, referring_details
    from ecl_sim.programs import build_program
    rng = np.random.default_rng([seed, i, 1])
    task_type = TASK_TYPES[int(rng.integers(len(TASK_TYPES)))]
    groups = _catalog_groups(task_type)
    combos = groups[int(rng.integers(len(groups)))]
    task = dict(combos[int(rng.integers(len(combos)))])
    knife = KNIVES[int(rng.integers(len(KNIVES)))]
    obj = task["object_target"]
    holders = sorted(c for c in CATALOG if CATALOG[c].kind == "fixture" and CATALOG[c].receptacle
                     and obj in CATALOG[c].accepts)
    start = holders[int(rng.integers(len(holders)))] if holders else None
    details = referring_details(task, rng, location=start)
    program = build_program(task, knife=knife)
    text = describe(task, program, rng, split=language_split, details=details,
                    conventions=conventions)["task_desc"]
    return {"text": text, "task": validate_task(task), "scene_id": None,
            "source": f"{language_split}-catalog"}


def _one_example(tasks: _SceneTasks, i: int, seed: int, language_split: str,
                 catalog_share: float = 0.0, conventions: bool = False) -> dict | None:
    from ecl_sim.language import describe, referring_details
    from ecl_sim.programs import build_program
    if catalog_share > 0 and np.random.default_rng([seed, i, 2]).random() < catalog_share:
        return _catalog_example(i, seed, language_split, conventions)
    rng = np.random.default_rng([seed, i])
    task_type = TASK_TYPES[int(rng.integers(len(TASK_TYPES)))]
    scenes = tasks.scenes_with(task_type)
    if not scenes:
        return None
    scene_id = scenes[int(rng.integers(len(scenes)))]
    by_type, knife = tasks.get(scene_id)
    combos = by_type[task_type]
    task = dict(combos[int(rng.integers(len(combos)))])
    program = build_program(task, knife=knife)
    # Where the object starts in this scene, so the goal may say "from the counter".
    obj = task["object_target"]
    starts = tasks.locations(scene_id).get(obj, [])
    start = starts[int(rng.integers(len(starts)))] if starts else None
    scene = tasks.summary(scene_id)
    details = referring_details(task, rng, location=start, scene=scene)
    text = describe(task, program, rng, split=language_split, details=details,
                    scene=scene, conventions=conventions)["task_desc"]
    return {"text": text, "task": validate_task(task), "scene_id": scene_id,
            "source": language_split}


def generate_examples(split: str, n: int, seed: int = 0, language_split: str | None = None,
                      progress: bool = False, catalog_share: float = 0.0,
                      conventions: bool = False) -> list[dict]:
    """``n`` goal instructions for feasible tasks of ``split``'s scenes.

    ``language_split`` (default ``split``) picks the grammar pool: unseen splits may use
    unseen-only words and shapes. An index whose task type is feasible in no scene of
    the split yields no example, so fewer than ``n`` may then come back. A
    ``catalog_share`` of the indices (decided per index by its own seeded draw) instead
    phrase a task drawn from :func:`catalog_tasks` (training uses
    :data:`TRAIN_CATALOG_SHARE`; held-out sets use none). ``conventions``: phrase with
    the human conventions of :mod:`ecl_sim.language_conventions` (training text, as
    demonstrations are; held-out sets are phrased as the benchmark's episodes, without).
    """
    if not 0.0 <= catalog_share <= 1.0:
        raise ValueError(f"catalog_share: expected a share in [0, 1], got {catalog_share!r}")
    from ecl_sim.splits import SPLITS
    if split not in SPLITS:
        raise ValueError(f"split: unknown split {split!r}; expected one of {list(SPLITS)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n: expected a non-negative integer, got {n!r}")
    language_split = language_split or split
    tasks = _scene_tasks(split)
    indices = range(n)
    if progress:
        from tqdm import tqdm
        indices = tqdm(indices, desc=f"examples {split}", unit="ex")
    out = [_one_example(tasks, i, seed, language_split, catalog_share, conventions)
           for i in indices]
    return [e for e in out if e is not None]


# The ecl_sim modules whose source shapes generated examples (the grammar and its words,
# templates and room rules; tasks, catalog and programs; every task type, below).
_GRAMMAR_MODULES = ("language", "language_lexicon", "language_templates", "language_realiser",
                    "language_rooms", "language_conventions", "tasks", "catalog", "programs")


def grammar_sources() -> list[Path]:
    """The source files :func:`grammar_fingerprint` hashes: :data:`_GRAMMAR_MODULES` and
    every module of :mod:`ecl_sim.task_types` (each type's goal wording lives there)."""
    import importlib

    import ecl_sim.task_types
    paths = [Path(inspect.getsourcefile(importlib.import_module(f"ecl_sim.{m}")))
             for m in _GRAMMAR_MODULES]
    package = Path(inspect.getsourcefile(ecl_sim.task_types)).parent
    return paths + sorted(package.glob("*.py"))


def grammar_fingerprint() -> str:
    """sha256 (first 16 hex digits) of the ecl_sim sources that shape generated examples
    (:func:`grammar_sources`) and of :data:`GENERATOR_VERSION` (bump it when the
    sampling here changes)."""
    h = hashlib.sha256()
    for path in grammar_sources():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(GENERATOR_VERSION.encode())
    return h.hexdigest()[:16]


def cached_examples(cache_dir: str | Path, split: str, n: int, seed: int = 0,
                    language_split: str | None = None, progress: bool = False,
                    catalog_share: float = 0.0, conventions: bool = False) -> list[dict]:
    """:func:`generate_examples`, stored in ``cache_dir`` as JSON (atomic write)."""
    language_split = language_split or split
    share = f"-c{catalog_share:g}" if catalog_share else ""
    share += "-conv" if conventions else ""
    name = (f"{split}-{language_split}-n{int(n)}-s{int(seed)}{share}-"
            f"{grammar_fingerprint()}.json")
    path = Path(cache_dir) / name
    if path.is_file():
        return json.loads(path.read_text())
    examples = generate_examples(split, n, seed, language_split, progress, catalog_share,
                                 conventions)
    write_text_atomic(path, json.dumps(examples))
    return examples


# --------------------------------------------------------------------------------------
# Out-of-domain texts
# --------------------------------------------------------------------------------------

# Things a household robot might hear about that the catalog does not have.
_FOREIGN_OBJECTS = ("laptop", "sofa", "guitar", "bicycle", "television", "piano", "umbrella",
                    "suitcase", "basketball", "skateboard", "helmet", "backpack", "printer",
                    "camera", "telescope", "hammer", "screwdriver", "violin", "dog", "cat",
                    "car", "tractor", "rocket", "banana", "pineapple", "wallet", "sunglasses")
# Words of other languages (salad of them is out of domain whatever the order).
_OTHER_LANGUAGES = (
    "der die das und ist nicht mit auf dem Tisch Küche bitte stellen nehmen Wasser",
    "le la les et est pas avec sur dans cuisine table mettre prendre eau s'il vous plaît",
    "el la los y es no con sobre en cocina mesa poner tomar agua por favor",
    "il lo gli e è non con su nel cucina tavolo mettere prendere acqua per favore",
    "o a os e é não com sobre na cozinha mesa colocar pegar água por favor",
    "в на и не с стол кухня положить взять вода",
    "把 放 在 桌子 上 厨房 请 拿 水 杯子",
    "テーブル の 上 に 置いて ください 台所 水 コップ",
)


def _swap_nouns(text: str, rng: np.random.Generator) -> str | None:
    """``text`` with its longest catalog phrase replaced by an object the catalog lacks."""
    from ecl_sim.language import VOCABULARY
    low = text.lower()
    phrases = sorted({p for ps in VOCABULARY.values() for p in ps if f" {p}" in f" {low}"},
                     key=len, reverse=True)
    if not phrases:
        return None
    k = low.find(phrases[0])
    new = _FOREIGN_OBJECTS[int(rng.integers(len(_FOREIGN_OBJECTS)))]
    return text[:k] + new + text[k + len(phrases[0]):]


def _salad(rng: np.random.Generator) -> str:
    words = _OTHER_LANGUAGES[int(rng.integers(len(_OTHER_LANGUAGES)))].split()
    return " ".join(words[int(rng.integers(len(words)))] for _ in range(int(rng.integers(3, 12))))


def _characters(rng: np.random.Generator) -> str:
    alphabet = "abcdefghijklmnopqrstuvwxyz0123456789 .,!?#@%&*"
    return "".join(alphabet[int(rng.integers(len(alphabet)))]
                   for _ in range(int(rng.integers(1, 30))))


def negative_texts(positives: list[dict], n: int, seed: int = 0) -> list[str]:
    """``n`` out-of-domain texts: a third noun-swapped positives, a third word salad in
    other languages, a third random characters (deterministic given ``seed``)."""
    rng = np.random.default_rng([seed, 7])
    out: list[str] = []
    while len(out) < n:
        kind = len(out) % 3
        if kind == 0 and positives:
            text = _swap_nouns(positives[int(rng.integers(len(positives)))]["text"], rng)
        else:
            text = _salad(rng) if kind == 1 else _characters(rng)
        if text and text.strip():
            out.append(text)
    return out


# --------------------------------------------------------------------------------------
# The human set (measurement only)
# --------------------------------------------------------------------------------------

def human_task(entry: dict) -> dict:
    """The ground-truth task of a human-set entry, in catalog classes.

    Raises ValueError saying why when the catalog cannot express it (a class it lacks,
    or a combination its rules forbid, e.g. a Ladle in a Pan)."""
    from ecl_sim.language_coverage import parse_human_task
    if not isinstance(entry, dict) or "task_type" not in entry or "action_sequence" not in entry:
        raise ValueError("entry: expected a dict with 'task_type' and 'action_sequence'")
    task, _ = parse_human_task(entry)
    try:
        return validate_task(task)
    except TaskError as e:
        raise ValueError(f"catalog rule: {e}") from None


def _sentences(entry: dict) -> list[tuple[str, str]]:
    out = [("human", s) for s in entry.get("human_instructions", [])]
    if entry.get("refined"):
        out.append(("refined", entry["refined"]))
    out += [("paraphrase", s) for s in entry.get("paraphrases", [])]
    return [(src, s.strip()) for src, s in out if isinstance(s, str) and s.strip()]


def load_human_set(path: str | Path) -> tuple[list[dict], Counter]:
    """(examples, skip reasons per skipped entry) for the human set at ``path``.

    One example per sentence; ``source`` is ``human`` (crowd instruction), ``refined``
    or ``paraphrase``; ``entry`` is the entry's index and ``task_id`` its ALFRED id."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"human set: no such file {path}")
    entries = json.loads(path.read_text())
    if not isinstance(entries, list):
        raise ValueError(f"{path}: expected a JSON list of entries")
    examples, skipped = [], Counter()
    for k, entry in enumerate(entries):
        try:
            task = human_task(entry)
        except ValueError as e:
            skipped[str(e)] += 1
            continue
        for src, text in _sentences(entry):
            examples.append({"text": text, "task": task, "scene_id": None, "source": src,
                             "entry": k, "task_id": entry.get("task_id")})
    return examples, skipped


def task_key(task: dict) -> tuple:
    """The fields exact match compares, in :data:`ecl_sim.tasks.TASK_KEYS` order."""
    return tuple(task.get(k) for k in TASK_KEYS)


def check_examples(examples: object) -> list[dict]:
    """Validate a list of examples; ValueError names the first bad one."""
    if not isinstance(examples, list) or not examples:
        raise ValueError("examples: expected a non-empty list of example dicts")
    for i, e in enumerate(examples):
        if not isinstance(e, dict) or not isinstance(e.get("text"), str) or not e["text"].strip():
            raise ValueError(f"examples[{i}]: expected a dict with a non-empty 'text'")
        try:
            validate_task(e.get("task"))
        except TaskError as err:
            raise ValueError(f"examples[{i}].{err}") from None
    return examples
