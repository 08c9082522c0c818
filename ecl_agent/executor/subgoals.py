"""One handler per subgoal of a program (:mod:`ecl_sim.programs`): what each subgoal
does with the executor's skills. A handler is a generator of action dicts over the
executor ``ex``; it raises :class:`~ecl_agent.executor.world.SubgoalFailed` when the
subgoal cannot be completed. The Heat / Cool / Clean macros open, use and close the
appliance as ALFRED's do.
"""

from __future__ import annotations

import math
from typing import Iterator

from ecl_agent.executor.geometry import bbox_centre, in_box
from ecl_agent.executor.world import SubgoalFailed

# Classes one common word names ("lamp", "light"): when the parser's choice is nowhere to
# be found, the executor goes for the other, whatever the text said (either serves a
# toggled light). Other families are tried only where the parser read a family word.
SAME_WORD = {"DeskLamp": "FloorLamp", "FloorLamp": "DeskLamp"}


def acted_on(sg: dict) -> str:
    """The class a subgoal acts on: a put's receptacle, else its target."""
    return sg.get("receptacle") or sg["target"]


def is_second_pick(ex, sg: dict) -> bool:
    """Whether an object of the subgoal's class was put somewhere earlier in the program
    (the second object of a two-object task: the first one is passed over)."""
    return any(p["action"] == "PutObject" and p["target"] == sg["target"]
               for p in ex.program[:ex.subgoal])


def others(ex, cls: str) -> list[str]:
    """What else the program's ``cls`` may be, likeliest first: the other members of the
    family the instruction named it by (the parser's ``alternatives``: "the knife" may be
    a butter knife), else the other lamp (:data:`SAME_WORD`)."""
    if ex.alternatives.get(cls):
        return list(ex.alternatives[cls])
    return [SAME_WORD[cls]] if cls in SAME_WORD else []


def substitute(ex, old: str, new: str) -> None:
    """Read ``new`` for ``old`` in the rest of the program."""
    ex.program = ex.program[:ex.subgoal] + [
        {k: (new if v == old else v) for k, v in sg.items()}
        for sg in ex.program[ex.subgoal:]]


def put_spot(ex, recep: str) -> tuple | None:
    """The bbox of the mapped ``recep`` the last interaction (a put) aimed at: the one
    holding that point, else the nearest to it; a small box around the point when
    none is mapped."""
    target = ex.memory.last_target
    if target is None:
        return None
    x, y, z = target
    insts = ex.world.map.instances(recep, min_prob=ex.config.min_instance_prob)
    holding = [i for i in insts if in_box(target, i["bbox"], 0.05)]
    if holding or insts:
        near = min(holding or insts, key=lambda i: math.dist(i["centroid"][:2], (x, y)))
        if math.dist(near["centroid"][:2], (x, y)) < 0.6:
            return near["bbox"]
    s = ex.config.put_spot
    return (x - s, y - s, z - 1.0, x + s, y + s, z + 1.0)


# --- the handlers ---------------------------------------------------------------------

def goto_location(ex, sg) -> Iterator[dict]:
    """Go to ``target`` (passing over where one was put, when the next subgoal picks up
    a second one; square in front of a basin to rinse in); when it is nowhere to be found,
    the classes the instruction's words may also mean (:func:`others`)."""
    nxt = ex.program[ex.subgoal + 1] if ex.subgoal + 1 < len(ex.program) else None
    avoid = nxt is not None and nxt["action"] == "PickupObject" and is_second_pick(ex, nxt)
    basin = nxt is not None and nxt["action"] == "CleanObject"  # to see into the basin
    found = yield from ex.goto(sg["target"], avoid_placed=avoid, close=basin, head_on=basin)
    for other in [] if found else others(ex, sg["target"]):
        found = yield from ex.goto(other, avoid_placed=avoid, close=basin, head_on=basin)
        if found:
            ex.world.event("substituted", target=sg["target"], by=other)
            substitute(ex, sg["target"], other)
            break
    if not found:
        raise SubgoalFailed("target_not_found", sg["target"])


def pickup(ex, sg) -> Iterator[dict]:
    """Pick up ``target``, then close what it came out of."""
    yield from ex.interact("PickupObject", sg["target"], is_second_pick(ex, sg))
    while ex.memory.left_open:
        recep, xyz = ex.memory.left_open.pop()
        yield from ex.close_opened(recep, near=xyz)


def put(ex, sg) -> Iterator[dict]:
    """Put the held object in ``receptacle``; remember where, for that class."""
    recep = sg["receptacle"]
    yield from ex.interact("PutObject", recep)
    box = put_spot(ex, recep)  # the receptacle instance the put aimed at
    if box is not None:
        ex.memory.use(recep, bbox_centre(box))
        ex.memory.place(sg["target"], box)


def open_(ex, sg) -> Iterator[dict]:
    yield from ex.interact("OpenObject", sg["target"])


def close(ex, sg) -> Iterator[dict]:
    yield from ex.interact("CloseObject", sg["target"])


def toggle(ex, sg) -> Iterator[dict]:
    yield from ex.interact("ToggleObjectOn", sg["target"])


def slice_(ex, sg) -> Iterator[dict]:
    """Slice ``target``; its slices are looked for where it was cut first."""
    yield from ex.interact("SliceObject", sg["target"])
    if ex.memory.last_target is not None:
        ex.memory.use(f"{sg['target']}Sliced", ex.memory.last_target[:2])


def appliance(ex, name: str, obj: str, toggle_it: bool) -> Iterator[dict]:
    """Open the appliance, put ``obj`` in, close it (run it, with ``toggle_it``), open it,
    take ``obj`` back from where it went, close it."""
    yield from ex.interact("OpenObject", name)
    yield from ex.interact("PutObject", name)
    box = put_spot(ex, name)
    yield from ex.interact("CloseObject", name)
    if toggle_it:
        yield from ex.interact("ToggleObjectOn", name)
        yield from ex.interact("ToggleObjectOff", name)
    yield from ex.interact("OpenObject", name)
    yield from ex.interact("PickupObject", obj, inside=box, container=name)
    yield from ex.interact("CloseObject", name)


def heat(ex, sg) -> Iterator[dict]:
    yield from appliance(ex, "Microwave", sg["target"], toggle_it=True)


def cool(ex, sg) -> Iterator[dict]:
    yield from appliance(ex, "Fridge", sg["target"], toggle_it=False)


def clean(ex, sg) -> Iterator[dict]:
    """Put ``target`` in the basin, run the faucet nearest it, take it back."""
    yield from ex.interact("PutObject", "SinkBasin")
    basin = put_spot(ex, "SinkBasin")
    if basin is not None:  # the faucet of this basin: the nearest one
        ex.memory.use("Faucet", bbox_centre(basin))
    found = yield from ex.goto("Faucet")
    if not found:
        raise SubgoalFailed("target_not_found", "Faucet")
    yield from ex.interact("ToggleObjectOn", "Faucet")
    yield from ex.interact("ToggleObjectOff", "Faucet")
    yield from ex.goto("SinkBasin")
    yield from ex.interact("PickupObject", sg["target"], inside=basin, container="SinkBasin")


HANDLERS = {
    "GotoLocation": goto_location, "PickupObject": pickup, "PutObject": put,
    "OpenObject": open_, "CloseObject": close, "ToggleObject": toggle,
    "SliceObject": slice_, "HeatObject": heat, "CoolObject": cool, "CleanObject": clean,
}
