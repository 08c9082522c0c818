"""The navigable grid agrees with the footprint and the fixtures."""

from ecl_sim.navgrid import AGENT_RADIUS, GRID, navgrid_for
from ecl_sim.spec import FixtureSpec, Pose

SQUARE = [[0, 0], [3, 0], [3, 3], [0, 3]]


def test_empty_room_cells_keep_the_body_inside():
    grid = navgrid_for(SQUARE, [])
    cells = grid.cells()
    assert cells and grid.components() == 1
    for x, y in cells:
        assert AGENT_RADIUS <= x <= 3 - AGENT_RADIUS and AGENT_RADIUS <= y <= 3 - AGENT_RADIUS


def test_fixture_blocks_cells_and_wall_splits_floor():
    box = FixtureSpec("Cabinet_0", "Cabinet", Pose(1.5, 1.5, 0, 0), [0.5, 0.5, 0.9])
    grid = navgrid_for(SQUARE, [box])
    assert not grid.is_free(1.5, 1.5)
    assert grid.is_free(0.5, 0.5)
    wall = FixtureSpec("Cabinet_1", "Cabinet", Pose(1.5, 1.5, 0, 0), [0.6, 3.0, 0.9])
    assert navgrid_for(SQUARE, [wall]).components() == 2


def test_high_fixtures_do_not_block():
    hung = FixtureSpec("Cabinet_0", "Cabinet", Pose(1.5, 1.5, 1.7, 0), [0.5, 0.5, 0.6])
    assert navgrid_for(SQUARE, [hung]).is_free(1.5, 1.5)


def test_l_shape_excludes_cut_corner():
    ell = [[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]]
    grid = navgrid_for(ell, [])
    assert not grid.is_free(3.0, 3.0)
    assert grid.is_free(1.0, 3.0) and grid.is_free(3.0, 1.0)
    assert grid.index(1.0 + GRID / 2, 1.0) is None
