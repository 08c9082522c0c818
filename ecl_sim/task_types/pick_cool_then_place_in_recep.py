"""ALFRED's ``pick_cool_then_place_in_recep``: cool the object in a fridge, then place it."""

from ecl_sim.task_types.base import StateChange
from ecl_sim.task_types.state_change import state_change_type

TASK_TYPE = state_change_type("pick_cool_then_place_in_recep", "cool", 60, StateChange(
    flag="cold", prop="coolable", appliance="Fridge", needs=(),
    action="CoolObject", word="cool"))
