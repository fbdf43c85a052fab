"""CMGPlanner against OMPL's own planners under `ompl.tools.Benchmark`, one experiment per problem.

Every planner runs on the SAME SimpleSetup, `cmg_ompl.baseline.make_baseline_setup(problem)`: the problem's space,
validity checker, goal and start, plus the QuasistaticMotionValidator that makes OMPL's planners respect the
physics (see cmg_ompl/baseline.py for exactly what the baselines are allowed). CMGPlanner ignores the motion
validator: it integrates the physics itself. Same time limit and run count for all; no path simplification.

Each OMPL planner with a range (RRT, RRTConnect, KPIECE1, RRTstar) runs once per --ranges entry, as its own planner
configuration: "default" keeps OMPL's range (0.2 of the space's longest extent, set up by the planner) under OMPL's
name ("RRT"); a number r sets the range and names the configuration "RRT[range=r]", so that Planner Arena shows
them side by side (0.2 is CMGPlanner's step h). BITstar has no range and runs once.

Run from the repository root:
  python -m benchmarks.ompl_benchmark [--problems p1,p2] [--planners cmg,rrt,rrtconnect,kpiece1,rrtstar,bitstar]
                                      [--ranges default,0.2,0.5] [--runs N] [--time-limit S] [--seed N] [--out DIR]
                                      [--jobs N | --scheduler ADDRESS] [--runs-per-job K]

With --jobs or --scheduler the runs are split into Dask jobs, one per problem, planner and slice of --runs-per-job
runs, each in a fresh process with its own OMPL seed (--seed + the job's index; CMG's runs keep their run numbers
as seeds); their logs DIR/<problem>-<planner>-r<first run>.log merge into one database, as
`ompl_benchmark_statistics a.log b.log -d benchmark.db` would.

It writes DIR/<problem>.log (OMPL's benchmark log), converts all logs into DIR/benchmark.db (ompl.tools'
readBenchmarkLog, as ompl_benchmark_statistics does) and prints a Markdown summary per problem read back from the
DB. Extra run columns, patched into the recorded experiment after each benchmark:
  CMG:       graph_states, graph_motions (its tree), nodes_in_path, modes_in_path, relocations, verified
             (cmg_ompl.verify of the plan, or of the path to the closest node when unsolved), planner_seed
             (run k uses seed k); its settings (without the seed) go into plannerConfigs.settings.
  baselines: valid_motions, invalid_motions and valid_segment_fraction from the validator's own counters (OMPL's
             stay at 0 for a Python validator). They include OMPL's check of the solution path after the run. When
             the run left a path (exact or approximate), nodes_in_path, modes_in_path, relocations and verified of
             its trajectory (cmg_ompl.baseline.baseline_trajectory: the validator's sub-steps, the placement that
             carried each motion, relocations between motions).
  both:      failed_checks ("check count" pairs, comma-separated) and relocation_failures from the verifier.
OMPL's correct_solution re-checks each path with the motion validator, so for CMG it only says whether the
baseline validator accepts CMG's steps; `verified` is every planner's correctness, `solved` only says that the path
ends in the goal.

BIT*'s ImplicitGraph::updateStartAndGoalStates pulls every goal sample before planning, which is why the goal
offers setup.GOAL_SAMPLES (1000) samples, not an unbounded count (with 2^31 - 1 a 1 s solve never returned).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sqlite3
import statistics
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ompl import base as ob  # noqa: E402
from ompl import geometric as og  # noqa: E402
from ompl import tools as ot  # noqa: E402
from ompl import util as ou  # noqa: E402

from benchmarks.table1 import parse_problems  # noqa: E402
from cmg_ompl.atomic import write_atomic  # noqa: E402
from cmg_ompl.baseline import (QuasistaticMotionValidator, baseline_trajectory, make_baseline_setup,  # noqa: E402
                               path_poses)
from cmg_ompl.planner import CMGPlanner  # noqa: E402
from cmg_ompl.problem import Problem, load_problem  # noqa: E402
from cmg_ompl.sweep import quiet_dask  # noqa: E402
from cmg_ompl.trajectory import Trajectory  # noqa: E402
from cmg_ompl.verifier import verify  # noqa: E402

log = logging.getLogger("benchmarks.ompl_benchmark")

OMPL_PLANNERS: dict[str, Callable[[ob.SpaceInformation], ob.Planner]] = {
    "rrt": og.RRT,
    "rrtconnect": og.RRTConnect,
    "kpiece1": og.KPIECE1,
    "rrtstar": og.RRTstar,
    "bitstar": og.BITstar,
}
RANGED = ("rrt", "rrtconnect", "kpiece1", "rrtstar")
"""The OMPL planners that have a range (setRange)."""
PLANNERS = ("cmg", *OMPL_PLANNERS)
DEFAULT_RANGE = "default"
RANGES = (DEFAULT_RANGE, 0.2, 0.5)
CMG_NAME = "CMG"
DATABASE = "benchmark.db"
RELOCATION_CHECK = "relocation-equilibrium"


def parse_planners(text: str) -> list[str]:
    """Planner keys from a comma-separated list, each one of PLANNERS."""
    names = [name.strip().lower() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in PLANNERS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown planner {unknown[0] if unknown else text!r}; "
                                         f"known: {', '.join(PLANNERS)}")
    return names


def parse_ranges(text: str) -> list[str | float]:
    """Ranges from a comma-separated list, each DEFAULT_RANGE or a number > 0."""
    ranges: list[str | float] = []
    for item in (part.strip().lower() for part in text.split(",") if part.strip()):
        ranges.append(item if item == DEFAULT_RANGE else positive(float)(item))
    if not ranges:
        raise argparse.ArgumentTypeError(f"no range in {text!r}")
    return ranges


def configuration_name(base: str, range_: str | float) -> str:
    """The planner configuration's name: OMPL's name for the default range, else "<name>[range=<r>]"."""
    return base if range_ == DEFAULT_RANGE else f"{base}[range={range_:g}]"


def ranged(factory: Callable[[ob.SpaceInformation], ob.Planner], range_: float
           ) -> Callable[[ob.SpaceInformation], ob.Planner]:
    """An allocator of factory's planner with the range set and named by configuration_name."""
    def allocate(si: ob.SpaceInformation) -> ob.Planner:
        planner = factory(si)
        planner.setName(configuration_name(planner.getName(), range_))
        planner.setRange(range_)
        return planner
    return allocate


