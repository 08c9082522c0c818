"""Realising one description: the words of a goal and its steps drawn from the lexicon
(:mod:`ecl_sim.language_lexicon`), the templates (:mod:`ecl_sim.language_templates`) and
the task type's goal wording (:mod:`ecl_sim.task_types`), with the caller's generator.
:mod:`ecl_sim.language` validates the input and finishes the text.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np

from ecl_sim.catalog import CATALOG
from ecl_sim import language_conventions as conv
from ecl_sim.language_lexicon import (AMBIGUOUS_PHRASES, LOOSE_NAMES, NAMED_BY, STATE_ADJ,
                                      UNSEEN_ADJ, UNSEEN_VERBS, VERBS, indefinite, inflect, ing,
                                      noun_table, plural)
from ecl_sim.language_rooms import ROOM_WORDS, Room, relation_classes
from ecl_sim.language_templates import (AT_PREP_OVERRIDES, AT_PREPS, CLAUSES, DOORLESS,
                                        GERUND_WRAPPERS, HOLDERS, I_WANT_WRAPPERS, IN_RECEPTACLES,
                                        JOIN2, JOIN3, LANDMARK_RELATIONS, LANDMARKS, LIGHT, NAV,
                                        POLITE, PREP_OVERRIDES, PREPS, SHAPE_WEIGHTS,
                                        SIDE_RELATIONS, SIDES, STACKED, STEP_PREFIX, STEPS,
                                        UNSEEN_STEPS, UNSEEN_TEMPLATE_RATE, UNSEEN_WRAPPERS,
                                        VERTICAL_RELATIONS, WITH_OBJ)
from ecl_sim.task_types import GoalLanguage, task_type


@dataclass(frozen=True)
class Rates:
    """How often the grammar takes each liberty (the values are :mod:`ecl_sim.language`'s
    ``DETAIL_RATE``, ``AMBIGUOUS_AVOID``, ``LANDMARK_RATE``, ``UNSAID_STATE_RATE``,
    ``UNSAID_SLICE_RATE``, ``ROOM_WORD_KEEP`` and ``LOOSE_RATE``)."""

    detail: float
    ambiguous_avoid: float
    landmark: float
    unsaid_state: float
    unsaid_slice: float
    room_word_keep: float
    loose: float


@dataclass(frozen=True)
class LanguageTask:
    """The task reduced to what language needs (classes are catalog names)."""

    task_type: str
    obj: str               # the object as placed: a slice class when sliced
    whole: str | None      # the whole it was sliced from, if sliced
    parent: str | None
    mrecep: str | None
    toggle: str | None

    @property
    def two(self) -> bool:
        return task_type(self.task_type).objects > 1

    @property
    def state(self) -> str | None:
        change = task_type(self.task_type).state_change
        return change.word if change else None



# --------------------------------------------------------------------------------------
# Realisation
# --------------------------------------------------------------------------------------

def pick_one(rng: np.random.Generator, options):
    return options[int(rng.random() * len(options))]


def _weighted(rng: np.random.Generator, pairs):
    u, acc = rng.random() * sum(w for _, w in pairs), 0.0
    for value, w in pairs:
        acc += w
        if u < acc:
            return value
    return pairs[-1][0]


def _loose_names(cls: str, room: Room) -> tuple[str, ...]:
    """The looser names of ``cls`` that name nothing else the room has (or may have)."""
    return tuple(w for w in LOOSE_NAMES.get(cls, ())
                 if not any(room.has(other) for other in NAMED_BY[w] if other != cls))


def _for_doors(templates: tuple[str, ...], cls: str) -> tuple[str, ...]:
    """``templates`` less those that speak of a door, for a class without one (a drawer)."""
    if cls not in DOORLESS:
        return templates
    return tuple(t for t in templates if not re.search(r"\bdoor\b", t)) or templates


def _prep_kind(cls: str) -> str:
    return "in" if cls in IN_RECEPTACLES else "on"


def _first_verb_ing(template: str) -> str:
    """Inflect a template's first word: "{put} ..." -> "{put_ing} ...", "turn x" -> "turning x"."""
    m = re.match(r"\{(\w+)\}", template)
    if m:
        return "{" + m.group(1) + "_ing}" + template[m.end():]
    first, _, rest = template.partition(" ")
    return ing(first) + (" " + rest if rest else "")


