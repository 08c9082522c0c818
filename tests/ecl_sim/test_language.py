"""Tests for the instruction generator (ecl_sim.language)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ecl_sim import language as L
from ecl_sim import language_lexicon as lexicon
from ecl_sim import language_templates as templates
from ecl_sim.catalog import CATALOG
from ecl_sim.task_types import task_type

# --- small plan builders (the real program templates live elsewhere) -------------------

_STATE_STEP = {"pick_heat_then_place_in_recep": ("Microwave", "HeatObject"),
               "pick_cool_then_place_in_recep": ("Fridge", "CoolObject"),
               "pick_clean_then_place_in_recep": ("SinkBasin", "CleanObject")}


def goto(t):
    return {"action": "GotoLocation", "target": t}


def pickup(t):
    return {"action": "PickupObject", "target": t}


def put(t, r):
    return {"action": "PutObject", "target": t, "receptacle": r}


def make_task(task_type, obj, parent=None, mrecep=None, toggle=None, sliced=False):
    return {"task_type": task_type, "object_target": obj, "parent_target": parent,
            "mrecep_target": mrecep, "toggle_target": toggle, "object_sliced": sliced}


def make_plan(task, source="CounterTop"):
    """An ALFRED-like expert plan for ``task``."""
    obj, parent, tt = task["object_target"], task["parent_target"], task["task_type"]
    plan = [goto(source)]
    if task["object_sliced"]:
        plan += [pickup("Knife"), goto("DiningTable"), {"action": "SliceObject", "target": obj},
                 put("Knife", "DiningTable")]
        obj = CATALOG[obj].slices_into
    plan.append(pickup(obj))
    if tt in _STATE_STEP:
        device, action = _STATE_STEP[tt]
        plan += [goto(device), {"action": action, "target": obj}]
    if tt == "look_at_obj_in_light":
        return plan + [goto(task["toggle_target"]),
                       {"action": "ToggleObject", "target": task["toggle_target"]}]
    if tt == "pick_and_place_with_movable_recep":
        plan += [goto(task["mrecep_target"]), put(obj, task["mrecep_target"]),
                 pickup(task["mrecep_target"])]
        obj = task["mrecep_target"]
    plan += [goto(parent), put(obj, parent)]
    if tt == "pick_two_obj_and_place":
        plan += [goto("DiningTable"), pickup(obj), goto(parent), put(obj, parent)]
    return plan


TASKS = {
    "pick_and_place_simple": dict(obj="Apple", parent="Fridge"),
    "pick_two_obj_and_place": dict(obj="Potato", parent="GarbageCan"),
    "look_at_obj_in_light": dict(obj="Tomato", toggle="DeskLamp"),
    "pick_clean_then_place_in_recep": dict(obj="Apple", parent="CounterTop"),
    "pick_heat_then_place_in_recep": dict(obj="Bread", parent="DiningTable"),
    "pick_cool_then_place_in_recep": dict(obj="Tomato", parent="Microwave"),
    "pick_and_place_with_movable_recep": dict(obj="Lettuce", parent="DiningTable", mrecep="Bowl"),
}


def word_in(phrase: str, text: str) -> bool:
    return re.search(rf"\b{re.escape(phrase)}\b", text, re.IGNORECASE) is not None


def mentions(text: str, classes) -> bool:
    forms = {f for c in classes for p in L.VOCABULARY[c] for f in (p, L.plural(p)) if f}
    return any(word_in(f, text) for f in forms)


@pytest.fixture
def no_typos(monkeypatch):
    monkeypatch.setattr(L, "TYPO_RATE", 0.0)


# --- determinism --------------------------------------------------------------------------

def test_same_seed_same_text_and_different_seeds_differ():
    for tt, kw in TASKS.items():
        task = make_task(tt, **kw)
        plan = make_plan(task)
        a = L.describe(task, plan, np.random.default_rng(7), "valid_unseen")
        b = L.describe(task, plan, np.random.default_rng(7), "valid_unseen")
        assert a == b
        outs = {L.describe(task, plan, np.random.default_rng(s))["task_desc"] for s in range(6)}
        assert len(outs) >= 4, outs


# --- every task type, sliced and not ------------------------------------------------------

@pytest.mark.parametrize("sliced", [False, True])
@pytest.mark.parametrize("task_type", L.TASK_TYPES)
def test_every_task_type_describes_goal_and_each_subgoal(task_type, sliced, no_typos):
    task = make_task(task_type, **TASKS[task_type], sliced=sliced)
    plan = make_plan(task)
    obj = task["object_target"]
    object_classes = (obj, CATALOG[obj].slices_into) if sliced else (obj,)
    rng = np.random.default_rng(3)
    for split in ("train", "test_unseen"):
        for _ in range(60):
            out = L.describe(task, plan, rng, split)
            assert set(out) == {"task_desc", "high_descs"}
            assert out["task_desc"].strip()
            assert len(out["high_descs"]) == len(plan)
            assert all(isinstance(s, str) and s.strip() for s in out["high_descs"])
            assert mentions(out["task_desc"], object_classes), out["task_desc"]
            assert "{" not in out["task_desc"] and "  " not in out["task_desc"]


def test_step_instructions_follow_the_subgoals(no_typos):
    task = make_task("pick_heat_then_place_in_recep", "Apple", "Fridge", sliced=True)
    plan = make_plan(task)
    rng = np.random.default_rng(0)
    outs = [L.describe(task, plan, rng)["high_descs"] for _ in range(100)]
    for steps in outs:
        for sg, text in zip(plan, steps):
            assert mentions(text, [sg["target"]]) or (
                sg["action"] == "PutObject" and mentions(text, [sg["receptacle"]])), (sg, text)
        assert any(word_in(w, steps[3]) for w in ("slice", "cut", "chop"))  # SliceObject
    put_in_fridge = [s[-1].lower() for s in outs]  # last step: Put(AppleSliced, Fridge)
    assert any("open" in s and "close" in s for s in put_in_fridge)
    assert any("open" not in s for s in put_in_fridge)
    # The pickup after walking to the counter sometimes says where the thing is.
    pickups = [s[1].lower() for s in outs]
    assert any(re.search(r"\b(on|off|from) the (counter|countertop|counter top|kitchen counter)", p)
               for p in pickups)


def test_less_common_subgoals(no_typos):
    task = make_task("pick_heat_then_place_in_recep", "Potato", "Fridge")
    plan = [goto("Fridge"), {"action": "OpenObject", "target": "Fridge"}, pickup("Potato"),
            {"action": "CloseObject", "target": "Fridge"}, goto("StoveBurner"),
            {"action": "ToggleObject", "target": "StoveBurner"},
            {"action": "HeatObject", "target": "Potato"},
            {"action": "ToggleObject", "target": "StoveBurner"},
            {"action": "SliceObject", "target": "Potato"}, goto("Fridge"), put("Potato", "Fridge")]
    rng = np.random.default_rng(6)
    outs = [L.describe(task, plan, rng)["high_descs"] for _ in range(80)]
    for steps in outs:
        assert "open" in steps[1].lower()
        assert re.search(r"\b(close|shut)", steps[3].lower())
        assert re.search(r"\bon\b", steps[5].lower()) and re.search(r"\boff\b", steps[7].lower())
        assert re.search(r"\b(stove|burner|stovetop)", steps[6].lower()) and "microwave" not in steps[6]
        assert word_in("potato", steps[8])
    # Picked up after opening the fridge: sometimes "take ... out of the fridge".
    assert any("out of the fridge" in s[2].lower() or "from the fridge" in s[2].lower() for s in outs)


def test_two_objects_are_plural(no_typos):
    task = make_task("pick_two_obj_and_place", "Knife", "Drawer")
    rng = np.random.default_rng(1)
    goals = [L.describe(task, make_plan(task), rng)["task_desc"] for _ in range(300)]
    plurals = [L.plural(p) for p in L.VOCABULARY["Knife"]]
    assert all(any(word_in(p, g) for p in plurals) for g in goals), goals
    for quantifier in ("two", "both", "a pair of"):
        assert any(word_in(quantifier, g) for g in goals), quantifier


def test_sliced_objects_and_state_synonyms(no_typos):
    rng = np.random.default_rng(2)

    def goals(task_type, obj, parent, sliced=False, n=400):
        task = make_task(task_type, obj, parent, sliced=sliced)
        return " ".join(L.describe(task, make_plan(task), rng)["task_desc"] for _ in range(n)).lower()

    heat = goals("pick_heat_then_place_in_recep", "Apple", "CounterTop", sliced=True)
    for form in ("slice of apple", "sliced apple", "apple slice"):
        assert form in heat
    for stem in ("heat", "warm", "cook", "microwave"):
        assert re.search(rf"\b{stem}", heat), stem
    cool = goals("pick_cool_then_place_in_recep", "Potato", "CounterTop")
    for stem in ("cool", "chill", "cold"):
        assert re.search(rf"\b{stem}", cool), stem
    clean = goals("pick_clean_then_place_in_recep", "Plate", "Cabinet")
    for stem in ("clean", "wash", "rins"):
        assert re.search(rf"\b{stem}", clean), stem


def test_goal_shapes_and_surface_vary(no_typos):
    task = make_task("pick_clean_then_place_in_recep", "Mug", "Cabinet")
    rng = np.random.default_rng(4)
    goals = [L.describe(task, make_plan(task), rng)["task_desc"] for _ in range(500)]
    text = "\n".join(goals).lower()
    for marker in ("could you", "please", ", then", "should", "i need", "i want"):
        assert marker in text, marker
    assert sum(g[0].isupper() for g in goals) > 0.6 * len(goals)
    assert any(g[0].islower() for g in goals)
    assert any(g.endswith(".") for g in goals) and any(g[-1].isalpha() for g in goals)


def test_details_add_colour_and_location(no_typos):
    task = make_task("pick_and_place_simple", "Apple", "Fridge")
    plan = make_plan(task, source="DiningTable")
    details = {"Apple": {"color": "red", "location": "CounterTop"}}
    rng = np.random.default_rng(5)
    with_detail = [L.describe(task, plan, rng, details=details) for _ in range(400)]
    coloured = sum("red apple" in o["task_desc"].lower() for o in with_detail) / 400
    assert 0.1 < coloured < L.DETAIL_RATE + 0.05
    assert any(re.search(r"red apple (on|off|from) the (counter|countertop|counter top|kitchen "
                         r"counter|island|kitchen island)", o["high_descs"][1].lower())
               for o in with_detail)
    plain = [L.describe(task, plan, rng)["task_desc"] for _ in range(200)]
    assert not any(word_in("red", g) for g in plain)


# --- the unseen-only pool ------------------------------------------------------------------

def _battery():
    """Tasks that between them use every class with unseen-only phrases."""
    tasks = []
    fixtures = [c for c, v in CATALOG.items() if v.kind == "fixture" and v.receptacle]
    for i, (name, c) in enumerate(CATALOG.items()):
        if c.kind == "small":
            parent = next(f for f in fixtures[i % len(fixtures):] + fixtures
                          if name in CATALOG[f].accepts)
            tasks.append(make_task("pick_and_place_simple", name, parent))
        elif c.kind == "fixture" and c.receptacle and c.accepts:
            tasks.append(make_task("pick_and_place_simple", c.accepts[0], name))
    tasks += [make_task("look_at_obj_in_light", "Vase", toggle=lamp) for lamp in ("DeskLamp", "FloorLamp")]
    tasks += [make_task(tt, food, "CounterTop", sliced=True)
              for tt in _STATE_STEP for food in ("Apple", "Bread", "Lettuce", "Potato", "Tomato")]
    tasks += [make_task("pick_and_place_with_movable_recep", "Apple", "DiningTable", mrecep=m)
              for m in ("Bowl", "Plate", "Pot")]
    tasks += [make_task("pick_two_obj_and_place", "Egg", "Fridge"),
              make_task("pick_heat_then_place_in_recep", "Potato", "Fridge")]
    return tasks


def _texts(split, samples, seed):
    rng = np.random.default_rng(seed)
    for task in _battery():
        plan = make_plan(task)
        for _ in range(samples):
            out = L.describe(task, plan, rng, split)
            yield " \n ".join([out["task_desc"], *out["high_descs"]]).lower()


def test_unseen_only_pool_never_in_seen_splits_and_present_in_unseen():
    longest_first = sorted(L.UNSEEN_ONLY_TERMS, key=len, reverse=True)
    pattern = re.compile("|".join(rf"\b{re.escape(t)}\b" for t in longest_first))
    seen_hits = [m.group() for split, seed in (("train", 0), ("valid_seen", 1), ("test_seen", 2))
                 for text in _texts(split, 25, seed) for m in pattern.finditer(text)]
    assert seen_hits == []
    unseen_found = {m.group() for text in _texts("valid_unseen", 60, 3) for m in pattern.finditer(text)}
    assert unseen_found == set(L.UNSEEN_ONLY_TERMS)


def test_object_phrases_pools():
    shared_total = unseen_total = 0
    for cls in CATALOG:
        seen = L.object_phrases(cls, "train")
        unseen = L.object_phrases(cls, "test_unseen")
        assert seen and set(seen) < set(unseen) or seen == unseen
        assert not set(unseen) - set(seen) & set(L.object_phrases(cls, "valid_seen"))
        assert set(unseen) == set(L.VOCABULARY[cls])
        shared_total += len(seen)
        unseen_total += len(unseen) - len(seen)
    assert 0.12 <= unseen_total / (shared_total + unseen_total) <= 0.25
    assert "refrigerator" in L.object_phrases("Fridge", "valid_unseen")
    assert "refrigerator" not in L.object_phrases("Fridge", "train")
    assert {"apple slice", "slice of apple", "sliced apple"} <= set(L.object_phrases("AppleSliced"))
    assert {"garbage can", "trash can", "bin"} <= set(L.object_phrases("GarbageCan"))


def test_vocabulary_names_each_phrase_once_except_declared_ambiguities():
    assert set(L.VOCABULARY) == set(CATALOG)
    owners: dict[str, list[str]] = {}
    for cls, phrases in L.VOCABULARY.items():
        for p in phrases:
            owners.setdefault(p, []).append(cls)
    shared = {p: tuple(cs) for p, cs in owners.items() if len(cs) > 1}
    assert shared == L.AMBIGUOUS_PHRASES


def test_plural_and_articles():
    assert L.plural("slice of apple") == "slices of apple"
    assert L.plural("knife") == "knives"
    assert L.plural("tomato") == "tomatoes"
    assert L.plural("glass") == "glasses"
    assert L.plural("bread") == "loaves of bread"
    assert L.plural("sliced bread") is None
    assert lexicon.indefinite("apple") == "an apple"
    assert lexicon.indefinite("bread") == "some bread"


# --- typos ---------------------------------------------------------------------------------

def test_typo_rate_and_form(monkeypatch):
    task = make_task("pick_cool_then_place_in_recep", "Apple", "CounterTop")
    plan = make_plan(task)

    def sentences():
        rng = np.random.default_rng(11)
        for _ in range(2000):
            out = L.describe(task, plan, rng)
            yield from [out["task_desc"], *out["high_descs"]]

    typed = list(sentences())
    monkeypatch.setattr(L, "TYPO_RATE", 0.0)
    clean = list(sentences())
    assert len(typed) == len(clean)
    changed = [(a, b) for a, b in zip(typed, clean) if a != b]
    rate = len(changed) / len(clean)
    assert 0.015 <= rate <= 0.04, rate
    for a, b in changed:  # one swap, drop or duplicate inside one word
        wa, wb = a.split(), b.split()
        assert len(wa) == len(wb)
        diff = [(x, y) for x, y in zip(wa, wb) if x != y]
        assert len(diff) == 1
        x, y = diff[0]
        assert abs(len(x) - len(y)) <= 1 and x[0] == y[0]


# --- errors --------------------------------------------------------------------------------

def _ok():
    task = make_task("pick_and_place_simple", "Apple", "Fridge")
    return task, make_plan(task)


@pytest.mark.parametrize("change, field", [
    (lambda t, p: t.update(task_type="juggle"), "task_type"),
    (lambda t, p: t.update(object_target="Banana"), "object_target"),
    (lambda t, p: t.update(parent_target="Sofa"), "parent_target"),
    (lambda t, p: t.update(parent_target=None), "parent_target"),
    (lambda t, p: t.update(task_type="pick_and_place_with_movable_recep"), "mrecep_target"),
    (lambda t, p: t.update(task_type="look_at_obj_in_light"), "toggle_target"),
    (lambda t, p: t.update(object_target="Egg", object_sliced=True), "object_sliced"),
    (lambda t, p: p[1].update(target="Banana"), r"plan\[1\]\.target"),
    (lambda t, p: p[0].update(action="Teleport"), r"plan\[0\]\.action"),
    (lambda t, p: p[-1].update(receptacle="Sofa"), r"plan\[3\]\.receptacle"),
])
def test_bad_input_raises_value_error_naming_the_field(change, field):
    task, plan = _ok()
    change(task, plan)
    with pytest.raises(ValueError, match=rf"^{field}\b"):
        L.describe(task, plan, np.random.default_rng(0))


def test_bad_split_and_details():
    task, plan = _ok()
    with pytest.raises(ValueError, match=r"^split\b"):
        L.describe(task, plan, np.random.default_rng(0), split="unseen")
    with pytest.raises(ValueError, match=r"^details\[Apple\]\.location\b"):
        L.describe(task, plan, np.random.default_rng(0), details={"Apple": {"location": "Moon"}})
    with pytest.raises(ValueError, match=r"^split\b"):
        L.object_phrases("Apple", "dev")
    with pytest.raises(ValueError, match=r"^cls\b"):
        L.object_phrases("Banana")


# --- gaps the human set showed (our own phrasings, seen pool) -----------------------------

def _goals(task, n=300, split="train", details=None):
    from ecl_sim.programs import build_program
    plan = build_program(task, knife="Knife")
    rng = np.random.default_rng(11)
    return [L.describe(task, plan, rng, split=split, details=details)["task_desc"].lower()
            for _ in range(n)]


def test_state_goals_always_say_the_state():
    """Every template of the state family carries the state (no "the mug needs to be put
    in the cabinet" for a clean-then-place task)."""
    family = task_type("pick_heat_then_place_in_recep").language.templates
    for shape, ts in family.items():
        for t in ts:
            assert "st_" in t, (shape, t)


def test_two_objects_may_be_a_bare_plural():
    task = {"task_type": "pick_two_obj_and_place", "object_target": "SprayBottle",
            "parent_target": "Cabinet", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    goals = _goals(task)
    bare = [g for g in goals if "spray bottles" in g and not any(
        q in g for q in ("two", "both", "pair", "2"))]
    assert bare, "no bare plural ('the spray bottles') among the goals"


def test_from_a_to_b_shapes_name_the_source_first():
    task = {"task_type": "pick_and_place_simple", "object_target": "Candle",
            "parent_target": "Toilet", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    goals = _goals(task, details={"Candle": {"location": "CounterTop"}})
    from_to = [g for g in goals if re.search(r"from (the )?(\w+ )?(counter|countertop|counter top|"
                                             r"kitchen counter|island|kitchen island) to", g)]
    assert len(from_to) >= 5


def test_referring_details_are_deterministic_and_drawn_from_the_attribute_lists():
    task = {"task_type": "pick_and_place_with_movable_recep", "object_target": "Fork",
            "parent_target": "DiningTable", "mrecep_target": "Mug", "toggle_target": None,
            "object_sliced": False}
    a = L.referring_details(task, np.random.default_rng(3), location="Drawer", rate=1.0)
    assert a == L.referring_details(task, np.random.default_rng(3), location="Drawer", rate=1.0)
    assert a["Fork"]["color"] in L.OBJECT_ATTRIBUTES and a["Fork"]["location"] == "Drawer"
    assert a["Mug"]["color"] in L.OBJECT_ATTRIBUTES
    assert a["DiningTable"]["color"] in L.PLACE_ATTRIBUTES
    assert L.referring_details(task, np.random.default_rng(3), rate=0.0) == {}
    goals = _goals({**task}, n=200, details=a)
    assert any(a["DiningTable"]["color"] + " " in g for g in goals)
    assert any(a["Fork"]["color"] + " " in g for g in goals)


def test_cabinet_under_the_sink_and_slice_chunks_are_seen_phrases():
    assert "cabinet under the sink" in L.object_phrases("Cabinet", "train")
    assert "chunk of apple" in L.object_phrases("AppleSliced", "train")
    assert "apple piece" not in L.object_phrases("AppleSliced", "train")


def test_shared_phrases_are_mostly_traded_for_distinct_ones():
    """"lamp" / "light" name both lamps; the grammar mostly says which one ("desk lamp")."""
    task = make_task("look_at_obj_in_light", "Candle", toggle="DeskLamp")
    goals = _goals(task, n=300)
    says_which = [word_in("desk lamp", g) or word_in("table lamp", g) for g in goals]
    distinct = [g for g, w in zip(goals, says_which) if w]
    bare = [g for g, w in zip(goals, says_which) if not w and re.search(r"\b(lamp|light)\b", g)]
    assert distinct and bare, "both the distinct and the shared phrase should occur"
    assert len(distinct) > 2 * len(bare)
    assert L.AMBIGUOUS_AVOID < 1.0


def test_receptacles_are_sometimes_placed_by_a_landmark(no_typos):
    task = make_task("pick_and_place_simple", "Apple", "DiningTable")
    goals = _goals(task, n=400)
    relation = "|".join(re.escape(r) for r in templates.LANDMARK_RELATIONS)
    placed = [g for g in goals if re.search(rf"table ({relation}) the ", g)]
    assert placed, "no 'table next to the ...' among the goals"
    assert len(placed) < 0.3 * len(goals)
    # the landmark is never one of the task's own classes
    assert not any(re.search(rf"({relation}) the (\w+ )?(apple|table)\b", g)
                   for g in placed)


def test_gaps_the_human_set_showed_are_covered_in_the_seen_pool():
    assert "toilet paper dispenser" in L.object_phrases("ToiletPaperHanger", "train")
    assert "drawer under the sink" in L.object_phrases("Drawer", "train")
    assert "spotless" in lexicon.STATE_ADJ["clean"] and "frozen" in lexicon.STATE_ADJ["cool"]
    task = make_task("pick_and_place_simple", "ToiletPaper", "ToiletPaperHanger")
    assert any(g.startswith("hang ") for g in _goals(task, n=300))


# --- what people leave unsaid, and looser names ------------------------------------------

_COOL_WORDS = r"\b(cool|chill|cold|frozen|ice cold|fridge)"  # "put it in the fridge for a while"


def test_goals_sometimes_leave_the_state_change_unsaid_but_the_steps_say_it(monkeypatch,
                                                                            no_typos):
    task = make_task("pick_cool_then_place_in_recep", "Egg", "CounterTop")
    plan = make_plan(task)
    rng = np.random.default_rng(12)
    outs = [L.describe(task, plan, rng) for _ in range(1000)]
    unsaid = [o for o in outs if not re.search(_COOL_WORDS, o["task_desc"].lower())]
    assert 0.5 * L.UNSAID_STATE_RATE < len(unsaid) / len(outs) < 2 * L.UNSAID_STATE_RATE
    assert all(mentions(o["task_desc"], ["Egg"]) and mentions(o["task_desc"], ["CounterTop"])
               for o in unsaid)
    cool_step = plan.index({"action": "CoolObject", "target": "Egg"})
    assert all(re.search(r"\b(cool|chill|fridge)", o["high_descs"][cool_step].lower())
               for o in unsaid)
    monkeypatch.setattr(L, "UNSAID_STATE_RATE", 0.0)
    assert all(re.search(_COOL_WORDS, L.describe(task, plan, rng)["task_desc"].lower())
               for _ in range(300))


def test_sliced_goals_sometimes_name_the_whole(no_typos):
    task = make_task("pick_and_place_simple", "Tomato", "Fridge", sliced=True)
    plan = make_plan(task)
    rng = np.random.default_rng(13)
    goals = [L.describe(task, plan, rng)["task_desc"].lower() for _ in range(1000)]
    slice_words = r"\b(slice|sliced|slices|piece|chunk|section|cut|pieces|chunks|sections)\b"
    whole = [g for g in goals if not re.search(slice_words, g)]
    assert 0.5 * L.UNSAID_SLICE_RATE < len(whole) / len(goals) < 2 * L.UNSAID_SLICE_RATE
    assert all(word_in("tomato", g) or word_in("tomatoes", g) for g in whole)


def _names(task, scene, n=600, seed=14):
    plan = make_plan(task)
    rng = np.random.default_rng(seed)
    return [" ".join([o["task_desc"], *o["high_descs"]]).lower()
            for o in (L.describe(task, plan, rng, scene=scene) for _ in range(n))]


def test_a_loose_name_is_used_only_where_nothing_else_in_the_room_has_it(no_typos):
    kitchen = ["CounterTop", "Cabinet", "SinkBasin", "StoveBurner", "Fridge"]
    mug = make_task("pick_and_place_simple", "Mug", "Cabinet")
    no_cups = _names(mug, {"room_type": "kitchen", "classes": kitchen + ["Mug"]})
    said_cup = [t for t in no_cups if word_in("cup", t)]
    assert 0.05 < len(said_cup) / len(no_cups) < 0.3
    assert not any(word_in("cup", t) for t in _names(mug, {"room_type": "kitchen",
                                                          "classes": kitchen + ["Mug", "Cup"]}))
    assert not any(word_in("cup", t) for t in _names(mug, None))  # a kitchen may hold cups
    ladle = make_task("pick_and_place_simple", "Ladle", "Drawer")
    assert any(word_in("spoon", t) for t in _names(ladle, {"room_type": "kitchen",
                                                          "classes": kitchen + ["Ladle"]}))
    spray = make_task("pick_and_place_simple", "SprayBottle", "Toilet")
    bath = ["CounterTop", "Toilet", "SinkBasin", "Cabinet"]
    def loose_bottle(t):
        return word_in("bottle", re.sub(r"\b((spray|soap|wine) bottle|bottle of \w+)", "", t))

    assert any(loose_bottle(t)
               for t in _names(spray, {"room_type": "bathroom", "classes": bath + ["SprayBottle"]}))
    assert not any(loose_bottle(t)
                   for t in _names(spray, {"room_type": "bathroom",
                                           "classes": bath + ["SprayBottle", "SoapBottle"]}))
    # loose names bring no new word: all are words of seen phrases
    seen_words = {w for c in CATALOG for p in L.object_phrases(c) for w in p.split()}
    assert all(set(n.split()) <= seen_words for ns in L.LOOSE_NAMES.values() for n in ns)
