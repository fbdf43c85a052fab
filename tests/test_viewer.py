"""The HTML plan viewer: the scene it embeds, the page's self-containment, the `view` verb and `plan --html`, and the
page itself driven in headless Chromium (Debian's chromium and chromium-driver through Selenium).

The browser tests skip with a message when Chromium, its driver or Selenium is missing, unless CMG_REQUIRE_BROWSER=1
(CI sets it), which turns a missing browser into a failure. tests/data/p1_broken.json is a P1 plan with step 7
moved 0.1 into the floor: the verifier fails steps 6 and 7.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cmg_ompl.api import plan
from cmg_ompl.cli import main
from cmg_ompl.loader import load_problem
from cmg_ompl.trajectory import Trajectory
from cmg_ompl.verifier import verify
from cmg_ompl.viewer import MODE_LABELS, page, scene
from conftest import PROBLEM_FILES, REPO, problem_file

P1 = str(problem_file("p1"))
BROKEN = REPO / "tests" / "data" / "p1_broken.json"
TASK_FILES = PROBLEM_FILES + sorted((REPO / "examples").glob("*.toml"))
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")
WINDOW = "--window-size=1280,800"


def embedded_scene(html: str) -> dict:
    """The scene JSON the page carries."""
    match = re.search(r'<script type="application/json" id="scene">(.*?)</script>', html, re.S)
    return json.loads(match.group(1))


@pytest.fixture(scope="module")
def p1_plan(p1, tmp_path_factory) -> tuple[Trajectory, Path]:
    """A solved P1 plan (seed 0) and its viewer page with the explored tree."""
    result = plan(p1, seed=0, time_limit=20)
    trajectory = result.trajectory
    assert trajectory.solved
    path = tmp_path_factory.mktemp("viewer") / "p1.html"
    path.write_text(page(p1, trajectory, verify(p1, trajectory), (result.poses, result.parents)), encoding="utf-8")
    return trajectory, path


@pytest.fixture(scope="module")
def broken(p1) -> tuple[Trajectory, list[int]]:
    """The broken P1 plan and the steps the verifier fails."""
    trajectory = Trajectory.from_json(BROKEN.read_text(), str(BROKEN))
    failing = sorted({f.step for f in verify(p1, trajectory).failures if f.step is not None})
    assert 7 in failing
    return trajectory, failing


def test_scene_carries_steps_forces_and_verdict(p1, p1_plan, broken):
    trajectory, _ = p1_plan
    data = scene(p1, trajectory, verify(p1, trajectory))
    assert len(data["steps"]) == len(trajectory.steps)
    assert [k for k, s in enumerate(data["steps"]) if s["event"] == "relocate"] == \
        [k for k, (a, b) in enumerate(zip(trajectory.steps, trajectory.steps[1:]))
         if a.q == b.q and a.finger_key() != b.finger_key()]
    assert sum(s["event"] == "relocate" for s in data["steps"]) == trajectory.finger_relocations
    assert data["valid"] and data["failures"] == []
    for step, shown in zip(trajectory.steps, data["steps"]):
        assert [c["mode"] for c in shown["contacts"]] == [c.mode.value for c in step.env_contacts]
        for finger, f in zip(step.fingers, shown["fingers"]):
            fn, ft = finger.force
            assert f["cone"] == (None if fn <= 0 else pytest.approx(abs(ft) / (p1.fingers.mu * fn), rel=1e-6))
            assert f["limit"] == pytest.approx(fn / p1.fingers.max_normal_force, rel=1e-6, abs=1e-12)
    bad, failing = broken
    report = verify(p1, bad)
    shown = scene(p1, bad, report)
    assert not shown["valid"] and shown["verdict"] == report.verdict
    assert [(f["step"], f["check"], f["reason"]) for f in shown["failures"]] == \
        [(f.step, f.check, f.reason) for f in report.failures]


def test_scene_carries_stability_margins(p1, p1_plan):
    trajectory, _ = p1_plan
    steps = list(trajectory.steps)
    steps[1], steps[2] = replace(steps[1], margin=0.25), replace(steps[2], margin=math.inf)
    marked = replace(trajectory, steps=tuple(steps))
    data = scene(p1, marked, verify(p1, marked))
    assert [s.get("margin") for s in data["steps"][:4]] == [None, 0.25, "unbounded", None]
    assert data["stats"]["min_stability_margin"] == 0.25


def test_page_is_self_contained_and_escapes_its_data(p1, p1_plan):
    trajectory, _ = p1_plan
    tricky = replace(p1, description="</script><script>alert(1)</script><!-- {{script}}")
    html = page(tricky, trajectory, verify(tricky, trajectory))
    assert html.count("</script>") == 2                       # the scene's and the script's own closing tags
    assert embedded_scene(html)["description"] == tricky.description
    for external in ("src=", "<link", "@import", "url(", "fetch(", "XMLHttpRequest", "<iframe"):
        assert external not in html
    assert set(re.findall(r"https?://[^\s\"']*", html)) == {"http://www.w3.org/2000/svg"}   # a namespace name


@pytest.mark.parametrize("task", TASK_FILES, ids=lambda path: path.stem)
def test_every_task_gets_a_page(task, tmp_path):
    """The page builds for every Table I task and example, from a short run's plan (the path to the closest node
    when unsolved), and its scene holds every step's pose."""
    problem = load_problem(task)
    result = plan(problem, seed=0, time_limit=5, max_nodes=10, restarts=False, simplify=False)
    html = page(problem, result.trajectory, verify(problem, result.trajectory), (result.poses, result.parents))
    data = embedded_scene(html)
    assert data["name"] == problem.name and len(data["steps"]) == len(result.trajectory.steps)
    np.testing.assert_allclose([s["q"] for s in data["steps"]], [s.q for s in result.trajectory.steps], rtol=1e-6,
                               atol=1e-12)
    assert len(data["tree"]["parents"]) == len(result.poses)


