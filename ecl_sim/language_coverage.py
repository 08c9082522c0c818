"""How much of real human ALFRED language the instruction grammar can produce.

The human set (``../shared/alfred_valid_seen_human.json``: 251 ALFRED valid_seen tasks,
each with its expert action sequence, crowd-written goal instructions, one refined
instruction and two paraphrases) is used **only for measuring**; nothing from it feeds
the grammar in :mod:`ecl_sim.language`.

For every human task whose task classes exist in the catalog, :func:`measure` rebuilds
the task and plan from the action sequence, generates grammar descriptions of it in
both pools (a seen and an unseen split), and compares:

* token / type coverage: the share of human content words (lower-cased, stop-words
  removed) that the grammar produces anywhere in its generated text;
* the most frequent human words it never produces;
* sentence shapes, via the small rule-based :func:`classify_shape`, human vs grammar;
* unsaid steps: how often a goal leaves out the state change or the slicing, human vs
  grammar;
* object phrases: for each task object a human names, whether ``object_phrases`` or
  ``LOOSE_NAMES`` produces the human's word (aligned by the heuristic in
  :func:`_object_mentions`).

Example:
    >>> path = human_set_path()
    >>> result = measure(path, samples_per_task=20) if path.exists() else None
"""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path

import numpy as np

from ecl_sim.catalog import CATALOG
from ecl_sim.language import (LOOSE_NAMES, describe, object_phrases, plural,
                              referring_details)

HUMAN_SET = "alfred_valid_seen_human.json"
SHAPES = ("imperative", "sequence", "gerund", "polite", "terse", "goal_first", "i_want", "other")
SOURCES = ("human", "refined", "paraphrase")  # crowd instructions; the set's refined/paraphrased

# A standard English stop-word list (function words only; content words are the rest).
STOP_WORDS = frozenset("""
a about above after again against all am an and any are as at be because been before being
below between both but by can could did do does doing don down during each few for from
further had has have having he her here hers him his how i if in into is it its itself just
me more most my no nor not now of off on once only onto or other our out over own same she
should so some such than that the their them then there these they this those through to
too under until up very was we were what when where which while who whom why will with would
you your inside
""".split())

# Verbs people start instructions with (for the shape classifier; independent of the grammar).
_VERBS = frozenset("""
put place set move take pick grab get bring carry drop toss throw lay store examine look
inspect check view turn switch hold heat warm cook microwave cool chill refrigerate freeze
clean wash rinse slice cut chop open close walk go find retrieve discard deliver transfer
return leave use make keep stick study observe read toast serve dispose remove locate
prepare wipe insert pour relocate gather organize shut pack dump stash fetch scrub
deposit scrutinize cleanse reheat
""".split())
_ADJECTIVE_VERBS = frozenset({"clean", "warm", "cool"})  # "clean mug in cabinet" is terse
_DETERMINERS = frozenset({"the", "a", "an", "two", "both", "it", "this", "that", "them", "some",
                          "one", "your", "up", "off", "down"})
_CLAUSE_OPENERS = frozenset({"and", "then", "to", "while", "after", "before", "first", "once",
                             ","})
_FINITE_MARKERS = frozenset({"should", "must", "needs", "need", "goes", "go", "belongs",
                             "belong", "has", "have", "is", "are", "be", "supposed"})

# Word stems that say a task's state change, or its slicing, in a goal (the device counts:
# "put it in the fridge for a while"); for the unsaid-step measure, independent of the grammar.
_STATE_SAID = {
    "pick_heat_then_place_in_recep": r"\b(heat|hot|warm|cook|microwav|toast|oven|stove|steam)",
    "pick_cool_then_place_in_recep": r"\b(cool|cold|chill|frozen|freez|refrigerat|fridge|ice|icy)",
    "pick_clean_then_place_in_recep": r"\b(clean|wash|rins|scrub|wet|sink|water|faucet|tap\b|"
                                      r"spotless|polish|basin)",
}
_SLICE_SAID = r"\b(slic|cut|chop|piece|half|halves|section|wedge|chunk|segment)"

