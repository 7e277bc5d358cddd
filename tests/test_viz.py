"""The meshcat viewer: the scene tree, the animation, the static page in headless Chromium, the CLI.

The browser tests open the self-contained page written by ``viz.show(..., html=)``
(and once the live meshcat server) in headless Chromium through selenium and
chromedriver (Debian ``chromium``, ``chromium-driver``; ``.ci/run`` installs
them), read the console log and screenshot the canvas.
"""
from __future__ import annotations

import base64
import io
import shutil
import tempfile
import time
import warnings

import numpy as np
import pytest
from lxml import etree

from conftest import cli_run, one_error_line
from modular_pkm.kinematics import forward_displacement_batch, load_robot, sample_poses
from modular_pkm.model.robot import with_kinematics, write_robot
from modular_pkm.support.errors import UserError

# meshcat's server module imports a deprecated pyzmq name (on `import meshcat`); not ours to fix
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning)
    from modular_pkm.viz import scene as viz
    from modular_pkm.viz.model_nodes import GHOST_RGBA, LEG_RGB, rgb_int
    from modular_pkm.viz.recorder import SceneRecorder, decode_static_commands
    from modular_pkm.viz.viewer import Viewer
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


def project_in_page(driver, points):
    """Base-frame points (n, 3) through the page's own scene and camera matrices (three.js,
    column-major): their clip coordinates (n, 4) and normalised device coordinates (n, 3)."""
    world, view_inv, proj = (np.array(m).reshape(4, 4).T for m in driver.execute_script(
        "var cam = viewer.camera; cam.updateMatrixWorld(); viewer.scene.updateMatrixWorld(true);"
        "var root = viewer.scene_tree.find(['meshcat']).object;"
        "return [root.matrixWorld.elements.slice(), cam.matrixWorldInverse.elements.slice(),"
        "        cam.projectionMatrix.elements.slice()];"))
    P = np.asarray(points, dtype=float)
    clip = (proj @ view_inv @ world @ np.c_[P, np.ones(len(P))].T).T
    return clip, clip[:, :3] / clip[:, 3:]


def canvas_pixels(driver) -> np.ndarray:
    """The canvas as drawn (the heads-up panel hidden: its colour swatches are not the scene)."""
    from PIL import Image

    driver.execute_script("var h = document.getElementById('pkm-hud'); if (h) h.style.display = 'none';")
    png = driver.find_element("tag name", "canvas").screenshot_as_png
    driver.execute_script("var h = document.getElementById('pkm-hud'); if (h) h.style.display = '';")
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
    commands = decode_static_commands(path.read_text())
    objects = [c["path"].split("/") for c in commands if c["type"] == "set_object"]
    linked = {p[4] for p in objects if p[1:4] == ["meshcat", "robot", "links"]}
    assert linked == expected
    # the URDF colours: the actuators' blue material
    colours = {c["object"]["materials"][0]["color"] for c in commands if c["type"] == "set_object"
               and c["path"].startswith("/meshcat/robot/links/leg1_q1_housing/")}
    assert colours == {rgb_int((0.15, 0.35, 0.75))}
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
    from modular_pkm.model.robot import configuration

    T, J = sample_poses(paper_robot, 1, seed=7)
    view = viz.build_scene(paper_robot, q=J[0])              # leg joints: platform fitted to the leg ends
    np.testing.assert_allclose(view.platform_poses[0], T[0], atol=1e-9)
    q = configuration(paper_robot, *reversed(home_pose(paper_robot)))
    np.testing.assert_allclose(viz.build_scene(paper_robot, q=q).platform_poses[0], home_pose(paper_robot)[0])
    with pytest.raises(UserError, match="expected Pinocchio's q"):
        viz.build_scene(paper_robot, q=[0.0, 1.0])
    assert repr(view) == "<Viewer of paper_rrrs: still>"


