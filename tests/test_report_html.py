"""The HTML calibration report: one self-contained page, escaped text, rendered in headless Chromium."""
from __future__ import annotations

import re
import time

import pytest
from test_viz import browser, canvas_pixels, robot_mask, severe  # noqa: F401  (browser is a fixture)

from conftest import cli_run
from modular_pkm.experiment.simulation import simulate
from modular_pkm.io.measurements import write_measurements
from modular_pkm.viz.report_html import calibration_report_html

pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated:DeprecationWarning")


@pytest.fixture(scope="module")
def cli_report(paper_robot, paper_urdf, tmp_path_factory):
    """`modular-pkm calibrate ... --html-report` on 30 simulated poses (5 held out)."""
    tmp = tmp_path_factory.mktemp("report")
    M = simulate(paper_robot, 30, seed=5, errors="table1").readings
    csv = write_measurements(tmp / "meas.csv", paper_robot, M)
    page = tmp / "report.html"
    result = cli_run("calibrate", paper_urdf, csv, "-o", tmp / "cal.urdf", "--report", tmp / "cal.json", "--holdout", "5",
                     "--html-report", page)
    assert result.exit_code == 0, result.output
    import json

    return page, json.loads((tmp / "cal.json").read_text()), result.output, tmp


def test_page_has_every_section_and_the_reports_numbers(cli_report):
    page, rep, output, tmp = cli_report
    text = page.read_text()
    assert str(page) in output
    for section in ("summary", "before-after", "figures", "identifiability", "corrections", "poses", "scene"):
        assert f'<section id="{section}">' in text
    assert f"{rep['rank']} of {rep['n_parameters']}" in text
    assert f"{rep['rms_history_m'][0]:.3e} m" in text
    assert text.count('<img alt="') == 4                    # progress, poses, error map, spectrum
    assert text.count("<tr><td>") >= 25 + 12                  # the per-pose table and the corrections
    assert str(tmp / "cal.urdf") in text and str(tmp / "meas.csv") in text
    # self-contained: nothing is fetched from elsewhere
    assert not re.search(r'(src|href)="(https?:)?//', text)


def test_untrusted_names_are_escaped(paper_robot, cli_report):
    from modular_pkm.io.measurements import read_measurements

    _, rep, _, tmp = cli_report
    M = read_measurements(tmp / "meas.csv", paper_robot)
    evil = '<script>alert("x")</script>&.csv'
    rep = dict(rep, robot=f"/tmp/{evil}.urdf", corrections=[dict(c, leg=evil) for c in rep["corrections"]])
    html = calibration_report_html(rep, paper_robot, M, measurements=evil, scene=False)
    assert evil not in html and "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt;&amp;.csv" in html
    assert html.count("<script") == 0                          # the page without the scene has no script at all


def test_report_renders_in_chromium(browser, cli_report, paper_urdf, tmp_path):  # noqa: F811
    page, rep, _, _ = cli_report
    browser.get_log("browser")
    browser.get(page.as_uri())
    time.sleep(0.5)
    sizes = browser.execute_script(
        "return Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight]);")
    assert len(sizes) == 4 and all(c and w > 300 and h > 200 for c, w, h in sizes), sizes
    rows = browser.execute_script("return document.querySelectorAll('#poses tbody tr').length")
    assert rows == rep["n_poses_fit"]
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and browser.execute_script(
            "var d = document.getElementById('scene-view').contentDocument; return !(d && d.getElementById('pkm-hud'))"):
        time.sleep(0.2)
    browser.switch_to.frame(browser.find_element("id", "scene-view"))
    try:
        deadline = time.monotonic() + 30
        script = ("return (typeof viewer === 'undefined') ? -1 : "
                  "Object.keys(viewer.scene_tree.find(['meshcat', 'robot', 'links']).children).length")
        while browser.execute_script(script) < 30 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert browser.execute_script("return viewer.animator.playing") is False     # the report opens paused
        time.sleep(0.5)
        img = canvas_pixels(browser)
        (tmp_path / "scene.png").write_bytes(browser.find_element("tag name", "canvas").screenshot_as_png)
        assert robot_mask(img).mean() > 0.1, "the comparison scene is not drawn"
        assert "ghost" in browser.find_element("id", "pkm-hud").text
    finally:
        browser.switch_to.default_content()
    assert severe(browser.get_log("browser")) == []


def test_not_converged_still_writes_the_page_without_a_scene(cli_report, paper_urdf):
    _, _, _, tmp = cli_report
    page = tmp / "short.html"
    result = cli_run("calibrate", paper_urdf, tmp / "meas.csv", "-o", tmp / "x.urdf", "--report", tmp / "x.json",
                     "--max-iter", "1", "--html-report", page)
    assert result.exit_code == 1, result.output
    text = page.read_text()
    assert "No 3-D scene: the calibration did not converge." in text and "<iframe" not in text
    assert "False (" in text and not (tmp / "x.urdf").exists()
