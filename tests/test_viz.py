"""The meshcat viewer: the scene tree, the animation, the static page in headless Chromium, the CLI.

The browser tests open the self-contained page written by ``viz.show(..., html=)``
(and once the live meshcat server) in headless Chromium through selenium and
chromedriver (Debian ``chromium``, ``chromium-driver``; ``.ci/run`` installs
them), read the console log and screenshot the canvas.
"""
from __future__ import annotations

import io
import shutil
import tempfile
import time

import numpy as np
import pytest
from click.testing import CliRunner
from lxml import etree

from modular_pkm import viz
from modular_pkm.cli import main
from modular_pkm.kinematics import forward_displacement_batch, sample_poses
from modular_pkm.robot import load_robot, with_kinematics, write_robot

# meshcat's server module imports a deprecated pyzmq name; not ours to fix
pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated:DeprecationWarning")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
CHROME_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--enable-unsafe-swiftshader", "--window-size=1000,700"]


# ---------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def poses_csv(paper_robot, tmp_path_factory):
    """Six reachable poses around home plus one unreachable one (row 4): joint readings as a CSV."""
    _, J = sample_poses(paper_robot, 6, seed=3)
    bad = J[0].copy()
    bad[paper_robot.joint_names.index("leg1_q2")] += 1.5      # an active joint far off: no assembly
    M = np.vstack([J[:3], bad, J[3:]])
    path = tmp_path_factory.mktemp("poses") / "poses.csv"
    write_csv(path, paper_robot.joint_names, M)
    return path, M


def write_csv(path, names, M):
    lines = [",".join(names)] + [",".join(f"{x:.12g}" for x in row) for row in M]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def ghost_urdf(paper_robot, tmp_path_factory):
    """A second model of the paper robot: anchors moved by a few mm (a stand-in for a calibrated URDF)."""
    anchors = paper_robot.anchor_points + np.array([[0.004, 0.0, 0.0], [0.0, -0.003, 0.0], [0.0, 0.0, 0.002]])
    ghost = with_kinematics(paper_robot, paper_robot.kin.replace(anchor_points=anchors))
    return write_robot(ghost, tmp_path_factory.mktemp("ghost") / "ghost.urdf")


@pytest.fixture(scope="module")
def home_page(paper_robot, tmp_path_factory):
    path = tmp_path_factory.mktemp("home") / "home.html"
    view = viz.show(paper_robot, html=path, echo=None)
    return path, view


@pytest.fixture(scope="module")
def anim_view(paper_robot, poses_csv, ghost_urdf, tmp_path_factory):
    path = tmp_path_factory.mktemp("anim") / "anim.html"
    messages = []
    view = viz.show(paper_robot, poses=poses_csv[0], compare=ghost_urdf, html=path, echo=messages.append)
    return path, view, messages


