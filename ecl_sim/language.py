"""The instruction generator: ALFRED-style language for scripted-expert demonstrations.

``describe`` turns a task (ALFRED's seven task types) and its high-level plan into a
goal sentence and one step instruction per subgoal, the way ALFRED's crowd workers
wrote them. The language is a small probabilistic grammar: every template, noun
phrase, verb and adjective is data, and a sentence is realised by drawing from those
tables with the caller's ``numpy`` generator, so the same generator state always gives
the same text. The words are in :mod:`ecl_sim.language_lexicon`, the sentence and step
templates in :mod:`ecl_sim.language_templates`, each task type's goal templates with
the type (:mod:`ecl_sim.task_types`), and the drawing in
:mod:`ecl_sim.language_realiser`; this module checks the input, sets the rates below,
finishes the text (capitals, punctuation, typos) and checks the pools at import.

Part of the grammar is held out: the *unseen-only pool* (some object phrases, verbs,
adjectives and a few templates) is produced only for ``valid_unseen`` / ``test_unseen``,
so a model trained on seen splits meets new words and shapes at test time.
``UNSEEN_ONLY_TERMS`` lists the pool; :func:`_check_pools` guarantees at import that no
seen text can contain any of it.

Phrases two classes share (``AMBIGUOUS_PHRASES``: "lamp", "knife", "towel") are mostly
traded for a distinct one (``AMBIGUOUS_AVOID``), so most text says which class it means;
the goal's receptacle is sometimes placed by a landmark fixture ("the drawer next to the
stove", ``LANDMARK_RATE``) so that a reader learns that the first noun is the receptacle.

Names, landmarks and attributes fit the room (:mod:`ecl_sim.language_rooms`): given the
scene (``describe(..., scene=spec)``), or else the room type the task's classes imply, a
bathroom counter is never "the kitchen island" and no landmark is one the room lacks.
As people do, a goal now and then leaves a step unsaid (the cooling, ``UNSAID_STATE_RATE``;
the slicing, ``UNSAID_SLICE_RATE``) and an object goes by a looser name where nothing
else in the room has it ("the cup" for a mug, ``LOOSE_RATE``). Asked for
(``conventions=True``: training text, demonstrations; never the benchmark's episodes),
it also takes the liberties of :mod:`ecl_sim.language_conventions`: "the spoon" for a
ladle whatever the room holds, "under the sink", "put the plate away".

Example:
    >>> import numpy as np
    >>> task = {"task_type": "pick_clean_then_place_in_recep", "object_target": "Mug",
    ...         "parent_target": "Cabinet", "mrecep_target": None,
    ...         "toggle_target": None, "object_sliced": False}
    >>> plan = [{"action": "GotoLocation", "target": "CounterTop"},
    ...         {"action": "PickupObject", "target": "Mug"},
    ...         {"action": "GotoLocation", "target": "SinkBasin"},
    ...         {"action": "CleanObject", "target": "Mug"},
    ...         {"action": "GotoLocation", "target": "Cabinet"},
    ...         {"action": "PutObject", "target": "Mug", "receptacle": "Cabinet"}]
    >>> out = describe(task, plan, np.random.default_rng(0))
    >>> len(out["high_descs"]) == len(plan)
    True
"""

from __future__ import annotations

import re

import numpy as np

from ecl_sim import task_types
from ecl_sim.catalog import CATALOG
from ecl_sim.language_conventions import PUT_AWAY
from ecl_sim.language_lexicon import (AMBIGUOUS_PHRASES, LOOSE_NAMES, OBJECT_ATTRIBUTES,
                                      PLACE_ATTRIBUTES, STATE_ADJ, UNSEEN_ADJ, UNSEEN_VERBS,
                                      VERBS, VOCABULARY, inflect, noun_table, plural)
from ecl_sim.language_realiser import LanguageTask, Rates, Realiser, pick_one
from ecl_sim.language_rooms import Room, relation_classes, room_from
from ecl_sim.language_templates import (CLAUSES, GERUND_WRAPPERS, I_WANT_WRAPPERS, JOIN2, JOIN3,
                                        LANDMARK_RELATIONS, LIGHT, NAV, POLITE, SIDES, STEP_PREFIX,
                                        STEPS, UNSEEN_MARKERS, UNSEEN_STEPS, UNSEEN_WRAPPERS,
                                        WITH_OBJ)
