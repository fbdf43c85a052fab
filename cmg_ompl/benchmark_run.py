"""One benchmark run: one planner configuration on one task under `ompl.tools.Benchmark` (runCount 1), with the
run's plan verified; what OMPL records, plus our columns, comes back as plain data (it may travel from a Dask worker).

Every planner runs on the same setup, `cmg_ompl.baseline.make_baseline_setup(problem, seed=run)`: the task's space,
validity checker, goal and start, plus the QuasistaticMotionValidator that makes OMPL's planners respect the physics
(cmg_ompl/baseline.py says exactly what a baseline is allowed). CMGPlanner ignores the motion validator: it
integrates the physics itself. No path simplification by OMPL (CMG simplifies its own plan within its time limit).

Columns added to OMPL's run properties:
  all:       run (the run number k: CMG's seed, and the seed of the validator's finger placements and goal samples),
             verified (cmg_ompl.verify of the run's plan, or of the path to the closest node when unsolved; 0 when
             the run left no path), nodes_in_path, modes_in_path, relocations, relocation_failures and
             failed_checks ("check count" pairs) of that plan;
  CMG:       graph_states and graph_motions (its tree; its settings go into plannerConfigs.settings);
  baselines: valid_motions, invalid_motions and valid_segment_fraction from the validator's own counters (OMPL's
             stay at 0 for a Python validator).
OMPL's correct_solution re-checks a path with the motion validator, so for CMG it only says whether the baseline
validator accepts CMG's steps; `verified` is every planner's correctness, `solved` only says that the path ends in
the goal. The baselines' OMPL random stream is OMPL's, one per process, not seeded per run.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

from .benchmark_configs import Config, setter_name

log = logging.getLogger(__name__)

RELOCATION_CHECK = "relocation-equilibrium"


@dataclass(frozen=True)
class RunSpec:
    """One run to do: the task (its name, its file for messages, its content), the configuration, the run number
    and the limits (seconds, MB)."""

    name: str
    source: str
    task: dict[str, Any]
    config: Config
    run: int
    time_limit: float
    memory_limit: float


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run the spec under OMPL's Benchmark: {"properties": {"<name> <TYPE>": text}, "progress": [{...}],
    "common": {setting: text}, "experiment": {...}} with OMPL's own keys, ours added."""
    from ompl import tools as ot
    from ompl import util as ou

    from .baseline import make_baseline_setup
    from .loader import parse_problem

    ou.setLogLevel(ou.LOG_ERROR)  # RRTConnect warns about every invalid goal sample
    problem = parse_problem(spec.task, spec.source)
    _warm_up(spec.config)
    ss = make_baseline_setup(problem, seed=spec.run)
    benchmark = ot.Benchmark(ss, problem.name)
    benchmark.addPlannerAllocator(lambda si: allocate(spec.config, si, problem, spec.run))
    extras: list[dict[str, str]] = []
    common: dict[str, str] = {}
    benchmark.setPostRunEvent(lambda planner, _run: _post_run(planner, problem, spec, extras, common))
    request = ot.Request(maxTime=spec.time_limit, maxMem=spec.memory_limit, runCount=1, displayProgress=False,
                         saveConsoleOutput=False, simplify=False)
    benchmark.benchmark(request)
    experiment = benchmark.getRecordedExperimentData()
    planner = experiment.planners[0]
    properties = planner.runs[0].to_dict()
    properties.update(extras[0] if extras else {})
    properties["run INTEGER"] = str(spec.run)
    progress_names = list(planner.progressPropertyNames)
    progress = [[{name: sample.get(name, "") for name in progress_names} for sample in _progress(series)]
                for series in planner.runsProgressData]
    return {"properties": properties, "progress_names": progress_names, "progress": progress[0] if progress else [],
            "common": {**planner.common.to_dict(), **common},
            "experiment": {"host": experiment.host, "cpuinfo": experiment.cpuInfo, "setup": experiment.setupInfo,
                           "seed": str(experiment.seed), "date": experiment.startTime.strftime("%Y-%m-%d %H:%M:%S"),
                           "totaltime": experiment.totalDuration}}


def _warm_up(config: Config) -> None:
    """Import what a first CMG solve would import inside its timed run (its QP backend, the verifier)."""
    from . import verifier  # noqa: F401
    from .qp import backend
    from .settings import Settings

    if config.is_cmg:
        backend(dict(config.settings).get("solver", Settings.solver))


def _progress(series) -> list[dict[str, str]]:
    """A run's progress samples as dicts (the bindings give a list of maps)."""
    return [sample if isinstance(sample, dict) else sample.to_dict() for sample in series]


def allocate(config: Config, si, problem, run: int):
    """The configuration's planner on si, named by the configuration, its settings applied; CMG seeded by run."""
    from ompl import geometric as og

    if config.is_cmg:
        from .planner import CMGPlanner

        return CMGPlanner(si, problem, name=config.name, seed=run, **{"simplify": False, **dict(config.settings)})
    planner = getattr(og, config.planner)(si)
    planner.setName(config.name)
    for key, value in config.settings:
        getattr(planner, setter_name(key))(value)
    return planner


def _post_run(planner, problem, spec: RunSpec, extras: list, common: dict) -> None:
    """Record the run's columns (an exception here would abort OMPL's benchmark: it is logged instead)."""
    try:
        if spec.config.is_cmg:
            extras.append(_cmg_extras(planner, problem))
            common.update({key: str(value) for key, value in asdict(planner.settings()).items() if key != "seed"})
        else:
            extras.append(_baseline_extras(planner, problem))
    except Exception:
        log.exception("post-run event failed; the run's extra columns stay empty")
        extras.append({})


def _cmg_extras(planner, problem) -> dict[str, str]:
    nodes = len(planner.tree)
    return {"graph states INTEGER": str(nodes), "graph motions INTEGER": str(max(0, nodes - 1)),
            **verification(problem, planner.trajectory())}


def _baseline_extras(planner, problem) -> dict[str, str]:
    """The validator's counters and, when the run left a path, its trajectory's statistics and verdict."""
    from ompl import base as ob

    from .baseline import baseline_trajectory, path_poses

    validator = planner.getSpaceInformation().getMotionValidator()
    valid, invalid = validator.valid_motions, validator.invalid_motions
    fraction = valid / (valid + invalid) if valid + invalid else 0.0
    extras = {"valid motions INTEGER": str(valid), "invalid motions INTEGER": str(invalid),
              "valid segment fraction REAL": f"{fraction:.6g}", "verified BOOLEAN": "0"}
    pdef = planner.getProblemDefinition()
    if pdef.hasSolution():
        data = ob.PlannerData(planner.getSpaceInformation())
        planner.getPlannerData(data)
        trajectory = baseline_trajectory(validator, path_poses(pdef.getSolutionPath()),
                                         solved=pdef.hasExactSolution(), tree_nodes=data.numVertices())
        extras.update(verification(problem, trajectory))
    return extras


def verification(problem, trajectory) -> dict[str, str]:
    """The plan's path statistics and cmg_ompl.verify's verdict, with the failures counted by check."""
    from .verifier import verify

    report = verify(problem, trajectory)
    failed = Counter(f.check for f in report.failures)
    return {"nodes in path INTEGER": str(trajectory.path_nodes),
            "modes in path INTEGER": str(trajectory.contact_modes_in_path),
            "relocations INTEGER": str(trajectory.finger_relocations),
            "verified BOOLEAN": str(int(report.valid)),
            "relocation failures INTEGER": str(failed[RELOCATION_CHECK]),
            "failed checks VARCHAR(512)": ", ".join(f"{check} {n}" for check, n in sorted(failed.items()))}
