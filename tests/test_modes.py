"""Contact-mode enumeration: ground truth from docs/original_code.md §3.2 and an LP brute-force reference."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from cmg_ompl import se2
from cmg_ompl.modes import MODE_BY_CODE, enumerate_modes, sign_vectors, velocity_rows

LETTER = {"separate": "S", "fixed": "F", "right": "R", "left": "L"}


def mode_words(points, normals) -> set[str]:
    """The modes of enumerate_modes as words such as "SF" (S separate, F fixed, R right, L left)."""
    return {"".join(LETTER[m] for m in mode) for mode in enumerate_modes(points, normals)}


def cone_feasible(a: np.ndarray, b: np.ndarray, word: str) -> bool:
    """Whether some twist v realises the mode word on the first len(word) contacts.

    S: a.v >= 1; F: a.v = 0, b.v = 0; R: a.v = 0, b.v >= 1; L: a.v = 0, b.v <= -1. The feasible twists of the
    strict version form a cone, so a margin of 1 is exact.
    """
    upper, equal = [], []
    for ai, bi, letter in zip(a, b, word):
        if letter == "S":
            upper.append(-ai)
            continue
        equal.append(ai)
        if letter == "F":
            equal.append(bi)
        else:
            upper.append(-bi if letter == "R" else bi)
    result = linprog(
        np.zeros(3),
        A_ub=np.array(upper) if upper else None,
        b_ub=-np.ones(len(upper)) if upper else None,
        A_eq=np.array(equal) if equal else None,
        b_eq=np.zeros(len(equal)) if equal else None,
        bounds=(None, None),
        method="highs",
    )
    assert result.status in (0, 2), result.message
    return result.status == 0


def reference_modes(points, normals) -> set[str]:
    """Brute force over {S, F, R, L}^n by LP feasibility (docs/original_code.md §2.5), skipping extensions of
    infeasible prefixes."""
    a, b = velocity_rows(points, normals)
    words = [""]
    for _ in range(len(a)):
        words = [w + letter for w in words for letter in "SFRL" if cone_feasible(a, b, w + letter)]
    return set(words)


def unit(angle: float) -> np.ndarray:
    """The unit vector at angle (radians) from +x."""
    return np.array([np.cos(angle), np.sin(angle)])


def random_contacts(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n contacts built from random, coplanar, shared-vertex, pinching and repeated pieces.

    Angles are multiples of 15 degrees half of the time, so exact degeneracies are frequent.
    """
    points: list[np.ndarray] = []
    normals: list[np.ndarray] = []

    def angle() -> float:
        return np.deg2rad(15 * rng.integers(24)) if rng.random() < 0.5 else rng.uniform(0, 2 * np.pi)

    while len(points) < n:
        kind = rng.choice(["random", "coplanar", "vertex", "pinch", "repeat"])
        p, normal = rng.uniform(-1, 1, 2), unit(angle())
        tangent = np.array([normal[1], -normal[0]])
        if kind == "random":
            new = [(p, normal)]
        elif kind == "coplanar":
            new = [(p + s * tangent, normal) for s in rng.uniform(-1, 1, rng.integers(2, 4))]
        elif kind == "vertex":
            new = [(p, unit(angle())) for _ in range(rng.integers(2, 4))]
        elif kind == "pinch":
            new = [(p, normal), (p - rng.uniform(0.2, 1) * normal + rng.uniform(-0.5, 0.5) * tangent, -normal)]
        elif points:
            i = rng.integers(len(points))
            new = [(points[i], normals[i])]
        else:
            continue
        for point, direction in new[: n - len(points)]:
            points.append(point)
            normals.append(direction)
    return np.array(points), np.array(normals)


def test_no_contacts_has_the_single_empty_mode():
    assert enumerate_modes(np.zeros((0, 2)), np.zeros((0, 2))) == [()]


def test_one_contact_has_four_modes():
    # docs/original_code.md §3.2: 1 contact (any): S, F, R, L.
    assert mode_words([(0.3, -0.7)], [unit(1.1)]) == {"S", "F", "R", "L"}


def test_blade_on_table():
    # docs/original_code.md §3.2 (the stored e_modes of test_stability_margin_c.py:24-32, plus SS).
    words = mode_words([(-1, -0.2), (1, -0.2)], [(0, 1), (0, 1)])
    assert words == {"SS", "SF", "SR", "SL", "FS", "FF", "RS", "RR", "LS", "LL"}


