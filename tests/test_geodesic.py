"""The grid geodesic: where a pose sees its goal nothing changes; behind a wall the distance and the target follow the
way round."""

import numpy as np
import pytest

from cmg_ompl import load_problem
from cmg_ompl.geodesic import Geodesic
from conftest import REPO, load_benchmark


@pytest.fixture(scope="module")
def maze() -> Geodesic:
    return Geodesic(load_problem(REPO / "examples" / "puck_maze.toml"))


def test_a_pose_that_sees_its_goal_keeps_the_problem_distance_and_target():
    problem = load_benchmark("p1")
    geodesic = Geodesic(problem)
    start = problem.start
    assert geodesic.ratios(start[None]).tolist() == [1.0]
    assert np.array_equal(geodesic.target(start, problem.goal_for(start)), problem.goal_for(start))
    assert geodesic.goal_distances(start[None], [1.0])[0] == pytest.approx(problem.goal_distance(start))
    assert "_search" not in vars(geodesic)  # no grid built for poses that all see the goal


def test_behind_the_maze_walls_the_distance_is_the_way_round(maze):
    start = maze.problem.start
    (rho,) = maze.ratios(start[None])
    straight = float(np.hypot(*(start[:2] - maze.problem.goal[:2])))
    # the shortest way of a disc of radius 0.1 round the blocks' corners (x 0.9, 2.3, 2.9, 4.3, 4.9, 6.3)
    corners = np.array([[0.5, 0.5], [0.9, 3.1], [2.3, 3.1], [2.9, 0.9], [4.3, 0.9], [4.9, 3.1], [6.3, 3.1], [6.6, 0.5]])
    way = float(np.hypot(*np.diff(corners, axis=0).T).sum())
    assert rho * straight == pytest.approx(way, rel=0.05)
    assert maze.goal_distances(start[None], [rho])[0] == pytest.approx(rho * maze.problem.goal_distance(start))


def test_the_geodesic_falls_along_the_way(maze):
    along = np.array([[0.5, 0.5, 0.0], [0.5, 3.4, 0.0], [2.6, 3.4, 0.0], [2.6, 0.5, 0.0], [4.6, 0.5, 0.0],
                      [4.6, 3.4, 0.0], [6.6, 3.4, 0.0]])
    g = maze.geodesic[maze._cells(along[:, :2])]
    assert np.all(np.diff(g) < 0)


def test_a_goal_extension_behind_a_wall_steers_to_the_furthest_point_of_the_way_it_sees(maze):
    start = maze.problem.start
    target = maze.target(start, maze.problem.goal_for(start))
    assert target[0] < 1.0 and target[1] > 2.8  # up the first corridor, not into the first block
    assert target[2] == maze.problem.goal[2]
    assert maze.sees(start[None, :2], target[None, :2])[0]
    last_leg = np.array([6.6, 2.5, 0.0])  # down the last corridor the goal is in sight
    assert np.array_equal(maze.target(last_leg, maze.problem.goal_for(last_leg)), maze.problem.goal_for(last_leg))