def test_camera_framed_on_robot(home_page):
    path, _ = home_page
    commands = decode_static_commands(path.read_text())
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

    commands = decode_static_commands(path.read_text())
    times, pos, track = animation_track(commands, "/meshcat/robot/links/platform", "position")
    _, quat, _ = animation_track(commands, "/meshcat/robot/links/platform", "quaternion")
    # pose p starts at player time p - 1/2 (shown around time p, its number): the skipped pose 4 (row 3)
    # leaves a gap, the frames after it do not shift; a closing key at 7.5 gives the last pose its slot
    fps = next(a for a in next(c for c in commands if c["type"] == "set_animation")["animations"]
               if a["path"] == "/meshcat/robot/links/platform")["clip"]["fps"]
    assert [t / fps for t in times] == [0.5, 1.5, 2.5, 4.5, 5.5, 6.5, 7.5] and track["interpolation"] == 2300
    np.testing.assert_allclose(pos[:-1], T[ok][:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(pos[-1], pos[-2])
    for k, Tk in enumerate(T[ok]):
        x, y, z, w = quat[k]
        R = pin.Quaternion(w, x, y, z).toRotationMatrix()
        np.testing.assert_allclose(R, Tk[:3, :3], atol=1e-12)
    # the leg ends follow the solved joints
    _, ends, _ = animation_track(commands, "/meshcat/robot/markers/end2", "position")
    anchors = np.einsum("mij,j->mi", T[ok][:, :3, :3], paper_robot.anchor_points[1]) + T[ok][:, :3, 3]
    np.testing.assert_allclose(ends[:-1], anchors, atol=1e-9)
    anim = next(c for c in commands if c["type"] == "set_animation")
    assert anim["options"]["repetitions"] == float("inf")                # loops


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
    commands = decode_static_commands(path.read_text())
    ghost_objects = [c for c in commands if c["type"] == "set_object" and c["path"].startswith("/meshcat/compare/links/")]
    assert {c["path"].split("/")[4] for c in ghost_objects} == set(view.recorder.nodes("meshcat", "robot", "links")) - {"base"}
    assert all(c["object"]["materials"][0]["transparent"] and c["object"]["materials"][0]["opacity"] < 0.5
               and c["object"]["materials"][0]["wireframe"] for c in ghost_objects)     # cannot pass for the model
    assert not any(c["object"]["materials"][0].get("wireframe") for c in commands if c["type"] == "set_object"
                   and c["path"].startswith("/meshcat/robot/links/"))
    # the ghost leaves out the base and has a colour of its own
    assert "base" not in {c["path"].split("/")[4] for c in ghost_objects}
    part_colours = {c["object"]["materials"][0]["color"] for c in commands if c["type"] == "set_object"
                    and c["path"].startswith("/meshcat/robot/links/")}
    ghost_rgb = np.array(GHOST_RGBA[:3])

    def rgb(c):
        return np.array([(c >> 16) & 255, (c >> 8) & 255, c & 255]) / 255

    assert min(np.linalg.norm(rgb(c) - ghost_rgb) for c in part_colours) > 0.4
    assert min(np.linalg.norm(np.array(c) - ghost_rgb) for c in LEG_RGB) > 0.4
    # segments: magnify x the discrepancy after removing the best similarity (all-revolute: scale free)
    from modular_pkm.viz.alignment import gauge_free_residuals

    A = leg_ends(paper_robot, view.joints).reshape(-1, 3)
    res, g = gauge_free_residuals(A, leg_ends(ghost, Jg).reshape(-1, 3), scale=True)
    assert view.scale_free and g.s != 1.0
    np.testing.assert_allclose(view.discrepancy_gauge_free, res.reshape(-1, 3), atol=1e-12)
    assert view.discrepancy_gauge_free.max() < view.discrepancy.max()
    _, scale, _ = animation_track(commands, "/meshcat/discrepancy/leg1", "scale")
    assert view.magnify >= 1
    np.testing.assert_allclose(scale[:-1, 0], view.magnify * view.discrepancy_gauge_free[:, 0], atol=1e-9)
    _, raw, _ = animation_track(commands, "/meshcat/discrepancy_raw/leg1", "scale")
    np.testing.assert_allclose(raw[:-1, 0], view.magnify * view.discrepancy[:, 0], atol=1e-9)
    # the ghost is drawn aligned: its root node carries the similarity
    root = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat/compare"]
    np.testing.assert_allclose(np.array(root[-1]["matrix"]).reshape(4, 4).T, g.matrix, atol=1e-6)
    said = [m for m in messages if "leg-end discrepancy" in m]
    assert len(said) == 1 and "after removing the best rigid motion and scale" in said[0] and "raw" in said[0]
    assert f"max {1e3 * view.discrepancy_gauge_free.max():.4g} mm" in said[0]
    assert f"max {1e3 * view.discrepancy.max():.4g} mm" in said[0]


def test_compare_must_be_the_same_robot(paper_robot, generated):
    with pytest.raises(UserError, match="same robot"):
        viz.build_scene(paper_robot, compare=generated("prrs"))


def test_compare_must_be_the_same_design(paper_robot, generated, ghost_urdf):
    """rrrs_roll has paper_rrrs's joint names, active joints and types (RRRS): only the
    assembled axes (the CSV fingerprint) tell them apart, and a ghost of another design
    would draw a meaningless discrepancy. A moved copy of the robot itself is accepted."""
    roll = load_robot(generated("rrrs_roll"))
    assert roll.joint_names == paper_robot.joint_names and roll.active_names == paper_robot.active_names
    with pytest.raises(UserError, match="another design.*same robot"):
        viz.build_scene(paper_robot, compare=roll)
    assert viz.build_scene(paper_robot, compare=ghost_urdf).compare is not None


# ---------------------------------------------------------------- the Viewer: load once, display, play

def node_matrix(recorder, *path) -> np.ndarray:
    """The 4x4 a node's last set_transform gave it, from the recorded scene tree."""
    import umsgpack

    node = recorder.tree["meshcat"]
    for p in path:
        node = node[p]
    return np.array(umsgpack.unpackb(node.transform)["matrix"]).reshape(4, 4).T      # column-major


def test_viewer_display_puts_links_where_pinocchio_places_them(paper_robot):
    """display(readings): the platform from the forward displacement of the active joints (the
    sampled poses come from the IK route), and each visual where Pinocchio's geometry placements
    put it (``updateGeometryPlacements``, what Pinocchio's own MeshcatVisualizer sends)."""
    import pinocchio as pin

    from modular_pkm.model.robot import configuration

    T, J = sample_poses(paper_robot, 2, seed=11)
    model = paper_robot.model
    gm = pin.buildGeomFromUrdf(model, str(paper_robot.urdf_path), pin.GeometryType.VISUAL)
    gd, data = pin.GeometryData(gm), model.createData()
    quarter = np.eye(4)
    quarter[:3, :3] = pin.utils.rotate("x", np.pi / 2)       # meshcat cylinders run along y, URDF's along z
    viewer = Viewer(paper_robot)
    for k, shown in enumerate([J[0], configuration(paper_robot, J[1], T[1])]):    # readings, then Pinocchio's q
        assert viewer.display(shown) is viewer
        np.testing.assert_allclose(viewer.platform_poses[0], T[k], atol=1e-9)
        pin.forwardKinematics(model, data, configuration(paper_robot, J[k], T[k]))
        pin.updateGeometryPlacements(model, data, gm, gd)
        for go, oMg in zip(gm.geometryObjects, gd.oMg):
            link = model.frames[go.parentFrame].name
            drawn = node_matrix(viewer.recorder, "robot", "links", link) @ \
                node_matrix(viewer.recorder, "robot", "links", link, go.name)
            expected = oMg.homogeneous @ (quarter if type(go.geometry).__name__ == "Cylinder" else np.eye(4))
            np.testing.assert_allclose(drawn, expected, atol=1e-9, err_msg=go.name)
    assert len(gm.geometryObjects) > 20 and viewer.frames == [] and viewer.animation is None
    with pytest.raises(UserError, match="forward displacement of its active joints failed"):
        far = J[0].copy()
        far[paper_robot.joint_names.index("leg1_q2")] += 1.5
        viewer.display(far)


def test_viewer_play_records_one_frame_per_pose(paper_robot):
    T, J = sample_poses(paper_robot, 5, seed=4)
    viewer = Viewer(paper_robot).play(J, dt=0.25)
    assert viewer.frames == [0, 1, 2, 3, 4] and viewer.n_poses == 5 and viewer.speed == 4.0
    commands = decode_static_commands(viewer.static_html())
    anim = next(c for c in commands if c["type"] == "set_animation")
    links = set(viewer.recorder.nodes("meshcat", "robot", "links"))
    animated = {a["path"].split("/")[-1] for a in anim["animations"] if a["path"].startswith("/meshcat/robot/links/")}
    assert animated == links
    # one key per pose where its slot starts (pose p: time p - 1/2), and the closing key that holds the
    # last pose for its slot
    times, pos, _ = animation_track(commands, "/meshcat/robot/links/platform", "position")
    fps = next(a for a in anim["animations"] if a["path"] == "/meshcat/robot/links/platform")["clip"]["fps"]
    assert [t / fps for t in times] == [0.5, 1.5, 2.5, 3.5, 4.5, 5.5]
    np.testing.assert_allclose(pos[:-1], T[:, :3, 3], atol=1e-9)
    np.testing.assert_allclose(pos[-1], pos[-2])
    # Pinocchio configurations are played as given: the same frames
    from modular_pkm.model.robot import configuration

    again = Viewer(paper_robot).play([configuration(paper_robot, j, t) for j, t in zip(J, T)])
    _, pos_q, _ = animation_track(decode_static_commands(again.static_html()), "/meshcat/robot/links/platform",
                                  "position")
    np.testing.assert_allclose(pos_q[:-1], T[:, :3, 3], atol=1e-12)
    assert again.speed == viz.SPEED
    with pytest.raises(UserError, match="dt: expected a positive"):
        again.play(J, dt=0)
    with pytest.raises(UserError, match="poses: expected"):
        again.play(np.zeros((2, 5)))


class CountingRecorder(SceneRecorder):
    """A SceneRecorder that counts the geometry it is sent (``set_object`` commands)."""

    def __init__(self):
        super().__init__()
        self.objects = 0

    def send(self, command):
        self.objects += command.lower()["type"] == "set_object"
        super().send(command)


def test_viewer_loads_the_geometry_once(paper_robot, paper_urdf, ghost_urdf):
    """Every object is sent by the constructor; display and play only move nodes. The count is
    the URDF's <visual> elements (the ghost's without the base), three markers per leg (end ball,
    anchor, closure bar), the ghost's leg ends, two discrepancy bars per leg, one triad per joint
    (three axis bars, their letters and its origin ball) and a name label per point of a leg's joints."""
    from modular_pkm.viz.model_nodes import frame_label_groups

    root = etree.parse(str(paper_urdf)).getroot()
    visuals = {link.get("name"): len(link.findall("visual")) for link in root.iter("link")}
    k = len(paper_robot.legs)
    points = sum(len(frame_label_groups(leg.chain, 1e-6)) for leg in paper_robot.legs)
    expected = (sum(visuals.values()) + sum(visuals.values()) - visuals[paper_robot.base_link]
                + 3 * k + k + 2 * k + 7 * len(paper_robot.joint_names) + points)
    window = CountingRecorder()
    viewer = Viewer(paper_robot, compare=ghost_urdf, window=window)
    assert window.objects == expected
    _, J = sample_poses(paper_robot, 3, seed=2)
    viewer.display()
    viewer.display(J[1])
    viewer.play(J)
    viewer.display()
    assert window.objects == expected
    assert viewer.animation is None and viewer.recorder.tree["meshcat"].animation is None   # the still clears the player
    assert viewer.discrepancy.shape == (1, k) and viewer.magnify >= 1


# ---------------------------------------------------------------- in the browser

@pytest.mark.slow
def test_static_page_renders_in_chromium(browser, home_page, paper_urdf, tmp_path):
    path, _ = home_page
    log = load_page(browser, path.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    img = canvas_pixels(browser)
    (tmp_path / "home.png").write_bytes(browser.find_element("tag name", "canvas").screenshot_as_png)
    h, w, _ = img.shape
    mask = robot_mask(img)
    assert mask.mean() > 0.15, f"robot covers only {mask.mean():.1%} of the view"
    assert platform_green(img).mean() > 0.01
    # the diagnostics are not hidden: every leg's marker colour shows (drawn on top of the parts)
    for rgb in LEG_RGB:
        near = np.abs(img - 255 * np.array(rgb)).max(axis=2) < 60
        assert near.mean() > 2e-4, f"leg marker colour {rgb} covers only {near.mean():.2%} of the view"
    ys, xs = np.nonzero(mask)
    # framed: the robot spans most of the view (meshcat's default camera shows it a quarter this size)
    assert (ys.max() - ys.min()) > 0.6 * h or (xs.max() - xs.min()) > 0.6 * w
    assert 0.3 * w < xs.mean() < 0.7 * w and 0.25 * h < ys.mean() < 0.75 * h


@pytest.mark.slow
def test_animation_plays_in_chromium(browser, anim_view, paper_urdf):
    """The page's player: seek to each frame and read the platform node's matrix."""
    path, view, _ = anim_view
    log = load_page(browser, path.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    assert browser.execute_script("return viewer.animator.duration") == pytest.approx(view.n_poses + 0.5)
    matrices = browser.execute_script(
        "viewer.animator.pause(); var o = viewer.scene_tree.find(['meshcat', 'robot', 'links', 'platform']).object;"
        "var out = []; for (var k of arguments[0]) {"
        "  viewer.animator.seek(k + 1); o.updateMatrix(); out.push(o.matrix.elements.slice()); }"
        "return out;", view.frames)                      # row k is pose k + 1, shown at player time k + 1
    shown = np.array(matrices).reshape(-1, 4, 4).transpose(0, 2, 1)      # three.js: column-major
    np.testing.assert_allclose(shown, view.platform_poses, atol=1e-6)


def platform_matrix(driver, t=None) -> np.ndarray:
    """The platform node's matrix in the page (at player time ``t`` if given)."""
    m = driver.execute_script(
        "if (arguments[0] !== null) { viewer.animator.pause(); viewer.animator.seek(arguments[0]); }"
        "var o = viewer.scene_tree.find(['meshcat', 'robot', 'links', 'platform']).object;"
        "o.updateMatrix(); return o.matrix.elements.slice();", t)
    return np.array(m).reshape(4, 4).T


@pytest.mark.slow
def test_viewer_pages_render_in_chromium(browser, paper_robot, paper_urdf, tmp_path):
    """The page of a Viewer's calls: a still, then the played poses, then a still again (the player cleared)."""
    T, J = sample_poses(paper_robot, 4, seed=5)
    viewer = Viewer(paper_robot)
    pages = {"still": viewer.display(J[0]).write_html(tmp_path / "still.html"),
             "played": viewer.play(J, dt=0.5, autoplay=False).write_html(tmp_path / "played.html"),
             "home": viewer.display().write_html(tmp_path / "home.html")}
    n = len(visual_links_of(paper_urdf))
    log = load_page(browser, pages["still"].as_uri(), n)
    assert severe(log) == [], log
    assert robot_mask(canvas_pixels(browser)).mean() > 0.15
    np.testing.assert_allclose(platform_matrix(browser), T[0], atol=1e-6)
    log = load_page(browser, pages["played"].as_uri(), n)
    assert severe(log) == [], log
    assert browser.execute_script("return viewer.animator.duration") == pytest.approx(4.5)
    np.testing.assert_allclose(platform_matrix(browser), T[0], atol=1e-6)      # paused at pose 1
    browser.execute_script("viewer.animator.play()")     # meshcat seeks only actions that have been started
    for k in range(4):
        np.testing.assert_allclose(platform_matrix(browser, k + 1), T[k], atol=1e-6)
    log = load_page(browser, pages["home"].as_uri(), n)
    assert severe(log) == [], log
    assert browser.execute_script("return viewer.animator.duration") == 0
    from modular_pkm.kinematics import home_pose

    np.testing.assert_allclose(platform_matrix(browser), home_pose(paper_robot)[0], atol=1e-6)


@pytest.mark.slow
def test_served_viewer_follows_display(browser, paper_robot, paper_urdf):
    """serve=True: each display() reaches the open browser through meshcat's server."""
    T, J = sample_poses(paper_robot, 1, seed=9)
    viewer = Viewer(paper_robot, serve=True)
    try:
        viewer.display()
        log = load_page(browser, viewer.url, len(visual_links_of(paper_urdf)))
        assert severe(log) == [], log
        viewer.display(J[0])
        deadline = time.monotonic() + 10
        while np.abs(platform_matrix(browser) - T[0]).max() > 1e-6 and time.monotonic() < deadline:
            time.sleep(0.1)
        np.testing.assert_allclose(platform_matrix(browser), T[0], atol=1e-6)
    finally:
        viewer.close()
    assert viewer.server.proc.poll() is not None


def hud_text(driver) -> str:
    return driver.find_element("id", "pkm-hud").text


@pytest.mark.slow
def test_hud_names_files_and_follows_the_pose_number(browser, anim_view, paper_urdf, ghost_urdf, poses_csv):
    """The panel: the model, ghost and poses files, the magnification; the pose number and its
    error as the player moves, the skipped pose marked in its own slot; the speed control."""
    path, view, _ = anim_view
    log = load_page(browser, path.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    browser.execute_script("viewer.animator.pause()")     # software rendering of a playing scene slows every command
    text = hud_text(browser)
    assert str(paper_urdf) in text and str(ghost_urdf) in text and str(poses_csv[0]) in text
    assert f"{view.magnify:g}\u00d7" in text and "7 poses" in text

    def at(t):
        browser.execute_script("viewer.animator.pause(); viewer.animator.seek(arguments[0]);"
                               "viewer.animator.time = arguments[0];", t)
        time.sleep(0.35)
        return browser.find_element("id", "pkm-pose").text, browser.find_element("id", "pkm-error").text

    # the pose number is the player time rounded (pose 1 also before 1/2, the last up to n + 1/2), and
    # the scene shows that pose's platform (the held pose 3 for the skipped pose 4), by three.js' player
    browser.execute_script("viewer.animator.play(); viewer.animator.pause();")    # seek needs started actions
    T_of_pose = {row + 1: T for row, T in zip(view.frames, view.platform_poses)}
    T_of_pose[4] = T_of_pose[3]
    for t, want in ((0.1, 1), (1.49, 1), (1.5, 2), (3.6, 4), (4.5, 5), (6.49, 6), (7.45, 7)):
        assert at(t)[0] == f"pose {want} of 7", t
        np.testing.assert_allclose(platform_matrix(browser), T_of_pose[want], atol=1e-6, err_msg=str(t))
    pose, err = at(5.0)                           # row 4 = pose 5, the 4th frame shown
    assert pose == "pose 5 of 7"
    assert f"leg 2 {1e3 * view.discrepancy_gauge_free[3, 1]:.3f} mm" in err      # (no-break spaces read as spaces)
    pose, err = at(4.0)                           # pose 4 could not be solved: marked, pose 3 held
    assert pose == "pose 4 of 7" and "skipped: unreachable" in err and "showing pose 3" in err
    pose, _ = at(7.0)
    assert pose == "pose 7 of 7"
    # one speed control: meshcat's own time-scale field shows the panel's speed, and a value typed
    # there is adopted by the panel, not undone
    from selenium.webdriver.support.ui import Select

    field = ("viewer.animator.folder.__folders['default'].__controllers"
             ".filter(function (c) { return c.property === 'timeScale'; })[0]")
    assert browser.execute_script(f"return [{field}.getValue(), viewer.animator.mixer.timeScale]") == [2, 2]
    browser.execute_script(f"{field}.setValue(0.75)")
    time.sleep(0.4)
    assert browser.execute_script("return viewer.animator.mixer.timeScale") == 0.75
    assert Select(browser.find_element("id", "pkm-speed")).first_selected_option.get_attribute("value") == "0.75"
    Select(browser.find_element("id", "pkm-speed")).select_by_value("5")
    time.sleep(0.3)
    assert browser.execute_script(f"return [{field}.getValue(), viewer.animator.mixer.timeScale]") == [5, 5]
    browser.find_element("id", "pkm-play").click()
    assert browser.execute_script("var p = viewer.animator.playing; viewer.animator.pause(); return p") is True
    # the gauge toggle: the ghost goes back to its raw placement, the raw segments show
    browser.find_element("xpath", "//label[contains(., 'remove gauge motion')]/input").click()
    shown = browser.execute_script(
        "var f = function (p) { return viewer.scene_tree.find(p).object; };"
        "return [f(['meshcat', 'discrepancy']).visible, f(['meshcat', 'discrepancy_raw']).visible,"
        "        (f(['meshcat', 'compare']).updateMatrix(), f(['meshcat', 'compare']).matrix.elements.slice())];")
    assert shown[:2] == [False, True]
    np.testing.assert_allclose(shown[2], np.eye(4).ravel(), atol=1e-12)


@pytest.mark.slow
def test_camera_contains_every_poses_robot(browser, paper_robot, paper_urdf, tmp_path):
    """Every corner of every pose's visuals, projected by the page's own camera (its matrices in
    Chromium), lies inside the view; a still picture was framed first, the poses reach beyond it."""
    from modular_pkm.model.robot import configuration

    _, J = sample_poses(paper_robot, 5, seed=11)
    viewer = Viewer(paper_robot)
    viewer.display()
    viewer.play(J, autoplay=False)
    page = viewer.write_html(tmp_path / "cam.html")
    nodes = viewer.nodes[0]
    corners: list = []
    for J_k, T_k in zip(viewer.joints, viewer.platform_poses):
        corners += nodes.outline(configuration(paper_robot, J_k, T_k)).tolist()
    load_page(browser, page.as_uri(), len(visual_links_of(paper_urdf)))
    clip, ndc = project_in_page(browser, corners)
    assert np.all(clip[:, 3] > 0)                                  # in front of the camera
    assert np.all(np.abs(ndc[:, :2]) <= 1.0), f"corners outside the view: {np.abs(ndc[:, :2]).max(axis=0)}"
    assert np.abs(ndc[:, :2]).max() > 0.75                        # framed, not a speck
    # and in the picture: at each pose the robot's pixels keep off the canvas border
    browser.execute_script("viewer.animator.play(); viewer.animator.pause();"
                           "document.querySelectorAll('.dg.main').forEach(function (e) { e.style.display = 'none'; });")
    for k in range(len(J)):
        browser.execute_script("viewer.animator.seek(arguments[0]); viewer.set_dirty();", k + 1)
        time.sleep(0.3)
        mask = robot_mask(canvas_pixels(browser))
        assert mask.mean() > 0.1 and not (mask[:3].any() or mask[-3:].any() or mask[:, :3].any()
                                          or mask[:, -3:].any()), f"pose {k + 1} touches the border"


@pytest.mark.slow
def test_discrepancy_bars_show_outside_the_markers(browser, anim_view, paper_urdf):
    """Hiding the bars changes the picture: they are drawn long enough to leave the markers."""
    path, view, _ = anim_view
    load_page(browser, path.as_uri(), len(visual_links_of(paper_urdf)))
    browser.execute_script("viewer.animator.pause(); viewer.animator.seek(0.5);")

    def shot(visible):
        browser.execute_script("viewer.scene_tree.find(['meshcat', 'discrepancy']).object.visible = arguments[0];"
                               "viewer.set_dirty();", visible)
        time.sleep(0.4)
        return canvas_pixels(browser)

    changed = np.abs(shot(True) - shot(False)).sum(axis=2) > 60
    assert changed.sum() > 300, f"the discrepancy bars cover only {changed.sum()} pixels"


@pytest.mark.slow
def test_hud_shows_hostile_file_names_as_text(browser, paper_robot, paper_urdf, tmp_path):
    """A file name is data: shown literally, never parsed as HTML or script."""
    import shutil as sh

    name = '<img src=x onerror="document.title=1"><b>"x'
    hostile = tmp_path / f"{name}.urdf"
    sh.copyfile(paper_urdf, hostile)
    sh.copyfile(paper_urdf.with_suffix(".yaml"), hostile.with_suffix(".yaml"))
    page = tmp_path / "hostile.html"
    viz.show(hostile, html=page, echo=None)
    log = load_page(browser, page.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    assert name in hud_text(browser)
    assert browser.execute_script("return document.querySelectorAll('#pkm-hud img').length") == 0
    assert browser.title == "MeshCat"


def test_joint_frames_are_the_local_poe_frames(paper_robot):
    """The triads sit at the POE joint frames, which are Pinocchio's joint placements (a second route)."""
    import pinocchio as pin

    view = viz.build_scene(paper_robot, frames=True)
    from modular_pkm.model.robot import configuration

    q = configuration(paper_robot, view.joints[0], view.platform_poses[0])
    pin.forwardKinematics(paper_robot.model, paper_robot.data, q)
    nodes = view.recorder.tree["meshcat"]["frames"]
    import umsgpack

    for i, leg in enumerate(paper_robot.legs, start=1):
        assert len(nodes[f"leg{i}"].keys()) == leg.chain.n
        for j, jid in enumerate(leg.joint_ids, start=1):
            T = np.array(umsgpack.unpackb(nodes[f"leg{i}"][f"j{j}"].transform)["matrix"]).reshape(4, 4).T
            np.testing.assert_allclose(T, paper_robot.data.oMi[jid].homogeneous, atol=1e-6)
    hidden = viz.build_scene(paper_robot)
    props = [umsgpack.unpackb(p) for p in hidden.recorder.tree["meshcat"]["frames"].properties]
    assert {"property": "visible", "value": False}.items() <= props[-1].items()


def test_joint_frame_labels_name_each_joint_once(paper_robot, generated):
    """Every joint's URDF name is written once beside its frame; names share a label exactly when
    Pinocchio puts their joints at one point (a second route to the grouping); x, y, z sit past the tips."""
    import io

    import pinocchio as pin
    import umsgpack
    from PIL import Image

    from modular_pkm.model.robot import configuration
    from modular_pkm.viz.labels import label_png

    def matrix(node):
        return np.array(umsgpack.unpackb(node.transform)["matrix"]).reshape(4, 4).T

    for robot in (paper_robot, load_robot(generated("prrs"))):
        view = viz.build_scene(robot, frames=True)
        q = configuration(robot, view.joints[0], view.platform_poses[0])
        pin.forwardKinematics(robot.model, robot.data, q)
        nodes = view.recorder.tree["meshcat"]["frames"]
        for i, leg in enumerate(robot.legs, start=1):
            names = leg.chain.joint_names
            covered, carriers = [], []
            for j in range(1, leg.chain.n + 1):
                frame = nodes[f"leg{i}"][f"j{j}"]
                for axis in "xyz":                                   # the letter just past its bar's tip
                    np.testing.assert_allclose(matrix(frame["labels"][axis])[:3, 3],
                                               1.15 * matrix(frame[axis])[:3, 0], atol=1e-12)
                if "name" not in frame["labels"].keys():
                    continue
                obj = umsgpack.unpackb(frame["labels"]["name"].object)["object"]    # the set_object's three.js JSON
                assert obj["object"]["type"] == "Sprite" and obj["materials"][0]["depthTest"] is False
                png = base64.b64decode(obj["images"][0]["url"].split(",", 1)[1])
                alpha = np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))[..., 3]
                assert alpha.max() == 255 and 0.1 < (alpha > 0).mean() < 0.9     # drawn text, not a blank
                group = [names[j - 1:j - 1 + k] for k in range(1, len(names) - j + 2)
                         if png == label_png(", ".join(names[j - 1:j - 1 + k])).data]
                assert len(group) == 1, f"leg{i} j{j}: the label is not the names from joint {j} on"
                covered += group[0]
                carriers.append(j)
            assert tuple(covered) == names                           # each joint named once, in order
            for k in range(1, leg.chain.n + 1):
                at = robot.data.oMi[leg.joint_ids[k - 1]].translation
                first = max(c for c in carriers if c <= k)
                gap = np.linalg.norm(at - robot.data.oMi[leg.joint_ids[first - 1]].translation)
                if k == first and k > 1:          # a label of its own: not at the previous joint's point
                    assert np.linalg.norm(at - robot.data.oMi[leg.joint_ids[k - 2]].translation) > 1e-3
                else:                              # named on an earlier frame: the same point
                    assert gap < 1e-9


@pytest.mark.slow
def test_expanded_panel_leaves_the_robot_clear(browser, paper_robot, paper_urdf, tmp_path):
    """In a wide page and a notebook-cell-sized one, with the panel expanded and collapsed, every
    corner of the robot's visuals, projected by the page's own camera, lies in the canvas and
    outside the panel's box."""
    from modular_pkm.model.robot import configuration

    viewer = Viewer(paper_robot, frames=True)
    viewer.display()
    page = viewer.write_html(tmp_path / "panel.html")
    corners = viewer.nodes[0].outline(configuration(paper_robot, viewer.joints[0], viewer.platform_poses[0]))
    try:
        for size in ((1000, 700), (1200, 560), (900, 520)):
            browser.set_window_size(*size)
            load_page(browser, page.as_uri(), len(visual_links_of(paper_urdf)))
            for collapsed in (False, True):
                browser.execute_script("var h = document.getElementById('pkm-hud');"
                                       "if (h.classList.contains('collapsed') !== arguments[0])"
                                       "  document.getElementById('pkm-title').click();", collapsed)
                time.sleep(0.5)
                rect, canvas = browser.execute_script(
                    "var r = document.getElementById('pkm-hud').getBoundingClientRect();"
                    "var c = viewer.renderer.domElement.getBoundingClientRect();"
                    "return [[r.left, r.top, r.right, r.bottom], [c.left, c.top, c.width, c.height]];")
                ndc = project_in_page(browser, corners)[1][:, :2]
                x = canvas[0] + (ndc[:, 0] + 1) / 2 * canvas[2]
                y = canvas[1] + (1 - ndc[:, 1]) / 2 * canvas[3]
                where = f"{size}, panel {'collapsed' if collapsed else 'expanded'}"
                assert np.all(np.abs(ndc) <= 1.0), f"{where}: corners outside the view"
                under = (x < rect[2]) & (y < rect[3])
                assert not under.any(), f"{where}: {under.sum()} corners under the panel {rect}"
                assert np.ptp(x) > 0.3 * canvas[2]                     # still framed, not a speck
    finally:
        browser.set_window_size(1000, 700)


@pytest.mark.slow
def test_served_scene_renders(browser, paper_robot, paper_urdf):
    view = viz.show(paper_robot, serve=True, echo=None)
    try:
        assert view.url.startswith("http://127.0.0.1:")
        log = load_page(browser, view.url, len(visual_links_of(paper_urdf)))
        assert severe(log) == [], log
        assert robot_mask(canvas_pixels(browser)).mean() > 0.15
        # the served page carries the panel too
        assert str(paper_urdf) in hud_text(browser) and "still picture" in hud_text(browser)
    finally:
        view.close()
    assert view.recorder.forward.server_proc.poll() is not None


# ---------------------------------------------------------------- the command line

def test_cli_writes_page(paper_urdf, tmp_path):
    out = tmp_path / "robot.html"
    result = cli_run("view", paper_urdf, "--html", out)
    assert result.exit_code == 0, result.output
    assert out.exists() and out.stat().st_size > 100_000 and f"wrote {out}" in result.output


def test_cli_poses_and_compare(paper_urdf, poses_csv, ghost_urdf, tmp_path):
    out = tmp_path / "anim.html"
    result = cli_run("view", paper_urdf, "--poses", poses_csv[0], "--compare", ghost_urdf, "--html", out,
                     "--magnify", "50", "--speed", "0.5", "--frames")
    assert result.exit_code == 0, result.output
    assert "skipped pose 4" in result.output and "leg-end discrepancy" in result.output
    assert "drawn 50x" in result.output and "looping at 0.5 poses/s" in result.output
    said = [ln for ln in result.output.splitlines() if "leg-end discrepancy" in ln]
    assert len(said) == 1 and "after removing the best rigid motion and scale" in said[0] and "raw" in said[0]
    page = out.read_text()
    assert '"magnify": 50.0' in page and '"speed": 0.5' in page and '"frames": true' in page
    one_error_line(cli_run("view", paper_urdf, "--html", tmp_path / "y.html", "--magnify", "0"), "--magnify")
    assert not (tmp_path / "y.html").exists()


def test_cli_without_terminal_writes_page_instead_of_serving(paper_urdf, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    result = cli_run("view", paper_urdf)           # click's runner: no TTY
    assert result.exit_code == 0, result.output
    # a fresh private folder (mkdtemp), never a name taken from the robot's files
    pages = list(tmp_path.glob("modular-pkm-view-*/view.html"))
    assert len(pages) == 1 and "not serving" in result.output and str(pages[0]) in result.output
    assert oct(pages[0].parent.stat().st_mode & 0o777) == "0o700"
    assert cli_run("view", paper_urdf).exit_code == 0
    assert len(list(tmp_path.glob("modular-pkm-view-*/view.html"))) == 2


def test_cli_open_without_display(paper_urdf, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "x.html"
    result = cli_run("view", paper_urdf, "--html", out, "--open")
    assert result.exit_code == 0, result.output
    assert "no display available" in result.output and str(out) in result.output and out.exists()


@pytest.mark.parametrize("case", ["missing urdf", "missing poses", "wrong columns", "no pose solvable",
                                  "other robot", "other design"])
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
    elif case == "other design":
        args += ["--compare", generated("rrrs_roll")]
    result = cli_run("view", *args)
    line = one_error_line(result)
    assert result.output.strip().splitlines()[-1] == line, result.output     # the last word
    assert not (tmp_path / "x.html").exists()


def test_panel_data_names_roles_planned_and_in_memory_poses(paper_robot, ghost_urdf, tmp_path):
    """The panel says which model is which (roles), that planned poses are not measurements, and
    what in-memory poses are (not "poses: poses")."""
    from modular_pkm.io.measurements import PLANNED_LINE
    from modular_pkm.viz.hud import hud_data

    _, J = sample_poses(paper_robot, 3, seed=6)
    view = Viewer(paper_robot, compare=ghost_urdf, roles=("nominal", "calibrated")).play(J)
    data = hud_data(view)
    assert data["roles"] == ["nominal", "calibrated"] and data["poses"] == "an array in memory"
    assert not data["planned"]
    assert data["legend"][0]["label"].startswith("model") and "calibrated (ghost: wireframe" in data["legend"][-1]["label"]
    planned = tmp_path / "plan.csv"
    write_csv(planned, paper_robot.joint_names, J)
    lines = planned.read_text().splitlines()
    planned.write_text("\n".join([lines[0], PLANNED_LINE] + lines[1:]) + "\n")
    assert hud_data(Viewer(paper_robot).play(planned))["planned"] is True
    page = Viewer(paper_robot).play(planned).static_html()
    assert "planned poses: passive joints predicted, not measured" in page


@pytest.fixture(scope="module")
def actual_urdf(paper_robot, tmp_path_factory):
    """A third model of the paper robot (a stand-in for the actual one): anchors moved otherwise than the ghost's."""
    anchors = paper_robot.anchor_points + np.array([[0.006, 0.0, 0.0], [0.0, -0.001, 0.002], [0.001, 0.0, 0.002]])
    actual = with_kinematics(paper_robot, paper_robot.kin.replace(anchor_points=anchors))
    return write_robot(actual, tmp_path_factory.mktemp("actual") / "actual.urdf")


def test_three_models_in_one_page(paper_urdf, paper_robot, ghost_urdf, actual_urdf, poses_csv, tmp_path):
    """nominal, calibrated and actual in one page: three role labels in the panel's data and legend,
    the two ghosts wireframes of two colours far from each other and from every part of the solid model,
    the third placed by its own forward displacement of the same active joints."""
    import json
    import re

    from modular_pkm.kinematics import leg_ends
    from modular_pkm.viz.model_nodes import ACTUAL_RGBA

    out = tmp_path / "three.html"
    result = cli_run("view", paper_urdf, "--compare", ghost_urdf, "--actual", actual_urdf,
                     "--poses", poses_csv[0], "--html", out)
    assert result.exit_code == 0, result.output
    assert "leg-end discrepancy to actual.urdf" in result.output and "leg-end discrepancy to ghost.urdf" in result.output
    page = out.read_text()
    data = json.loads(re.search(r'id="pkm-hud-data">(.*?)</script>', page, re.S).group(1))
    assert data["roles"] == ["nominal", "calibrated", "actual"]
    assert data["ghost"] == str(ghost_urdf) and data["actual"] == str(actual_urdf)
    labels = [item["label"] for item in data["legend"]]
    for role in ("nominal (solid", "calibrated (ghost: cyan wireframe", "actual (ghost: violet wireframe"):
        assert sum(label.startswith(role) for label in labels) == 1, labels
    swatches = {item["label"].split(" ")[0]: item["color"] for item in data["legend"]}
    assert len({swatches["nominal"], swatches["calibrated"], swatches["actual"]}) == 3

    def rgb(c):
        return np.array([(c >> 16) & 255, (c >> 8) & 255, c & 255]) / 255

    commands = [c for c in decode_static_commands(page) if c["type"] == "set_object"]
    parts = {root: [c["object"]["materials"][0] for c in commands if c["path"].startswith(f"/meshcat/{root}/links/")]
             for root in ("robot", "compare", "actual")}
    assert parts["compare"] and len(parts["actual"]) == len(parts["compare"])
    assert not any(m.get("wireframe") for m in parts["robot"])
    assert all(m["wireframe"] for m in parts["compare"] + parts["actual"])
    assert {m["color"] for m in parts["compare"]} == {rgb_int(GHOST_RGBA)}
    assert {m["color"] for m in parts["actual"]} == {rgb_int(ACTUAL_RGBA)}
    assert np.linalg.norm(np.array(GHOST_RGBA[:3]) - ACTUAL_RGBA[:3]) > 0.8
    ghost_colours = [np.array(GHOST_RGBA[:3]), np.array(ACTUAL_RGBA[:3])]
    assert min(np.linalg.norm(rgb(m["color"]) - g) for m in parts["robot"] for g in ghost_colours) > 0.4
    assert min(np.linalg.norm(np.array(c) - ACTUAL_RGBA[:3]) for c in LEG_RGB) > 0.4
    # the third model: its own forward displacement of the model's active joints (second route: the batch solver)
    view = Viewer(paper_robot, compare=ghost_urdf, actual=actual_urdf).play(poses_csv[0])
    actual = load_robot(actual_urdf)
    cols = [paper_robot.joint_names.index(n) for n in paper_robot.active_names]
    Ja, _, ok = forward_displacement_batch(actual, view.joints[:, cols], view.joints)
    assert ok.all()
    expected = np.linalg.norm(leg_ends(paper_robot, view.joints) - leg_ends(actual, Ja), axis=2)
    np.testing.assert_allclose(view.actual_discrepancy.raw, expected, atol=1e-9)
    assert not np.allclose(view.actual_discrepancy.raw, view.discrepancy)


@pytest.mark.parametrize("case", ["other robot", "no compare"])
def test_cli_bad_third_model(case, paper_urdf, ghost_urdf, generated, tmp_path):
    """A third model of another robot, or --actual without --compare: one line, exit 2, nothing written."""
    args = [paper_urdf, "--html", tmp_path / "x.html", "--actual"]
    if case == "other robot":
        args += [generated("prrs"), "--compare", ghost_urdf]
        line = one_error_line(cli_run("view", *args), "prrs", "compare models of the same robot")
    else:
        args += [ghost_urdf]
        line = one_error_line(cli_run("view", *args), "--actual needs --compare")
    assert line
    assert not (tmp_path / "x.html").exists()


@pytest.mark.slow
def test_three_model_page_in_chromium(browser, paper_robot, paper_urdf, ghost_urdf, actual_urdf, tmp_path):
    """The three-model page renders with an empty console; the actual model has its own checkbox, and the
    gauge toggle puts it back at its raw placement too (its node's matrix the identity; its gauge before)."""
    _, J = sample_poses(paper_robot, 3, seed=6)
    view = Viewer(paper_robot, compare=ghost_urdf, actual=actual_urdf).play(J, autoplay=False)
    page = view.write_html(tmp_path / "three.html")
    log = load_page(browser, page.as_uri(), len(visual_links_of(paper_urdf)))
    assert severe(log) == [], log
    matrix = ("var n = viewer.scene_tree.find(['meshcat', 'actual']).object; n.updateMatrix();"
              "return [n.visible, n.matrix.elements.slice()];")
    visible, M = browser.execute_script(matrix)
    assert visible and not np.allclose(view.actual_discrepancy.gauge.matrix, np.eye(4), atol=1e-6)
    np.testing.assert_allclose(np.array(M).reshape(4, 4).T, view.actual_discrepancy.gauge.matrix, atol=1e-9)
    browser.find_element("xpath", "//label[normalize-space(.)='actual']/input").click()
    assert browser.execute_script(matrix)[0] is False
    browser.find_element("xpath", "//label[contains(., 'remove gauge motion')]/input").click()
    np.testing.assert_allclose(browser.execute_script(matrix)[1], np.eye(4).ravel(), atol=1e-12)
    assert browser.execute_script("return viewer.scene_tree.find(['meshcat', 'compare']).object.visible") is True