def test_view_verb_and_plan_html(tmp_path, capsys):
    out = tmp_path / "broken.html"
    assert main(["view", P1, str(BROKEN), "-o", str(out)]) == 0
    assert "verifier: INVALID" in capsys.readouterr().out
    assert not embedded_scene(out.read_text())["valid"]
    planned = tmp_path / "p1.html"
    assert main(["plan", P1, "--seed", "0", "--quiet", "--html", str(planned), "--tree", str(tmp_path / "t.png")]) == 0
    data = embedded_scene(planned.read_text())
    assert data["valid"] and data["tree"] is not None and data["solved"]


@pytest.mark.parametrize("args, fault", [
    (["-o", "plan.png"], "--out plan.png: expected a file name ending in .html or .htm"),
    (["-o", "missing/plan.html"], "--out missing/plan.html: the folder does not exist"),
])
def test_view_rejects_a_bad_output_name(args, fault, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["view", P1, str(BROKEN), *args]) == 2
    assert capsys.readouterr().err.strip() == f"error: {fault}"


def test_view_rejects_a_plan_for_another_problem(tmp_path, capsys):
    out = tmp_path / "p2.html"
    assert main(["view", str(problem_file("p2")), str(BROKEN), "-o", str(out)]) == 2
    assert "the plan is for 'p1_move_pivot'" in capsys.readouterr().err
    assert not out.exists()


def _browser_paths() -> tuple[str, str]:
    """Chromium and its driver, or a skip (a failure under CMG_REQUIRE_BROWSER=1) saying what is missing."""
    paths = {name: shutil.which(name) for name in ("chromium", "chromedriver")}
    missing = [name for name, path in paths.items() if path is None]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium (pip install '.[test]')")
    if missing:
        message = f"no browser for the viewer tests: missing {', '.join(missing)} (apt-get install chromium " \
                  f"chromium-driver)"
        if os.environ.get("CMG_REQUIRE_BROWSER") == "1":
            pytest.fail(message)
        pytest.skip(message)
    return paths["chromium"], paths["chromedriver"]


@pytest.fixture(scope="module")
def chromium(tmp_path_factory):
    """One headless Chromium session for the module's browser tests."""
    binary, driver_path = _browser_paths()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in (*CHROMIUM_FLAGS, WINDOW, f"--user-data-dir={tmp_path_factory.mktemp('chromium')}"):
        options.add_argument(flag)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SE_OFFLINE", "true")          # Selenium Manager must not look for a driver online
        driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=options)
    yield driver
    driver.quit()


def _text(driver, css: str) -> str:
    return driver.find_element("css selector", css).text


