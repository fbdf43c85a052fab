"""The tables of docs/baselines.md: `cmg-ompl benchmark` with the arguments given, then one Markdown table per
experiment read back from its database, and CMG's median time against the best baseline configuration's.

  python benchmarks/ompl_benchmark.py TASK.toml... --out RESULTS.db [any other `cmg-ompl benchmark` option]
  python benchmarks/ompl_benchmark.py --summary RESULTS.db        # the tables only, from an existing database

The best baseline configuration of a task solves the most runs, then has the lowest median time; the ratio is
taken only where it solves a run. Times are OMPL's `time` column of every run (an unsolved run counts at the time
it stopped, about the limit).
"""

from __future__ import annotations

import sqlite3
import statistics
import sys
from collections import Counter
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's package, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cmg_ompl.benchmark_configs import CMG  # noqa: E402
from cmg_ompl.benchmark_plot import runs_by_experiment  # noqa: E402
from cmg_ompl.cli import main as cli_main  # noqa: E402


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _number(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _failed_checks(texts: list[str | None]) -> str:
    """The "check count" lists of several runs, summed per check."""
    total: Counter[str] = Counter()
    for text in texts:
        for item in (text or "").split(", "):
            if item:
                check, count = item.rsplit(" ", 1)
                total[check] += int(count)
    return ", ".join(f"{check} {n}" for check, n in sorted(total.items())) or "–"


def summary(database: Path) -> str:
    """Per experiment: runs solved, solved runs verified, median times, graph size, valid motion fraction and the
    verifier's failures over the solved runs, per configuration; then CMG against the best baseline."""
    with sqlite3.connect(database) as db:
        grouped = runs_by_experiment(db)
        extra = db.execute("SELECT e.name, e.timelimit, p.name, r.graph_states, r.valid_segment_fraction, "
                           "r.failed_checks, r.solved FROM runs r JOIN experiments e ON r.experimentid = e.id "
                           "JOIN plannerConfigs p ON r.plannerid = p.id ORDER BY e.id, p.id, r.id").fetchall()
    details: dict[tuple[str, float, str], list[tuple]] = {}
    for task, limit, planner, *values in extra:
        details.setdefault((task, limit, planner.removeprefix("geometric_")), []).append(values)
    lines = []
    for (task, limit), planners in grouped.items():
        lines += [f"### {task} (time limit {limit:g} s)", "",
                  "| planner | solved | verified | median time (s) | median time solved (s) | median graph states "
                  "| valid motion fraction | failed checks (solved runs) |", "|---|---|---|---|---|---|---|---|"]
        for planner, runs in planners.items():
            rows = details[(task, limit, planner)]
            solved = [r for r in runs if r[1]]
            fraction = "–" if planner.startswith(CMG) else _number(_median([r[1] or 0.0 for r in rows]), 3)
            lines.append(f"| {planner} | {len(solved)}/{len(runs)} | {sum(r[2] for r in solved)}/{len(solved)} "
                         f"| {_number(_median([r[0] for r in runs]))} | {_number(_median([r[0] for r in solved]))} "
                         f"| {_number(_median([r[0] or 0 for r in rows]), 0)} | {fraction} "
                         f"| {_failed_checks([r[2] for r in rows if r[3]])} |")
        lines += ["", _versus(planners), ""]
    return "\n".join(lines)


def _versus(planners: dict[str, list[tuple[float, bool, bool]]]) -> str:
    """CMG's median time against the best baseline configuration's (where one solves a run)."""
    cmg = planners.get(CMG)
    baselines = {name: runs for name, runs in planners.items() if not name.startswith(CMG)}
    if cmg is None or not baselines:
        return "(no CMG or no baseline configuration in this experiment)"
    mine = statistics.median(t for t, _, _ in cmg)
    best = min(baselines, key=lambda n: (-sum(s for _, s, _ in baselines[n]), statistics.median(
        t for t, _, _ in baselines[n])))
    solved = sum(s for _, s, _ in baselines[best])
    if not solved:
        return f"No baseline configuration solves a run; CMG's median time is {mine:.2f} s."
    theirs = statistics.median(t for t, _, _ in baselines[best])
    return (f"Best baseline: {best} ({solved}/{len(baselines[best])} solved), median time {theirs:.2f} s, against "
            f"CMG's {mine:.2f} s: {theirs / mine:.0f}x.")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--summary"] and len(argv) == 2:
        print(summary(Path(argv[1])))
        return 0
    status = cli_main(["benchmark", *argv])
    if status == 0:
        print(summary(Path(argv[argv.index("--out") + 1])))
    return status


if __name__ == "__main__":
    sys.exit(main())
