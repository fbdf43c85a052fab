"""Raw against simplified plans: seeds 0-9 of every problem, each raw plan simplified and verified.

Prints, per task, the medians over the seeds, raw -> simplified, of contact_modes_in_path (runs), motion_states (the
distinct pairs of touching-contact modes and finger placements over the steps that move the object, rests left out)
next to the paper's Table I "contact modes in path", finger_states (the finger placements of those steps, the
paper's count for P6), finger_relocations, distinct_contact_states (rests included) and total_turn (radians), then
the median simplification time against the median planning time and how many simplified plans verified:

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

def counts(trajectory: Trajectory) -> tuple[float, ...]:
    """Runs, motion states, finger states, relocations, distinct contact states, total turn."""
    return (trajectory.contact_modes_in_path, trajectory.motion_states, trajectory.finger_states,
            trajectory.finger_relocations, trajectory.distinct_contact_states, trajectory.total_turn)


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
    cells = [f"{statistics.median(a):.3g} → {statistics.median(b):.3g}"
             for a, b in zip(zip(*raw), zip(*simplified))]
    return (f"| {problem.name} | {cells[0]} | {cells[1]} | {PAPER.get(problem.name, '–')} | {' | '.join(cells[2:])} "
            f"| {statistics.median(simplifying):.2f} | {statistics.median(planning):.2f} | {valid}/{len(seed_list)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=sorted((ROOT / "problems").glob("p*.toml")))
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="e.g. 0-9 (default) or 0,5")
    args = parser.parse_args()
    print("| task | runs (raw → simplified) | motion states | paper | finger states | finger relocations | "
          "distinct contact states | total turn, rad | simplification s | planning s | verified |")
    print("|---|---|---|---:|---|---|---|---|---:|---:|---:|")
    for path in args.tasks:
        print(row(path, args.seeds), flush=True)


if __name__ == "__main__":
    main()
