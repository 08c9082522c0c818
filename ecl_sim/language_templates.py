"""The grammar's sentence templates: the goal shapes' wrappers and weights, the clauses of
composed goals, the step templates per subgoal action, and prepositions per receptacle.
Each task type's own goal templates live with it (:mod:`ecl_sim.task_types`).
"""

from __future__ import annotations

# --------------------------------------------------------------------------------------
# Templates. Slots in braces are filled by Realiser; a leading verb slot can be inflected
# ("{put}" -> "{put_ing}") to make gerund forms. Each task type's goal templates live with
# it (ecl_sim.task_types, GoalLanguage); below are the shapes' wrappers, the clauses of
# composed goals and the step templates. "unseen" entries are the unseen-only templates.
# --------------------------------------------------------------------------------------

# Wrappers that turn an imperative core (lower case, no punctuation) into another shape.
POLITE = ("please {core}", "{core}, please", "could you please {core}?", "can you {core}?",
           "could you {core}?", "would you please {core}?", "will you {core}?", "kindly {core}")
I_WANT_WRAPPERS = ("I want you to {core}", "I need you to {core}", "I'd like you to {core}")
GERUND_WRAPPERS = ("{core_ing}", "to {core}")
UNSEEN_WRAPPERS = {"polite": ("would you mind {core_ing}?",),
                    "i_want": ("it would be great if you could {core}",)}
# Each unseen-only template contains one of these; seen templates contain none.
UNSEEN_MARKERS = ("supposed to", "would you mind", "would be great", "make your way")

SHAPE_WEIGHTS = (("imperative", 0.50), ("sequence", 0.19), ("gerund", 0.08), ("polite", 0.06),
                ("terse", 0.06), ("goal_first", 0.05), ("i_want", 0.06))
UNSEEN_TEMPLATE_RATE = 0.3  # in unseen splits, chance a wrapper/goal-first shape is unseen-only

# Clauses for composed multi-step goals; {ref} is the object reference the composer sets.
CLAUSES: dict[str, tuple[str, ...]] = {
    "slice": ("{slice} {the_whole}", "{slice} {the_whole} with {a_knife}",
              "{slice} {the_whole} using {the_knife}", "cut {the_whole} into slices"),
    "pick": ("{pick} {ref}", "{pick} {ref} {src}"),
    "state": ("{st_verb} {ref}", "{st_verb} {ref} {st_where}", "{st_verb} {ref} {st_where}",
              "{put} {ref} in {st_device} and take {it} out again",
              "{put} {ref} in {st_device} to {st_verb} {it}",
              "{put} {ref} {st_prep} {st_device}", "{put} {ref} {st_prep} {st_device} for a while"),
    "put": ("{put} {ref} {prep} {the_recep}", "{move} {ref} to {the_recep}",
            "{put} {ref} down {prep} {the_recep}"),
    "mput": ("{put} {ref} {mprep} {a_mrecep}", "{put} {ref} {mprep} {the_mrecep}"),
    "mmove": ("{put} {the_mrecep} {prep} {the_recep}", "{move} {the_mrecep} to {the_recep}",
              "{pick} {the_mrecep} and {put} it {prep} {the_recep}"),
    "lamp": ("{turn_on} {the_lamp}", "turn {the_lamp} on", "switch {the_lamp} on"),
    "look": ("{look} {ref}", "{look} {ref} {light}"),
}
JOIN2 = ("{0} and {1}", "{0}, then {1}", "{0} and then {1}", "first {0}, then {1}",
          "{0}, and {1}", "{0} then {1}", "{0} as well as {1}")
JOIN3 = ("{0}, {1} and {2}", "{0}, {1}, then {2}", "first {0}, then {1}, and finally {2}",
          "{0}, {1}, and then {2}")

LIGHT = ("under {the_lamp}", "by the light of {the_lamp}", "in the light of {the_lamp}",
          "under the light of {the_lamp}", "with {the_lamp} on", "using {the_lamp}",
          "by {the_lamp}", "in {lamp} light", "under the light", "in the light",
          "underneath {the_lamp}", "under the lit {lamp}")
WITH_OBJ = ("with {a_obj} {in_it_m}", "containing {a_obj}", "holding {a_obj}",
             "with {a_obj}", "that has {a_obj} {in_it_m}", "with {the_obj} {in_it_m}",
             "with {the_obj}")
# Where a receptacle is, by a landmark fixture: "the drawer to the left of the stove".
LANDMARK_RELATIONS = ("next to", "by", "beside", "near", "to the left of", "to the right of",
                       "left of", "under", "below", "above", "across from", "opposite")
VERTICAL_RELATIONS = ("under", "below", "above")
SIDE_RELATIONS = tuple(r for r in LANDMARK_RELATIONS if r not in VERTICAL_RELATIONS)
# (receptacle, landmark) pairs a vertical relation fits: cupboards and drawers sit under
# counters and what stands on them, wall cabinets above.
STACKED = {(r, m) for r in ("Cabinet", "Drawer")
            for m in ("SinkBasin", "StoveBurner", "CounterTop", "Microwave", "CoffeeMachine",
                      "Toaster")}
