"""End-effector calibration (issue 20, item 3): the tracker CSV, the world and tool frames in the
URDF, the fit of world -> base, tool and scale on the self-calibrated mechanism, its uncertainty
and the commands."""
import json
import shutil
import subprocess
import warnings

import numpy as np
import pinocchio as pin
import pytest

import modular_pkm as mp
from modular_pkm.calibration.tool import calibrate_tool
from modular_pkm.experiment.tracker import simulate_tracker
from modular_pkm.io.tracker import TrackerData, read_tracker, write_tracker
from modular_pkm.kinematics import leg_ends, sensor_forward_displacement_batch
from modular_pkm.model.end_effector import with_end_effector
from modular_pkm.model.kinematic_model import anchor_distances
from modular_pkm.model.robot import read_robot, write_robot
from modular_pkm.support.errors import MeasurementError, URDFError
from tests.conftest import cli_run, one_error_line


def similarity(X, Y):
    """Umeyama: (c, R, t) minimising |Y - (c R X + t)| over points (n,3): an independent route."""
    mx, my = X.mean(0), Y.mean(0)
    A, B = X - mx, Y - my
    U, S, Vt = np.linalg.svd(B.T @ A / len(X))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    c = np.trace(np.diag(S) @ D) / np.mean(np.sum(A ** 2, axis=1))
    return c, R, my - c * R @ mx


@pytest.fixture(scope="module")
def exact(paper_robot):
    """Exact readings of the Table I robot at 42 poses, self-calibrated; a tracker on every pose."""
    sim = mp.simulate(paper_robot, 42, seed=5)
    result = mp.calibrate(paper_robot, sim.readings)
    return sim, result


@pytest.mark.parametrize("kind", ["point", "pose"])
def test_noise_free_recovers_the_frames_and_the_scale(exact, kind):
    sim, result = exact
    tr = simulate_tracker(sim, kind=kind, noise=0.0)
    tool = calibrate_tool(result, sim.readings, tr.data, holdout=8)
    # what the joint readings cannot see, computed independently: the similarity taking the calibrated
    # leg ends onto the actual ones (Umeyama) gives the scale and where B really is
    X = leg_ends(result.model, sim.readings).reshape(-1, 3)
    Y = leg_ends(sim.actual, sim.actual_joints).reshape(-1, 3)
    c, R, t = similarity(X, Y)
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = R, t
    true_perimeter = anchor_distances(sim.actual).sum()
    assert abs(tool.scale - c) < 1e-9 and abs(tool.scale - true_perimeter / result.distances.sum()) < 1e-9
    assert tool.scale - 1 > 1e-3                         # Table I: each distance 2 mm longer
    assert np.abs(tool.world_to_base - tr.world_to_base @ G).max() < 1e-9
    # the tool in the scaled calibrated platform frame: t' = R_A^T (G^-1 X_tool - s p_A)
    T_cal = sensor_forward_displacement_batch(result.model, sim.readings)[0]
    X_tool = (sim.actual_poses @ tr.platform_to_tool)[:, :3, 3]
    local = np.linalg.inv(G)[:3, :3] @ X_tool.T + np.linalg.inv(G)[:3, 3:]
    t_expected = np.einsum("mji,mj->mi", T_cal[:, :3, :3], local.T - c * T_cal[:, :3, 3])
    assert np.abs(t_expected - tool.platform_to_tool[:3, 3]).max() < 1e-9
    h = tool.heldout
    assert h["position_rms_m"]["after"] < 1e-11 < 1e-4 < h["position_rms_m"]["before"]
    if kind == "pose":
        assert h["orientation_rms_rad"]["after"] < 1e-11


def test_the_actual_mechanism_recovers_the_drawn_truth(exact):
    """On the actual robot itself (nothing to absorb) the drawn T_W,B and tool come back, scale 1."""
    sim, _ = exact
    tr = simulate_tracker(sim, kind="pose", noise=0.0, poses=10)
    tool = calibrate_tool(sim.actual, sim.readings, tr.data)
    assert np.abs(tool.world_to_base - tr.world_to_base).max() < 1e-9
    assert np.abs(tool.platform_to_tool - tr.platform_to_tool).max() < 1e-9
    assert tool.scale == 1.0 and not tool.scale_identified
    assert np.abs(tool.predict(sim.readings[tr.data.poses - 1]) - tr.exact).max() < 1e-9