def _wait_text(driver, css: str, predicate, timeout: float = 5.0) -> str:
    """The element's text once predicate(text) holds (events such as hashchange and the play timer are async)."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, timeout).until(lambda d: predicate(_text(d, css)))
    return _text(driver, css)


def _open(driver, path: Path, fragment: str = "") -> None:
    """Load the page afresh (the same page with another fragment would only fire a later hashchange)."""
    driver.get("about:blank")
    driver.get(path.as_uri() + fragment)


def _press(driver, key: str) -> None:
    from selenium.webdriver.common.action_chains import ActionChains

    ActionChains(driver).send_keys(key).perform()


def test_dump_dom_opens_at_the_fragments_step(p1_plan, tmp_path):
    binary, _ = _browser_paths()
    trajectory, path = p1_plan
    dom = subprocess.run([binary, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path}", "--dump-dom",
                          path.as_uri() + "#step=5"], capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, HOME=str(tmp_path))).stdout
    assert re.search(rf'<h2 id="step-label"[^>]*>step 5 / {len(trajectory.steps) - 1}</h2>', dom)


def test_slider_keys_and_fragment_move_the_step(chromium, p1_plan):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    trajectory, path = p1_plan
    last = len(trajectory.steps) - 1
    _open(chromium, path)
    assert _text(chromium, "#step-label") == f"step 0 / {last}"
    slider = chromium.find_element("id", "slider")
    ActionChains(chromium).click(slider).perform()                      # the slider's middle
    k = int(slider.get_attribute("value"))
    assert abs(k - last / 2) <= 1
    assert _text(chromium, "#step-label") == f"step {k} / {last}"
    assert chromium.execute_script("return location.hash") == f"#step={k}"
    _press(chromium, Keys.ARROW_RIGHT)
    _press(chromium, Keys.ARROW_RIGHT)
    _press(chromium, Keys.ARROW_LEFT)
    assert _text(chromium, "#step-label") == f"step {k + 1} / {last}"
    assert chromium.execute_script("return location.hash") == f"#step={k + 1}"
    chromium.execute_script("location.hash = '#step=3'")
    assert _wait_text(chromium, "#step-label", lambda t: t.startswith("step 3 ")) == f"step 3 / {last}"
    _open(chromium, path, f"#step={last + 50}")
    assert _text(chromium, "#step-label") == f"step {last} / {last}"


def test_panel_shows_the_contacts_modes_and_the_drawing_changes(chromium, p1_plan):
    trajectory, path = p1_plan
    k = next(k for k, s in enumerate(trajectory.steps) if s.env_contacts and s.q != trajectory.steps[0].q)
    _open(chromium, path, "#step=0")
    body_first = chromium.find_element("id", "body").get_attribute("d")
    picture_first = chromium.find_element("id", "world").screenshot_as_png
    _open(chromium, path, f"#step={k}")
    shown = [e.text for e in chromium.find_elements("css selector", "#contacts .mode-text")]
    assert shown == [MODE_LABELS[c.mode.value] for c in trajectory.steps[k].env_contacts]
    assert len(chromium.find_elements("css selector", "#fingers tr")) == len(trajectory.steps[k].fingers) + 1
    assert len(chromium.find_elements("css selector", "#layer-contacts circle.contact")) == \
        len(trajectory.steps[k].env_contacts)
    assert chromium.find_element("id", "body").get_attribute("d") != body_first
    assert chromium.find_element("id", "world").screenshot_as_png != picture_first
    marks = chromium.find_elements("css selector", "#timeline .relocation-mark")
    assert len(marks) == trajectory.finger_relocations
    assert all(m.value_of_css_property("fill") == "rgb(44, 123, 182)" for m in marks)


def test_toggles_play_and_pan_zoom_reset(chromium, p1_plan):
    from selenium.webdriver.support.ui import Select

    trajectory, path = p1_plan
    _open(chromium, path, "#step=2")
    tree = chromium.find_element("id", "layer-tree")
    assert tree.is_displayed() and len(tree.find_elements("css selector", "path")) == 2
    chromium.find_element("id", "show-tree").click()
    assert not tree.is_displayed()
    arrows = chromium.find_elements("css selector", "#world .arrow")
    assert arrows and all(a.is_displayed() for a in arrows)
    chromium.find_element("id", "show-arrows").click()
    assert not any(a.is_displayed() for a in chromium.find_elements("css selector", "#world .arrow"))
    world = chromium.find_element("id", "world")
    initial = world.get_dom_attribute("viewBox")
    chromium.execute_script("arguments[0].dispatchEvent(new WheelEvent('wheel', {deltaY: -300, clientX: 300, "
                            "clientY: 300, bubbles: true, cancelable: true}))", world)
    zoomed = [float(x) for x in world.get_dom_attribute("viewBox").split()]
    assert zoomed[2] < float(initial.split()[2])
    chromium.find_element("id", "reset-view").click()
    assert world.get_dom_attribute("viewBox") == initial
    Select(chromium.find_element("id", "speed")).select_by_value("0.25")     # 2.5 steps a second
    chromium.find_element("id", "play").click()
    assert _text(chromium, "#play") == "Pause"
    _wait_text(chromium, "#step-label", lambda t: int(t.split()[1]) > 2)
    chromium.find_element("id", "play").click()
    paused = _text(chromium, "#step-label")
    assert _text(chromium, "#play") == "Play" and int(paused.split()[1]) > 2
    time.sleep(0.5)
    assert _text(chromium, "#step-label") == paused


def test_broken_plan_is_marked_red(chromium, p1, broken, tmp_path):
    trajectory, failing = broken
    path = tmp_path / "broken.html"
    path.write_text(page(p1, trajectory, verify(p1, trajectory)), encoding="utf-8")
    _open(chromium, path, "#step=7")
    assert "INVALID" in _text(chromium, "#verdict")
    assert "invalid" in chromium.find_element("id", "verdict").get_attribute("class")
    marks = chromium.find_elements("css selector", "#timeline .fail-mark")
    assert sorted(int(m.get_attribute("data-step")) for m in marks) == failing
    assert all(m.value_of_css_property("fill") == "rgb(215, 25, 28)" for m in marks)
    assert chromium.find_element("id", "step-label").get_attribute("class") == "failing"
    messages = [e.text for e in chromium.find_elements("css selector", "#step-failures li")]
    assert any(m.startswith("penetration: ") for m in messages)
    assert len(chromium.find_elements("css selector", "#failures li")) == len(verify(p1, trajectory).failures)
    chromium.find_element("css selector", "#failures li a").click()
    assert _text(chromium, "#step-label").startswith(f"step {failing[0]} /")
