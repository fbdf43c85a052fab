"""Fingerprints of trees and trajectories, to prove a refactor changes no result.

For every task and seed it plans with the default parameters but a single tree (restarts off: the node cap ends
every run, so no time limit has to, and a result never depends on the machine's speed), simplification off
(--simplify turns it on), and prints one line: the task, the seed, a hash of the tree (every node's pose, parent
and fingers, as repr of floats) and a hash of the trajectory file without its times and without the stats added
since the fingerprints were first taken (ADDED_STATS, derived from the steps, which are hashed). Two runs of the
same code print the same lines; a
refactor that keeps the results must too:

  python benchmarks/fingerprint.py > before.txt      # on the old code
  python benchmarks/fingerprint.py | diff before.txt -
  python benchmarks/fingerprint.py --seeds 0-4 problems/p1_move_pivot.toml examples/*.toml
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

from cmg_ompl import load_problem, plan  # noqa: E402
from cmg_ompl.sweep import parse_seeds  # noqa: E402

ADDED_STATS = ("distinct_contact_states", "motion_states", "finger_states", "total_turn")
"""Stats left out of the hash, so that lines taken before they existed still compare."""

DEFAULT_TASKS = sorted((ROOT / "problems").glob("p*.toml")) + sorted((ROOT / "examples").glob("*.toml"))


def digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def fingerprint(path: Path, seed: int, simplify: bool = False) -> str:
    """'<task> s<seed> tree <hash> trajectory <hash>' for one planning run."""
    problem = load_problem(path)
    result = plan(problem, seed=seed, time_limit=1e5, restarts=False, simplify=simplify)
    tree = repr([(tuple(q.tolist()), int(p)) for q, p in zip(result.poses, result.parents)])
    data = json.loads(result.trajectory.to_json())
    data.pop("planning_time_s")
    data.pop("simplification_time_s", None)
    for key in ADDED_STATS:
        data["stats"].pop(key)
    return f"{problem.name} s{seed} tree {digest(tree)} trajectory {digest(json.dumps(data, sort_keys=True))}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=DEFAULT_TASKS)
    parser.add_argument("--seeds", type=parse_seeds, default=[0, 1, 2], help="e.g. 0-2 (default) or 0,5")
    parser.add_argument("--simplify", action="store_true", help="fingerprint the simplified plans")
    args = parser.parse_args()
    for path in args.tasks:
        for seed in args.seeds:
            print(fingerprint(path, seed, args.simplify), flush=True)


if __name__ == "__main__":
    main()