@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip("headless Chromium not installed (Debian: apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in CHROME_FLAGS:
        opts.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="modular-pkm-chromium-")
    opts.add_argument(f"--user-data-dir={profile}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def load_page(driver, url, n_links):
    """Open ``url`` and wait until the robot's link nodes exist and a few frames are drawn; the console log."""
    driver.get_log("browser")                                  # drop earlier pages' messages
    driver.get(url)
    script = ("return (typeof viewer === 'undefined') ? -1 : "
              "Object.keys(viewer.scene_tree.find(['meshcat', 'robot', 'links']).children).length")
    deadline = time.monotonic() + 20
    while driver.execute_script(script) < n_links and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    return driver.get_log("browser")


def canvas_pixels(driver) -> np.ndarray:
    from PIL import Image

    png = driver.find_element("tag name", "canvas").screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def robot_mask(img) -> np.ndarray:
    """Pixels that are not meshcat's background (a vertical gradient: uniform along each row),
    with 1-pixel grid lines removed."""
    from scipy.ndimage import binary_opening

    background = np.median(img, axis=1, keepdims=True)
    mask = np.abs(img - background).sum(axis=2) > 60
    return binary_opening(mask, structure=np.ones((5, 5), bool))


def platform_green(img) -> np.ndarray:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (g > r + 40) & (g > b + 20)        # the platform's material (0.2 0.6 0.3); the sky is never green


def visual_links_of(urdf) -> set[str]:
    root = etree.parse(str(urdf)).getroot()
    return {link.get("name") for link in root.iter("link") if link.find("visual") is not None}


def severe(log) -> list:
    """Console errors; meshcat's server has no favicon (a 404 the browser logs), which is not the page's."""
    return [e for e in log if e["level"] == "SEVERE" and "favicon.ico" not in e["message"]]


# ---------------------------------------------------------------- scene tree

def test_one_node_per_visual_link(paper_robot, paper_urdf, home_page):
    path, view = home_page
    expected = visual_links_of(paper_urdf)
    assert set(view.recorder.nodes("meshcat", "robot", "links")) == expected
    # ... and in the page a user gets: every geometry under robot/links/<link>/<visual>
    commands = viz.decode_static_commands(path.read_text())
    objects = [c["path"].split("/") for c in commands if c["type"] == "set_object"]
    linked = {p[4] for p in objects if p[1:4] == ["meshcat", "robot", "links"]}
    assert linked == expected
    # the URDF colours: the actuators' blue material
    colours = {c["object"]["materials"][0]["color"] for c in commands if c["type"] == "set_object"
               and c["path"].startswith("/meshcat/robot/links/leg1_q1_housing/")}
    assert colours == {viz._rgb_int((0.15, 0.35, 0.75))}
    # spherical joint centres and anchors marked, one per leg
    assert {"end1", "end2", "end3", "anchor1", "anchor2", "anchor3"} <= set(view.recorder.nodes("meshcat", "robot", "markers"))


def test_still_picture_is_the_home_pose(paper_robot, home_page):
    from modular_pkm.kinematics import home_pose

    _, view = home_page
    T, J = home_pose(paper_robot)
    np.testing.assert_allclose(view.platform_poses[0], T, atol=1e-12)
    np.testing.assert_allclose(view.joints[0], J, atol=1e-12)
    assert view.animation is None and view.frames == []


def test_still_picture_from_leg_joints(paper_robot):
    from modular_pkm.kinematics import home_pose, sample_poses
    from modular_pkm.robot import configuration

    T, J = sample_poses(paper_robot, 1, seed=7)
    view = viz.build_scene(paper_robot, q=J[0])              # leg joints: platform fitted to the leg ends
    np.testing.assert_allclose(view.platform_poses[0], T[0], atol=1e-9)
    q = configuration(paper_robot, *reversed(home_pose(paper_robot)))
    np.testing.assert_allclose(viz.build_scene(paper_robot, q=q).platform_poses[0], home_pose(paper_robot)[0])
    with pytest.raises(viz.UserError, match="expected Pinocchio's q"):
        viz.build_scene(paper_robot, q=[0.0, 1.0])
    assert repr(view) == "<View of paper_rrrs: still>"


def test_camera_framed_on_robot(home_page):
    path, _ = home_page
    commands = viz.decode_static_commands(path.read_text())
    cam = [c for c in commands if c["path"] == "/Cameras/default/rotated/<object>" and c["type"] == "set_property"]
    assert cam and cam[0]["property"] == "position"
    distance = np.linalg.norm(cam[0]["value"])
    assert 0.5 < distance < 2.5            # meshcat's default is 3.2 m from the origin, looking at z = 0


# ---------------------------------------------------------------- animation

def animation_track(commands, node, prop):
    anim = next(c for c in commands if c["type"] == "set_animation")
    clip = next(a["clip"] for a in anim["animations"] if a["path"] == node)
    track = next(t for t in clip["tracks"] if t["name"] == "." + prop)
    return [k["time"] for k in track["keys"]], np.array([k["value"] for k in track["keys"]]), track


def test_animation_frames_are_forward_displacement(paper_robot, poses_csv, anim_view):
    import pinocchio as pin

    _, M = poses_csv
    path, view, messages = anim_view
    cols = [paper_robot.joint_names.index(n) for n in paper_robot.active_names]
    J, T, ok = forward_displacement_batch(paper_robot, M[:, cols], M)
    assert list(ok) == [True, True, True, False, True, True, True]
    assert view.frames == [0, 1, 2, 4, 5, 6]
    np.testing.assert_allclose(view.platform_poses, T[ok], atol=1e-12)

    commands = viz.decode_static_commands(path.read_text())
    times, pos, track = animation_track(commands, "/meshcat/robot/links/platform", "position")
    _, quat, _ = animation_track(commands, "/meshcat/robot/links/platform", "quaternion")
    assert times == list(range(6)) and track["interpolation"] == 2300      # one discrete frame per pose
    np.testing.assert_allclose(pos, T[ok][:, :3, 3], atol=1e-12)
    for k, Tk in enumerate(T[ok]):
        x, y, z, w = quat[k]
        R = pin.Quaternion(w, x, y, z).toRotationMatrix()
        np.testing.assert_allclose(R, Tk[:3, :3], atol=1e-12)
    # the leg ends follow the solved joints
    _, ends, _ = animation_track(commands, "/meshcat/robot/markers/end2", "position")
    anchors = np.einsum("mij,j->mi", T[ok][:, :3, :3], paper_robot.anchor_points[1]) + T[ok][:, :3, 3]
    np.testing.assert_allclose(ends, anchors, atol=1e-9)


def test_unreachable_pose_is_skipped_and_said(anim_view, poses_csv):
    _, view, messages = anim_view
    assert [i for i, _ in view.skipped] == [3]
    said = [m for m in messages if "skipped pose 4" in m]
    assert len(said) == 1 and str(poses_csv[0]) in said[0] and "unreachable" in said[0]
    assert any("6 frames" in m and "1 skipped" in m for m in messages)


def test_compare_ghost_and_discrepancy(paper_robot, ghost_urdf, anim_view):
    path, view, messages = anim_view
    ghost = load_robot(ghost_urdf)
    assert view.discrepancy.shape == (6, 3)
    assert 1e-4 < view.discrepancy.max() < 0.02
    # the discrepancy is between the two models' leg ends, both solved from the same active joints
    cols = [paper_robot.joint_names.index(n) for n in paper_robot.active_names]
    Jg, _, okg = forward_displacement_batch(ghost, view.joints[:, cols], view.joints)
    assert okg.all()
    from modular_pkm.kinematics import leg_ends

    expected = np.linalg.norm(leg_ends(paper_robot, view.joints) - leg_ends(ghost, Jg), axis=2)
    np.testing.assert_allclose(view.discrepancy, expected, atol=1e-9)
    commands = viz.decode_static_commands(path.read_text())
    ghost_objects = [c for c in commands if c["type"] == "set_object" and c["path"].startswith("/meshcat/compare/links/")]
    assert {c["path"].split("/")[4] for c in ghost_objects} == set(view.recorder.nodes("meshcat", "robot", "links"))
    assert all(c["object"]["materials"][0]["transparent"] and c["object"]["materials"][0]["opacity"] < 0.5
               for c in ghost_objects)
    _, scale, _ = animation_track(commands, "/meshcat/discrepancy/leg1", "scale")
    assert view.magnify >= 1
    np.testing.assert_allclose(scale[:, 0], view.magnify * view.discrepancy[:, 0], atol=1e-9)
    assert any("leg-end discrepancy" in m and "mm" in m for m in messages)


def test_compare_must_be_the_same_robot(paper_robot, generated):
    with pytest.raises(viz.UserError, match="same robot"):
        viz.build_scene(paper_robot, compare=generated("prrs"))


# ---------------------------------------------------------------- in the browser

def test_static_page_renders_in_chromium(browser, home_page, paper_urdf, tmp_path):
    path, _ = home_page
    log = load_page(browser, path.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    img = canvas_pixels(browser)
    (tmp_path / "home.png").write_bytes(browser.find_element("tag name", "canvas").screenshot_as_png)
    h, w, _ = img.shape
    mask = robot_mask(img)
    assert mask.mean() > 0.15, f"robot covers only {mask.mean():.1%} of the view"
    assert platform_green(img).mean() > 0.03
    ys, xs = np.nonzero(mask)
    # framed: the robot spans most of the view (meshcat's default camera shows it a quarter this size)
    assert (ys.max() - ys.min()) > 0.6 * h or (xs.max() - xs.min()) > 0.6 * w
    assert 0.3 * w < xs.mean() < 0.7 * w and 0.25 * h < ys.mean() < 0.75 * h


def test_animation_plays_in_chromium(browser, anim_view, paper_urdf):
    """The page's player: seek to each frame and read the platform node's matrix."""
    path, view, _ = anim_view
    log = load_page(browser, path.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    assert browser.execute_script("return viewer.animator.duration") == pytest.approx(len(view.frames) - 1)
    matrices = browser.execute_script(
        "viewer.animator.pause(); var o = viewer.scene_tree.find(['meshcat', 'robot', 'links', 'platform']).object;"
        "var out = []; for (var k = 0; k < arguments[0]; k++) {"
        "  viewer.animator.seek(k + 0.5); o.updateMatrix(); out.push(o.matrix.elements.slice()); }"
        "return out;", len(view.frames))
    shown = np.array(matrices).reshape(-1, 4, 4).transpose(0, 2, 1)      # three.js: column-major
    np.testing.assert_allclose(shown, view.platform_poses, atol=1e-6)


def test_served_scene_renders(browser, paper_robot, paper_urdf):
    view = viz.show(paper_robot, serve=True, echo=None)
    try:
        assert view.url.startswith("http://127.0.0.1:")
        log = load_page(browser, view.url, len(visual_links_of(paper_urdf)))
        assert severe(log) == [], log
        assert robot_mask(canvas_pixels(browser)).mean() > 0.15
    finally:
        view.close()
    assert view.recorder.forward.server_proc.poll() is not None


# ---------------------------------------------------------------- the command line

def run(*args):
    result = CliRunner().invoke(main, ["view", *map(str, args)])
    return result


def test_cli_writes_page(paper_urdf, tmp_path):
    out = tmp_path / "robot.html"
    result = run(paper_urdf, "--html", out)
    assert result.exit_code == 0, result.output
    assert out.exists() and out.stat().st_size > 100_000 and f"wrote {out}" in result.output


def test_cli_poses_and_compare(paper_urdf, poses_csv, ghost_urdf, tmp_path):
    out = tmp_path / "anim.html"
    result = run(paper_urdf, "--poses", poses_csv[0], "--compare", ghost_urdf, "--html", out)
    assert result.exit_code == 0, result.output
    assert "skipped pose 4" in result.output and "leg-end discrepancy" in result.output
    assert out.exists()


def test_cli_without_terminal_writes_page_instead_of_serving(paper_urdf, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    result = run(paper_urdf)                      # CliRunner: no TTY
    assert result.exit_code == 0, result.output
    page = tmp_path / "modular-pkm-view-paper_rrrs.html"
    assert page.exists() and "not serving" in result.output and str(page) in result.output


def test_cli_open_without_display(paper_urdf, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "x.html"
    result = run(paper_urdf, "--html", out, "--open")
    assert result.exit_code == 0, result.output
    assert "no display available" in result.output and str(out) in result.output and out.exists()


@pytest.mark.parametrize("case", ["missing urdf", "missing poses", "wrong columns", "no pose solvable",
                                  "other robot"])
def test_cli_bad_input(case, paper_urdf, generated, poses_csv, paper_robot, tmp_path):
    args = [paper_urdf, "--html", tmp_path / "x.html"]
    if case == "missing urdf":
        args[0] = tmp_path / "nope.urdf"
    elif case == "missing poses":
        args += ["--poses", tmp_path / "nope.csv"]
    elif case == "wrong columns":
        bad = tmp_path / "bad.csv"
        names = list(paper_robot.joint_names)
        names[0] = "leg9_q1"
        write_csv(bad, names, poses_csv[1])
        args += ["--poses", bad]
    elif case == "no pose solvable":
        bad = tmp_path / "far.csv"
        M = poses_csv[1][3:4]                      # only the unreachable pose
        write_csv(bad, paper_robot.joint_names, M)
        args += ["--poses", bad]
    elif case == "other robot":
        args += ["--compare", generated("prrs")]
    result = run(*args)
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert lines[-1].startswith("modular-pkm: error: ") and "Traceback" not in result.output
    assert len([ln for ln in lines if ln.startswith("modular-pkm: error")]) == 1
    assert not (tmp_path / "x.html").exists()