# Words that describe or locate an object rather than name it (for aligning human nouns).
_NON_OBJECT_WORDS = frozenset("""
clean cleaned washed rinsed dirty wet cold chilled cooled cool heated warm warmed hot cooked
microwaved sliced cut chopped fresh freshly red yellow white black green blue brown purple
pink grey gray silver orange gold small large big tall little metal wooden plastic left
right top bottom front back side corner middle center near next edge end far behind beside
across room kitchen bathroom living two both one pair another second three all away ready
used order then also piece slice slices pieces half section
""".split())


def human_set_path() -> Path:
    """``<repo>/../shared/alfred_valid_seen_human.json`` (may not exist)."""
    return Path(__file__).resolve().parents[1].parent / "shared" / HUMAN_SET


def tokenize(text: str) -> list[str]:
    """Lower-cased content words: letters only, stop-words and single letters removed."""
    return [w for w in re.findall(r"[a-z]+", text.lower()) if len(w) > 1 and w not in STOP_WORDS]


# --------------------------------------------------------------------------------------
# Sentence shapes
# --------------------------------------------------------------------------------------

def _verb_form(word: str) -> str | None:
    """The base verb of ``word`` if it is a known verb or its -ing form."""
    if word in _VERBS:
        return word
    if _is_gerund(word):
        stem = word[:-3]
        for base in (stem, stem + "e", stem[:-1]):
            if base in _VERBS:
                return base
    return None


def _is_gerund(word: str) -> bool:
    return word.endswith("ing") and len(word) > 4 and word not in _VERBS


def _is_verb_at(words: list[str], i: int) -> bool:
    w, after = words[i], words[i + 1] if i + 1 < len(words) else ""
    if not _verb_form(w) or after == "of":  # "slice of apple" is a noun
        return False
    if w in _ADJECTIVE_VERBS:  # verb only when an object follows
        return after in _DETERMINERS
    return True


def classify_shape(sentence: str) -> str:
    """One of :data:`SHAPES`, by surface rules (first match wins):
    polite ("please", "could you"), i_want ("I need ..."), gerund ("Putting ...",
    "To put ..."), sequence (two clause-initial verbs: "wash it and put it ..."),
    imperative (starts with a verb), goal_first (subject first with a finite verb:
    "The mug should ..."), terse (no verb at all), other."""
    words = re.findall(r"[a-z']+|,", sentence.lower())
    if not words:
        return "other"
    text = " ".join(w for w in words if w != ",")
    if words[0] in ("please", "kindly") or "please" in words or \
            text.startswith(("could you", "can you", "would you", "will you")):
        return "polite"
    if text.startswith(("i want", "i need", "i'd like", "i would like", "we need",
                        "it would be great")):
        return "i_want"
    if (_is_gerund(words[0]) and _verb_form(words[0])) or \
            (words[0] == "to" and len(words) > 1 and _verb_form(words[1])):
        return "gerund"
    starts = [i for i in range(len(words))
              if (i == 0 or words[i - 1] in _CLAUSE_OPENERS) and _is_verb_at(words, i)]
    if len(starts) >= 2:
        return "sequence"
    if _is_verb_at(words, 0):
        return "imperative"
    if any(w in _FINITE_MARKERS for w in words[1:]):
        return "goal_first"
    if not starts:
        return "terse"
    return "other"


# --------------------------------------------------------------------------------------
# Human tasks -> (task, plan)
# --------------------------------------------------------------------------------------

_BY_LOWER = {name.lower(): name for name in CATALOG}
_KNIVES = ("Knife", "ButterKnife")


class SkipTask(ValueError):
    """A human task the catalog cannot express; the message says why."""


def _steps(action_sequence: str) -> list[tuple[str, list[str]]]:
    return [(m[1], [a.strip() for a in m[2].split(",") if a.strip()])
            for m in re.finditer(r"(\w+)\(([^)]*)\)", action_sequence)]


