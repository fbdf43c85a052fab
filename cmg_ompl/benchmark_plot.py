"""The picture of a benchmark database, in the spirit of Planner Arena's default charts: per experiment (task and
time limit) a row of two panels, the box plot of each configuration's run times (unsolved runs drawn as crosses,
the time limit dashed) and its rates of solved runs and of runs solved with a verified plan."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from .benchmark_db import PREFIX


def runs_by_experiment(db: sqlite3.Connection) -> dict[tuple[str, float], dict[str, list[tuple[float, bool, bool]]]]:
    """(task, time limit) -> configuration -> [(time, solved, verified)] in run order."""
    columns = {row[1] for row in db.execute("PRAGMA table_info(runs)")}
    verified = "r.verified" if "verified" in columns else "NULL"
    rows = db.execute(f"SELECT e.name, e.timelimit, p.name, r.time, r.solved, {verified} FROM runs r JOIN experiments "
                      "e ON r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id ORDER BY e.id, p.id, r.id")
    grouped: dict[tuple[str, float], dict[str, list[tuple[float, bool, bool]]]] = {}
    for task, limit, planner, seconds, solved, good in rows:
        grouped.setdefault((task, limit), {}).setdefault(planner.removeprefix(PREFIX), []).append(
            (float(seconds or 0.0), bool(solved), bool(good)))
    return grouped


def draw_benchmark(database: str | Path, out: str | Path) -> int:
    """Draw the database's experiments into out; returns how many were drawn (ValueError when none)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with sqlite3.connect(database) as db:
        grouped = runs_by_experiment(db)
    if not grouped:
        raise ValueError(f"{database}: no benchmark runs to draw")
    widest = max(len(planners) for planners in grouped.values())
    figure, axes = plt.subplots(len(grouped), 2, squeeze=False, figsize=(4.0 + 1.1 * widest, 3.2 * len(grouped)),
                                gridspec_kw={"width_ratios": [3, 2]})
    for (task, limit), (times, rates) in zip(grouped, axes):
        planners = grouped[(task, limit)]
        _times_panel(times, planners, limit)
        times.set_title(f"{task}: time per run (limit {limit:g} s)", fontsize=9)
        _rates_panel(rates, planners, widest)
        rates.set_title("runs solved / solved and verified", fontsize=9)
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return len(grouped)


def _times_panel(axis, planners: dict[str, list[tuple[float, bool, bool]]], limit: float) -> None:
    names = list(planners)
    positions = range(1, len(names) + 1)
    axis.boxplot([[t for t, _, _ in planners[name]] for name in names], positions=list(positions), widths=0.5)
    for x, name in zip(positions, names):
        unsolved = [t for t, solved, _ in planners[name] if not solved]
        axis.plot([x] * len(unsolved), unsolved, "x", color="tab:red", markersize=5)
    axis.axhline(limit, color="grey", linestyle="--", linewidth=0.8)
    axis.set_yscale("log")
    shortest = min(t for runs in planners.values() for t, _, _ in runs)
    axis.set_ylim(min(0.8 * shortest, limit / 10), 1.5 * limit)  # a decade at least: readable log ticks
    axis.set_ylabel("time (s)")
    axis.set_xticks(list(positions), names, rotation=30, ha="right", fontsize=8)
    if any(not solved for runs in planners.values() for _, solved, _ in runs):
        axis.plot([], [], "x", color="tab:red", label="unsolved run")
        axis.legend(fontsize=7, loc="lower right")


def _rates_panel(axis, planners: dict[str, list[tuple[float, bool, bool]]], slots: int) -> None:
    names = list(planners)
    solved = [sum(s for _, s, _ in planners[n]) / len(planners[n]) for n in names]
    good = [sum(s and v for _, s, v in planners[n]) / len(planners[n]) for n in names]
    x = range(len(names))
    axis.bar([i - 0.2 for i in x], solved, width=0.4, label="solved", color="tab:blue")
    axis.bar([i + 0.2 for i in x], good, width=0.4, label="solved, verified", color="tab:green")
    axis.set_ylim(0, 1.05)
    axis.set_xlim(-0.6, slots - 0.4)  # bars of one width in every row
    axis.set_ylabel("fraction of runs")
    axis.set_xticks(list(x), names, rotation=30, ha="right", fontsize=8)
    axis.legend(fontsize=7)