def test_noisy_error_is_of_the_noise_order_and_the_uncertainty_fits(paper_robot):
    """A few draws (the full check is benchmarks/end_effector.py, 50 draws: ratio 0.95): the held-out
    tool error against the truth scatters like its reported value, within a loose bound."""
    sim = mp.simulate(paper_robot, 40, seed=1)
    tr = simulate_tracker(sim, noise=0.0, poses=32, seed=1)
    held = tr.data.poses[-10:] - 1
    rng = np.random.default_rng(11)
    err2, pred2 = [], []
    for _ in range(3):
        Q = sim.readings + rng.normal(0.0, 1e-4, sim.readings.shape)
        data = TrackerData("point", tr.data.poses, tr.data.values + rng.normal(0.0, 5e-5, tr.data.values.shape), 5e-5)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tool = calibrate_tool(mp.calibrate(paper_robot, Q), Q, data, holdout=10)
        e = tool.predict(Q[held]) - tr.exact[-10:]
        err2.append(np.mean(np.sum(e ** 2, axis=1)))
        pred2.append(tool.heldout["position_rms_m"]["predicted_after"] ** 2)
        assert tool.heldout["position_rms_m"]["after"] < 0.3 * tool.heldout["position_rms_m"]["before"]
    rms, pred = np.sqrt(np.mean(err2)), np.sqrt(np.mean(pred2))
    assert 2e-5 < rms < 5e-4                         # of the noises' order (50 um, 1e-4 rad x 0.4 m)
    assert 0.4 < rms / pred < 2.5


def test_too_few_or_degenerate_tracker_poses_are_refused(exact):
    sim, result = exact
    tr = simulate_tracker(sim, noise=0.0, poses=6)
    with pytest.raises(MeasurementError, match="measure at least 4 poses"):
        calibrate_tool(result, sim.readings, tr.data, holdout=3)
    flat = TrackerData("point", np.arange(1, 7), np.tile([0.1, 0.2, 0.3], (6, 1)) + np.arange(6)[:, None] * 1e-3, 5e-5)
    same = np.tile(sim.readings[:1], (42, 1))            # the platform never turns: the tool is not seen
    with pytest.raises(MeasurementError, match="do not determine"):
        calibrate_tool(result.model, same, flat)


def test_world_and_tool_frames_round_trip_and_keep_the_kinematics(paper_robot, tmp_path):
    W = np.eye(4)
    W[:3, :3], W[:3, 3] = pin.rpy.rpyToMatrix(0.3, -0.2, 1.1), (1.5, -0.7, 0.25)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = pin.rpy.rpyToMatrix(0.1, 0.0, -0.4), (0.02, -0.03, 0.12)
    placed = with_end_effector(paper_robot, W, T)
    path = write_robot(placed, tmp_path / "placed.urdf", note="placed")
    if shutil.which("check_urdf"):
        out = subprocess.run(["check_urdf", str(path)], capture_output=True, text=True)
        assert out.returncode == 0 and "root Link: world" in out.stdout, out.stdout + out.stderr
    back = read_robot(path)
    assert back.base_link == "base" and back.model.frames[1].name == "base"
    assert np.abs(back.world_to_base - W).max() < 1e-12 and np.abs(back.platform_to_tool - T).max() < 1e-12
    for a, b in zip(back.kin.chains, paper_robot.kin.chains):       # the kinematics stay in B
        assert np.abs(np.asarray(a.frames) - np.asarray(b.frames)).max() < 1e-12
    # Pinocchio reads the whole file: the tool frame is where T_W,B T_B,A T_A,tool puts it
    full = pin.buildModelFromUrdf(str(path))
    data = full.createData()
    T_BA = paper_robot.kin.mode.home_T_BA
    q = pin.neutral(full)
    jid = full.frames[full.getFrameId(back.platform_link)].parentJoint
    q[full.joints[jid].idx_q:full.joints[jid].idx_q + 7] = pin.SE3ToXYZQUAT(pin.SE3(T_BA))
    pin.framesForwardKinematics(full, data, q)
    assert np.abs(data.oMf[full.getFrameId("tool")].homogeneous - W @ T_BA @ T).max() < 1e-12
    # placed again, in memory and from the file: the frames move, none is added
    for robot in (placed, back):
        again = write_robot(with_end_effector(robot, np.eye(4), np.eye(4)), tmp_path / "again.urdf")
        text = again.read_text()
        assert text.count('<link name="world"/>') == 1 and text.count('<link name="tool"/>') == 1
        moved = read_robot(again)
        assert np.abs(moved.world_to_base - np.eye(4)).max() < 1e-15
        assert np.abs(moved.platform_to_tool - np.eye(4)).max() < 1e-15


