"""Fast-marching navigation: reaching goals on the lattice, unreachable goals, recovery."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from ecl_agent.navigation import (
    HEADINGS,
    Decision,
    NavConfig,
    Plan,
    decide,
    goal_near,
    next_action,
    plan,
    traversable_map,
)
from ecl_agent.semantic_map import BEVGrid, MapConfig, SemanticMap

GRID = BEVGrid(-2.0, -2.0, 0.05, (80, 80))  # 4 m x 4 m, lattice nodes on cell corners
STEP = 0.25


def disk(grid, x, y, r):
    xs, ys = grid.cell_to_world(*np.indices(grid.shape))
    return np.hypot(xs - x, ys - y) <= r


def box(grid, x0, y0, x1, y1):
    xs, ys = grid.cell_to_world(*np.indices(grid.shape))
    return (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)


def apply(pose, action):
    """The simulator's lattice motion (no collision check)."""
    x, y, yaw, h = pose
    if action == "MoveAhead":
        return (round(x + STEP * math.cos(math.radians(yaw)), 6),
                round(y + STEP * math.sin(math.radians(yaw)), 6), yaw, h)
    return (x, y, (yaw + (90 if action == "RotateLeft" else -90)) % 360, h)


def lattice_reachable(obstacle, goal, start) -> bool:
    """Ground truth: BFS over lattice nodes with body-clear moves to a goal node."""
    free = traversable_map(obstacle, GRID)
    probe = Plan(np.zeros(GRID.shape, np.float32), free, goal, GRID, NavConfig())
    seen, queue = {start}, deque([start])
    while queue:
        x, y = queue.popleft()
        i, j = GRID.world_to_cell(x, y)
        if goal[i, j] and free[i, j]:
            return True
        for di, dj in HEADINGS:
            nxt = (round(x + di * STEP, 6), round(y + dj * STEP, 6))
            if nxt not in seen and GRID.inside(*GRID.world_to_cell(*nxt)) \
                    and probe.segment_free(np.array((x, y)), np.array(nxt)):
                seen.add(nxt)
                queue.append(nxt)
    return False


def drive(obstacle, goal, pose, max_steps=200):
    """Follow next_action on a fully known map; returns (arrived, steps)."""
    p = plan(obstacle, np.ones_like(obstacle), pose, goal, GRID)
    free = traversable_map(obstacle, GRID)
    for step in range(max_steps):
        action = next_action(pose, p)
        if action is None:
            return True, step
        new = apply(pose, action)
        if action == "MoveAhead":
            assert p.segment_free(np.array(pose[:2]), np.array(new[:2]))
            assert free[GRID.world_to_cell(*new[:2])], "entered an obstacle"
        pose = new
    return False, max_steps


def random_map(rng):
    obstacle = np.zeros(GRID.shape, bool)
    for _ in range(rng.integers(5, 12)):
        x, y = rng.uniform(-1.8, 1.8, 2)
        w, h = rng.uniform(0.1, 0.8, 2)
        obstacle |= box(GRID, x, y, x + w, y + h)
    obstacle[GRID.world_to_cell(-0.15, -0.15)[0]:GRID.world_to_cell(0.15, 0.15)[0],
             GRID.world_to_cell(-0.15, -0.15)[1]:GRID.world_to_cell(0.15, 0.15)[1]] = False
    gx, gy = rng.uniform(-1.6, 1.6, 2)
    return obstacle, disk(GRID, gx, gy, 0.2)


def test_reaches_goals_on_random_maps_and_reports_unreachable_ones():
    rng = np.random.default_rng(0)
    outcomes = {"arrived": 0, "unreachable": 0}
    for _ in range(30):
        obstacle, goal = random_map(rng)
        start = (0.0, 0.0, float(rng.choice([0, 90, 180, 270])), 30.0)
        reachable = lattice_reachable(obstacle, goal, (0.0, 0.0))
        p = plan(obstacle, np.ones_like(obstacle), start, goal, GRID)
        if p is None:
            assert not reachable
            outcomes["unreachable"] += 1
            continue
        if reachable:
            arrived, _steps = drive(obstacle, goal, start)
            assert arrived
            outcomes["arrived"] += 1
    assert outcomes["arrived"] >= 15 and outcomes["unreachable"] >= 1


def test_path_is_short_on_an_empty_map():
    goal = disk(GRID, 1.5, 1.0, 0.1)
    arrived, steps = drive(np.zeros(GRID.shape, bool), goal, (0.0, 0.0, 0.0, 30.0))
    assert arrived and steps == 10 + 1  # the L1 distance in moves and a single turn


def test_enclosed_or_blocked_goals_are_unreachable():
    walls = box(GRID, 0.8, 0.8, 1.8, 1.8) & ~box(GRID, 0.9, 0.9, 1.7, 1.7)
    assert plan(walls, walls, (0.0, 0.0), disk(GRID, 1.3, 1.3, 0.2), GRID) is None
    solid = box(GRID, 1.0, -0.5, 1.5, 0.5)
    assert plan(solid, solid, (0.0, 0.0), box(GRID, 1.1, -0.2, 1.4, 0.2), GRID) is None
    assert plan(solid, solid, (0.0, 0.0), np.zeros(GRID.shape, bool), GRID) is None


