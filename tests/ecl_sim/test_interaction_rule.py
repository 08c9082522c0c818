"""ALFRED's interaction rule: the instances under a mask ranked by IoU, and only
interactable ones (not held, within reach) taken."""

from __future__ import annotations

import numpy as np
import pytest

def _frame():
    """A 20 x 20 instance frame: a counter (id 1) filling the lower half, an apple (id 2)
    of 4 x 4 pixels on it, a far cabinet (id 3) in the top-left corner."""
    inst = np.zeros((20, 20), np.int32)
    inst[10:, :] = 1
    inst[6:10, 8:12] = 2
    inst[:5, :5] = 3
    return inst


def _resolver(inst, far=("Cabinet_0",), held=None):
    from types import SimpleNamespace
    ids = [None, "CounterTop_0", "Apple_0", "Cabinet_0"]
    return SimpleNamespace(height=20, width=20, _last_instance=inst, instance_ids=ids,
                           held=held, distance_to=lambda t: 3.0 if t in far else 1.0)


def test_a_mask_bleeding_from_a_small_object_onto_its_counter_picks_the_object():
    from ecl_sim.sim import Simulator, rank_by_iou
    inst = _frame()
    mask = np.zeros((20, 20), bool)
    mask[6:14, 8:12] = True  # the apple (16 px) and 16 px of the counter below it
    mask[10:14, 4:8] = True  # and 16 more px of counter: more counter than apple
    ranked = rank_by_iou(inst, mask)
    assert [i for i, _ in ranked] == [2, 1]
    assert ranked[0][1] == pytest.approx(16 / 48)  # apple: all 16 of its px, mask of 48
    sim = _resolver(inst)
    assert Simulator._resolve_target(sim, "PickupObject", mask, None) == ("Apple_0", None)
    sim.held = "Apple_0"  # the held object is never the target: the counter is
    assert Simulator._resolve_target(sim, "PutObject", mask, None) == ("CounterTop_0", None)


def test_a_mask_over_a_far_object_is_too_far_and_never_falls_through():
    from ecl_sim.sim import Simulator
    inst = _frame()
    mask = np.zeros((20, 20), bool)
    mask[:5, :5] = True  # the far cabinet
    sim = _resolver(inst)
    assert Simulator._resolve_target(sim, "OpenObject", mask, None) == ("Cabinet_0", "too far")
    mask[:12, :5] = True  # a strip of the near counter too: the counter is interactable
    assert Simulator._resolve_target(sim, "OpenObject", mask, None)[0] == "CounterTop_0"
    empty = np.zeros((20, 20), bool)
    empty[5:6, 15:16] = True  # only the room shell (0)
    assert Simulator._resolve_target(sim, "OpenObject", empty, None) == \
        (None, "no object under mask")
