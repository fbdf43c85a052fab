"""Benchmark results in the SQLite schema of OMPL's `ompl_benchmark_statistics` (what Planner Arena reads), and OMPL's
benchmark log format written back from them.

Tables as OMPL's script makes them: `experiments` (one row per task and limits, plus the experiment property
column `task_hash`), `plannerConfigs` (name 'geometric_<configuration>', settings "key = value\\n;" lines), `runs`
(one row per run; a column per run property, typed by the property's last word), `progress` and `enums`, and the
views `bestPlannerConfigs` and `bestPlannerConfigsPerExperiment`. Runs are inserted one by one as they finish, so an
interrupted benchmark keeps what it did and a rerun adds only the runs missing (by configuration and run number).
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

PREFIX = "geometric_"
"""OMPL's prefix of a geometric planner's name in the log."""

SCHEMA = """
CREATE TABLE IF NOT EXISTS experiments (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), totaltime REAL,
    timelimit REAL, memorylimit REAL, runcount INTEGER, version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT,
    date DATETIME, seed VARCHAR(24), setup TEXT);
CREATE TABLE IF NOT EXISTS plannerConfigs (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL,
    settings TEXT);
CREATE TABLE IF NOT EXISTS enums (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
CREATE TABLE IF NOT EXISTS runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
    FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
    FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS progress (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
    FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
"""

STATUS = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
          "Approximate solution", "Exact solution", "Crash", "Unknown status", "Unknown status")
"""OMPL's `status` enum, as its benchmark log lists it."""

TASK_HASH = "task_hash"
_FIXED_RUN_COLUMNS = ("id", "experimentid", "plannerid")


class ResultsError(Exception):
    """A results file that is not an SQLite database."""


@dataclass(frozen=True)
class ExperimentKey:
    """What makes runs comparable: the task (name and a hash of its content) and the limits."""

    name: str
    task_hash: str
    time_limit: float
    memory_limit: float


def open_results(path: str | Path) -> sqlite3.Connection:
    """The results database at path, OMPL's tables created if missing; ResultsError if the file is no database."""
    db = sqlite3.connect(path)
    try:
        db.execute("SELECT name FROM sqlite_master").fetchall()
        db.executescript(SCHEMA)
        if TASK_HASH not in _columns(db, "experiments"):
            db.execute(f"ALTER TABLE experiments ADD {TASK_HASH} VARCHAR(16)")
        db.executemany("INSERT OR IGNORE INTO enums VALUES (?, ?, ?)",
                       [("status", value, text) for value, text in enumerate(STATUS)])
        _views(db)
        db.commit()
    except sqlite3.DatabaseError as error:
        db.close()
        raise ResultsError(f"{path}: not an SQLite results database ({error})") from None
    return db


def _columns(db: sqlite3.Connection, table: str) -> dict[str, str]:
    """Column name -> declared type."""
    return {row[1]: row[2] for row in db.execute(f"PRAGMA table_info({table})")}


def find_experiment(db: sqlite3.Connection, key: ExperimentKey) -> int | None:
    row = db.execute(f"SELECT id FROM experiments WHERE name = ? AND {TASK_HASH} = ? AND timelimit = ? AND "
                     "memorylimit = ? ORDER BY id LIMIT 1",
                     (key.name, key.task_hash, key.time_limit, key.memory_limit)).fetchone()
    return None if row is None else row[0]


def done_runs(db: sqlite3.Connection, experiment: int | None) -> set[tuple[str, int]]:
    """(configuration name, run number) of the experiment's recorded runs."""
    if experiment is None or "run" not in _columns(db, "runs"):
        return set()
    rows = db.execute("SELECT p.name, r.run FROM runs r JOIN plannerConfigs p ON r.plannerid = p.id "
                      "WHERE r.experimentid = ? AND r.run IS NOT NULL", (experiment,))
    return {(name.removeprefix(PREFIX), int(run)) for name, run in rows}


def add_run(db: sqlite3.Connection, key: ExperimentKey, runs: int, config: str, result: dict[str, Any]) -> int:
    """Insert one run's result (benchmark_run.execute) under the key's experiment (created with the run's host,
    setup and date if new) and its configuration; returns the experiment's id."""
    experiment = find_experiment(db, key)
    info = result["experiment"]
    if experiment is None:
        from importlib import metadata

        cursor = db.execute(
            f"INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, version, hostname, "
            f"cpuinfo, date, seed, setup, {TASK_HASH}) VALUES (?, 0, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (key.name, key.time_limit, key.memory_limit, runs, f"OMPL {metadata.version('ompl')}", info["host"],
             info["cpuinfo"], info["date"], info["seed"], info["setup"], key.task_hash))
        experiment = cursor.lastrowid
    db.execute("UPDATE experiments SET totaltime = totaltime + ?, runcount = MAX(runcount, ?) WHERE id = ?",
               (info["totaltime"], runs, experiment))
    settings = "".join(f"{name} = {value}\n;" for name, value in sorted(result["common"].items()))
    planner = _planner_id(db, PREFIX + config, settings)
    run = _insert(db, "runs", {"experimentid": experiment, "plannerid": planner}, result["properties"])
    for sample in result["progress"]:
        try:
            _insert(db, "progress", {"runid": run}, sample)
        except sqlite3.IntegrityError:  # two samples at one time: OMPL's parser skips the second too
            pass
    _views(db)
    db.commit()
    return experiment


def _planner_id(db: sqlite3.Connection, name: str, settings: str) -> int:
    row = db.execute("SELECT id FROM plannerConfigs WHERE name = ? AND settings = ?", (name, settings)).fetchone()
    if row is not None:
        return row[0]
    return db.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", (name, settings)).lastrowid


def _insert(db: sqlite3.Connection, table: str, fixed: dict[str, Any], properties: dict[str, str]) -> int:
    """Insert a row of "<name words> <TYPE>" -> text properties, adding missing columns as OMPL's parser does
    (name words joined by '_'; empty, nan and inf values stored as NULL)."""
    columns = _columns(db, table)
    values = dict(fixed)
    for key, text in properties.items():
        *words, kind = key.split()
        column = "_".join(words)
        if column not in columns:
            db.execute(f'ALTER TABLE {table} ADD "{column}" {kind}')
            columns[column] = kind
        values[column] = None if text in ("", "nan", "inf") else text
    names = ", ".join(f'"{name}"' for name in values)
    return db.execute(f"INSERT INTO {table} ({names}) VALUES ({', '.join('?' * len(values))})",
                      tuple(values.values())).lastrowid


def _views(db: sqlite3.Connection) -> None:
    """OMPL's two views of the best configuration (by mean solved, then mean time + simplification_time)."""
    time = "time + simplification_time" if "simplification_time" in _columns(db, "runs") else "time"
    runs = ("SELECT plannerid, plannerConfigs.name AS plannerName, experimentid, solved, "
            f"{time} AS total_time FROM plannerConfigs INNER JOIN experiments INNER JOIN runs "
            "ON plannerConfigs.id = runs.plannerid AND experiments.id = runs.experimentid")
    per_experiment = (f"SELECT plannerid, experimentid, MIN(avg_solved) AS avg_solved, avg_total_time FROM ("
                      "SELECT plannerid, plannerName, experimentid, AVG(solved) AS avg_solved, "
                      f"AVG(total_time) AS avg_total_time FROM ({runs}) GROUP BY plannerid, experimentid) "
                      "GROUP BY plannerName, experimentid ORDER BY avg_solved DESC, avg_total_time ASC")
    overall = ("SELECT plannerid, MIN(avg_solved) AS avg_solved, avg_total_time FROM (SELECT plannerid, plannerName, "
               f"AVG(solved) AS avg_solved, AVG(total_time) AS avg_total_time FROM ({runs}) GROUP BY plannerid) "
               "GROUP BY plannerName ORDER BY avg_solved DESC, avg_total_time ASC")
    for name, query in (("bestPlannerConfigsPerExperiment", per_experiment), ("bestPlannerConfigs", overall)):
        db.execute(f"DROP VIEW IF EXISTS {name}")
        db.execute(f"CREATE VIEW {name} AS {query}")


def records(db: sqlite3.Connection, experiments: Iterable[int] | None = None) -> list[dict[str, Any]]:
    """One dict per run (of the given experiments, default all): 'task', 'planner' (the configuration's name),
    the time limit, then every run column that has a value."""
    columns = [c for c in _columns(db, "runs") if c not in _FIXED_RUN_COLUMNS]
    selected = ", ".join(f'r."{c}"' for c in columns)
    query = (f"SELECT e.id, e.name, e.timelimit, p.name, {selected} FROM runs r JOIN experiments e ON "
             "r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id")
    wanted = None if experiments is None else set(experiments)
    out = []
    for experiment, task, limit, planner, *values in db.execute(query + " ORDER BY e.id, r.id"):
        if wanted is None or experiment in wanted:
            out.append({"task": task, "planner": planner.removeprefix(PREFIX), "time_limit": limit,
                        **{c: v for c, v in zip(columns, values) if v is not None}})
    return out


def log_text(db: sqlite3.Connection, experiment: int) -> str:
    """The experiment in OMPL's benchmark log format (what `ompl.tools.Benchmark.saveResultsToFile` writes and
    `ompl_benchmark_statistics` reads)."""
    e = db.execute(f"SELECT name, totaltime, timelimit, memorylimit, runcount, version, hostname, cpuinfo, date, "
                   f"seed, setup, {TASK_HASH} FROM experiments WHERE id = ?", (experiment,)).fetchone()
    name, total, limit, memory, count, version, host, cpuinfo, date, seed, setup, task_hash = e
    library, _, number = (version or "OMPL 0.0.0").partition(" ")
    lines = [f"{library} version {number}", f"Experiment {name}", "1 experiment properties",
             f"{TASK_HASH} VARCHAR(16) = {task_hash}", f"Running on {host}", f"Starting at {date}",
             "<<<|", (setup or "").rstrip("\n"), "|>>>", "<<<|", (cpuinfo or "").rstrip("\n"), "|>>>",
             f"{seed} is the random seed", f"{limit:g} seconds per run", f"{memory:g} MB per run",
             f"{count} runs per planner", f"{total:g} seconds spent to collect the data", "1 enum type",
             "|".join(("status", *STATUS))]
    planners = db.execute("SELECT DISTINCT p.id, p.name, p.settings FROM runs r JOIN plannerConfigs p ON "
                          "r.plannerid = p.id WHERE r.experimentid = ? ORDER BY p.id", (experiment,)).fetchall()
    lines.append(f"{len(planners)} planners")
    for planner, planner_name, settings in planners:
        lines += _planner_lines(db, experiment, planner, planner_name, settings or "")
    return "\n".join(lines) + "\n"


def _planner_lines(db: sqlite3.Connection, experiment: int, planner: int, name: str, settings: str) -> list[str]:
    common = [line for line in settings.split("\n;") if line]
    kinds = {c: t for c, t in _columns(db, "runs").items() if c not in _FIXED_RUN_COLUMNS}
    cursor = db.execute(f"SELECT id, {', '.join(f'{chr(34)}{c}{chr(34)}' for c in kinds)} FROM runs WHERE "
                        "experimentid = ? AND plannerid = ? ORDER BY id", (experiment, planner))
    rows = cursor.fetchall()
    used = [i for i, _ in enumerate(kinds) if any(row[i + 1] is not None for row in rows)]
    names = list(kinds)
    lines = [name, f"{len(common)} common properties", *common, f"{len(used)} properties for each run",
             *(f"{names[i].replace('_', ' ')} {kinds[names[i]]}" for i in used), f"{len(rows)} runs"]
    lines += ["".join(f"{_text(row[i + 1])}; " for i in used) for row in rows]
    return lines + _progress_lines(db, [row[0] for row in rows])


def _progress_lines(db: sqlite3.Connection, runs: list[int]) -> list[str]:
    """The planner's progress block ('.' alone when its runs recorded no progress)."""
    kinds = {c: t for c, t in _columns(db, "progress").items() if c != "runid"}
    names = list(kinds)
    quoted = ", ".join(f'"{c}"' for c in names)
    series = [db.execute(f"SELECT {quoted} FROM progress WHERE runid = ? ORDER BY time", (run,)).fetchall()
              for run in runs]
    if not any(series):
        return ["."]
    used = [i for i in range(len(names)) if any(sample[i] is not None for samples in series for sample in samples)]
    lines = [f"{len(used)} progress properties for each run",
             *(f"{names[i].replace('_', ' ')} {kinds[names[i]]}" for i in used), f"{len(runs)} runs"]
    lines += ["".join("".join(f"{_text(sample[i])}," for i in used) + ";" for sample in samples) for samples in series]
    return lines + ["."]


def _text(value: Any) -> str:
    return "" if value is None else f"{value:.6g}" if isinstance(value, float) else str(value)
