"""Finger clearance: whether axis-aligned finger squares miss the obstacles eroded by FINGER_CLEARANCE.

An axis-aligned box obstacle eroded is the box shrunk by the clearance, so closed intervals decide for it; only a
square that meets the bounding box of another obstacle goes to shapely's exact test against the eroded shapes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
import shapely

from cmg_ompl.polygons import Polygon
from cmg_ompl.tolerances import FINGER_CLEARANCE

THIN_BOX = 4.0 * FINGER_CLEARANCE
"""An axis-aligned box obstacle no thicker than this goes to shapely's exact test: thinner than 2 clearances it
erodes to nothing, and near that GEOS's rounding decides; twice that keeps well clear of it."""

Box = tuple[float, float, float, float]
"""A closed axis-aligned box (xmin, ymin, xmax, ymax)."""


def _boxes_meet(a: Box, b: Box) -> bool:
    """Whether the closed boxes a and b share a point."""
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def _is_axis_aligned_box(polygon: Polygon) -> bool:
    """True when the polygon is a rectangle with edges along the world axes."""
    d = polygon.edge_directions
    return len(d) == 4 and bool(np.all(np.abs(d).min(axis=1) == 0.0))


class Clearance:
    """The obstacles eroded by FINGER_CLEARANCE: the thick axis-aligned boxes as shrunk boxes, the others as one
    prepared shapely shape, with their bounding boxes."""

    def __init__(self, obstacles: Sequence[Polygon]) -> None:
        rectangles = [_is_axis_aligned_box(o) and bool(np.ptp(o.vertices, axis=0).min() > THIN_BOX)
                      for o in obstacles]
        extents = [(*o.vertices.min(axis=0).tolist(), *o.vertices.max(axis=0).tolist()) for o in obstacles]
        c = FINGER_CLEARANCE
        self._eroded_boxes = [(x0 + c, y0 + c, x1 - c, y1 - c)
                              for (x0, y0, x1, y1), box in zip(extents, rectangles) if box]
        self._other_boxes = [extent for extent, box in zip(extents, rectangles) if not box]
        eroded = shapely.union_all([shapely.Polygon(o.vertices).buffer(-FINGER_CLEARANCE)
                                    for o, box in zip(obstacles, rectangles) if not box])
        shapely.prepare(eroded)
        self._eroded = eroded

    def square_clear(self, centres: ArrayLike, size: float) -> list[bool]:
        """Per world centre (x, y): whether the axis-aligned square of side size (a point if 0) there misses every
        obstacle eroded by FINGER_CLEARANCE (reaches no point deeper than that inside an obstacle)."""
        return [self._square_clear(x, y, size / 2.0) for x, y in centres]

    def _square_clear(self, x: float, y: float, half: float) -> bool:
        """square_clear for the square [x - half, x + half] x [y - half, y + half]."""
        square = (x - half, y - half, x + half, y + half)
        if any(_boxes_meet(square, box) for box in self._eroded_boxes):
            return False
        if any(_boxes_meet(square, box) for box in self._other_boxes):
            shape = shapely.box(*square) if half > 0.0 else shapely.Point(x, y)
            return not shapely.intersects(self._eroded, shape)
        return True