from ecl_sim.programs import ACTIONS
from ecl_sim.splits import SEEN_SPLITS, SPLITS, UNSEEN_SPLITS  # noqa: F401 (public)
from ecl_sim.task_types import CLASS_PARAMS, task_type
from ecl_sim.tasks import TASK_TYPES

__all__ = ["AMBIGUOUS_PHRASES", "LOOSE_NAMES", "OBJECT_ATTRIBUTES", "PLACE_ATTRIBUTES",
           "UNSEEN_ONLY_TERMS", "VOCABULARY", "describe", "object_phrases", "plural",
           "referring_details"]

TYPO_RATE = 0.025     # fraction of sentences that get one character-level typo
DETAIL_RATE = 0.35    # chance an object with given details is referred to by them
AMBIGUOUS_AVOID = 0.6  # chance a drawn shared phrase ("lamp") is replaced by a distinct one
LANDMARK_RATE = 0.12  # chance the goal's receptacle is placed by a landmark ("by the sink")
# People leave out what the task makes obvious to them; chance that
UNSAID_STATE_RATE = 0.06  # a heat / cool / clean goal never says so ("put an egg on the table")
UNSAID_SLICE_RATE = 0.1   # a sliced-object goal names the whole ("put the apple in the fridge")
ROOM_WORD_KEEP = 0.35  # chance a drawn phrase naming the room ("kitchen sink") is kept
LOOSE_RATE = 0.15  # an object goes by a looser name nothing else in the room has ("cup": a mug)


def _rates() -> Rates:
    """The rates above as they stand now (a test may change one)."""
    return Rates(detail=DETAIL_RATE, ambiguous_avoid=AMBIGUOUS_AVOID, landmark=LANDMARK_RATE,
                 unsaid_state=UNSAID_STATE_RATE, unsaid_slice=UNSAID_SLICE_RATE,
                 room_word_keep=ROOM_WORD_KEEP, loose=LOOSE_RATE)


def referring_details(task: dict, rng: np.random.Generator, location: str | None = None,
                      rate: float = 0.5, scene=None) -> dict:
    """Random referring detail for ``task``'s classes, as :func:`describe` takes it:
    each of object, movable receptacle and parent gets an attribute with chance
    ``rate`` (:data:`OBJECT_ATTRIBUTES` / :data:`PLACE_ATTRIBUTES`, less those that
    name another room: no "kitchen drawer" in a bathroom; the room is ``scene``'s, as
    :func:`describe` takes it, or the one the task's classes imply); ``location`` (the
    class the object starts in) is passed on for the object. For training text only:
    the attributes are invented, not read from a scene."""
    out: dict[str, dict] = {}
    room = room_from(scene, [task.get(k) for k in _TASK_CLASS_FIELDS if task.get(k) in CATALOG])
    places = tuple(a for a in PLACE_ATTRIBUTES if room.fits(a))
    for key, pool in (("object_target", OBJECT_ATTRIBUTES), ("mrecep_target", OBJECT_ATTRIBUTES),
                      ("parent_target", places)):
        cls = task.get(key)
        if cls is None or cls in out:
            continue
        d = {}
        if rng.random() < rate:
            d["color"] = pick_one(rng, pool)
        if key == "object_target" and location is not None and location != cls:
            d["location"] = location
        if d:
            out[cls] = d
    return out


_TASK_CLASS_FIELDS = ("object_target", "parent_target", "mrecep_target", "toggle_target")


def object_phrases(cls: str, split: str = "train", scene=None) -> list[str]:
    """The noun phrases the grammar may use for ``cls`` in ``split`` (unseen splits add
    the unseen-only phrases): in any room, or, given ``scene`` (as :func:`describe`
    takes it), those that fit that room (no "kitchen island" in a bathroom)."""
    _check_split(split)
    _check_class(cls, "cls")
    shared, unseen = noun_table(cls)
    phrases = list(shared + unseen) if split in UNSEEN_SPLITS else list(shared)
    if scene is None:
        return phrases
    room = room_from(scene, [])
    return [p for p in phrases if room.fits(p)]


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------

def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"split: unknown split {split!r}; expected one of {list(SPLITS)}")