LANDMARKS = ("SinkBasin", "StoveBurner", "Fridge", "Microwave", "CoffeeMachine", "Toaster",
              "Toilet", "BathtubBasin", "CounterTop", "DiningTable", "GarbageCan", "Cabinet")

# Step templates, one table per subgoal action.
STEPS: dict[str, tuple[str, ...]] = {
    "goto": ("{nav}{go} to {the_target}{side}", "{nav}{go} over to {the_target}{side}",
             "{nav}{go} up to {the_target}", "{nav}{go} towards {the_target}",
             "{nav}face {the_target}", "find {the_target}"),
    "goto_object": ("{nav}{go} to {the_target}", "{go} to where {the_target} is",
                    "{nav}{go} to {the_target} {at_loc}", "find {the_target} {at_loc}"),
    "pickup": ("{pick} {the_obj}", "{pick} {the_obj} {at_src}", "{pick} {the_obj} {src}",
               "{pick} {the_obj} {at_src}"),
    "pickup_from_inside": ("{take_out} {the_obj} from {the_loc}",
                           "take {the_obj} out of {the_loc}"),
    "pickup_holder": ("{pick} {the_obj} with {the_content} {in_it_c}",
                      "{pick} {the_obj} holding {the_content}"),
    "put": ("{put} {the_obj} {prep} {the_recep}", "{put} {the_obj} {prep} {the_recep}",
            "{put} {it} {prep} {the_recep}"),
    "put_surface": ("{put} {the_obj} down {prep} {the_recep}", "set {it} down {prep} {the_recep}"),
    "put_closed": ("open {the_recep}, {put} {the_obj} inside and close {it_recep}",
                   "open {the_recep} and {put} {the_obj} inside, then close the door",
                   "{put} {the_obj} {prep} {the_recep} and close the door",
                   "open the door of {the_recep}, {put} {the_obj} in, and shut it"),
    "put_garbage": ("{throw} {the_obj}", "{toss} {the_obj} {prep} {the_recep}"),
    "open": ("{open} {the_target}", "open the door of {the_target}"),
    "close": ("{close} {the_target}", "close the door of {the_target}"),
    "toggle_on": ("{turn_on} {the_target}", "turn {the_target} on", "switch {the_target} on"),
    "toggle_off": ("{turn_off} {the_target}", "turn {the_target} off"),
    "slice": ("{slice} {the_obj}", "{slice} {the_obj} with {the_knife}",
              "cut {the_obj} into slices", "{slice} {the_obj} using {the_knife}"),
    "slice_no_knife": ("{slice} {the_obj}", "cut {the_obj} into slices"),
    "heat": ("{heat} {the_obj} in {the_device}",
             "{heat} {the_obj} in {the_device}, then take {it} out",
             "put {the_obj} in {the_device}, turn it on, then take {the_obj} back out",
             "open {the_device}, {heat} {the_obj} inside and take {it} out again"),
    "heat_stove": ("{heat} {the_obj} on {the_device}", "cook {the_obj} on {the_device}"),
    "cool": ("{cool} {the_obj} in {the_device}",
             "{cool} {the_obj} in {the_device} and take {it} back out",
             "put {the_obj} in {the_device}, close the door, then take {it} out again",
             "open {the_device}, put {the_obj} inside to {cool} {it}, then take {it} out"),
    "clean": ("{clean} {the_obj} in {the_device}",
              "{clean} {the_obj} in {the_device} and pick {it} up again",
              "put {the_obj} in {the_device}, turn the water on and off, then take {it} out",
              "{clean} {the_obj} under {the_faucet}"),
}
UNSEEN_STEPS = {"goto": ("make your way to {the_target}",)}
NAV = ("turn around and ", "turn left and ", "turn right and ", "turn left, then ",
        "turn right, then ", "go straight and ", "walk forward and ", "take a step back and ")
SIDES = (" on your left", " on your right", " ahead", " in front of you", " to your left",
          " to your right")
STEP_PREFIX = ("then ", "next, ", "now ", "after that, ")

HOLDERS = ("TowelHolder", "HandTowelHolder", "ToiletPaperHanger")  # things hang on these
DOORLESS = {"Drawer"}  # openable, but "close the door" would be wrong
# Receptacles things go *in*; everything else takes "on".
IN_RECEPTACLES = {"Fridge", "Microwave", "Cabinet", "Drawer", "SinkBasin", "GarbageCan",
                   "BathtubBasin", "Bowl", "Mug", "Cup", "Pot", "Pan", "CoffeeMachine"}
PREPS = {"in": ("in", "in", "into", "inside"), "on": ("on", "on", "onto", "on top of")}
PREP_OVERRIDES = {"Toilet": ("on", "on", "on top of", "on the back of", "in")}
# Where something *is* (no motion): "should end up in", never "should end up into".
AT_PREPS = {"in": ("in", "in", "inside"), "on": ("on", "on", "on top of")}
AT_PREP_OVERRIDES = {"Toilet": ("on", "on top of", "on the back of")}
