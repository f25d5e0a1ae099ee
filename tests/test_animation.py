"""The 3D animation page (rledctl.viz): its data, its CLI, and the page in a real browser.

The browser tests open ``animation.html`` from a file URL in Debian's headless Chromium
(``/usr/bin/chromium`` through ``/usr/bin/chromedriver``, installed by ``.ci/install-browser``
from ``make test``), advance the time slider with the mouse, take screenshots at two times
and check that the arm is drawn where the view frames it and that it moved. Without the
browser they skip (and fail under CI=true, where the set-up must have installed it).
"""

from __future__ import annotations

import base64
import functools
import io
import json
import os
import re
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rledctl import load_robot, load_scenario, simulate
from rledctl.cli.main import main
from rledctl.errors import ModelError
from rledctl.sim.results import SimResult
from rledctl.viz import animate, robot_scene

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")


@functools.cache
def paper_run() -> tuple[SimResult, object]:
    scenario = load_scenario(ROOT / "configs/two_link_paper.yaml").with_updates(
        simulation={"duration": 2.0}
    )
    return simulate(scenario, progress=False), scenario


@functools.cache
def ur5_run() -> tuple[SimResult, object]:
    scenario = load_scenario(ROOT / "configs/ur5.yaml").with_updates(simulation={"duration": 1.0})
    return simulate(scenario, progress=False), scenario


def page_data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="rled-data">(.*?)</script>', html, re.S)
    assert m, "no data block in the page"
    return json.loads(m.group(1))


def decode(data: dict, key: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(data[key]), dtype=dtype)


def meshless_urdf(tmp: Path) -> Path:
    """The two-link arm whose links name mesh files that do not exist."""
    text = (ROOT / "robots/two_link/two_link.urdf").read_text()
    for link in ("link1", "link2"):
        visual = (
            f'<link name="{link}">\n    <visual><geometry>'
            f'<mesh filename="package://no_such_package/meshes/{link}.dae"/></geometry></visual>'
        )
        text = text.replace(f'<link name="{link}">', visual, 1)
    path = tmp / "two_link_missing_meshes.urdf"
    path.write_text(text)
    return path


def load_quietly(source):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "mesh file(s) not found": what this test is about
        return load_robot(source)


# --------------------------------------------------------------------------- the data


def test_paper_case_page_is_self_contained_and_placed_by_pinocchio():
    result, scenario = paper_run()
    anim = animate(result, scenario=scenario)
    assert anim.geometry == "link geometry"  # the bundled two-link URDF has no visuals
    assert anim.n_frames == 61 and anim.t_end == pytest.approx(2.0)  # 30 fps over 2 s
    html = anim.html
    # one file, nothing fetched: no external script, style, image or request
    assert not re.search(r"""<(script|link|img|iframe)[^>]*\s(src|href)\s*=""", html, re.I)
    assert not re.search(r"https?://", html)
    assert "fetch(" not in html and "XMLHttpRequest" not in html and "import(" not in html
    data = page_data(html)
    names = [b["name"] for b in data["bodies"]]
    assert names == ["base_link", "link1", "link2", "payload0:tool"]
    # the page's placements are Pinocchio's at the interpolated q (the page has no kinematics)
    robot = scenario.build_robot()
    F, B = data["n_frames"], data["n_bodies"]
    poses = decode(data, "poses", "<f4").reshape(F, B, 7)
    ghost = decode(data, "ghost", "<f4").reshape(F, B, 7)
    times = decode(data, "times", "<f8")
    model, pdata = robot.model, robot.model.createData()
    for k in (0, 17, F - 1):
        for arr, src in ((poses, result.q), (ghost, result.q_des)):
            q = np.array([np.interp(times[k], result.t, src[:, j]) for j in range(robot.n)])
            pin.framesForwardKinematics(model, pdata, robot.to_pin_q(q))
            for body, frame in ((2, "link2"), (3, "tool")):
                M = pdata.oMf[model.getFrameId(frame)]
                got = arr[k, body]
                np.testing.assert_allclose(got[:3], M.translation, atol=2e-6)
                quat = pin.Quaternion(M.rotation).coeffs()
                assert abs(abs(float(np.dot(got[3:], quat))) - 1) < 1e-6
    np.testing.assert_allclose(decode(data, "q", "<f4").reshape(F, 2)[-1], result.q[-1], atol=1e-6)


def test_frames_are_decimated_to_the_display_rate():
    result, scenario = paper_run()
    for fps, frames in ((10, 21), (50, 101)):
        anim = animate(result, scenario=scenario, fps=fps)
        assert anim.n_frames == frames
    assert len(result.t) == 2001  # logged at 1 kHz: 20× more samples than 50 fps frames