def allocators(planners: Sequence[str], ranges: Sequence[str | float]
               ) -> list[Callable[[ob.SpaceInformation], ob.Planner]]:
    """The OMPL planner configurations to benchmark, in order: each ranged planner once per range, the others once."""
    configurations = []
    for name in planners:
        if name == "cmg":
            continue
        factory = OMPL_PLANNERS[name]
        for range_ in (ranges if name in RANGED else [DEFAULT_RANGE]):
            configurations.append(factory if range_ == DEFAULT_RANGE else ranged(factory, range_))
    return configurations


def positive(kind: type) -> Callable[[str], float | int]:
    """An argparse type: a number of `kind` greater than zero."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
        return value
    return parse


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.ompl_benchmark", description=__doc__.split("\n")[0])
    parser.add_argument("--problems", type=parse_problems, default=parse_problems("p1,p2"),
                        help="comma-separated problem names, matched by prefix in problems/ (default p1,p2)")
    parser.add_argument("--planners", type=parse_planners, default=list(PLANNERS),
                        help=f"comma-separated, of {', '.join(PLANNERS)} (default all)")
    parser.add_argument("--ranges", type=parse_ranges, default=list(RANGES),
                        help="comma-separated ranges for RRT, RRTConnect, KPIECE1 and RRTstar, each 'default' "
                             "(OMPL's) or a number (default default,0.2,0.5)")
    parser.add_argument("--runs", type=positive(int), default=3, help="runs per planner (default 3)")
    parser.add_argument("--time-limit", type=positive(float), default=10.0, help="seconds per run (default 10)")
    parser.add_argument("--seed", type=positive(int), default=1, help="OMPL's global seed (default 1)")
    parser.add_argument("--out", type=Path, default=Path("ompl_benchmark"), help="output directory")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=positive(int), help="split the runs into Dask jobs on a local cluster of N "
                                                          "processes (default: everything in this process)")
    where.add_argument("--scheduler", help="split the runs into jobs on this Dask scheduler's cluster")
    parser.add_argument("--runs-per-job", type=positive(int), default=1,
                        help="runs of one planner per distributed job (default 1)")
    parser.add_argument("--first-run", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--logs-only", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


class RunRecorder:
    """Per-run extras collected by the pre- and post-run events, patched into the experiment afterwards; each run
    ends with a progress line on stderr (of `runs` per planner)."""

    def __init__(self, problem: Problem, runs: int, first_run: int = 0):
        self.problem = problem
        self.runs = runs
        self.extras: dict[str, list[dict[str, str]]] = {}
        self.cmg_settings: dict[str, str] = {}
        self.cmg_runs = first_run

    def pre_run(self, planner: ob.Planner) -> None:
        """Zero the validator's counters and forget its carriers; give CMG run k the seed k."""
        try:
            _validator(planner).reset()
            if isinstance(planner, CMGPlanner):
                planner.seed = self.cmg_runs
                self.cmg_runs += 1
        except Exception:  # an exception here would abort the whole benchmark
            log.exception("pre-run event failed")

    def post_run(self, planner: ob.Planner, run) -> None:
        """Record this run's extras: exactly one entry per run, so that they line up with the recorded runs."""
        extras: dict[str, str] = {}
        try:
            extras = self._cmg_extras(planner) if isinstance(planner, CMGPlanner) else self._baseline_extras(planner)
        except Exception:  # an exception here would abort the whole benchmark
            log.exception("post-run event failed; the run's extra columns stay empty")
        done = self.extras.setdefault(planner.getName(), [])
        done.append(extras)
        solved = "solved" if planner.getProblemDefinition().hasExactSolution() else "not solved"
        print(f"  {planner.getName()} run {len(done)}/{self.runs}: {solved}", file=sys.stderr, flush=True)

    def _cmg_extras(self, planner: CMGPlanner) -> dict[str, str]:
        self.cmg_settings = {key: str(value) for key, value in planner.settings().items() if key != "seed"}
        nodes = len(planner.tree)
        return {"graph states INTEGER": str(nodes), "graph motions INTEGER": str(max(0, nodes - 1)),
                **self._verification(planner.trajectory()), "planner seed INTEGER": str(planner.seed)}

    def _baseline_extras(self, planner: ob.Planner) -> dict[str, str]:
        """The validator's counters and, when the run left a path, its trajectory's statistics and verdict."""
        validator = _validator(planner)
        valid, invalid = validator.valid_motions, validator.invalid_motions
        fraction = valid / (valid + invalid) if valid + invalid else 0.0
        extras = {"valid motions INTEGER": str(valid), "invalid motions INTEGER": str(invalid),
                  "valid segment fraction REAL": f"{fraction:.6g}"}
        pdef = planner.getProblemDefinition()
        if pdef.hasSolution():
            data = ob.PlannerData(planner.getSpaceInformation())
            planner.getPlannerData(data)
            trajectory = baseline_trajectory(validator, path_poses(pdef.getSolutionPath()),
                                             solved=pdef.hasExactSolution(), tree_nodes=data.numVertices())
            extras.update(self._verification(trajectory))
        return extras

    def _verification(self, trajectory: Trajectory) -> dict[str, str]:
        """The trajectory's path statistics and cmg_ompl.verify's verdict, with the failures counted by check."""
        report = verify(self.problem, trajectory)
        failed = Counter(f.check for f in report.failures)
        return {"nodes in path INTEGER": str(trajectory.path_nodes),
                "modes in path INTEGER": str(trajectory.contact_modes_in_path),
                "relocations INTEGER": str(trajectory.finger_relocations),
                "verified BOOLEAN": str(int(report.valid)),
                "relocation failures INTEGER": str(failed[RELOCATION_CHECK]),
                "failed checks VARCHAR(512)": ", ".join(f"{check} {n}" for check, n in sorted(failed.items()))}

    def patch(self, experiment) -> None:
        """Write the extras into the recorded runs and CMG's settings into its common properties."""
        for pe in experiment.planners:
            name = pe.name.removeprefix("geometric_")
            for run, extras in zip(pe.runs, self.extras.get(name, [])):
                for key, value in extras.items():
                    run[key] = value
            if name == CMG_NAME:
                for key, value in self.cmg_settings.items():
                    pe.common[key] = value


