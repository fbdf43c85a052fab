"""An obstacle-aware distance to the goal over (x, y): the geodesic of a coarse grid, for goal-directed extensions.

The object contains the disc of radius r about its origin (r: the origin's distance to the object's outline), so
wherever the object fits, its origin lies at least r from every obstacle. With cells of side c, a cell is free when
its centre lies at least r - c/sqrt(2) from the obstacles: every pose the object can take has its origin in a free
cell, and a free motion of the origin runs through 8-adjacent free cells. Dijkstra's algorithm over the free cells
with 16 neighbours each gives every cell its geodesic distance G to the goal's cell and its next cell toward it.

Where the straight segment from a pose's origin to its goal point (problem.goal_for) keeps that clearance, nothing
changes: the goal distance and the steering target are the problem's. Where it does not:

- the (x, y) part of the goal distance is scaled by rho = max(1, G / E), E the straight distance;
- a goal-directed extension steers toward the furthest cell of the grid path to the goal that the origin still sees,
  with the goal's angle.

The grid is built at the first pose that does not see its goal point, so a task whose poses all see it never
builds one; a goal the grid cannot reach leaves every distance and target as the problem's.
"""

from __future__ import annotations

import math
from functools import cached_property, lru_cache

import numpy as np
import shapely
from numpy.typing import ArrayLike

MAX_CELLS = 128
"""Cells along the longer side of the grid at most; the cell side is the larger of r / 2 and the side / MAX_CELLS."""

_STEPS = np.array([(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)])
"""Half of the 16 neighbour offsets (the other half by symmetry); a knight's step also needs its two cells between
free, checked by the midpoint's cell."""


@lru_cache(maxsize=8)
def geodesic_for(problem) -> Geodesic:
    """The Geodesic of a problem, made once per problem (the trees of a run with restarts share it)."""
    return Geodesic(problem)


