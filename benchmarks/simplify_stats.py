"""Raw against simplified plans: seeds 0-9 of every problem, each raw plan simplified and verified.

Prints, per task, the medians over the seeds, raw -> simplified, of contact_modes_in_path (runs), motion_states (the
distinct pairs of touching-contact modes and finger placements over the steps that move the object, rests left out)
next to the paper's Table I "contact modes in path", finger_states (the finger placements of those steps, the
paper's count for P6), finger_relocations, distinct_contact_states (rests included) and total_turn (radians), then
the median simplification time against the median planning time and how many simplified plans verified:

  python benchmarks/simplify_stats.py [--seeds 0-9] [--families mirrored,friction,...] [TASK.toml ...]

With --families, each task's variants of those families (cmg_ompl.variants) run instead of the task, one row per
family pooling its variants of all the tasks.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

from cmg_ompl import Trajectory, load_problem, plan, simplify, verify  # noqa: E402
from cmg_ompl.problem import Problem  # noqa: E402
from cmg_ompl.sweep import parse_seeds  # noqa: E402
from cmg_ompl.variants import FAMILIES, variants  # noqa: E402

PAPER = {"p1_move_pivot": 3, "p2_pick_blade": 3, "p3_unpacking": 5, "p4_cliff": 5, "p5_obstacle_course": 9,
         "p6_inhand_t": 4.5, "p7_planar_passage": 9.5}
"""The paper's Table I medians of "contact modes in path"."""

def counts(trajectory: Trajectory) -> tuple[float, ...]:
    """Runs, motion states, finger states, relocations, distinct contact states, total turn."""
    return (trajectory.contact_modes_in_path, trajectory.motion_states, trajectory.finger_states,
            trajectory.finger_relocations, trajectory.distinct_contact_states, trajectory.total_turn)


def runs(problem: Problem, seed_list: list[int]) -> list[tuple]:
    """Per seed: the counts of the raw plan and of the simplified one, the planning and simplification times, and
    whether the simplified plan verified."""
    out = []
    for seed in seed_list:
        before = plan(problem, seed=seed, time_limit=problem.time_limit or 60.0, simplify=False).trajectory
        after = simplify(problem, before, seed=seed)
        out.append((counts(before), counts(after), before.planning_time_s, after.simplification_time_s,
                    verify(problem, after).valid))
    return out


def row(name: str, results: list[tuple]) -> str:
    """One table row: the medians over the runs, raw -> simplified, and how many simplified plans verified."""
    raw, simplified, planning, simplifying, valid = zip(*results)
    cells = [f"{statistics.median(a):.3g} → {statistics.median(b):.3g}"
             for a, b in zip(zip(*raw), zip(*simplified))]
    return (f"| {name} | {cells[0]} | {cells[1]} | {PAPER.get(name, '–')} | {' | '.join(cells[2:])} "
            f"| {statistics.median(simplifying):.2f} | {statistics.median(planning):.2f} | "
            f"{sum(valid)}/{len(valid)} |")


def family_rows(paths: list[Path], families: list[str], seed_list: list[int]) -> list[str]:
    """One row per family: its variants of every task, each with every seed (variants that do not validate are
    left out, as benchmarks/variants.py drops them)."""
    pooled = defaultdict(list)
    for path in paths:
        task = tomllib.loads(path.read_text(encoding="utf-8"))
        for variant in variants(task, str(path), families):
            if variant.problem is not None:
                pooled[variant.family].extend(runs(variant.problem, seed_list))
    return [row(family, pooled[family]) for family in families if pooled[family]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=sorted((ROOT / "problems").glob("p*.toml")))
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="e.g. 0-9 (default) or 0,5")
    parser.add_argument("--families", type=lambda text: text.split(","),
                        help=f"comma-separated variant families of the tasks instead ({', '.join(FAMILIES)})")
    args = parser.parse_args()
    unknown = sorted(set(args.families or ()) - set(FAMILIES))
    if unknown:
        parser.error(f"--families: unknown {', '.join(unknown)}")
    print("| task | runs (raw → simplified) | motion states | paper | finger states | finger relocations | "
          "distinct contact states | total turn, rad | simplification s | planning s | verified |")
    print("|---|---|---|---:|---|---|---|---|---:|---:|---:|")
    if args.families:
        print("\n".join(family_rows(args.tasks, args.families, args.seeds)))
        return
    for path in args.tasks:
        problem = load_problem(path)
        print(row(problem.name, runs(problem, args.seeds)), flush=True)


if __name__ == "__main__":
    main()