def _validator(planner: ob.Planner) -> QuasistaticMotionValidator:
    return planner.getSpaceInformation().getMotionValidator()


def run_problem(path: Path, planners: Sequence[str], ranges: Sequence[str | float], runs: int, time_limit: float,
                out: Path, first_run: int = 0, log_name: str | None = None) -> Path:
    """Benchmark the planners (the ranged ones once per range) on one problem, CMG's runs seeded from first_run on;
    returns the log file written (out/<problem>.log unless log_name is given)."""
    problem = load_problem(path)
    ss = make_baseline_setup(problem)
    benchmark = ot.Benchmark(ss, problem.name)
    if "cmg" in planners:
        benchmark.addPlannerAllocator(lambda si: CMGPlanner(si, problem, name=CMG_NAME))
    for allocator in allocators(planners, ranges):
        benchmark.addPlannerAllocator(allocator)
    recorder = RunRecorder(problem, runs, first_run)
    benchmark.setPreRunEvent(recorder.pre_run)
    benchmark.setPostRunEvent(recorder.post_run)
    request = ot.Request(maxTime=time_limit, runCount=runs, displayProgress=False, saveConsoleOutput=False,
                         simplify=False)
    benchmark.benchmark(request)
    recorder.patch(benchmark.getRecordedExperimentData())
    log_file = out / (log_name or f"{problem.name}.log")
    benchmark.saveResultsToFile(str(log_file))
    print(f"wrote {log_file}", file=sys.stderr, flush=True)
    return log_file