def _known(word: str, role: str) -> str:
    if word not in _BY_LOWER:
        raise SkipTask(f"{role} {word!r} not in catalog")
    return _BY_LOWER[word]


def parse_human_task(entry: dict) -> tuple[dict, list[dict]]:
    """The ALFRED task parameters and a plan in :mod:`ecl_sim.language`'s format, from a
    human-set entry's ``task_type`` and ``action_sequence``. Subgoals naming classes
    outside the catalog (a side table the object is fetched from) are dropped; unknown
    task classes raise :class:`SkipTask`."""
    tt, steps = entry["task_type"], _steps(entry["action_sequence"])
    names = _role_names(tt, steps)
    task = {"task_type": tt, "object_target": None, "parent_target": None,
            "mrecep_target": None, "toggle_target": None, "object_sliced": False}
    for role in ("object_target", "mrecep_target", "parent_target", "toggle_target"):
        if names.get(role):
            task[role] = _known(names[role], role)
    obj = task["object_target"]
    task["object_sliced"] = any(act == "SliceObject" and args and _BY_LOWER.get(args[0]) == obj
                                for act, args in steps) and CATALOG[obj].sliceable
    return task, _plan(steps, task)


def _role_names(tt: str, steps: list[tuple[str, list[str]]]) -> dict[str, str]:
    """The lower-case names of the task's classes, by role, read off the expert's steps."""
    puts = [args for act, args in steps if act == "PutObject" and len(args) == 2]
    pickups = [args[0] for act, args in steps if act == "PickupObject" and args]
    if tt == "look_at_obj_in_light":
        toggles = [args[0] for act, args in steps if act == "ToggleObject" and args]
        if not pickups or not toggles:
            raise SkipTask("no PickupObject/ToggleObject in action sequence")
        return {"object_target": pickups[-1], "toggle_target": toggles[-1]}
    if not puts:
        raise SkipTask("no PutObject in action sequence")
    if tt == "pick_and_place_with_movable_recep":
        obj, mrecep, parent = _movable_roles(puts)
        return {"object_target": obj, "mrecep_target": mrecep, "parent_target": parent}
    obj, parent = puts[-1]
    return {"object_target": obj, "parent_target": parent}


def _movable_roles(puts: list[list[str]]) -> tuple[str, str, str]:
    """(object, movable receptacle, parent) whichever order the expert used: the object
    is what went into a movable receptacle, the parent where that receptacle went."""
    moved = {a for a, _ in puts}

    def movable(name: str) -> bool:  # an unknown name that is moved later counts, so that
        # the skip reason names it as not in the catalog
        return CATALOG[_BY_LOWER[name]].movable_receptacle if name in _BY_LOWER else name in moved

    inner = [(a, b) for a, b in puts if movable(b)]
    if not inner:
        raise SkipTask("no object put into a movable receptacle")
    not_knives = [(a, b) for a, b in inner if _BY_LOWER.get(a) not in _KNIVES]
    obj, mrecep = (not_knives or inner)[-1]
    placed = [b for a, b in puts if a == mrecep]
    if not placed:
        raise SkipTask(f"movable receptacle {mrecep!r} is never placed")
    return obj, mrecep, placed[-1]


def _plan(steps: list[tuple[str, list[str]]], task: dict) -> list[dict]:
    obj, plan, sliced = task["object_target"], [], False
    for act, args in steps:
        if act == "Done":
            continue
        classes = [_BY_LOWER.get(a) for a in args] or [obj]  # "CoolObject()" means the object
        if None in classes:
            continue
        if sliced and act != "GotoLocation":
            classes = [CATALOG[obj].slices_into if c == obj else c for c in classes]
        sg = {"action": act, "target": classes[0]}
        if act == "PutObject":
            if len(classes) != 2:
                continue
            sg["receptacle"] = classes[1]
        plan.append(sg)
        sliced = sliced or (act == "SliceObject" and classes[0] == obj)
    return plan


