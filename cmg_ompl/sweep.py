"""Many planning runs on Dask distributed: every (task, seed) planned and verified, results streamed back.

A `Run` carries the task itself (the dict its TOML file reads as), not its path, so that workers on other machines need
no shared disk; they send back the trajectory as JSON text and the client writes every file. The cluster is an embedded
`LocalCluster` of `jobs` single-threaded worker processes (the planner holds the GIL), or an existing one given its
scheduler's address. A run whose worker dies is rerun elsewhere by the scheduler (up to distributed's allowed-failures,
3); a run that raises is reported in its summary row, not retried: it would raise again.

`run_key` hashes what decides a run's result (the task, the seed, the time limit, the planner parameters and
the package version): a sweep into a folder that already holds a run's plan under the same key skips that run.
Files and summary rows are keyed by task name and seed, so the tasks of a sweep must have distinct names
(`make_runs` refuses two files of one name before anything runs).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import importlib
import json
import logging
import math
import signal
import time
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from .atomic import write_atomic
from .errors import ProblemError
from .settings import resolve

SUMMARY_COLUMNS = ("task", "seed", "solved", "valid", "planning_time_s", "simplification_time_s", "tree_nodes",
                   "path_nodes", "contact_modes_in_path", "distinct_contact_states", "finger_relocations", "error",
                   "run_key")
"""The columns of summary.csv, one row per run."""

@dataclass(frozen=True)
class Run:
    """One planning run: the task (its name, its file for messages, its content), the seed, the time limit and the
    planner parameters."""

    name: str
    source: str
    task: dict[str, Any]
    seed: int
    time_limit: float
    params: tuple[tuple[str, Any], ...] = ()

    @property
    def stem(self) -> str:
        """The plan file's name without suffix: '<task name>-s<seed>'."""
        return f"{self.name}-s{self.seed}"

    @property
    def run_key(self) -> str:
        """A hash of everything that decides the result (module docstring)."""
        from . import __version__

        blob = json.dumps([self.task, self.seed, self.time_limit, sorted(self.params), __version__], sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def parse_seeds(text: str) -> list[int]:
    """Seeds (>= 0) from a list of integers and ranges: "0-9", "0,3,5", "0-4,7"; argparse.ArgumentTypeError if
    the text is none."""
    seeds = []
    try:
        for part in text.split(","):
            low, _, high = part.strip().partition("-")
            seeds.extend(range(int(low), int(high or low) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad seed list {text!r}; expected e.g. 0-9 or 0,3,5") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"empty seed list {text!r}")
    return seeds


def make_runs(paths: Iterable[Path], seeds: Iterable[int], time_limit: float | None,
              params: dict[str, Any]) -> list[Run]:
    """The runs of every task file and seed, each task validated first: ProblemError on the first bad one, or on a
    task whose name another file has or that is no file name; ValueError on a parameter out of its range. The time
    limit (None: not given; params may give it too) resolves against each task file (settings.resolve)."""
    from .loader import load_problem

    runs = []
    seeds = list(seeds)
    sources: dict[str, str] = {}
    for path in paths:
        problem = load_problem(path)
        if problem.name in sources:
            raise ProblemError(f"{path}: name: {problem.name!r} is also the name of {sources[problem.name]}; a sweep "
                               f"keys its plan files and summary rows by task name, so give each task its own")
        if Path(problem.name).name != problem.name or problem.name in ("", ".", ".."):
            raise ProblemError(f"{path}: name: {problem.name!r} cannot name the sweep's plan files (<name>-s<seed>"
                               f".json): no folder separators")
        sources[problem.name] = str(path)
        limits, _ = resolve(problem, {"time_limit": time_limit, **params})
        with Path(path).open("rb") as handle:
            task = tomllib.load(handle)
        rest = tuple(sorted((name, value) for name, value in params.items() if name != "time_limit"))
        runs.extend(Run(problem.name, str(path), task, seed, limits.time_limit, rest) for seed in seeds)
    return runs


def execute(run: Run) -> dict[str, Any]:
    """Plan and verify one run (in a worker): the summary row's values, the verifier's first failure (or "") and
    the trajectory's JSON text."""
    from .api import plan
    from .loader import parse_problem
    from .verifier import verify

    problem = parse_problem(run.task, run.source)
    trajectory = plan(problem, seed=run.seed, time_limit=run.time_limit, **dict(run.params)).trajectory
    report = verify(problem, trajectory)
    return {"task": run.name, "seed": run.seed, "solved": trajectory.solved, "valid": report.valid,
            "planning_time_s": round(trajectory.planning_time_s, 4),
            "simplification_time_s": "" if trajectory.simplification_time_s is None else round(
                trajectory.simplification_time_s, 4), **trajectory.stats(), "error": "",
            "run_key": run.run_key, "first_failure": str(report.failures[0]) if report.failures else "",
            "trajectory": trajectory.to_json()}


def _crashed(run: Run, error: BaseException) -> dict[str, Any]:
    """The summary row of a run that raised: everything empty but the error."""
    return {**dict.fromkeys(SUMMARY_COLUMNS, ""), "task": run.name, "seed": run.seed,
            "error": f"{type(error).__name__}: {error}", "run_key": run.run_key}


@dataclass
class Progress:
    """Runs done of the total, failures (unsolved, invalid or crashed) and an estimate of the time left."""

    total: int
    done: int = 0
    failures: int = 0
    started: float = field(default_factory=time.perf_counter)

    def count(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failures += not (row["solved"] is True and row["valid"] is True)

    def line(self) -> str:
        elapsed = time.perf_counter() - self.started
        left = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        left_text = f"~{left:.0f} s left" if math.isfinite(left) else "time left unknown"
        width = 30
        filled = width * self.done // max(self.total, 1)
        return (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, {self.failures} "
                f"failed, {elapsed:.0f} s, {left_text}")


def quiet_dask(level: int = logging.ERROR) -> None:
    """Only messages of `level` and above from distributed's loggers (each has its own level, set from dask's
    config at import)."""
    importlib.import_module("distributed")  # creates its loggers
    for name in list(logging.root.manager.loggerDict):
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(level)


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run as each worker of dask_client's LocalCluster starts: the worker ignores SIGINT (a
    terminal's Ctrl-C reaches the whole process group, and only the client is to shut the cluster down) and logs
    nothing (a run's error reaches its summary row; the messages of an interrupted sweep's shutdown, cancelled
    runs and closed connections, are no news)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    quiet_dask(logging.CRITICAL + 1)


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT held back within the block (the cluster's start), then delivered if it came."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def dask_client(jobs: int | None, scheduler: str | None) -> Iterator[Any]:
    """A Dask client on the given scheduler, or on a new LocalCluster of `jobs` single-threaded processes set up by
    dask_setup (its dashboard on a free port: None would still claim 8787, dask/distributed#8136)."""
    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler, timeout="20s") as client:
            yield client
        return
    with _sigint_blocked():
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=":0",
                               preload=[__name__])
    with cluster, Client(cluster) as client:
        yield client


def stream(runs: list[Run], *, jobs: int | None = None, scheduler: str | None = None) -> Iterator[dict[str, Any]]:
    """Execute the runs on a Dask cluster and yield each result as it arrives (a crashed run: its error row)."""
    if not runs:
        return
    from distributed import as_completed

    with dask_client(jobs, scheduler) as client:
        pending = dict(zip(client.map(execute, runs, pure=False), runs))
        for future in as_completed(list(pending)):
            run = pending.pop(future)
            error = future.exception()
            yield _crashed(run, error) if error is not None else future.result()
            future.release()


def _read_summary(path: Path) -> dict[tuple[str, int], dict[str, str]]:
    """The rows of an existing summary.csv by (task, seed); {} if there is none."""
    if not path.exists():
        return {}
    with path.open(newline="", encoding="utf-8") as handle:
        return {(row["task"], int(row["seed"])): row for row in csv.DictReader(handle)}


def _summary_text(rows: Iterable[dict[str, Any]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=SUMMARY_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: (r["task"], int(r["seed"]))):
        writer.writerow(row)
    return out.getvalue()


def _done(run: Run, out: Path, kept: dict[tuple[str, int], dict[str, str]]) -> dict[str, str] | None:
    """The summary row of run kept in out, when out holds its plan under the same run_key without error; else None."""
    row = kept.get((run.name, run.seed))
    if row is not None and row["run_key"] == run.run_key and not row["error"] and (out / f"{run.stem}.json").exists():
        return row
    return None


def pending(runs: list[Run], out: Path) -> list[Run]:
    """The runs that a sweep into out would run: those it does not already hold (the module docstring)."""
    kept = _read_summary(out / "summary.csv")
    return [run for run in runs if _done(run, out, kept) is None]


def sweep(runs: list[Run], out: Path, *, jobs: int | None = None, scheduler: str | None = None,
          on_progress: Callable[[Progress], None] = lambda progress: None) -> list[dict[str, Any]]:
    """Run what `out` does not already hold, write each plan as out/<stem>.json and rewrite out/summary.csv after
    every result (all atomically); returns the summary rows of every run, skipped ones included. Interrupted, it
    keeps every run finished, and a sweep of the same runs into out resumes with the others."""
    out.mkdir(parents=True, exist_ok=True)
    summary = out / "summary.csv"
    kept = _read_summary(summary)
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    todo = []
    for run in runs:
        row = _done(run, out, kept)
        if row is not None:
            rows[(run.name, run.seed)] = row
        else:
            todo.append(run)
    progress = Progress(total=len(todo))
    on_progress(progress)
    stems = {(run.name, run.seed): run.stem for run in todo}
    for result in stream(todo, jobs=jobs, scheduler=scheduler):
        key = (result["task"], result["seed"])
        trajectory = result.pop("trajectory", None)
        if trajectory is not None:
            write_atomic(out / f"{stems[key]}.json", trajectory)
        rows[key] = result
        write_atomic(summary, _summary_text({**kept, **rows}.values()))
        progress.count(result)
        on_progress(progress)
    return [rows[(run.name, run.seed)] for run in runs]
