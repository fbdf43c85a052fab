"""The numerical tolerances that more than one module relies on. A tolerance that belongs to one computation is
named in its module with its reason (docs/design.md, "Tolerances").

Lengths are in the task file's units, angles in radians, twists per integration step.
"""

CONTACT_DISTANCE = 0.015
"""A pair of features closer than this (signed distance < 0.015) is a contact, as in the original code."""

PENETRATION = 0.01
"""Largest penetration depth a pose may have and still be valid (planner, validity checker, verifier)."""

PENETRATION_INTERPOLATED = 0.02
"""Largest penetration the verifier accepts along the straight SE(2) interpolation between two steps."""

FINGER_CLEARANCE = 1e-3
"""A finger square collides when it overlaps the environment deeper than this."""

ZERO_VELOCITY = 1e-3
"""A twist whose norm is below this is zero: the motion is trapped."""

GEOMETRY_EPS = 1e-9
"""Floating-point slack for exact geometric predicates (on-segment, same point, parallel)."""

QP_RESIDUAL = 1e-6
"""A QP answer is feasible when no constraint is violated by more than this, relative to 1 + the largest bound."""

CONTACT_MERGE = 1e-6
"""Two contacts whose points and unit normals agree within this in every coordinate are one contact."""