def _check_class(cls, field: str) -> str:
    if not isinstance(cls, str) or cls not in CATALOG:
        raise ValueError(f"{field}: unknown object class {cls!r}")
    return cls


def _parse_task(task: dict) -> LanguageTask:
    if not isinstance(task, dict):
        raise ValueError(f"task: expected a dict, got {type(task).__name__}")
    tt = task.get("task_type")
    if tt not in TASK_TYPES:
        raise ValueError(f"task_type: unknown task type {tt!r}; expected one of {list(TASK_TYPES)}")
    obj = _check_class(task.get("object_target"), "object_target")
    sliced = task.get("object_sliced", False)
    if not isinstance(sliced, bool):
        raise ValueError(f"object_sliced: expected true or false, got {sliced!r}")
    whole = None
    if CATALOG[obj].kind == "slice":
        whole = obj[: -len("Sliced")]
    elif sliced:
        if not CATALOG[obj].sliceable:
            raise ValueError(f"object_sliced: {obj} cannot be sliced")
        whole, obj = obj, CATALOG[obj].slices_into
    roles = {f: f in task_type(tt).required_params for f in CLASS_PARAMS}
    values = {}
    for field, required in roles.items():
        v = task.get(field)
        if v is None and required:
            raise ValueError(f"{field}: required for {tt}")
        values[field] = None if v is None else _check_class(v, field)
    return LanguageTask(tt, obj, whole, values["parent_target"], values["mrecep_target"],
                 values["toggle_target"])


def _check_plan(plan) -> list[dict]:
    if not isinstance(plan, list):
        raise ValueError(f"plan: expected a list of subgoals, got {type(plan).__name__}")
    for i, sg in enumerate(plan):
        if not isinstance(sg, dict):
            raise ValueError(f"plan[{i}]: expected a dict, got {type(sg).__name__}")
        if sg.get("action") not in ACTIONS:
            raise ValueError(f"plan[{i}].action: unknown action {sg.get('action')!r}")
        _check_class(sg.get("target"), f"plan[{i}].target")
        if sg["action"] == "PutObject":
            _check_class(sg.get("receptacle"), f"plan[{i}].receptacle")
    return plan


def _check_details(details) -> dict:
    if details is None:
        return {}
    if not isinstance(details, dict):
        raise ValueError(f"details: expected a dict, got {type(details).__name__}")
    for cls, d in details.items():
        _check_class(cls, "details")
        if not isinstance(d, dict):
            raise ValueError(f"details[{cls}]: expected a dict, got {type(d).__name__}")
        if d.get("location") is not None:
            _check_class(d["location"], f"details[{cls}].location")
        if d.get("color") is not None and not isinstance(d["color"], str):
            raise ValueError(f"details[{cls}].color: expected a string, got {d['color']!r}")
    return details


# --------------------------------------------------------------------------------------
# Surface: spacing, capitals, punctuation, typos
# --------------------------------------------------------------------------------------

# Phrasal verbs put a pronoun object before the particle: "warm up it" -> "warm it up".
_PARTICLE_PRONOUN = re.compile(r"\b(\w+) (up|off|down|out|away|on) (it|them)\b")
_PHRASAL_HEADS = {"pick", "warm", "heat", "cool", "rinse", "wash", "throw", "take", "pull",
                  "cut", "slice", "chop", "hold", "put", "set", "get", "turn", "switch",
                  "picking", "warming", "heating", "cooling", "rinsing", "washing", "throwing",
                  "taking", "pulling", "cutting", "slicing", "chopping", "holding", "putting",
                  "setting", "getting", "turning", "switching"}


def _particle_order(m: re.Match) -> str:
    verb, particle, pronoun = m.groups()
    if verb not in _PHRASAL_HEADS or (particle == "on" and not verb.startswith(("turn", "switch"))):
        return m[0]
    return f"{verb} {pronoun} {particle}"


def _tidy(text: str) -> str:
    """Collapse spaces left by empty slots and fix particle order."""
    text = re.sub(r"\s+", " ", text).strip()
    text = _PARTICLE_PRONOUN.sub(_particle_order, text)
    return re.sub(r" ([,?])", r"\1", text)