# --------------------------------------------------------------------------------------
# Object phrases: which word did a human use for each task object?
# --------------------------------------------------------------------------------------

def _role_classes(task: dict) -> dict[str, tuple[str, ...]]:
    """Role -> classes whose phrases count as naming it (a slice may be named by its whole)."""
    obj = task["object_target"]
    roles = {"object": (CATALOG[obj].slices_into, obj) if task["object_sliced"] else (obj,)}
    for role in ("parent_target", "mrecep_target", "toggle_target"):
        if task[role]:
            roles[role.split("_")[0]] = (task[role],)
    return roles


def _phrase_forms(classes: tuple[str, ...]) -> list[str]:
    """Every name the grammar gives these classes in some room: their phrases and their
    looser names (:data:`ecl_sim.language.LOOSE_NAMES`, said where nothing else in the
    room goes by them), with plurals."""
    forms = set()
    for cls in classes:
        for p in object_phrases(cls, "valid_unseen") + list(LOOSE_NAMES.get(cls, ())):
            forms.update({p, plural(p) or p})
    return sorted(forms, key=len, reverse=True)


def _object_mentions(sentence: str, task: dict) -> list[tuple[str, str, bool]]:
    """[(class, human words, covered)] for the task objects the sentence names.

    A role is covered when some phrase of its class occurs in the sentence. When exactly
    one role is not covered, the sentence's remaining content words (less verbs,
    adjectives, colours, places, anything after "from") are taken as the human's name
    for it; with several uncovered roles the sentence is not aligned."""
    text = " " + " ".join(re.findall(r"[a-z]+", sentence.lower())) + " "
    found, uncovered = [], []
    for classes in _role_classes(task).values():
        hit = next((p for p in _phrase_forms(classes) if f" {p} " in text), None)
        if hit:
            found.append((classes[0], hit, True))
            text = text.replace(f" {hit} ", " ", 1)
        else:
            uncovered.append(classes[0])
    if len(uncovered) == 1:
        text = re.sub(r" from( \w+)+?(?= (to|on|in|into|onto|and)\b|\s*$)", " ", text)
        rest = [w for w in tokenize(text) if not _verb_form(w) and w not in _NON_OBJECT_WORDS]
        if rest:
            found.append((uncovered[0], " ".join(rest), False))
    return found


# --------------------------------------------------------------------------------------
# The measurement
# --------------------------------------------------------------------------------------

def _human_sentences(entry: dict) -> dict[str, list[str]]:
    return {"human": [s for s in entry["human_instructions"] if s.strip()],
            "refined": [entry["refined"]] if entry.get("refined") else [],
            "paraphrase": [s for s in entry.get("paraphrases", []) if s.strip()]}


def _unsaid(task: dict) -> list[str]:
    """Which of "state" / "slice" ``task`` has to say (for counting goals that do not)."""
    return ((["state"] if task["task_type"] in _STATE_SAID else [])
            + (["slice"] if task["object_sliced"] else []))


def _count_unsaid(counts: Counter, task: dict, goal: str) -> None:
    """Count ``goal`` under ("state", n) and ("state", unsaid), likewise "slice"."""
    low = goal.lower()
    for step in _unsaid(task):
        pattern = _STATE_SAID[task["task_type"]] if step == "state" else _SLICE_SAID
        counts[(step, "n")] += 1
        counts[(step, "unsaid")] += not re.search(pattern, low)


def _unsaid_rates(counts: Counter) -> dict[str, float]:
    return {step: round(counts[(step, "unsaid")] / counts[(step, "n")], 4)
            if counts[(step, "n")] else 0.0 for step in ("state", "slice")}


def _coverage(tokens: Counter, vocabulary: set[str]) -> tuple[float, float]:
    """(token coverage, type coverage) of ``tokens`` by ``vocabulary``."""
    total = sum(tokens.values())
    covered = sum(n for w, n in tokens.items() if w in vocabulary)
    return (covered / total if total else 0.0,
            sum(1 for w in tokens if w in vocabulary) / len(tokens) if tokens else 0.0)


