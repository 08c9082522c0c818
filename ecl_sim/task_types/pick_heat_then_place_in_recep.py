"""ALFRED's ``pick_heat_then_place_in_recep``: heat the object in a microwave, then place it."""

from ecl_sim.task_types.base import StateChange
from ecl_sim.task_types.state_change import state_change_type

TASK_TYPE = state_change_type("pick_heat_then_place_in_recep", "heat", 50, StateChange(
    flag="hot", prop="heatable", appliance="Microwave", needs=(),
    action="HeatObject", word="heat"))