def test_a_world_root_on_a_moving_joint_is_refused(paper_robot, tmp_path):
    text = paper_robot.urdf_text.replace("</robot>", '<link name="world"/><joint name="w" type="floating">'
                                         '<parent link="world"/><child link="base"/></joint></robot>')
    (tmp_path / "r.urdf").write_text(text)
    shutil.copy(paper_robot.urdf_path.with_suffix(".yaml"), tmp_path / "r.yaml")
    with pytest.raises(URDFError, match="must hang the robot's base on one fixed joint"):
        read_robot(tmp_path / "r.urdf")


def test_tracker_csv_round_trip_and_refusals(paper_robot, generated, tmp_path):
    data = TrackerData("pose", np.array([3, 1]), np.array([[0.1, 0.2, 0.3, 0.01, 0.0, -0.2],
                                                          [1.0, 2.0, 3.0, 0.0, 0.5, 0.0]]), 5e-5, 5e-4)
    p = write_tracker(tmp_path / "t.csv", paper_robot, data)
    back = read_tracker(p, paper_robot, n_poses=3)
    assert back.kind == "pose" and back.poses.tolist() == [3, 1] and np.array_equal(back.values, data.values)
    assert (back.noise_m, back.noise_rad) == (5e-5, 5e-4)
    with pytest.raises(MeasurementError, match="pose 3 is not one of 1 to 2"):
        read_tracker(p, paper_robot, n_poses=2)
    other = mp.load_robot(generated("rrrs_roll"))
    with pytest.raises(MeasurementError, match="recorded from robot"):
        read_tracker(p, other)
    cases = {"pose,x,y\n1,0,0\n": "expected pose,x,y,z", "pose,x,y,z\n1,0,0,500\n": "mm?",
             "pose,x,y,z\n0,0,0,0\n": "is not one of", "pose,x,y,z\n1.5,0,0,0\n": "not a pose number",
             "# tracker: pose\npose,x,y,z\n1,0,0,0\n": "columns are a point's",
             "pose,x,y,z,rx,ry,rz\n1,0,0,0,4,0,0\n": "longer than pi", "pose,x,y,z\n1,0,nan,0\n": "finite"}
    for text, words in cases.items():
        (tmp_path / "bad.csv").write_text(text)
        with pytest.raises(MeasurementError, match=words.replace("?", r"\?")):
            read_tracker(tmp_path / "bad.csv")


def test_commands_simulate_and_calibrate_with_a_tracker(paper_urdf, tmp_path):
    meas, trk, truth = tmp_path / "m.csv", tmp_path / "t.csv", tmp_path / "actual.urdf"
    r = cli_run("simulate", paper_urdf, "--poses", 30, "--seed", 2, "-o", meas, "--tracker", trk,
                "--tracker-noise", 0, "--tracker-kind", "pose", "--truth", truth)
    assert r.exit_code == 0, r.output
    assert read_robot(truth).world_to_base is not None
    out, rep = tmp_path / "cal.urdf", tmp_path / "rep.json"
    r = cli_run("calibrate", paper_urdf, meas, "--tracker", trk, "--tracker-holdout", 6, "-o", out, "--report", rep)
    assert r.exit_code == 0, r.output
    assert "held-out tool position error" in r.output
    ee = json.loads(rep.read_text())["end_effector"]
    assert ee["kind"] == "pose" and ee["heldout"]["position_rms_m"]["after"] < 1e-9 and ee["scale"]["identified"]
    cal = read_robot(out)
    assert cal.world_to_base is not None and cal.platform_to_tool is not None
    assert "world_joint" not in (tmp_path / "cal.calibration.yaml").read_text()
    for args in (("validate", out, meas), ("info", out), ("export", out, "--mjcf", tmp_path / "cal.xml")):
        r = cli_run(*args)                     # the rest of the package reads a URDF with a world root
        assert r.exit_code == 0, r.output
    # the actual robot's tool, predicted by the calibrated URDF: the same point in the world
    act = read_robot(truth)
    q = np.loadtxt(meas, delimiter=",", comments="#", skiprows=2)[:5]
    T_a = sensor_forward_displacement_batch(act, q)[0]
    T_c = sensor_forward_displacement_batch(cal, q)[0]
    assert np.abs(act.world_to_base @ T_a @ act.platform_to_tool
                  - cal.world_to_base @ T_c @ cal.platform_to_tool).max() < 1e-9
    # too few tracker poses: one line, exit 2, nothing written
    few = tmp_path / "few.csv"
    few.write_text("\n".join(trk.read_text().splitlines()[:5]) + "\n")
    r = cli_run("calibrate", paper_urdf, meas, "--tracker", few, "-o", tmp_path / "x.urdf", "--report",
                tmp_path / "x.json")
    one_error_line(r, "few.csv", "needs at least 3")
    assert not (tmp_path / "x.urdf").exists() and not (tmp_path / "x.json").exists()
