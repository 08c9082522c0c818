"""ALFRED's action set and the constants of the agent's motion."""

from __future__ import annotations

NAVIGATION = ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown")
INTERACTION = ("PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
               "ToggleObjectOff", "SliceObject")
ACTIONS: tuple[str, ...] = NAVIGATION + INTERACTION + ("Stop",)
ACTION_INDEX = {name: i for i, name in enumerate(ACTIONS)}

MOVE_STEP = 0.25  # metres
ROTATE_STEP = 90.0  # degrees
LOOK_STEP = 15.0  # degrees
HORIZON_MIN, HORIZON_MAX = -30.0, 60.0  # up is negative, ALFRED's convention
INTERACT_DISTANCE = 1.5  # metres from the camera to the nearest point of the target
# Scenes guarantee every thing is visible from this closer range, so the expert always
# has a little slack below the interaction limit.
PLANNING_REACH = INTERACT_DISTANCE - 0.1


class ActionError(ValueError):
    """An action that is not an action at all (unknown name, bad mask type)."""


def action_name(action) -> str:
    """Accept an index or a name; return the name or raise ActionError naming the input."""
    if isinstance(action, str):
        if action not in ACTION_INDEX:
            raise ActionError(f"unknown action {action!r}; expected one of {', '.join(ACTIONS)}")
        return action
    try:
        index = int(action)
    except (TypeError, ValueError):
        raise ActionError(f"action must be a name or an index, got {action!r}") from None
    if not 0 <= index < len(ACTIONS) or index != action:
        raise ActionError(f"action index {action!r} out of range 0..{len(ACTIONS) - 1}")
    return ACTIONS[index]
