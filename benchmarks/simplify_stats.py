"""Raw against simplified plans: seeds 0-9 of every problem, each raw plan simplified and verified.

Prints, per problem, the medians of contact_modes_in_path (runs), distinct_contact_states and finger_relocations of
the raw paths and the simplified ones, the paper's Table I column, the motion states of both (the distinct pairs of
touching-contact modes and finger placements over the steps that move the object, rests left out) and the finger
placements those steps use (the paper's count for P6), and the median simplification time against the median
planning time:

  python benchmarks/simplify_stats.py [--seeds 0-9] [problems/p1_move_pivot.toml ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

from cmg_ompl import Trajectory, load_problem, plan, simplify, verify  # noqa: E402
from cmg_ompl.sweep import parse_seeds  # noqa: E402

PAPER = {"p1_move_pivot": 3, "p2_pick_blade": 3, "p3_unpacking": 5, "p4_cliff": 5, "p5_obstacle_course": 9,
         "p6_inhand_t": 4.5, "p7_planar_passage": 9.5}
"""The paper's Table I medians of "contact modes in path"."""

def counts(trajectory: Trajectory) -> tuple[int, ...]:
    """Runs, distinct contact states, relocations, then the motion states (distinct Step.mode_key pairs over the
    steps whose next pose differs) and the finger placements of those steps."""
    keys = [a.mode_key() for a, b in zip(trajectory.steps, trajectory.steps[1:]) if a.q != b.q]
    return (trajectory.contact_modes_in_path, trajectory.distinct_contact_states, trajectory.finger_relocations,
            len(set(keys)), len({fingers for _, fingers in keys}))


def row(path: Path, seed_list: list[int]) -> str:
    """One table row: the medians over the seeds, raw -> simplified, and how many simplified plans verified."""
    problem = load_problem(path)
    raw, simplified = [], []
    planning, simplifying, valid = [], [], 0
    for seed in seed_list:
        before = plan(problem, seed=seed, time_limit=problem.time_limit or 60.0, simplify=False).trajectory
        after = simplify(problem, before, seed=seed)
        raw.append(counts(before))
        simplified.append(counts(after))
        planning.append(before.planning_time_s)
        simplifying.append(after.simplification_time_s)
        valid += verify(problem, after).valid
    cells = [f"{statistics.median(a):g} → {statistics.median(b):g}" for a, b in zip(zip(*raw), zip(*simplified))]
    return (f"| {problem.name} | {cells[0]} | {cells[1]} | {PAPER.get(problem.name, '–')} | {cells[2]} | "
            f"{cells[3]} | {cells[4]} | {statistics.median(simplifying):.2f} | {statistics.median(planning):.2f} | "
            f"{valid}/{len(seed_list)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=sorted((ROOT / "problems").glob("p*.toml")))
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="e.g. 0-9 (default) or 0,5")
    args = parser.parse_args()
    print("| problem | runs (raw → simplified) | distinct contact states | paper | finger relocations | "
          "motion states | finger placements in motion | simplification s | planning s | verified |")
    print("|---|---|---|---:|---|---|---|---:|---:|---:|")
    for path in args.tasks:
        print(row(path, args.seeds), flush=True)


if __name__ == "__main__":
    main()