def _finish(text: str, rng: np.random.Generator, casual: bool = False,
            exclaim: bool = True) -> str:
    """Capitalise and punctuate the way people type: mostly, not always."""
    text = _tidy(text)
    question = text.endswith("?")
    text = text.rstrip("?")
    if rng.random() < (0.45 if casual else 0.85):
        text = text[0].upper() + text[1:]
    end = rng.random()
    if question:
        text += "?" if end < 0.85 else ""
    elif end < (0.3 if casual else 0.75):
        text += "."
    elif exclaim and end < (0.32 if casual else 0.78):
        text += "!"
    return text


def _typo(text: str, rng: np.random.Generator) -> str:
    """One character-level typo (swap, drop or duplicate) inside a word of 3+ letters."""
    words = list(re.finditer(r"[A-Za-z]{3,}", text))
    if not words:
        return text
    m = pick_one(rng, words)
    w, op = m.group(), pick_one(rng, ("swap", "drop", "duplicate"))
    i = 1 + int(rng.random() * (len(w) - 1))  # never the first letter
    if op == "swap" and i < len(w) - 1 and w[i] != w[i + 1]:
        w = w[:i] + w[i + 1] + w[i] + w[i + 2:]
    elif op == "drop":
        w = w[:i] + w[i + 1:]
    else:
        w = w[:i] + w[i] + w[i:]
    return text[: m.start()] + w + text[m.end():]


def _maybe_typo(text: str, rng: np.random.Generator) -> str:
    return _typo(text, rng) if rng.random() < TYPO_RATE else text


# --------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------

def describe(task: dict, plan: list[dict], rng: np.random.Generator, split: str = "train",
             details: dict | None = None, scene=None, conventions: bool = False) -> dict:
    """Goal and step language for one task.

    Args:
        task: ALFRED task parameters (task_type, object_target, parent_target,
            mrecep_target, toggle_target, object_sliced).
        plan: high-level subgoals, e.g. ``{"action": "PutObject", "target": "Apple",
            "receptacle": "Fridge"}``.
        rng: the only source of randomness; equal states give equal text.
        split: unseen splits (``UNSEEN_SPLITS``) may use the unseen-only pool.
        details: optional ``{cls: {"color": str, "location": cls}}`` referring detail.
        scene: the room the task is in, so that names, landmarks and attributes fit it
            (no "kitchen island" in a bathroom, no "by the stove" where there is none):
            a :class:`~ecl_sim.spec.SceneSpec` or its
            :func:`~ecl_sim.language_rooms.scene_summary`. None: the room type the
            task's classes imply, if any, with anything that room type may hold.
        conventions: also take the human liberties of
            :mod:`ecl_sim.language_conventions` ("the spoon" for a ladle whatever the
            room, "under the sink", "put it away"): for training text and
            demonstrations. Off (the benchmark's instructions), the text and every
            number drawn are what they were without them.

    Returns:
        ``{"task_desc": str, "high_descs": [str, one per subgoal]}``.

    Raises:
        ValueError: naming the bad field (``task_type``, ``object_target``,
            ``plan[2].target``, ``split``, ``details[Apple].location``,
            ``scene.room_type`` ...).
    """
    parsed = _parse_task(task)
    _check_split(split)
    if not isinstance(conventions, bool):
        raise ValueError(f"conventions: expected true or false, got {conventions!r}")
    details = _check_details(details)
    plan = _check_plan(plan)
    room = room_from(scene, _named_classes(parsed, plan))
    # Typos come from their own stream so they never shift the words drawn after them.
    typo_rng = np.random.default_rng(int(rng.integers(2**63)))
    r = Realiser(parsed, plan, rng, split in UNSEEN_SPLITS, details, room, _rates(),
                 conventions=conventions)
    goal_text, shape = r.goal()
    goal = _maybe_typo(_finish(goal_text, rng, casual=shape == "terse"), typo_rng)
    steps = [_maybe_typo(_finish(r.step_prefix() + s, rng, exclaim=False), typo_rng)
             for s in r.steps()]
    return {"task_desc": goal, "high_descs": steps}


def _named_classes(task: LanguageTask, plan: list[dict]) -> list[str]:
    """Every class the task and its plan name (all of them are in the room)."""
    named = [task.obj, task.whole, task.parent, task.mrecep, task.toggle]
    named += [c for sg in plan for c in (sg["target"], sg.get("receptacle"))]
    return list(dict.fromkeys(c for c in named if c is not None))


