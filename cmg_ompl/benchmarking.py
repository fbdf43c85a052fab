"""`cmg_ompl.benchmark`: planner configurations raced on task files under OMPL's benchmark harness, every run's plan
verified, the results in OMPL's database schema and log format (Planner Arena reads both).

Each run is one configuration on one task under `ompl.tools.Benchmark` (benchmark_run). Runs go in this process
one after the other, or, with `jobs` or `scheduler`, on Dask distributed as `sweep`'s runs do (they carry the task's
content, not its path, and send their results back; the client writes every file). Results go into the SQLite
database `out` as each run finishes (benchmark_db); a rerun into the same database adds only the runs it lacks,
per task, limits, configuration and run number. Logs, one per experiment (task and limits), are written from the
database.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Sequence

from .benchmark_configs import DEFAULT_PLANNERS, MEMORY_LIMIT, RUNS, TIME_LIMIT, Config, parse_configs

if TYPE_CHECKING:
    from .benchmark_db import ExperimentKey
    from .benchmark_run import RunSpec


class RunProgress:
    """Runs done of the total and the runs solved and verified, with an estimate of the time left."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.done = 0
        self.good = 0
        self.started = time.perf_counter()

    def count(self, properties: dict[str, str]) -> None:
        self.done += 1
        self.good += properties.get("solved BOOLEAN") == "1" and properties.get("verified BOOLEAN") == "1"

    def line(self) -> str:
        elapsed = time.perf_counter() - self.started
        left = f"~{elapsed / self.done * (self.total - self.done):.0f} s left" if self.done else "time left unknown"
        width = 30
        filled = width * self.done // max(self.total, 1)
        return (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, {self.good} solved and "
                f"verified, {elapsed:.0f} s, {left}")


def task_specs(paths: Iterable[str | Path]) -> list[tuple[str, str, dict[str, Any]]]:
    """(name, file, content) of every task file, each validated first (ProblemError on the first bad one)."""
    import tomllib

    from .loader import load_problem

    tasks = []
    for path in paths:
        problem = load_problem(path)
        with Path(path).open("rb") as handle:
            tasks.append((problem.name, str(path), tomllib.load(handle)))
    return tasks


def task_hash(task: dict[str, Any]) -> str:
    """A hash of the task file's content: runs of an edited task are not mixed with the old ones."""
    import hashlib
    import json

    return hashlib.sha256(json.dumps(task, sort_keys=True, default=str).encode()).hexdigest()[:16]


def benchmark(tasks: Sequence[str | Path], planners: str | Sequence[str | Config] = DEFAULT_PLANNERS, *,
              runs: int = RUNS, time_limit: float = TIME_LIMIT, memory_limit: float = MEMORY_LIMIT,
              out: str | Path | None = None, logs: str | Path | None = None, jobs: int | None = None,
              scheduler: str | None = None,
              on_progress: Callable[[RunProgress], None] = lambda progress: None) -> list[dict[str, Any]]:
    """Run every configuration `runs` times on every task file and return one dict per run (task, planner, the
    time limit and the run's columns: time, solved, verified, ...), the runs an earlier call left in `out`
    included. `planners` is a list like "cmg,RRT[range=0.2]" (benchmark_configs) or of Configs. `out`: the
    SQLite database to fill (none: a temporary one); `logs`: a folder for one OMPL log per task."""
    import tempfile

    from .benchmark_db import ExperimentKey, add_run, find_experiment, open_results, records

    configs = _configs(planners)
    if runs < 1 or not time_limit > 0 or not memory_limit > 0:
        raise ValueError(f"runs must be >= 1 and the limits > 0, got {runs}, {time_limit}, {memory_limit}")
    specs = task_specs(tasks)
    with tempfile.TemporaryDirectory() as scratch:
        db = open_results(out if out is not None else Path(scratch) / "results.db")
        try:
            keys = {name: ExperimentKey(name, task_hash(task), float(time_limit), float(memory_limit))
                    for name, _, task in specs}
            todo = _missing(db, specs, keys, configs, runs, float(time_limit), float(memory_limit))
            progress = RunProgress(len(todo))
            on_progress(progress)
            for spec, result in _results(todo, jobs, scheduler):
                add_run(db, keys[spec.name], runs, spec.config.name, result)
                progress.count(result["properties"])
                on_progress(progress)
            if logs is not None:
                write_logs(db, Path(logs))
            return records(db, [e for e in (find_experiment(db, key) for key in keys.values()) if e is not None])
        finally:
            db.close()


def _configs(planners: str | Sequence[str | Config]) -> list[Config]:
    if isinstance(planners, str):
        return parse_configs(planners)
    configs = []
    for planner in planners:
        configs.extend([planner] if isinstance(planner, Config) else parse_configs(planner))
    return configs


def _missing(db, specs, keys: dict[str, ExperimentKey], configs: list[Config], runs: int, time_limit: float,
             memory_limit: float) -> list[RunSpec]:
    """The runs the database lacks, run number by run number (every configuration's run 0 first)."""
    from .benchmark_db import done_runs, find_experiment
    from .benchmark_run import RunSpec

    todo = []
    for name, source, task in specs:
        done = done_runs(db, find_experiment(db, keys[name]))
        todo += [RunSpec(name, source, task, config, run, time_limit, memory_limit)
                 for run in range(runs) for config in configs if (config.name, run) not in done]
    return todo


def _results(specs: list[RunSpec], jobs: int | None, scheduler: str | None) -> Iterator[tuple[RunSpec, dict]]:
    """Each spec with its result, in this process or as results arrive from Dask."""
    from .benchmark_run import execute

    if not specs:
        return
    if jobs is None and scheduler is None:
        for spec in specs:
            yield spec, execute(spec)
        return
    from distributed import as_completed

    from .sweep import dask_client

    with dask_client(jobs, scheduler) as client:
        pending = dict(zip(client.map(execute, specs, pure=False), specs))
        for future in as_completed(list(pending)):
            spec = pending.pop(future)
            yield spec, future.result()
            future.release()


def write_logs(db, folder: Path) -> list[Path]:
    """One OMPL benchmark log per experiment of the database, folder/<task>.log (<task>-<k>.log for the k-th
    experiment of a task, k >= 2: other limits or an edited task file), each written atomically."""
    from .atomic import write_atomic
    from .benchmark_db import log_text

    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    seen: dict[str, int] = {}
    for experiment, name in db.execute("SELECT id, name FROM experiments ORDER BY id").fetchall():
        seen[name] = seen.get(name, 0) + 1
        path = folder / (f"{name}.log" if seen[name] == 1 else f"{name}-{seen[name]}.log")
        write_atomic(path, log_text(db, experiment))
        written.append(path)
    return written