def write_database(logs: Sequence[Path], database: Path) -> None:
    """Convert the logs into a fresh SQLite database with OMPL's parser and views (its progress lines go to
    stderr, so that stdout holds only the summary)."""
    database.unlink(missing_ok=True)
    with contextlib.redirect_stdout(sys.stderr):
        ot.readBenchmarkLog(str(database), [str(p) for p in logs], False)
        ot.computeViews(str(database), False)


def _median(values: list) -> float | None:
    present = [v for v in values if v is not None]
    return statistics.median(present) if present else None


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


def _first_solutions(db: sqlite3.Connection) -> dict[int, float]:
    """Run id -> the earliest progress time with a finite best cost (planners that report progress: RRT*, BIT*)."""
    if "best_cost" not in {row[1] for row in db.execute("PRAGMA table_info(progress)")}:
        return {}
    return dict(db.execute("SELECT runid, MIN(time) FROM progress WHERE best_cost < 1e300 GROUP BY runid"))


def summary(database: Path) -> str:
    """Markdown tables, one per experiment, read from the DB, per planner configuration: runs solved, solved runs
    verified, median time and graph size, the median time to the first solution of the solved runs (the progress
    record's for planners that keep optimizing until the limit, else the run's time), the baselines' median valid
    motion fraction, and the verifier's failures summed over the solved runs."""
    with sqlite3.connect(database) as db:
        columns = {row[1] for row in db.execute("PRAGMA table_info(runs)")}
        optional = [f"r.{c}" if c in columns else "NULL" for c in ("verified", "valid_segment_fraction",
                                                                     "failed_checks")]
        rows = db.execute(
            f"SELECT e.name, e.timelimit, p.name, r.solved, r.time, r.graph_states, {', '.join(optional)}, r.id "
            "FROM runs r JOIN experiments e ON r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id "
            "ORDER BY e.id, r.id").fetchall()
        first = _first_solutions(db)
    tables: dict[tuple[str, float], dict[str, list[tuple]]] = {}
    for experiment, limit, planner, *values in rows:
        tables.setdefault((experiment, limit), {}).setdefault(planner.removeprefix("geometric_"), []).append(values)
    lines = []
    for (experiment, limit), planners in tables.items():
        lines += [f"### {experiment} (time limit {limit:g} s)", "",
                  "| planner | solved | verified | median time (s) | median first solution (s) | median graph states "
                  "| valid motion fraction | failed checks (solved runs) |",
                  "|---|---|---|---|---|---|---|---|"]
        for planner, runs in planners.items():
            solved = [r for r in runs if r[0]]
            fraction = "–" if planner == CMG_NAME else _number(_median([r[4] for r in runs]), 3)
            first_solution = _median([first.get(r[6], r[1]) for r in solved])
            lines.append(f"| {planner} | {len(solved)}/{len(runs)} | {sum(bool(r[3]) for r in solved)}/{len(solved)} "
                         f"| {_number(_median([r[1] for r in runs]))} | {_number(first_solution)} "
                         f"| {_number(_median([r[2] for r in runs]), 0)} | {fraction} "
                         f"| {_failed_checks([r[5] for r in solved])} |")
        lines.append("")
    return "\n".join(lines)