# --------------------------------------------------------------------------------------
# The unseen-only pool, and the import-time check that seen text cannot contain it
# --------------------------------------------------------------------------------------

def _unseen_only_terms() -> tuple[str, ...]:
    terms = [p for c in CATALOG for p in noun_table(c)[1]]
    terms += [v for vs in UNSEEN_VERBS.values() for v in vs]
    terms += [a for a_s in UNSEEN_ADJ.values() for a in a_s]
    return tuple(dict.fromkeys(terms + list(UNSEEN_MARKERS)))


UNSEEN_ONLY_TERMS = _unseen_only_terms()


def _goal_templates() -> list:
    """Each registered task type's goal templates (:mod:`ecl_sim.task_types`)."""
    return [task_type(n).language.templates for n in task_types.names()]


def _seen_text() -> str:
    """Every literal a seen split can produce, one per line (for the pool check)."""
    parts = [p for c in CATALOG for p in noun_table(c)[0]]
    parts += [plural(p) or p for p in parts]
    parts += [v for vs in VERBS.values() for v in vs]
    parts += [a for a_s in STATE_ADJ.values() for a in a_s]
    parts += [inflect(v, f) for vs in VERBS.values() for v in vs for f in ("ing", "pp")]
    for templates in _goal_templates():
        parts += [t for shape, ts in templates.items() if not shape.startswith("unseen")
                  for t in ts]
    parts += [*POLITE, *I_WANT_WRAPPERS, *GERUND_WRAPPERS, *LIGHT, *WITH_OBJ, *NAV, *SIDES,
              *LANDMARK_RELATIONS,
              *STEP_PREFIX, *JOIN2, *JOIN3]
    parts += [t for ts in (*STEPS.values(), *CLAUSES.values()) for t in ts]
    parts += list(PUT_AWAY)
    return "\n".join(parts).lower()


def _unseen_templates() -> list[str]:
    return ([t for templates in _goal_templates() for t in templates["unseen_goal_first"]]
            + [t for ts in (*UNSEEN_WRAPPERS.values(), *UNSEEN_STEPS.values()) for t in ts])


def _check_rooms() -> None:
    """Every class has a seen phrase in every room it may be in (and, if it may be in
    any room, one that fits wherever it is); every reference point is known."""
    for c, info in CATALOG.items():
        for phrase in VOCABULARY[c]:
            relation_classes(phrase)  # raises for an unknown reference point
        rooms = [Room(r) for r in info.room_types] + [Room(None)]
        for room in rooms:
            if room.has(c) and not any(room.fits(p) for p in noun_table(c)[0]):
                raise AssertionError(f"class {c} has no seen phrase for room {room.room_type}")


def _check_pools() -> None:
    for c in CATALOG:
        noun_table(c)
    _check_rooms()
    seen_words = {w for c in CATALOG for p in noun_table(c)[0] for w in p.split()}
    for c, names in LOOSE_NAMES.items():
        for name in names:
            if not set(name.split()) <= seen_words:
                raise AssertionError(f"loose name {name!r} of {c} brings a new word")
    for t in _unseen_templates():
        if not any(m in t.lower() for m in UNSEEN_MARKERS):
            raise AssertionError(f"unseen-only template {t!r} has none of UNSEEN_MARKERS")
    seen = _seen_text()
    for term in UNSEEN_ONLY_TERMS:
        if re.search(rf"\b{re.escape(term)}\b", seen):
            raise AssertionError(f"unseen-only term {term!r} also occurs in the seen grammar")
    for phrase, classes in AMBIGUOUS_PHRASES.items():
        users = tuple(c for c in CATALOG if phrase in VOCABULARY[c])
        if users != classes:
            raise AssertionError(f"AMBIGUOUS_PHRASES[{phrase!r}] lists {classes}, used by {users}")
    owners: dict[str, str] = {}
    for c, phrases in VOCABULARY.items():
        for p in phrases:
            if p in owners and p not in AMBIGUOUS_PHRASES:
                raise AssertionError(f"phrase {p!r} names both {owners[p]} and {c}")
            owners[p] = c


_check_pools()