def test_diverged_run_is_animated_up_to_the_divergence():
    result, scenario = paper_run()
    q = result.q.copy()
    q[result.t > 1.2] = np.nan  # the loop stopped logging finite values after diverging
    info = {
        **result.info,
        "status": "diverged",
        "divergence": {"t": 1.0, "cause": "|I| > max_current"},
    }
    diverged = replace(result, q=q, info=info)
    anim = animate(diverged, scenario=scenario)
    assert anim.diverged and anim.t_end == pytest.approx(1.0)
    data = page_data(anim.html)
    assert data["divergence"] == {"t": 1.0, "cause": "|I| > max_current"}
    assert np.isfinite(decode(data, "poses", "<f4")).all()


def test_urdf_without_resolvable_meshes_animates_with_link_geometry(tmp_path):
    robot = load_quietly(meshless_urdf(tmp_path))
    scene = robot_scene(robot)
    assert scene.geometry == "link geometry"
    assert any("not resolved" in n and "no_such_package" in n for n in scene.notes)
    assert {b.name for b in scene.bodies} == {"base_link", "link1", "link2"}
    assert all(b.kind == "link" and b.n_triangles > 100 for b in scene.bodies)
    result, _ = paper_run()
    anim = animate(result, robot)
    assert anim.geometry == "link geometry" and anim.n_frames == 61


def test_a_link_whose_mesh_is_missing_is_link_geometry_among_meshes(tmp_path):
    text = meshless_urdf(tmp_path).read_text()
    box = '<box size="0.5 0.04 0.04"/>'
    text = text.replace('<mesh filename="package://no_such_package/meshes/link1.dae"/>', box)
    path = tmp_path / "mixed.urdf"
    path.write_text(text)
    scene = robot_scene(load_quietly(path))
    assert scene.geometry == "meshes + link geometry"
    assert {b.name: b.kind for b in scene.bodies} == {"link1": "mesh", "link2": "link"}


def test_resolved_meshes_are_used_and_decimated():
    robot = load_robot("ur5")
    scene = robot_scene(robot, max_triangles=20_000)
    assert scene.geometry == "meshes"
    assert 15_000 < scene.n_triangles <= 21_000
    assert any("decimated" in n for n in scene.notes)
    colours = {tuple(p.color) for b in scene.bodies for p in b.parts}
    assert len(colours) >= 2  # the .dae materials, not one default grey


def test_robot_must_match_the_result():
    result, _ = paper_run()
    with pytest.raises(ModelError, match="6"):
        animate(result, "ur5")


def test_notebook_shows_it_inline():
    result, scenario = paper_run()
    anim = animate(result, scenario=scenario, fps=5)
    inline = anim._repr_html_()
    assert "<iframe" in inline and "srcdoc=" in inline and "<script" not in inline
    assert anim.display().data == inline


