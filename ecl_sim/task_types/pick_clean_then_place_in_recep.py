"""ALFRED's ``pick_clean_then_place_in_recep``: wash the object in a sink, then place it."""

from ecl_sim.task_types.base import StateChange
from ecl_sim.task_types.state_change import state_change_type

TASK_TYPE = state_change_type("pick_clean_then_place_in_recep", "clean", 40, StateChange(
    flag="clean", prop="cleanable", appliance="SinkBasin", needs=("Faucet",),
    action="CleanObject", word="clean"))