def _distribution(shapes: Counter) -> dict[str, float]:
    total = sum(shapes.values()) or 1
    return {s: round(shapes[s] / total, 4) for s in SHAPES}


def _usable(entries: list[dict]) -> tuple[list[tuple[dict, dict, list[dict]]], Counter]:
    """[(entry, task, plan)] for the entries the catalog can express; skip reasons."""
    used, skipped = [], Counter()
    for entry in entries:
        try:
            used.append((entry, *parse_human_task(entry)))
        except SkipTask as e:
            skipped[str(e)] += 1
    return used, skipped


def _grammar_sample(used, samples_per_task: int, seed: int, details: bool = True,
                    conventions: bool = True) -> dict:
    """Words the grammar produces for these tasks: by pool, goal-only, and goal shapes.
    ``details``: with random referring attributes (:func:`referring_details`), as the
    parser's training text has them; ``conventions``: with the human conventions, as
    training text and demonstrations have them."""
    rng = np.random.default_rng(seed)
    vocab = {"seen": set(), "unseen": set(), "goal": set()}
    shapes, unsaid = Counter(), Counter()
    for _, task, plan in used:
        for pool, split in (("seen", "train"), ("unseen", "valid_unseen")):
            for _ in range(samples_per_task):
                extra = referring_details(task, rng) if details else None
                out = describe(task, plan, rng, split, details=extra, conventions=conventions)
                shapes[classify_shape(out["task_desc"])] += 1
                _count_unsaid(unsaid, task, out["task_desc"])
                goal = tokenize(out["task_desc"])
                vocab["goal"].update(goal)
                vocab[pool].update(goal, *(tokenize(s) for s in out["high_descs"]))
    return {"vocab": vocab, "all": vocab["seen"] | vocab["unseen"], "shapes": shapes,
            "unsaid": unsaid}


def _human_sample(used) -> dict:
    """Human content tokens by source, crowd sentence shapes, and object mentions."""
    tokens = {s: Counter() for s in SOURCES}
    shapes, covered, missing, unsaid = Counter(), Counter(), Counter(), Counter()
    for entry, task, _ in used:
        for source, sentences in _human_sentences(entry).items():
            for s in sentences:
                tokens[source].update(tokenize(s))
                if source != "human":
                    continue
                shapes[classify_shape(s)] += 1
                _count_unsaid(unsaid, task, s)
                for cls, words, ok in _object_mentions(s, task):
                    (covered if ok else missing)[(cls, words)] += 1
    return {"tokens": tokens, "shapes": shapes, "covered": covered, "missing": missing,
            "unsaid": unsaid}


