"""How big the viewer page of a plan is and how fast headless Chromium opens and paints it.

Plans the task (seed 0, its own time limit) unless --plan names a plan file, writes the page with the explored tree
(the largest page `plan --html --tree` writes), and opens it --runs times at #step=5 in one headless Chromium
session (Debian's chromium and chromium-driver through Selenium). Per run it reads performance.now() after two
animation frames, i.e. the milliseconds from the start of navigation until the first step has been painted.

Run from the repository root: python -m benchmarks.viewer_load [TASK.toml] [--plan PLAN.json] [--runs 10]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.bench_mechanics import machine  # noqa: E402
from cmg_ompl.api import plan  # noqa: E402
from cmg_ompl.loader import load_problem  # noqa: E402
from cmg_ompl.trajectory import Trajectory  # noqa: E402
from cmg_ompl.verifier import verify  # noqa: E402
from cmg_ompl.viewer import write_html  # noqa: E402

TASK = Path(__file__).resolve().parent.parent / "problems" / "p7_planar_passage.toml"
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")
PAINTED = ("const done = arguments[0]; "
           "requestAnimationFrame(() => requestAnimationFrame(() => done(performance.now())));")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", nargs="?", default=str(TASK))
    parser.add_argument("--plan", help="a plan file of the task (default: plan it, seed 0)")
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    problem = load_problem(args.task)
    if args.plan:
        trajectory, tree = Trajectory.from_json(Path(args.plan).read_text(), args.plan), None
    else:
        result = plan(problem, seed=0, time_limit=problem.time_limit or 60.0)
        trajectory, tree = result.trajectory, (result.poses, result.parents)
    with tempfile.TemporaryDirectory() as folder:
        page = Path(folder) / "plan.html"
        write_html(problem, trajectory, page, verify(problem, trajectory), tree)
        options = webdriver.ChromeOptions()
        options.binary_location = "/usr/bin/chromium"
        for flag in (*CHROMIUM_FLAGS, "--window-size=1280,800", f"--user-data-dir={folder}/profile"):
            options.add_argument(flag)
        driver = webdriver.Chrome(service=Service(executable_path="/usr/bin/chromedriver"), options=options)
        try:
            times = []
            for _ in range(args.runs):
                driver.get("about:blank")          # else the same URL again is only a fragment change
                driver.get(page.as_uri() + "#step=5")
                times.append(driver.execute_async_script(PAINTED))
            label = driver.find_element("id", "step-label").text
        finally:
            driver.quit()
        size = page.stat().st_size
    trees = "no tree" if tree is None else f"a tree of {len(tree[1])} nodes"
    print(f"{problem.name}: {len(trajectory.steps)} steps, {trees}; page {size / 1e6:.3f} MB; shown: {label!r}")
    print(f"navigation start to first paint over {args.runs} runs: median {statistics.median(times):.0f} ms, "
          f"max {max(times):.0f} ms ({machine()})")


if __name__ == "__main__":
    main()
