"""Raw against simplified plans: seeds 0-9 of every problem, simplification on, every simplified plan verified.

Prints, per problem, the medians of contact_modes_in_path (runs), distinct_contact_states and finger_relocations of
the raw paths (stats.unsimplified) and the simplified ones, the paper's Table I column, and the median simplification
time against the median planning time:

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

from cmg_ompl import load_problem, plan, verify  # noqa: E402
from cmg_ompl.sweep import parse_seeds  # noqa: E402

PAPER = {"p1_move_pivot": 3, "p2_pick_blade": 3, "p3_unpacking": 5, "p4_cliff": 5, "p5_obstacle_course": 9,
         "p6_inhand_t": 4.5, "p7_planar_passage": 9.5}
"""The paper's Table I medians of "contact modes in path"."""

COUNTS = ("contact_modes_in_path", "distinct_contact_states", "finger_relocations")


def row(path: Path, seed_list: list[int]) -> str:
    """One table row: the medians over the seeds, raw -> simplified, and how many simplified plans verified."""
    problem = load_problem(path)
    raw = {key: [] for key in COUNTS}
    simplified = {key: [] for key in COUNTS}
    planning, simplifying, valid = [], [], 0
    for seed in seed_list:
        trajectory = plan(problem, seed=seed, time_limit=problem.time_limit or 60.0, simplify=True).trajectory
        stats = trajectory.stats()
        for key in COUNTS:
            raw[key].append(stats["unsimplified"][key])
            simplified[key].append(stats[key])
        planning.append(trajectory.planning_time_s)
        simplifying.append(trajectory.simplification_time_s)
        valid += verify(problem, trajectory).valid
    cells = [f"{statistics.median(raw[key]):g} → {statistics.median(simplified[key]):g}" for key in COUNTS]
    return (f"| {problem.name} | {cells[0]} | {cells[1]} | {PAPER.get(problem.name, '–')} | {cells[2]} | "
            f"{statistics.median(simplifying):.2f} | {statistics.median(planning):.2f} | {valid}/{len(seed_list)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=sorted((ROOT / "problems").glob("p*.toml")))
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="e.g. 0-9 (default) or 0,5")
    args = parser.parse_args()
    print("| problem | runs (raw → simplified) | distinct contact states | paper | finger relocations | "
          "simplification s | planning s | verified |")
    print("|---|---|---|---:|---|---:|---:|---:|")
    for path in args.tasks:
        print(row(path, args.seeds), flush=True)


if __name__ == "__main__":
    main()