class _Slots(dict):
    """A format_map mapping that asks the realiser for each slot the first time it is used."""

    def __init__(self, realiser: "Realiser", fixed: dict):
        super().__init__(fixed)
        self.realiser = realiser

    def __missing__(self, key: str) -> str:
        value = self.realiser.slot(key, self)
        self[key] = value
        return value


class Realiser:
    """Draws the words of one description. Noun choices are fixed per description so the
    goal and the steps call each thing the same way. ``conventions``: also take the
    liberties of :mod:`ecl_sim.language_conventions` (they draw only then)."""

    def __init__(self, task: LanguageTask, plan: list[dict], rng: np.random.Generator,
                 unseen: bool, details: dict, room: Room, rates: Rates,
                 conventions: bool = False):
        self.task, self.plan, self.rng, self.unseen = task, plan, rng, unseen
        self.details, self.room, self.rates = details, room, rates
        self.conventions = conventions
        self._nouns: dict[str, str] = {}
        self._detail: dict[str, tuple[str | None, str | None]] = {}
        self.source = self._source()
        self.knife = next((sg["target"] for sg in plan if sg["action"] == "PickupObject"
                           and sg["target"] in ("Knife", "ButterKnife")), "Knife")
        self.device = self._devices()
        self._slot_table = self._build_slot_table()

    # --- what the plan tells us ----------------------------------------------------------
    def _source(self) -> str | None:
        """Where the task's object is picked up, from the plan (the Goto before its Pickup)."""
        place = None
        for sg in self.plan:
            if sg["action"] == "GotoLocation":
                place = sg["target"]
            elif sg["action"] == "PickupObject" and sg["target"] in (self.task.obj,
                                                                      self.task.whole):
                usable = place and place != sg["target"] and CATALOG[place].receptacle
                return place if usable else None
        return None

    def _devices(self) -> dict[str, str]:
        """The appliance used for each state change: the fixture visited before it."""
        devices = {"heat": "Microwave", "cool": "Fridge", "clean": "SinkBasin"}
        place = None
        for sg in self.plan:
            if sg["action"] == "GotoLocation":
                place = sg["target"]
            state = {"HeatObject": "heat", "CoolObject": "cool", "CleanObject": "clean"}.get(
                sg["action"])
            if state and place and CATALOG[place].kind == "fixture":
                devices[state] = place
        return devices

    # --- lexical choice ------------------------------------------------------------------
    def options(self, table: dict, key: str, unseen_table: dict | None = None) -> tuple:
        extra = unseen_table.get(key, ()) if (self.unseen and unseen_table) else ()
        return tuple(table[key]) + tuple(extra)

    def verb(self, meaning: str) -> str:
        options = self.options(VERBS, meaning, UNSEEN_VERBS)
        if meaning == "heat" and self.device["heat"] != "Microwave":
            options = tuple(v for v in options if v != "microwave")
        return pick_one(self.rng, options)

    def noun(self, cls: str) -> str:
        """The phrase for ``cls`` in this description (countable where it may be plural)."""
        if cls not in self._nouns and self.conventions:
            habit = self._habitual(cls)
            if habit is not None:
                self._nouns[cls] = habit
        if cls not in self._nouns:
            shared, unseen = noun_table(cls)
            options = shared + unseen if self.unseen else shared
            options = tuple(p for p in options if self.room.fits(p)) or options
            if self.task.two and cls == self.task.obj:
                options = tuple(p for p in options if plural(p)) or options
            loose = _loose_names(cls, self.room)
            if loose and self.rng.random() < self.rates.loose:
                self._nouns[cls] = pick_one(self.rng, loose)
            else:
                phrase = self._plain(pick_one(self.rng, options), options)
                self._nouns[cls] = self._distinct(phrase, options)
        return self._nouns[cls]

    def _task_classes(self) -> set[str]:
        t = self.task
        return {c for c in (t.obj, t.whole, t.parent, t.mrecep, t.toggle) if c is not None}

    def _habitual(self, cls: str) -> str | None:
        """A name from habit (:mod:`ecl_sim.language_conventions`), or None: "the spoon"
        for a ladle whatever the room holds; "the sink" for a bathroom's counter."""
        classes = self._task_classes()
        names = conv.habitual_names(cls, classes)
        if names and self.rng.random() < conv.HABIT_RATE:
            return pick_one(self.rng, names)
        if (cls == "CounterTop" and self.room.room_type == "bathroom"
                and self.room.has("SinkBasin") and "SinkBasin" not in classes
                and self.source != "SinkBasin" and self.rng.random() < conv.SINK_COUNTER_RATE):
            return "sink"
        return None

    def _plain(self, phrase: str, options: tuple[str, ...]) -> str:
        """Mostly trade a phrase that names the room ("the kitchen counter", "the island")
        for a plain one: people seldom say which room they are in (:data:`ROOM_WORD_KEEP`)."""
        names_room = set(phrase.split()) & set(ROOM_WORDS)
        if not names_room or self.rng.random() < self.rates.room_word_keep:
            return phrase
        plain = tuple(p for p in options if not set(p.split()) & set(ROOM_WORDS))
        return pick_one(self.rng, plain) if plain else phrase

    def _distinct(self, phrase: str, options: tuple[str, ...]) -> str:
        """Mostly trade a phrase two classes share ("lamp") for one naming only ``cls``."""
        if phrase not in AMBIGUOUS_PHRASES or self.rng.random() >= self.rates.ambiguous_avoid:
            return phrase
        distinct = tuple(p for p in options if p not in AMBIGUOUS_PHRASES)
        return pick_one(self.rng, distinct) if distinct else phrase

    def detail(self, cls: str) -> tuple[str | None, str | None]:
        """(colour, location class) to refer to ``cls`` by, decided once per description."""
        if cls not in self._detail:
            d = self.details.get(cls)
            if d is None and cls == self.task.obj and self.task.whole:
                d = self.details.get(self.task.whole)
            use = bool(d) and self.rng.random() < self.rates.detail
            colour = d.get("color") if use else None
            if colour is not None and not self.room.fits(colour):
                colour = None  # "the kitchen drawer" in a bathroom
            self._detail[cls] = (colour, d.get("location") if use else None)
        return self._detail[cls]

    # --- noun phrases --------------------------------------------------------------------
    def bare(self, cls: str, plural_form: bool = False) -> str:
        colour, _ = self.detail(cls)
        noun = self.noun(cls)
        if plural_form:
            noun = plural(noun) or noun
        return f"{colour} {noun}" if colour else noun

    def np(self, cls: str, definite: bool, adj: str = "", two: bool = False) -> str:
        """"the red mug", "a clean mug", "both apples", "a pair of heated apples"."""
        words = " ".join(w for w in (adj, self.bare(cls, plural_form=two)) if w)
        if two:
            quant = ("the two", "both", "both of the", "the two", "the") if definite else \
                ("two", "two", "a pair of", "2", "")
            return f"{pick_one(self.rng, quant)} {words}".strip()
        return "the " + words if definite else indefinite(words)

    def the_place(self, cls: str) -> str:
        colour = self.detail(cls)[0] if CATALOG[cls].kind == "fixture" else None
        return "the " + (f"{colour} " if colour else "") + self.noun(cls)

    def landmark(self, cls: str) -> str:
        """Sometimes " next to the sink": a fixture near ``cls`` that is none of the task's
        classes (so the parser learns that the first noun is the receptacle) and that the
        room has (or, with no scene, may have)."""
        if self.rng.random() >= self.rates.landmark:
            return ""
        t = self.task
        taken = {t.obj, t.whole, t.parent, t.mrecep, t.toggle, self.source}
        if self.conventions:  # no "the sink next to the sink", "cabinet under the sink by
            # the sink" (the base grammar keeps them: the benchmark's text is frozen)
            taken.update(relation_classes(self.noun(cls)))
            if self._nouns.get("CounterTop") == "sink":
                taken.add("SinkBasin")
        options = [c for c in LANDMARKS if c not in taken and self.room.has(c)]
        if not options:
            return ""
        relation = pick_one(self.rng, LANDMARK_RELATIONS)
        mark = pick_one(self.rng, options)
        if relation in VERTICAL_RELATIONS and (cls, mark) not in STACKED:
            relation = pick_one(self.rng, SIDE_RELATIONS)  # no "the counter above the tub"
        return f" {relation} {self.the_place(mark)}"

    def place_phrase(self, cls: str | None, lead: str) -> str:
        """"from the counter" (lead="from") or "on the counter" (lead="at"); "" if unknown."""
        if cls is None:
            return ""
        if lead == "at":
            lead = "in" if _prep_kind(cls) == "in" else pick_one(self.rng, ("on", "on", "off"))
        return f"{lead} {self.the_place(cls)}"

    def prep(self, cls: str, n: int = 4) -> str:
        return pick_one(self.rng, PREP_OVERRIDES.get(cls, PREPS[_prep_kind(cls)])[:n])

    def light_phrases(self) -> tuple[str, ...]:
        """LIGHT, less "by the light of the light" when the lamp is called "light"."""
        if self.noun(self.task.toggle) != "light":
            return LIGHT
        return tuple(p for p in LIGHT if "light" not in p)

    def src_class(self) -> str | None:
        """Where the goal may say the object comes from (never its destination)."""
        _, loc = self.detail(self.task.obj)
        src = loc or self.source
        return None if src in (self.task.parent, self.task.mrecep) else src

    # --- slots ---------------------------------------------------------------------------
    def _build_slot_table(self) -> dict:
        """Slot name -> function of the sentence's slots (so slots can build on slots)."""
        t, rng, two = self.task, self.rng, self.task.two
        in_it = {"in": "in it", "on": "on it"}
        return {
            "obj": lambda s: self.bare(t.obj, plural_form=two),
            "objs": lambda s: self.bare(t.obj, plural_form=True),
            "a_obj": lambda s: self.np(t.obj, False, two=two),
            "the_obj": lambda s: self.np(t.obj, True, two=two),
            "st_obj": lambda s: " ".join(w for w in ("two" if two else "", s["st_adj"],
                                                     self.bare(t.obj, plural_form=two)) if w),
            "a_st_obj": lambda s: self.np(t.obj, False, s["st_adj"], two),
            "the_st_obj": lambda s: self.np(t.obj, True, s["st_adj"], two),
            "st_adj": lambda s: pick_one(rng, self.options(STATE_ADJ, t.state, UNSEEN_ADJ))
            if t.state else "",
            "st_where": lambda s: pick_one(rng, ("", "in " + self.the_place(self.device[t.state]))),
            "st_device": lambda s: self.the_place(self.device[t.state]),
            "st_prep": lambda s: self.prep(self.device[t.state], n=3),
            "it": lambda s: "them" if two else "it",
            "is": lambda s: "are" if two else "is",
            "s": lambda s: "" if two else "s",
            "es": lambda s: "" if two else "es",
            "es_m": lambda s: "es",
            "recep": lambda s: self.noun(t.parent),
            "the_recep": lambda s: self.the_place(t.parent) + self.landmark(t.parent),
            "a_recep": lambda s: indefinite(self.noun(t.parent), mass_article="the"),
            "prep": lambda s: self.prep(t.parent),
            "at": lambda s: pick_one(rng, AT_PREP_OVERRIDES.get(
                t.parent, AT_PREPS[_prep_kind(t.parent)])),
            "in_it": lambda s: in_it[_prep_kind(t.parent)],
            "mrecep": lambda s: self.bare(t.mrecep),
            "the_mrecep": lambda s: self.np(t.mrecep, True),
            "a_mrecep": lambda s: self.np(t.mrecep, False),
            "mprep": lambda s: self.prep(t.mrecep, n=3),
            "in_it_m": lambda s: in_it[_prep_kind(t.mrecep)],
            "with_obj": lambda s: self.fill(pick_one(rng, WITH_OBJ), s),
            "lamp": lambda s: self.noun(t.toggle),
            "the_lamp": lambda s: self.the_place(t.toggle),
            "light": lambda s: self.fill(pick_one(rng, self.light_phrases()), s),
            "the_whole": lambda s: self.np(t.whole or t.obj, True),
            "the_knife": lambda s: self.the_place(self.knife),
            "a_knife": lambda s: indefinite(self.noun(self.knife)),
            "src": lambda s: self.place_phrase(self.src_class(), "from"),
            "src_bare": lambda s: f"from {self.noun(self.src_class())}" if self.src_class()
            else "",
        }

    def slot(self, key: str, slots: _Slots) -> str:
        if key in self._slot_table:
            return self._slot_table[key](slots)
        base, form = key, ""
        for suffix in ("_ing", "_pp"):
            if key.endswith(suffix):
                base, form = key[: -len(suffix)], suffix[1:]
        if base == "st_verb":
            return inflect(self.verb(self.task.state), form)
        if base in VERBS:
            return inflect(self.verb(base), form)
        raise KeyError(f"template slot {{{key}}} is not defined")

    def fill(self, template: str, slots: _Slots | None = None, **fixed) -> str:
        if slots is None:
            slots = _Slots(self, fixed)
        else:
            slots.update(fixed)
        return template.format_map(slots)

    # --- goal ----------------------------------------------------------------------------
    def goal(self) -> tuple[str, str]:
        """(goal sentence without final punctuation, the shape it was drawn as); now and
        then it leaves out a step, as people do (:data:`UNSAID_STATE_RATE`,
        :data:`UNSAID_SLICE_RATE`)."""
        said = self._said_task()
        if said is self.task:
            return self._conventional_goal()
        full, self.task = self.task, said
        self._slot_table = self._build_slot_table()
        try:
            return self._conventional_goal()
        finally:
            self.task = full
            self._slot_table = self._build_slot_table()

    def _said_task(self) -> LanguageTask:
        """The task as the goal will say it: sometimes without its state change (a
        plain place task) or with the whole where the slice is meant."""
        t = self.task
        if t.state and self.rng.random() < self.rates.unsaid_state:
            t = replace(t, task_type="pick_and_place_simple")
        if t.whole and self.rng.random() < self.rates.unsaid_slice:
            t = replace(t, obj=t.whole, whole=None)
        return t

    def _conventional_goal(self) -> tuple[str, str]:
        """:meth:`_goal`, and with conventions now and then "put the plate away" for a
        cabinet, or "under the sink" for the cabinet below it."""
        if not self.conventions:
            return self._goal()
        t = self.task
        if conv.put_away_fits(t.task_type, t.parent) and self.rng.random() < conv.PUT_AWAY_RATE:
            templates = conv.put_away_templates(has_state=t.state is not None)
            return self.fill(pick_one(self.rng, templates)), "imperative"
        text, shape = self._goal()
        clipped = conv.clip_under_sink(text)
        if clipped is not None and self.rng.random() < conv.UNDER_SINK_RATE:
            text = clipped
        return text, shape

    def _goal(self) -> tuple[str, str]:
        table = self.wording().templates
        shape = _weighted(self.rng, SHAPE_WEIGHTS)
        held_out = self.unseen and self.rng.random() < UNSEEN_TEMPLATE_RATE
        if shape == "sequence":
            if self.rng.random() < 0.3:
                return self.fill(pick_one(self.rng, table["sequence"])), shape
            return self.composed(), shape
        if shape == "goal_first" and held_out:
            return self.fill(pick_one(self.rng, table["unseen_goal_first"])), shape
        if shape in ("terse", "goal_first") or (shape == "i_want" and self.rng.random() < 0.5):
            return self.fill(pick_one(self.rng, table[shape])), shape
        core = self.core_template()
        if shape == "imperative":
            return self.fill(core), shape
        wrappers = {"polite": POLITE, "i_want": I_WANT_WRAPPERS,
                    "gerund": GERUND_WRAPPERS}[shape]
        if held_out and shape in UNSEEN_WRAPPERS:
            wrappers = UNSEEN_WRAPPERS[shape]
        wrapper = pick_one(self.rng, wrappers)
        if "{core_ing}" in wrapper:
            return wrapper.format(core_ing=self.fill(_first_verb_ing(core))), shape
        return wrapper.format(core=self.fill(core)), shape

    def wording(self) -> GoalLanguage:
        """The goal wording of the task type as said (:mod:`ecl_sim.task_types`)."""
        return task_type(self.task.task_type).language

    def core_template(self) -> str:
        """An imperative template for the goal (garbage and storage verbs where they fit)."""
        wording = self.wording()
        options = wording.templates["imperative"]
        own_verbs = wording.receptacle_verbs
        if own_verbs and self.task.parent == "GarbageCan":
            options = options + ("{throw} {the_st_obj}", "{toss} {the_st_obj} {prep} {the_recep}")
        elif own_verbs and self.task.parent in ("Fridge", "Cabinet", "Drawer"):
            options = options + ("{store} {the_st_obj} {prep} {the_recep}",)
        elif own_verbs and self.task.parent in HOLDERS:
            options = options + ("hang {the_st_obj} {prep} {the_recep}",
                                 "hang {the_st_obj} up {prep} {the_recep}")
        return pick_one(self.rng, options)

    def composed(self) -> str:
        """A multi-clause goal built from the task's steps: "wash the mug, then put it away"."""
        clauses = [self.fill(c) for c in self.clause_templates()]
        if len(clauses) > 3:
            return ", ".join(clauses[:-1]) + " and " + clauses[-1]
        return pick_one(self.rng, JOIN2 if len(clauses) == 2 else JOIN3).format(*clauses)

    def clause_templates(self) -> list[str]:
        t, rng = self.task, self.rng
        steps: list[str] = []
        if t.whole and not t.two and rng.random() < 0.6:
            steps.append("slice")
        steps += self.wording().clauses(rng)
        out, mentioned = [], False
        for step in steps:
            template = pick_one(rng, CLAUSES[step])
            if "{ref}" in template:
                ref = self.reference(mentioned, after_slice="slice" in steps)
                template = template.replace("{ref}", ref)
                mentioned = True
            out.append(template)
        return out

    def reference(self, mentioned: bool, after_slice: bool) -> str:
        """How a composed clause refers to the object: a noun phrase first, then a pronoun."""
        if mentioned:
            return pick_one(self.rng, ("{it}", "{it}", "{the_obj}"))
        if after_slice:
            return pick_one(self.rng, ("a slice", "a piece", "one slice", "a slice of it",
                                       "{a_obj}"))
        return pick_one(self.rng, ("{a_obj}", "{the_obj}"))

    # --- steps ---------------------------------------------------------------------------
    def steps(self) -> list[str]:
        """One instruction per subgoal, tracking what is held, inside what, and switched on."""
        out, last_goto, held, last_handled = [], None, None, None
        contents: dict[str, str] = {}
        opened: set[str] = set()
        switched_on: set[str] = set()
        for sg in self.plan:
            act, target = sg["action"], sg["target"]
            handled = last_handled  # the object of the last non-walking subgoal
            if act != "GotoLocation":
                last_handled = target
            if act == "GotoLocation":
                out.append(self.step_goto(target))
                last_goto = target
            elif act == "PickupObject":
                out.append(self.step_pickup(target, last_goto, contents))
                held = target
            elif act == "PutObject":
                rec = sg["receptacle"]
                out.append(self.step_put(target, rec, handled == target, opened))
                contents[rec] = target
                held = None if held == target else held
            elif act in ("OpenObject", "CloseObject"):
                (opened.add if act == "OpenObject" else opened.discard)(target)
                out.append(self.step_simple("open" if act == "OpenObject" else "close", target))
            elif act == "ToggleObject":
                key = "toggle_off" if target in switched_on else "toggle_on"
                switched_on ^= {target}
                out.append(self.step_simple(key, target))
            elif act == "SliceObject":
                key = "slice" if held in ("Knife", "ButterKnife") else "slice_no_knife"
                out.append(self.fill(pick_one(self.rng, STEPS[key]), the_obj=self.np(target, True)))
            else:
                out.append(self.step_state(act[: -len("Object")].lower(), target))
        return out

    def step_simple(self, key: str, target: str) -> str:
        return self.fill(pick_one(self.rng, _for_doors(STEPS[key], target)),
                         the_target=self.np(target, True))

    def step_goto(self, target: str) -> str:
        if CATALOG[target].kind != "fixture":
            _, loc = self.detail(target)
            return self.fill(pick_one(self.rng, STEPS["goto_object"]), nav=self.nav(),
                             the_target=self.np(target, True), at_loc=self.place_phrase(loc, "at"))
        side = pick_one(self.rng, SIDES) if self.rng.random() < 0.3 else ""
        options = self.options(STEPS, "goto", UNSEEN_STEPS)
        return self.fill(pick_one(self.rng, options), nav=self.nav(), side=side,
                         the_target=self.np(target, True))

    def nav(self) -> str:
        return pick_one(self.rng, NAV) if self.rng.random() < 0.45 else ""

    def step_pickup(self, target: str, last_goto: str | None, contents: dict) -> str:
        _, loc = self.detail(target)
        if loc is None and last_goto and last_goto != target and CATALOG[last_goto].receptacle:
            loc = last_goto
        sliced = CATALOG[target].kind == "slice"
        the_obj = self.np(target, definite=not sliced or self.rng.random() < 0.5)
        if target in contents:
            return self.fill(pick_one(self.rng, STEPS["pickup_holder"]), the_obj=the_obj,
                             the_content=self.np(contents[target], True),
                             in_it_c="in it" if _prep_kind(target) == "in" else "on it")
        if loc and CATALOG[loc].openable and self.rng.random() < 0.5:
            return self.fill(pick_one(self.rng, STEPS["pickup_from_inside"]), the_obj=the_obj,
                             the_loc=self.the_place(loc))
        return self.fill(pick_one(self.rng, STEPS["pickup"]), the_obj=the_obj,
                         at_src=self.place_phrase(loc, "at"), src=self.place_phrase(loc, "from"))

    def step_put(self, target: str, rec: str, just_handled: bool, opened: set[str]) -> str:
        """``just_handled``: the last thing done (past any walking) was to this object, so
        "it" is unambiguous."""
        key = "put"
        if CATALOG[rec].openable and rec not in opened and self.rng.random() < 0.6:
            key = "put_closed"
        elif rec == "GarbageCan" and self.rng.random() < 0.4:
            key = "put_garbage"
        elif _prep_kind(rec) == "on" and self.rng.random() < 0.25:
            key = "put_surface"
        the_obj = self.np(target, True)
        return self.fill(pick_one(self.rng, _for_doors(STEPS[key], rec)), the_obj=the_obj,
                         it="it" if just_handled else the_obj, the_recep=self.the_place(rec),
                         prep=self.prep(rec), it_recep="it")

    def step_state(self, state: str, target: str) -> str:
        device = self.device[state]
        key = "heat_stove" if state == "heat" and device == "StoveBurner" else state
        return self.fill(pick_one(self.rng, STEPS[key]), the_obj=self.np(target, True), it="it",
                         the_device=self.the_place(device), the_faucet=self.the_place("Faucet"))

    def step_prefix(self) -> str:
        return pick_one(self.rng, STEP_PREFIX) if self.rng.random() < 0.15 else ""
