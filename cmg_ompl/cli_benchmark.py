"""`cmg-ompl benchmark`: CMG and OMPL's planners raced on task files under OMPL's benchmark harness
(cmg_ompl.benchmarking), or a results database drawn."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from .cli_common import PICTURE_SUFFIXES, UsageError, output_ok, progress_printer
from .settings import MAX_TIME_LIMIT, Interval


def add_benchmark(commands) -> None:
    """The benchmark subcommand's parser."""
    from .benchmark_configs import DEFAULT_PLANNERS, MEMORY_LIMIT, RUNS, TIME_LIMIT

    bench = commands.add_parser("benchmark", help="race CMG and OMPL's planners on task files (OMPL's benchmark)",
                                description="Run each planner configuration --runs times on each task under OMPL's "
                                "benchmark harness, verify every run's plan, and write the runs into RESULTS.db "
                                "(OMPL's ompl_benchmark_statistics schema, for Planner Arena) and one OMPL log per "
                                "task and limits into --logs. A rerun into the same RESULTS.db adds only the missing "
                                "runs. With --plot, draw RESULTS.db instead. Exit 0 done, 2 bad input (nothing is "
                                "run).")
    bench.add_argument("tasks", nargs="*", metavar="TASK.toml", help="the task files")
    bench.add_argument("--planners", default=DEFAULT_PLANNERS, metavar="LIST",
                       help=f"configurations as OMPL names with settings (default {DEFAULT_PLANNERS})")
    bench.add_argument("--runs", type=Interval(1, integer=True).parse, default=RUNS, metavar="N",
                       help=f"runs per configuration and task (default {RUNS})")
    bench.add_argument("--time-limit", type=Interval(0.0, MAX_TIME_LIMIT, low_open=True).parse, default=TIME_LIMIT,
                       metavar="SECONDS",
                       help=f"per run (default {TIME_LIMIT:g})")
    bench.add_argument("--memory-limit", type=Interval(0, low_open=True).parse, default=MEMORY_LIMIT, metavar="MB",
                       help=f"per run (default {MEMORY_LIMIT:g})")
    bench.add_argument("--out", metavar="RESULTS.db", help="the SQLite database to fill")
    bench.add_argument("--logs", metavar="DIR", help="write one OMPL benchmark log per task (and limits) here")
    where = bench.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=Interval(1, integer=True).parse, metavar="N",
                       help="run on a local Dask cluster of N processes (default: one run after the other here)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on a running Dask scheduler's cluster")
    bench.add_argument("--plot", metavar="RESULTS.db", help="draw this database (with -o) instead of running")
    bench.add_argument("-o", metavar="OUT.png", dest="picture", help="the picture --plot writes")


def benchmark_command(args) -> int:
    """Run the benchmark into --out (or with --plot, draw a database)."""
    if args.plot:
        return _benchmark_plot(args)
    from .benchmarking import benchmark
    from .benchmark_configs import ConfigError, parse_configs
    from .benchmark_db import ResultsError

    if not args.tasks:
        raise UsageError("benchmark: give the task files (or --plot RESULTS.db -o OUT.png)")
    if args.out is None:
        raise UsageError("benchmark: the following argument is required: --out")
    if args.picture:
        raise UsageError("benchmark: -o goes with --plot")
    output_ok(args.out, "--out")
    if args.logs and Path(args.logs).exists() and not Path(args.logs).is_dir():
        raise UsageError(f"--logs {args.logs}: is a file, expected a folder")
    if (args.jobs or args.scheduler) and importlib.util.find_spec("distributed") is None:
        raise UsageError("--jobs and --scheduler need Dask distributed: pip install 'cmg-ompl[sweep]'")
    try:
        configs = parse_configs(args.planners)
    except ConfigError as error:
        raise UsageError(f"--planners: {error}") from None
    tasks = [Path(task) for task in args.tasks]
    from .benchmarking import task_specs

    task_specs(tasks)
    if args.jobs or args.scheduler:
        from .sweep import quiet_dask

        quiet_dask()
    print(f"{len(tasks)} task(s) x {len(configs)} configuration(s) x {args.runs} run(s) of {args.time_limit:g} s: "
          f"{', '.join(c.name for c in configs)}")
    try:
        rows = benchmark(tasks, configs, runs=args.runs, time_limit=args.time_limit, memory_limit=args.memory_limit,
                         out=args.out, logs=args.logs, jobs=args.jobs, scheduler=args.scheduler,
                         on_progress=progress_printer([]))
    except ResultsError as error:
        raise UsageError(f"--out {error}") from None
    print(_benchmark_summary(rows))
    print(f"wrote {args.out}" + (f" and the logs in {args.logs}" if args.logs else ""))
    return 0


def _benchmark_summary(rows: list[dict]) -> str:
    """Per task and configuration: runs solved, solved runs verified, median time."""
    import statistics

    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["task"], row["planner"]), []).append(row)
    lines = []
    for (task, planner), runs in groups.items():
        solved = [r for r in runs if r.get("solved")]
        median = statistics.median(float(r.get("time", 0.0)) for r in runs)
        lines.append(f"{task} | {planner}: solved {len(solved)}/{len(runs)}, verified "
                     f"{sum(bool(r.get('verified')) for r in solved)}/{len(solved)}, median time {median:.3g} s")
    return "\n".join(lines)


def _benchmark_plot(args) -> int:
    import sqlite3

    from .benchmark_plot import draw_benchmark

    if args.tasks or args.out:
        raise UsageError("benchmark --plot takes no task files nor --out; it draws RESULTS.db into -o OUT.png")
    if not args.picture:
        raise UsageError("benchmark --plot: the following argument is required: -o")
    output_ok(args.picture, "-o", PICTURE_SUFFIXES)
    if not Path(args.plot).is_file():
        raise UsageError(f"--plot {args.plot}: no such file")
    try:
        count = draw_benchmark(args.plot, args.picture)
    except (sqlite3.DatabaseError, ValueError) as error:
        raise UsageError(f"--plot {args.plot}: {error}") from None
    print(f"wrote {args.picture} ({count} experiment(s))")
    return 0