def jobs_of(args: argparse.Namespace) -> list[list[str]]:
    """The command lines of the distributed jobs: one per problem, planner and slice of at most --runs-per-job
    runs, each with its own OMPL seed (args.seed + job index) and CMG seeds (the slice's run numbers)."""
    ranges = ",".join(str(r) for r in args.ranges)
    jobs = []
    for path in args.problems:
        for planner in args.planners:
            for first in range(0, args.runs, args.runs_per_job):
                count = min(args.runs_per_job, args.runs - first)
                jobs.append(["--problems", path.stem, "--planners", planner, "--ranges", ranges, "--runs", str(count),
                             "--first-run", str(first), "--time-limit", str(args.time_limit),
                             "--seed", str(args.seed + len(jobs)), "--logs-only"])
    return jobs


def run_job(argv: list[str]) -> tuple[str, str]:
    """One job in a fresh process (OMPL's seed can be set only once per process): its log's name and text. The
    worker needs this repository at the same path."""
    with tempfile.TemporaryDirectory() as folder:
        subprocess.run([sys.executable, str(Path(__file__).resolve()), *argv, "--out", folder], check=True,
                       capture_output=True, text=True)
        log_file = next(Path(folder).glob("*.log"))
        return log_file.name, log_file.read_text()


def run_distributed(args: argparse.Namespace) -> list[Path]:
    """Every job on Dask (a LocalCluster of --jobs processes or --scheduler's cluster); the logs written to --out."""
    from distributed import Client, LocalCluster, as_completed

    jobs = jobs_of(args)
    with contextlib.ExitStack() as stack:
        if args.scheduler:
            client = stack.enter_context(Client(args.scheduler, timeout="20s"))
        else:
            cluster = stack.enter_context(LocalCluster(n_workers=args.jobs, threads_per_worker=1,
                                                       dashboard_address=":0"))
            client = stack.enter_context(Client(cluster))
        logs = []
        for done, future in enumerate(as_completed(client.map(run_job, jobs, pure=False)), start=1):
            name, text = future.result()
            logs.append(args.out / name)
            write_atomic(logs[-1], text)
            print(f"job {done}/{len(jobs)}: wrote {logs[-1]}", file=sys.stderr, flush=True)
    return sorted(logs)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    ou.RNG.setSeed(args.seed)
    ou.setLogLevel(ou.LOG_ERROR)  # RRTConnect warns about every invalid goal sample
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.jobs or args.scheduler:
        quiet_dask()
        logs = run_distributed(args)
    else:
        logs = []
        for path in args.problems:
            print(f"benchmarking {path.stem}: {', '.join(args.planners)}, {args.runs} runs x {args.time_limit:g} s",
                  file=sys.stderr, flush=True)
            job_log = f"{path.stem}-{'-'.join(args.planners)}-r{args.first_run}.log" if args.logs_only else None
            logs.append(run_problem(path, args.planners, args.ranges, args.runs, args.time_limit, args.out,
                                    args.first_run, job_log))
    if args.logs_only:
        return 0
    database = args.out / DATABASE
    write_database(logs, database)
    print(f"wrote {database}", file=sys.stderr, flush=True)
    print(summary(database))
    return 0


if __name__ == "__main__":
    sys.exit(main())