def measure(human_path, samples_per_task: int = 20, seed: int = 0, details: bool = True,
            conventions: bool = True) -> dict:
    """Coverage of the human set by the grammar (plain JSON-able dict; see module doc).

    ``samples_per_task`` descriptions are generated per task in each pool (``train`` for
    seen, ``valid_unseen`` for unseen), all from one generator seeded with ``seed``, with
    random referring attributes (colours, materials, positions:
    :func:`ecl_sim.language.referring_details`, as the parser trains on; the set has
    no ground-truth colours to give); ``details=False`` measures the bare grammar;
    ``conventions=False`` measures it without the human conventions
    (:mod:`ecl_sim.language_conventions`), as the benchmark's instructions are phrased.
    Headline figures (``token_coverage``, ``type_coverage``, ``missing_words``) are for
    the crowd-written
    instructions; ``by_source`` repeats them for the refined instruction and the
    paraphrases; ``token_coverage_seen_pool`` counts only seen-split text;
    ``unsaid_human`` / ``unsaid_grammar`` are the shares of goals for heat / cool / clean
    tasks that never say the state change (``state``), and for sliced-object tasks that
    never say the slicing (``slice``)."""
    entries = json.loads(Path(human_path).read_text())
    used, skipped = _usable(entries)
    grammar = _grammar_sample(used, samples_per_task, seed, details, conventions)
    human = _human_sample(used)
    crowd, vocab = human["tokens"]["human"], grammar["all"]
    token_cov, type_cov = _coverage(crowd, vocab)
    n_cov, n_miss = sum(human["covered"].values()), sum(human["missing"].values())
    return {
        "tasks_total": len(entries),
        "tasks_used": len(used),
        "tasks_skipped": sum(skipped.values()),
        "skip_reasons": dict(skipped.most_common()),
        "samples_per_task": samples_per_task,
        "referring_details": details,
        "conventions": conventions,
        "human_tokens": sum(crowd.values()),
        "human_types": len(crowd),
        "token_coverage": round(token_cov, 4),
        "type_coverage": round(type_cov, 4),
        "goal_token_coverage": round(_coverage(crowd, grammar["vocab"]["goal"])[0], 4),
        "token_coverage_seen_pool": round(_coverage(crowd, grammar["vocab"]["seen"])[0], 4),
        "by_source": {s: dict(zip(("token_coverage", "type_coverage"),
                                  (round(x, 4) for x in _coverage(human["tokens"][s], vocab))))
                      for s in SOURCES},
        "missing_words": [[w, n] for w, n in Counter(
            {w: n for w, n in crowd.items() if w not in vocab}).most_common(50)],
        "shape_distribution_human": _distribution(human["shapes"]),
        "shape_distribution_grammar": _distribution(grammar["shapes"]),
        "unsaid_human": _unsaid_rates(human["unsaid"]),
        "unsaid_grammar": _unsaid_rates(grammar["unsaid"]),
        "object_phrase_coverage": {
            "mentions": n_cov + n_miss,
            "covered": n_cov,
            "rate": round(n_cov / (n_cov + n_miss), 4) if n_cov + n_miss else 0.0,
            "missing": [[c, w, n] for (c, w), n in human["missing"].most_common(40)],
            "covered_top": [[c, w, n] for (c, w), n in human["covered"].most_common(20)],
        },
    }


def format_report(result: dict) -> str:
    """The measurement as markdown tables."""
    oc = result["object_phrase_coverage"]
    lines = [
        "| measure | value |", "|---|---|",
        f"| tasks used / total | {result['tasks_used']} / {result['tasks_total']} |",
        f"| tasks skipped | {result['tasks_skipped']} |",
        f"| human content tokens (types) | {result['human_tokens']} ({result['human_types']}) |",
        f"| token coverage | {result['token_coverage']:.3f} |",
        f"| type coverage | {result['type_coverage']:.3f} |",
        f"| token coverage, goal text only | {result['goal_token_coverage']:.3f} |",
        f"| token coverage, seen pool only | {result['token_coverage_seen_pool']:.3f} |",
        *(f"| token / type coverage, {s} | {v['token_coverage']:.3f} / {v['type_coverage']:.3f} |"
          for s, v in result["by_source"].items()),
        f"| object-phrase coverage | {oc['rate']:.3f} ({oc['covered']} of {oc['mentions']}) |",
        *(f"| goals leaving the {k} unsaid, human / grammar | {result['unsaid_human'][k]:.3f} / "
          f"{result['unsaid_grammar'][k]:.3f} |" for k in ("state", "slice")),
        "", "| sentence shape | human | grammar |", "|---|---|---|",
        *(f"| {s} | {result['shape_distribution_human'][s]:.3f} | "
          f"{result['shape_distribution_grammar'][s]:.3f} |" for s in SHAPES),
        "", "| missing word | count |", "|---|---|",
        *(f"| {w} | {n} |" for w, n in result["missing_words"]),
        "", "| class | human words not produced | count |", "|---|---|---|",
        *(f"| {c} | {w} | {n} |" for c, w, n in oc["missing"]),
        "", "| skipped because | tasks |", "|---|---|",
        *(f"| {r} | {n} |" for r, n in result["skip_reasons"].items()),
    ]
    return "\n".join(lines) + "\n"