def test_cli_simulate_animate_and_animate_saved_result(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            str(ROOT / "configs/two_link_paper.yaml"),
            "--duration",
            "0.5",
            "--no-figures",
            "--no-check",
            "--animate",
            "--json",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["animation"] == str(out / "animation.html")
    assert (out / "animation.html").stat().st_size > 10_000
    SimResult.load(out)  # the page beside the result does not make it a "mixed" directory
    target = tmp_path / "again" / "animation.html"  # --out DIR: DIR/animation.html
    assert main(["animate", str(out), "--out", str(target.parent), "--fps", "10", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 6 and summary["geometry"] == "link geometry"
    assert target.is_file() and summary["animation"] == str(target)
    assert main(["animate", str(out), "--robot", "ur5"]) == 2
    assert "6" in capsys.readouterr().err


# --------------------------------------------------------------------------- the browser


@pytest.fixture(scope="module")
def browser():
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        missing.append("selenium (pip install -e '.[dev]')")
    if missing:
        msg = f"no headless browser ({', '.join(missing)}): run `make browser`"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    profile = tempfile.mkdtemp(prefix="rledctl-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",  # WebGL on the CPU (SwiftShader), opted in explicitly
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1100,720",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    try:
        yield driver
    finally:
        driver.quit()


def _open(driver, path: Path) -> dict:
    driver.get(path.as_uri() + "?paused")
    deadline = time.time() + 20
    while not driver.execute_script("return !!window.rledAnim"):
        assert time.time() < deadline, "the page did not start"
        time.sleep(0.05)
    state = driver.execute_script("return window.rledAnim.state()")
    assert state["gl"], "WebGL did not start"
    return state


def _errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _wait_rendered(driver) -> dict:
    deadline = time.time() + 10
    while True:
        s = driver.execute_script("return window.rledAnim.state()")
        if s["renderedT"] == s["t"]:
            return s
        assert time.time() < deadline, "the frame was not rendered"
        time.sleep(0.03)


def _shot(driver) -> np.ndarray:
    from PIL import Image

    png = driver.get_screenshot_as_png()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _click_slider(driver, frac: float) -> dict:
    from selenium.webdriver.common.action_chains import ActionChains

    slider = driver.find_element("id", "slider")
    width = slider.size["width"]
    ActionChains(driver).move_to_element_with_offset(
        slider, int((frac - 0.5) * (width - 16)), 0
    ).click().perform()
    return _wait_rendered(driver)


def _arm_mask(driver, canvas_box) -> tuple[np.ndarray, np.ndarray]:
    """The screenshot and the pixels where the arm is: it against the same view without it."""
    img = _shot(driver)
    driver.execute_script("window.rledAnim.setVisible(false, false)")
    time.sleep(0.15)
    bg = _shot(driver)
    driver.execute_script("window.rledAnim.setVisible(true, true)")
    time.sleep(0.15)
    x0, y0, x1, y1 = canvas_box
    diff = np.abs(img - bg).sum(axis=2)[y0:y1, x0:x1]
    return img[y0:y1, x0:x1], diff > 40


def _check_page(driver, path: Path, n_joints: int) -> dict:
    state = _open(driver, path)
    canvas = driver.find_element("id", "gl")
    r = canvas.rect
    box = (int(r["x"]), int(r["y"]), int(r["x"] + r["width"]), int(r["y"] + r["height"]))
    # the play button runs the time (paused again from the script: a click on a page that
    # renders continuously waits for the software renderer)
    driver.find_element("id", "play").click()
    time.sleep(0.4)
    s = driver.execute_script("var s = window.rledAnim.state(); window.rledAnim.pause(); return s")
    assert s["playing"] and s["t"] > state["t0"], "play did not advance the time"
    shots = []
    for frac in (0.25, 0.8):
        s = _click_slider(driver, frac)
        assert s["t"] == pytest.approx(state["t0"] + frac * (state["t1"] - state["t0"]), abs=0.15)
        label = driver.find_element("id", "time").text
        assert label.startswith(f"t = {s['t']:.3f}")
        rows = driver.find_elements("css selector", "#joints tbody tr")
        assert len(rows) == n_joints
        img, arm = _arm_mask(driver, box)
        h, w = arm.shape
        assert arm.sum() > 0.004 * h * w, f"the arm is not drawn at t = {s['t']:.3f}"
        ys, xs = np.nonzero(arm)
        # where the view frames it: its pixels centred in the canvas, away from the edges
        assert 0.2 * w < xs.mean() < 0.85 * w and 0.1 * h < ys.mean() < 0.9 * h
        shots.append((img, arm, driver.find_element("id", "joints").text))
    (img1, arm1, text1), (img2, arm2, text2) = shots
    assert (np.abs(img1 - img2).sum(axis=2) > 40).mean() > 0.002, "the arm did not move"
    assert (arm1 != arm2).sum() > 0.1 * min(arm1.sum(), arm2.sum())
    assert text1 != text2  # the joint values follow the slider
    assert not _errors(driver)
    return s


def test_browser_paper_case(browser, tmp_path):
    result, scenario = paper_run()
    path = animate(result, scenario=scenario).save(tmp_path)
    _check_page(browser, path, n_joints=2)
    browser.save_screenshot(str(tmp_path / "paper.png"))


@pytest.mark.slow  # the paper case's page runs in make test; the meshes here, in CI
def test_browser_ur5(browser, tmp_path):
    result, scenario = ur5_run()
    anim = animate(result, scenario=scenario)
    assert anim.geometry == "meshes"
    _check_page(browser, anim.save(tmp_path), n_joints=6)


@pytest.mark.slow  # as test_browser_ur5: a second whole page in the browser
def test_browser_link_geometry_and_divergence(browser, tmp_path):
    robot = load_quietly(meshless_urdf(tmp_path))
    result, _ = paper_run()
    info = {**result.info, "status": "diverged", "divergence": {"t": 1.5, "cause": "test"}}
    anim = animate(replace(result, info=info), robot)
    assert anim.geometry == "link geometry"
    path = anim.save(tmp_path)
    _check_page(browser, path, n_joints=2)
    banner = browser.find_element("id", "banner")
    assert banner.is_displayed() and banner.text.startswith("DIVERGED at t = 1.5000 s")
    assert browser.find_element("id", "divmark").is_displayed()
    assert browser.execute_script("return window.rledAnim.state().t1") == pytest.approx(1.5)


def test_animate_a_saved_run_of_a_urdf_finds_its_robot_in_the_saved_scenario(tmp_path, capsys):
    """A URDF that is no zoo name: `rledctl animate DIR` reads the scenario.yaml that
    `rledctl simulate --out` wrote beside the result (info.json's name alone cannot load it)."""
    urdf = tmp_path / "my_arm.urdf"
    text = (ROOT / "robots/two_link/two_link.urdf").read_text()
    urdf.write_text(text.replace('<robot name="two_link">', '<robot name="my_arm">'))
    out = tmp_path / "run"
    argv = ["simulate", str(urdf), str(ROOT / "configs/two_link_actuators.yaml")]
    argv += ["--duration", "0.2", "--no-figures", "--no-check", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert (out / "scenario.yaml").is_file()
    assert main(["animate", str(out), "--json", "--fps", "10"]) == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 3 and (out / "animation.html").is_file()