def test_unknown_space_is_traversable():
    unknown = np.zeros(GRID.shape, bool)
    p = plan(unknown, unknown, (0.0, 0.0), disk(GRID, 1.5, 0.0, 0.1), GRID)
    assert p is not None and next_action((0.0, 0.0, 0.0, 30.0), p) == "MoveAhead"
    assert next_action((0.0, 0.0, 180.0, 30.0), p) in ("RotateLeft", "RotateRight")
    assert next_action((0.0, 0.0, 90.0, 30.0), p) == "RotateRight"


def test_arrival_and_stuck_are_reported():
    goal = disk(GRID, 0.0, 0.0, 0.1)
    p = plan(np.zeros(GRID.shape, bool), np.zeros(GRID.shape, bool), (0.0, 0.0), goal, GRID)
    assert decide((0.0, 0.0, 0.0, 30.0), p).reason == "arrived"
    # a slot narrower than the body: fast marching already calls it closed
    wall = box(GRID, 0.5, -2.0, 0.6, 2.0) & ~box(GRID, 0.5, -0.05, 0.6, 0.05)
    assert plan(wall, wall, (0.0, 0.0), disk(GRID, 1.5, 0.0, 0.1), GRID) is None
    # boxed in on the lattice although the field is finite: reported, not a crash
    boxed = Plan(np.ones(GRID.shape, np.float32), np.zeros(GRID.shape, bool),
                 np.zeros(GRID.shape, bool), GRID, NavConfig())
    assert decide((0.0, 0.0, 0.0, 30.0), boxed) == Decision("RotateLeft", "stuck")


def test_replans_after_blocked_moves():
    """The map does not know a wall; failed moves mark it (mark_blocked) and re-planning
    goes around."""
    smap = SemanticMap(num_classes=1, config=MapConfig(extent=3.0))
    hidden = box(smap.grid, 1.0, -1.0, 1.1, 1.0)
    truth = traversable_map(hidden, smap.grid)
    goal = disk(smap.grid, 2.0, 0.0, 0.15)
    pose, failures = (0.0, 0.0, 0.0, 30.0), 0
    for _ in range(400):
        p = plan(smap.obstacle(), smap.explored(), pose, goal, smap.grid)
        assert p is not None
        action = next_action(pose, p)
        if action is None:
            break
        new = apply(pose, action)
        if action == "MoveAhead" and not truth[smap.world_to_cell(*new[:2])]:
            failures += 1
            smap.mark_blocked(pose)  # the environment's odometry was all zeros
            continue
        pose = new
    else:
        pytest.fail("did not arrive")
    assert failures >= 1 and pose[0] > 1.5


def test_point_goal_navigation_in_the_simulator():
    """The whole stack in the environment (GT depth): map, plan, act, recover."""
    from tools.bench_map import bench_nav
    out = bench_nav(trials=2, size=64, max_steps=80)
    assert out["success"] == 1.0 and out["spl"] > 0.7


def test_goal_near_ring_and_line_of_sight():
    target = np.argwhere(box(GRID, 0.95, -0.05, 1.05, 0.05))
    ring = goal_near(target, GRID, 0.5, 0.8)
    xs, ys = GRID.cell_to_world(*np.nonzero(ring))
    d = np.hypot(xs - 1.0, ys - 0.0)
    assert ring.any() and d.min() > 0.45 and d.max() < 0.9
    wall = box(GRID, 0.3, -1.0, 0.4, 1.0)  # hides the target from the -x side
    seen = goal_near(target, GRID, 0.5, 0.8, obstacle=wall)
    xs, _ = GRID.cell_to_world(*np.nonzero(seen))
    assert seen.sum() < ring.sum() and xs.min() > 0.3


def test_bad_input_is_named():
    empty = np.zeros(GRID.shape, bool)
    with pytest.raises(ValueError, match="goal_mask"):
        plan(empty, empty, (0.0, 0.0), empty.astype(int), GRID)
    with pytest.raises(ValueError, match="outside"):
        plan(empty, empty, (9.0, 0.0), empty, GRID)
    with pytest.raises(ValueError, match="target_cells"):
        goal_near(np.zeros(5, int), GRID)


def test_a_walled_in_goal_region_with_no_free_border_is_unreachable():
    """Every free cell inside the enclosure is a goal: fast marching has no front to start
    from (scikit-fmm raises); the planner reports the goal unreachable instead."""
    walls = box(GRID, 0.8, 0.8, 1.8, 1.8) & ~box(GRID, 0.9, 0.9, 1.7, 1.7)
    assert plan(walls, walls, (0.0, 0.0), box(GRID, 0.85, 0.85, 1.75, 1.75), GRID) is None
