"""Questions about a room for the concept-reasoning benchmark (the ECL paper's Table 3).

Two kinds, asked of one scene and answered from its ground truth (evaluation side):

* ``exist``: "is there a X in the room?" -- per scene one question answered *yes* (a
  class the room shows) and one answered *no* (a class this room type can hold, by the
  catalog's ``room_types``, of which the scene has no instance at all);
* ``count``: "how many X are there?" -- answers ``0``, ``1``, ``2`` or ``3+``; across a
  split, each scene's count questions take the answer bins asked least so far among those
  the scene offers, so the bins are as balanced as the scenes allow.

What counts is what an explorer can see without opening anything: an object inside a
closed openable receptacle (a fridge, cabinet, drawer, microwave; the rooms start with
them closed), directly or through a holder, is *hidden*. A count question is never asked
of a class with a hidden instance, and a *yes* needs a visible instance.

Only small objects are asked about (fixtures are part of every room of a type). A class
is named by one of the grammar's noun phrases that no other class shares ("bath towel",
not "towel"); unseen splits add the unseen-only noun phrases and, as instructions do,
draw held-out sentence templates at :data:`UNSEEN_TEMPLATE_RATE`.

A split's questions are a fixed list, scene by scene in the split's order
(:data:`PER_SCENE` each), seeded by (version, split, scene): the same every time.
Changing what any (split, index) yields bumps :data:`QUESTIONS_VERSION`.

Example:
    >>> qs = split_questions("valid_seen", scenes=2)
    >>> [q.kind for q in qs]
    ['exist', 'exist', 'count', 'count', 'exist', 'exist', 'count', 'count']
    >>> split_questions("valid_seen", scenes=2) == qs
    True
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass

import numpy as np

from ecl_sim.catalog import CATALOG, class_names
from ecl_sim.episodes import derive_seed
from ecl_sim.language_lexicon import VOCABULARY, indefinite, plural
from ecl_sim.splits import SPLITS, UNSEEN_SPLITS, list_scenes, load_scene

QUESTIONS_VERSION = 1
KINDS = ("exist", "count")
EXIST_ANSWERS = ("no", "yes")
COUNT_ANSWERS = ("0", "1", "2", "3+")
PER_SCENE = {"exist": 2, "count": 2}  # per scene: one yes and one no; two count bins
UNSEEN_TEMPLATE_RATE = 0.3  # in unseen splits, chance a question uses a held-out template

EXIST_TEMPLATES = ("is there {a} in the room?", "is there {a} here?",
                   "do you see {a} anywhere?", "can you find {a} in this room?",
                   "does this room have {a}?")
EXIST_UNSEEN = ("would I find {a} somewhere in here?", "is {a} present in the room?")
COUNT_TEMPLATES = ("how many {pl} are there?", "how many {pl} are in the room?",
                   "count the {pl} in this room.", "how many {pl} can you see here?")
COUNT_UNSEEN = ("what is the number of {pl} in here?", "tell me how many {pl} this room holds.")


@dataclass(frozen=True)
class Question:
    """One question and its ground-truth answer (one of :data:`EXIST_ANSWERS` or
    :data:`COUNT_ANSWERS`); ``count`` is the visible instances of ``cls``."""

    qid: str
    split: str
    scene_id: str
    kind: str
    cls: str
    text: str
    answer: str
    count: int

    def to_dict(self) -> dict:
        return asdict(self)


def count_bin(n: int) -> str:
    """The count answer of ``n`` instances: ``0``, ``1``, ``2`` or ``3+``."""
    if int(n) < 0:
        raise ValueError(f"count: expected >= 0, got {n!r}")
    return COUNT_ANSWERS[min(int(n), 3)]


# --- ground truth ---------------------------------------------------------------------

def _hidden(obj, things: dict) -> bool:
    holder = obj.receptacle
    seen = set()
    while holder is not None and holder not in seen:
        seen.add(holder)
        thing = things[holder]
        if CATALOG[thing.cls].openable:
            return True
        holder = getattr(thing, "receptacle", None) or getattr(thing, "parent", None)
    return False


def room_counts(spec) -> tuple[Counter, Counter]:
    """(visible, hidden) instance counts per small-object class of a scene."""
    things = {t.id: t for t in spec.things()}
    visible, hidden = Counter(), Counter()
    for o in spec.objects:
        if CATALOG[o.cls].kind == "small":
            (hidden if _hidden(o, things) else visible)[o.cls] += 1
    return visible, hidden


def askable(room_type: str) -> list[str]:
    """The small-object classes a room of ``room_type`` can hold (catalog order)."""
    return class_names("small", room_type)


# --- wording --------------------------------------------------------------------------

def _own_phrases(cls: str, split: str) -> list[str]:
    """Noun phrases for ``cls`` in ``split`` that name no other class."""
    from ecl_sim.language import object_phrases
    return [p for p in object_phrases(cls, split)
            if sum(p in VOCABULARY[c] for c in CATALOG) == 1]


def phrasing(kind: str, cls: str, split: str, rng: np.random.Generator) -> str | None:
    """A question of ``kind`` about ``cls`` in ``split``'s wording, or None when the
    grammar has no phrase for it (a count needs a plural)."""
    phrases = _own_phrases(cls, split)
    if kind == "count":
        phrases = [plural(p) for p in phrases if plural(p)]
    if not phrases:
        return None
    noun = phrases[int(rng.integers(len(phrases)))]
    seen, unseen = (EXIST_TEMPLATES, EXIST_UNSEEN) if kind == "exist" else \
        (COUNT_TEMPLATES, COUNT_UNSEEN)
    held_out = split in UNSEEN_SPLITS and rng.random() < UNSEEN_TEMPLATE_RATE
    table = unseen if held_out else seen
    template = table[int(rng.integers(len(table)))]
    text = template.format(a=indefinite(noun), pl=noun)
    return text[0].upper() + text[1:]


# --- selection ------------------------------------------------------------------------

def _candidates(spec, split: str) -> dict:
    """Per answer, the classes that would give it: exist yes / no, count bins."""
    visible, hidden = room_counts(spec)
    classes = askable(spec.room_type)
    with_plural = {c for c in classes if any(plural(p) for p in _own_phrases(c, split))}
    named = {c for c in classes if _own_phrases(c, split)}
    out = {"yes": [c for c in classes if visible[c] > 0 and c in named],
           "no": [c for c in classes if visible[c] + hidden[c] == 0 and c in named]}
    for b in COUNT_ANSWERS:
        out[b] = [c for c in classes if c in with_plural and hidden[c] == 0
                  and count_bin(visible[c]) == b]
    return out


def _question(split, spec, k, kind, cls, rng) -> Question:
    visible, _ = room_counts(spec)
    n = visible[cls]
    answer = ("yes" if n else "no") if kind == "exist" else count_bin(n)
    return Question(f"{split}/{spec.scene_id}/{k}", split, spec.scene_id, kind, cls,
                    phrasing(kind, cls, split, rng), answer, int(n))


def scene_questions(spec, split: str, bins_asked: Counter | None = None) -> list[Question]:
    """The :data:`PER_SCENE` questions of one scene; ``bins_asked`` (updated) holds the
    count answers asked so far in the split, so the scene takes the rarest it can give."""
    if split not in SPLITS:
        raise ValueError(f"split: unknown split {split!r}; expected one of {list(SPLITS)}")
    bins_asked = Counter() if bins_asked is None else bins_asked
    rng = np.random.default_rng(derive_seed("ecl-sim-questions", QUESTIONS_VERSION, split,
                                            spec.scene_id))
    cand = _candidates(spec, split)
    picks: list[tuple[str, str]] = []
    for answer in ("yes", "no"):
        if cand[answer]:
            picks.append(("exist", cand[answer][int(rng.integers(len(cand[answer])))]))
    used: set[str] = set()
    for _ in range(PER_SCENE["count"]):
        offered = [b for b in COUNT_ANSWERS if [c for c in cand[b] if c not in used]]
        if not offered:
            break
        b = min(offered, key=lambda a: (bins_asked[a], COUNT_ANSWERS.index(a)))
        pool = [c for c in cand[b] if c not in used]
        cls = pool[int(rng.integers(len(pool)))]
        used.add(cls)
        bins_asked[b] += 1
        picks.append(("count", cls))
    return [_question(split, spec, k, kind, cls, rng) for k, (kind, cls) in enumerate(picks)]


def split_questions(split: str, scenes: int | None = None) -> list[Question]:
    """The questions of ``split``'s first ``scenes`` scenes (all by default), scene by
    scene in the split's order; a prefix of the split's full list."""
    ids = list_scenes(split)
    ids = ids if scenes is None else ids[:max(0, int(scenes))]
    bins: Counter = Counter()
    out: list[Question] = []
    for scene_id in ids:
        out += scene_questions(load_scene(scene_id), split, bins)
    return out


def first_questions(split: str, n: int) -> list[Question]:
    """The first ``n`` questions of ``split`` (as few scenes as that takes)."""
    if int(n) < 1:
        raise ValueError(f"questions: expected >= 1, got {n!r}")
    per = sum(PER_SCENE.values())
    total = len(list_scenes(split))
    scenes = min(total, -(-int(n) // per) + 1)
    qs = split_questions(split, scenes)
    while len(qs) < n and scenes < total:
        scenes = min(total, scenes + 2)
        qs = split_questions(split, scenes)
    return qs[:int(n)]


def training_questions(spec, split: str = "train", variants: int = 2) -> list[Question]:
    """Every question a scene can answer, for supervised training (the video baseline):
    per askable class with a phrase, an exist question, and a count question unless the
    class has a hidden instance; ``variants`` phrasings each."""
    rng = np.random.default_rng(derive_seed("ecl-sim-questions-train", QUESTIONS_VERSION,
                                            split, spec.scene_id))
    _, hidden = room_counts(spec)
    cand = _candidates(spec, split)
    exist = sorted(set(cand["yes"]) | set(cand["no"]), key=askable(spec.room_type).index)
    count = [c for c in askable(spec.room_type) if any(c in cand[b] for b in COUNT_ANSWERS)]
    out: list[Question] = []
    for v in range(int(variants)):
        for kind, classes in (("exist", exist), ("count", count)):
            for cls in classes:
                q = _question(split, spec, len(out), kind, cls, rng)
                out.append(q)
    return out
