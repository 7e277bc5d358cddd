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
    for section in ("summary", "before-after", "estimator", "trust", "flagged", "figures", "identifiability",
                    "uncertainty", "corrections", "poses", "scene"):
        assert f'<section id="{section}">' in text
    assert f"{rep['rank']} of {rep['n_parameters']}" in text
    assert f"{rep['rms_history_m'][0]:.3e} m" in text
    assert text.count('<img alt="') == 5                    # progress, poses, held-out, error map, spectrum
    assert text.count("<tr><td>") >= 25 + 12                  # the per-pose table and the corrections
    assert str(tmp / "cal.urdf") in text and str(tmp / "meas.csv") in text
    # self-contained: nothing is fetched from elsewhere
    assert not re.search(r'(src|href)="(https?:)?//', text)


def test_page_shows_estimator_noise_checks_uncertainty_and_flagged_poses(paper_robot, paper_urdf, tmp_path):
    """What the JSON has is on the page: the estimator, the estimated noise with its unit, every
    trust check, the flagged poses with their sigmas, each correction's std; round-off is said as
    such and numbers are right-aligned; with --truth, identified vs true is drawn."""
    import json

    sim = simulate(paper_robot, 30, seed=8, noise=1e-4)
    M = sim.readings.copy()
    M[[4, 11], paper_robot.joint_names.index("leg2_q1")] += 0.02          # poses 5 and 12: gross errors
    csv = write_measurements(tmp_path / "meas.csv", paper_robot, M)
    from modular_pkm.model.robot import write_robot

    truth = write_robot(sim.actual, tmp_path / "actual.urdf")
    page = tmp_path / "r.html"
    r = cli_run("calibrate", paper_urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "c.json",
                "--html-report", page, "--truth", truth, "--plot", tmp_path / "c.png")
    assert r.exit_code == 0, r.output
    rep, text = json.loads((tmp_path / "c.json").read_text()), page.read_text()
    assert rep["outliers"]["flagged_poses"] == [5, 12]
    section = text.split('<section id="flagged">')[1].split("</section>")[0]
    assert "5, 12" in section and f"{rep['outliers']['flagged_sigmas'][0]:.3g}" in section
    est = text.split('<section id="estimator">')[1].split("</section>")[0]
    assert rep["estimator"]["text"] in est and f"{rep['uncertainty']['sigma']:.3g} rad" in est
    trust = text.split('<section id="trust">')[1].split("</section>")[0]
    assert trust.count("<tr>") == len(rep["trust_checks"]) + 1
    unc = text.split('<section id="uncertainty">')[1].split("</section>")[0]
    assert all(f"{k} {v * 1e6:.3g} &micro;m" in unc for k, v in rep["uncertainty"]["distance_std_m"].items())
    corr = text.split('<section id="corrections">')[1].split("</section>")[0]
    std = dict(zip(rep["uncertainty"]["parameter_names"], rep["uncertainty"]["parameter_std"]))
    first = f"{std['leg1/0-1/dv_x'] * 1e3:.3g}, {std['leg1/0-1/dv_y'] * 1e3:.3g}, {std['leg1/0-1/dv_z'] * 1e3:.3g}"
    assert "&plusmn; std (mm)" in corr and first in corr
    assert '<td class="num">' in corr
    assert "identified against true parameter errors" in text            # --truth: the parameters figure
    # a field of a newer calibration is shown, not dropped; round-off is not printed as data
    rep2 = dict(rep, pose_rms_after_m=[3e-17] * len(rep["pose_rms_after_m"]), some_new_field={"sandwich": 1.5})
    html2 = calibration_report_html(rep2, paper_robot, M, scene=False)
    assert '<section id="other">' in html2 and "sandwich: 1.5" in html2
    assert "0 (round-off)" in html2 and "e-11 &micro;m" not in html2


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
    assert len(sizes) == 5 and all(c and w > 300 and h > 200 for c, w, h in sizes), sizes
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


def test_page_shows_the_end_effector_calibration(paper_urdf, tmp_path):
    """calibrate --tracker --html-report: the page's end-effector section gives the JSON's frames,
    scale and held-out tool error (in µm), not only the joints' self-calibration."""
    import json

    sim = cli_run("simulate", paper_urdf, "--poses", "40", "--noise", "1e-4", "--seed", "3", "-o", tmp_path / "m.csv",
                  "--tracker", tmp_path / "t.csv", "--tracker-noise", "5e-5")
    assert sim.exit_code == 0, sim.output
    page = tmp_path / "r.html"
    res = cli_run("calibrate", paper_urdf, tmp_path / "m.csv", "-o", tmp_path / "cal.urdf", "--report",
                  tmp_path / "cal.json", "--tracker", tmp_path / "t.csv", "--tracker-holdout", "8", "--html-report", page)
    assert res.exit_code == 0, res.output
    ee = json.loads((tmp_path / "cal.json").read_text())["end_effector"]
    text = page.read_text()
    section = text.split('<section id="end-effector">', 1)[1].split("</section>", 1)[0]
    held = ee["heldout"]["position_rms_m"]
    for key in ("before", "after", "expected_residual", "predicted_after"):
        assert f"{held[key] * 1e6:.4g} &micro;m" in section, key
    assert f"{ee['scale']['value']:.9f}" in section
    assert ", ".join(f"{v:.6f}" for v in ee["world_to_base"]["xyz_m"]) + " m" in section
    assert held["after"] < 0.5 * held["before"]              # the tool fit helps: the figure is the real one