class Geodesic:
    """The grid geodesic of a problem (module docstring); goal_distances and target replace the problem's goal
    distance and goal point for the search."""

    def __init__(self, problem):
        self.problem = problem
        obj = shapely.Polygon(problem.obj.vertices)
        radius = float(obj.exterior.distance(shapely.Point(0.0, 0.0))) if obj.contains(shapely.Point(0, 0)) else 0.0
        bounds = np.asarray(problem.bounds[:2], dtype=float)
        self.cell = max(radius / 2.0, float((bounds[:, 1] - bounds[:, 0]).max()) / MAX_CELLS)
        self.clearance = max(radius - self.cell / math.sqrt(2.0), 0.0)
        self.origin = bounds[:, 0] - 2.0 * self.cell
        self.shape = tuple(np.ceil((bounds[:, 1] - bounds[:, 0]) / self.cell).astype(int) + 4)
        obstacles = shapely.union_all([shapely.Polygon(o.vertices) for o in problem.obstacles])
        self.blocked_region = obstacles.buffer(self.clearance) if self.clearance > 0 else obstacles
        shapely.prepare(self.blocked_region)

    # -- the straight case ----------------------------------------------------------------------------------------

    def sees(self, points: ArrayLike, ends: ArrayLike) -> np.ndarray:
        """Whether each segment from points[i] to ends[i] (x, y) keeps the clearance from every obstacle."""
        segments = shapely.linestrings(np.stack([np.asarray(points, float), np.asarray(ends, float)], axis=-2))
        return ~shapely.intersects(self.blocked_region, segments)

    def ratios(self, poses: ArrayLike) -> np.ndarray:
        """rho of each pose: 1 where its origin sees its goal point, else max(1, G / E) (1 where G is unknown)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        goals = self.problem.goal_for(poses)
        rho = np.ones(len(poses))
        hidden = np.flatnonzero(~self.sees(poses[:, :2], goals[:, :2]))
        if hidden.size == 0:
            return rho
        g = self.geodesic[self._cells(poses[hidden, :2])]
        e = np.hypot(*(poses[hidden, :2] - goals[hidden, :2]).T)
        known = np.isfinite(g) & (e > 0)
        rho[hidden[known]] = np.maximum(1.0, g[known] / e[known])
        return rho

    def goal_distances(self, poses: ArrayLike, rho: ArrayLike) -> np.ndarray:
        """The problem's goal-ellipse distance with the (x, y) part scaled by rho: sqrt(rho^2 d_xy^2 + d_theta^2)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        tolerance = self.problem.goal_tolerance
        delta = poses - self.problem.goal
        delta[:, 2] = np.angle(np.exp(1j * delta[:, 2]))
        scaled = np.where(np.isfinite(tolerance), delta / tolerance, 0.0) ** 2
        return np.sqrt(np.asarray(rho) ** 2 * scaled[:, :2].sum(axis=1) + scaled[:, 2])

    def region_distances(self, poses: ArrayLike, rho: ArrayLike, w_r: float) -> np.ndarray:
        """The eq. 8 distance to each pose's goal point with the (x, y) part scaled by rho: rho |dxy| + w_r |dtheta|."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        delta = poses - self.problem.goal_for(poses)
        return np.asarray(rho) * np.hypot(delta[:, 0], delta[:, 1]) + w_r * np.abs(np.angle(np.exp(1j * delta[:, 2])))

    def target(self, q: ArrayLike, goal: ArrayLike) -> np.ndarray:
        """The steering target of a goal-directed extension from q toward its goal point: the goal itself where q's
        origin sees it (or the grid does not reach it), else the furthest cell of q's grid path that q sees, with
        the goal's angle."""
        q, goal = np.asarray(q, dtype=float), np.asarray(goal, dtype=float)
        if self.sees(q[None, :2], goal[None, :2])[0]:
            return goal
        path = self._path(self._cells(q[None, :2])[0])
        if path is None:
            return goal
        centres = self._centres(path)
        seen = self.sees(np.broadcast_to(q[:2], centres.shape), centres)
        last = int(np.argmin(seen)) - 1 if not seen.all() else len(path) - 1
        x, y = centres[max(last, 0)]
        return np.array([x, y, goal[2]])

    # -- the grid -------------------------------------------------------------------------------------------------

    def _centres(self, cells: np.ndarray) -> np.ndarray:
        rows, cols = np.unravel_index(cells, self.shape)
        return self.origin + self.cell * (np.column_stack([rows, cols]) + 0.5)

    def _cells(self, points: np.ndarray) -> np.ndarray:
        """The free cell of each point: its own, or the nearest free one where its own is blocked or off the grid."""
        index = np.floor((np.asarray(points) - self.origin) / self.cell).astype(int)
        index = np.clip(index, 0, np.array(self.shape) - 1)
        nearest = self._nearest_free[:, index[:, 0], index[:, 1]]
        return np.ravel_multi_index((nearest[0], nearest[1]), self.shape)

    @cached_property
    def _free(self) -> np.ndarray:
        rows, cols = np.indices(self.shape)
        x, y = self.origin[0] + self.cell * (rows + 0.5), self.origin[1] + self.cell * (cols + 0.5)
        return ~shapely.contains_xy(self.blocked_region, x, y)

    @cached_property
    def _nearest_free(self) -> np.ndarray:
        from scipy import ndimage  # with the grid only: most tasks never build one

        return ndimage.distance_transform_edt(~self._free, return_distances=False, return_indices=True)

    @cached_property
    def _search(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, the next cell toward the goal) of every cell, flat; G = inf where the goal is out of reach."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        free, (n0, n1) = self._free, self.shape
        cells = np.arange(free.size).reshape(self.shape)
        sources, targets, weights = [], [], []
        for d0, d1 in _STEPS:
            a0, a1 = slice(max(0, -d0), n0 - max(0, d0)), slice(max(0, -d1), n1 - max(0, d1))
            ok = free[a0, a1] & self._shifted(d0, d1, a0, a1)
            if abs(d0) == 2:
                ok &= self._shifted(d0 // 2, 0, a0, a1) & self._shifted(d0 // 2, d1, a0, a1)
            elif abs(d1) == 2:
                ok &= self._shifted(0, d1 // 2, a0, a1) & self._shifted(d0, d1 // 2, a0, a1)
            sources.append(cells[a0, a1][ok])
            targets.append(self._shifted(d0, d1, a0, a1, cells)[ok])
            weights.append(np.full(int(ok.sum()), self.cell * math.hypot(d0, d1)))
        source, target, weight = (np.concatenate(v) for v in (sources, targets, weights))
        graph = coo_matrix((weight, (source, target)), shape=(free.size, free.size)).tocsr()
        distances, following, _ = dijkstra(graph, directed=False, indices=self._goal_cells(),
                                           return_predecessors=True, min_only=True)
        return distances, following

    def _shifted(self, d0: int, d1: int, a0: slice, a1: slice, grid: np.ndarray | None = None) -> np.ndarray:
        """grid[i + d0, j + d1] (default: the free mask) over the cells (i, j) of the slices a0, a1."""
        grid = self._free if grid is None else grid
        return grid[a0.start + d0:a0.stop + d0, a1.start + d1:a1.stop + d1]

    def _goal_cells(self) -> np.ndarray:
        """The goal point's free cell; with a free goal axis, every free cell of its row or column along that axis
        (all free cells when both are free)."""
        cell = self._cells(np.asarray(self.problem.goal[None, :2]))
        free_axes = ~np.isfinite(self.problem.goal_tolerance[:2])
        if not free_axes.any():
            return cell
        mask = np.ones(self.shape, dtype=bool)
        index = np.unravel_index(cell[0], self.shape)
        for axis in (0, 1):
            if not free_axes[axis]:
                mask &= (np.indices(self.shape)[axis] == index[axis])
        return np.flatnonzero(mask & self._free)

    @property
    def geodesic(self) -> np.ndarray:
        """G of every cell, flat."""
        return self._search[0]

    def _path(self, cell: int) -> np.ndarray | None:
        """The cells from `cell` to the goal's cell along the next-cell links, or None where the goal is out of
        reach."""
        if not np.isfinite(self.geodesic[cell]):
            return None
        following = self._search[1]
        path = [cell]
        while following[path[-1]] >= 0:
            path.append(int(following[path[-1]]))
        return np.array(path)