def test_corner_goal_floor_and_wall_vertices():
    # docs/original_code.md §3.2: 10 modes; the list is not recorded there, so it is checked against the LP reference.
    points, normals = [(0, -0.707), (-0.707, 0)], [(0, 1), (1, 0)]
    words = mode_words(points, normals)
    assert len(words) == 10
    assert words == reference_modes(points, normals)


def test_unit_box_in_a_corner():
    # docs/original_code.md §3.2, contact order floor (-0.5, -0.5), (0.5, -0.5), wall (-0.5, -0.5), (-0.5, 0.5).
    words = mode_words([(-0.5, -0.5), (0.5, -0.5), (-0.5, -0.5), (-0.5, 0.5)], [(0, 1), (0, 1), (1, 0), (1, 0)])
    assert words == {"SSSS", "SSSL", "SSLS", "SSLL", "SFLS", "SRSS", "FFFF", "RSSS", "RSSF", "RRSS"}


BLOCK_POINTS = [(-0.5, 0.2), (-0.5, -0.2), (-0.5, -0.2), (0.5, -0.2)]
BLOCK_NORMALS = [(1, 0), (1, 0), (0, 1), (0, 1)]
BLOCK_MODES = {"SSSS", "SSSR", "SSRS", "SSRR", "SLSS", "SLSF", "FSRS", "FFFF", "LSSS", "LLSS"}


def test_block_against_left_wall_on_floor():
    # docs/original_code.md §3.2 with the contacts of its §3.3 row 3 (test_stability_margin_c.py:58), in the order
    # written there:
    # wall (-0.5, 0.2), wall (-0.5, -0.2), floor (-0.5, -0.2), floor (0.5, -0.2).
    assert mode_words(BLOCK_POINTS, BLOCK_NORMALS) == BLOCK_MODES


@pytest.mark.parametrize("order", [p for p in itertools.permutations(range(4)) if p != (0, 1, 2, 3)])
def test_block_mode_list_fixes_the_contact_order(order):
    points, normals = [BLOCK_POINTS[i] for i in order], [BLOCK_NORMALS[i] for i in order]
    assert mode_words(points, normals) != BLOCK_MODES


def test_two_normals_at_one_vertex():
    # docs/original_code.md §3.2: floor normal then wall normal at the same point.
    assert mode_words([(0.4, -0.3), (0.4, -0.3)], [(0, 1), (1, 0)]) == {"SS", "SL", "FF", "RS"}


def test_pinched_block_never_separates():
    # Opposite normals on one line: a_1 v = vx = -a_2 v, so both touch and the two slips are independent.
    words = mode_words([(-0.5, 0), (0.5, 0)], [(1, 0), (-1, 0)])
    assert words == {x + y for x in "FRL" for y in "FRL"}


def test_order_is_deterministic_and_sorted():
    points, normals = [(-0.5, -0.5), (0.5, -0.5), (-0.5, -0.5)], [(0, 1), (0, 1), (1, 0)]
    modes = enumerate_modes(points, normals)
    assert modes == enumerate_modes(np.array(points), np.array(normals))
    assert modes == sorted(set(modes), key=lambda mode: [MODE_BY_CODE.index(m) for m in mode])
    assert modes[0] == ("separate",) * 3


BRUTE_FORCE_CASES = {1: 15, 2: 15, 3: 15, 4: 10, 5: 8}


@pytest.mark.parametrize(("n", "seed"), [(n, seed) for n, count in BRUTE_FORCE_CASES.items() for seed in range(count)])
def test_matches_lp_brute_force(n, seed):
    rng = np.random.default_rng(100 * n + seed)
    points, normals = random_contacts(rng, n)
    assert mode_words(points, normals) == reference_modes(points, normals)


@pytest.mark.parametrize("seed", range(40))
def test_same_modes_in_world_and_object_frame(seed):
    rng = np.random.default_rng(1000 + seed)
    points, normals = random_contacts(rng, 1 + seed % 6)
    q = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi)])
    world = enumerate_modes(se2.to_world_arrays(q, points), se2.rotate(q[2], normals))
    assert world == enumerate_modes(points, normals)


def test_sign_vectors_of_planes_sharing_one_line():
    # Rank 2: the planes x = 0, x + z = 0 and x - z = 0 all contain the y axis; each sector of the xz-plane counts.
    signs = {tuple(s) for s in sign_vectors(np.array([[1.0, 0, 0], [1, 0, 1], [1, 0, -1]]))}
    assert len(signs) == 1 + 6 + 6
    assert {(0, 0, 0), (1, 1, 1), (1, 1, -1), (0, 1, -1)} <= signs
    assert (1, -1, -1) not in signs
