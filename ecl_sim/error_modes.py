"""Why a failed episode failed, read from its log (the ECL paper's error analysis).

Each failed episode gets exactly one mode, by these rules in order:

1. ``grounding`` -- grounding error / target not found: the agent reported a target it
   could not find (event ``target_not_found``), or it acted on an object of another
   class than the one it meant (the action's ``intent`` differs from the class of the
   object the simulator resolved).
2. When the episode ended at the failed-action limit, the most frequent kind among the
   failed actions decides: ``collision`` (MoveAhead blocked), ``blocking`` (not
   accessible: the target too far, not visible, a closed or full receptacle) or
   ``interaction`` (every other failed interaction: nothing under the mask, the wrong
   kind of object, hands full, ...).
3. Otherwise any failed interaction makes it ``interaction`` (``blocking`` for the
   not-accessible errors); an episode with collisions only is ``collision``.
4. ``others`` -- it stopped, or ran out of steps, with no failure to blame.
"""

from __future__ import annotations

from collections import Counter

ERROR_MODES: tuple[str, ...] = ("grounding", "interaction", "collision", "blocking", "others")
BLOCKING_ERRORS = ("too far", "not visible", "receptacle closed", "receptacle full")
# Episodes that did not run to their end; each is a failure counted under its status.
FAILED_RUNS: tuple[str, ...] = ("crashed", "unavailable")


def failure_kind(step: dict) -> str | None:
    """``collision``, ``blocking``, ``interaction`` or None (the step succeeded or was a
    look up/down past the limit, which hurts nothing)."""
    if step.get("success", True):
        return None
    if step["action"] == "MoveAhead":
        return "collision"
    if step["action"] in ("LookUp", "LookDown", "RotateLeft", "RotateRight"):
        return None
    error = step.get("error") or ""
    return "blocking" if error in BLOCKING_ERRORS else "interaction"


def wrong_object(step: dict) -> bool:
    intent, got = step.get("intent"), step.get("target_class")
    return bool(step.get("success")) and intent is not None and got is not None and intent != got


def classify(record: dict) -> str | None:
    """The error mode of an episode record (None when it succeeded)."""
    if record["success"]:
        return None
    steps = record.get("actions", [])
    if any(e.get("event") == "target_not_found" for e in record.get("agent_events", [])) \
            or any(wrong_object(s) for s in steps):
        return "grounding"
    kinds = Counter(k for k in map(failure_kind, steps) if k is not None)
    if record.get("end_reason") == "max_failures" and kinds:
        return kinds.most_common(1)[0][0]
    if kinds["interaction"]:
        return "interaction"
    if kinds["blocking"]:
        return "blocking"
    if kinds["collision"]:
        return "collision"
    return "others"


def count_modes(records: list[dict]) -> dict[str, int]:
    """Failed episodes per mode, every mode present (zeros included)."""
    counts = Counter(r.get("error_mode") or classify(r) for r in records if not r["success"])
    return {m: int(counts.get(m, 0)) for m in ERROR_MODES}
