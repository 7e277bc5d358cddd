"""The working mode: calibrated and simulated-actual robots stay in the machine's assembly mode.

On the nominal paper robot the yaw +40 and -40 deg level homes tie exactly (mirror
images), so a robot that searched its own home could land in the mirror working
mode (active joints near -1.67, -1.22 instead of +1.61, +1.27). These tests check,
on the paper's section-5 protocol (Table I errors, 60 poses), that every derived
robot inherits the nominal's mode in memory and keeps it through its sidecar.
Independent routes: the readings themselves (simulated by the actual robot), the
nominal IK at the same platform poses, and per-leg Jacobian determinant signs.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from conftest import cli_run, one_error_line
from modular_pkm import kinematics as K
from modular_pkm.calibration import calibrate
from modular_pkm.experiment.simulation import simulate
from modular_pkm.experiment.validation import validate
from modular_pkm.io.measurements import write_measurements
from modular_pkm.kinematics import load_robot
from modular_pkm.model.kinematic_model import anchor_distances, anchor_pair_names, anchor_pairs
from modular_pkm.model.robot import configuration, with_kinematics, write_robot
from modular_pkm.support.errors import UserError


@pytest.fixture(scope="module")
def section5(paper_robot, tmp_path_factory):
    """Nominal robot, 60 simulated readings, the truth robot (in memory and read back), the
    calibration and the calibrated robot written and read back."""
    out = tmp_path_factory.mktemp("mode")
    sim = simulate(paper_robot, 60, seed=0)
    write_robot(sim.actual, out / "actual.urdf", note=sim.note)
    R = sim.readings
    result = calibrate(paper_robot, R)
    result.write(out / "calibrated.urdf")
    return {"nominal": paper_robot, "R": R, "sim": sim, "out": out, "result": result,
            "truth": load_robot(out / "actual.urdf"), "calibrated": load_robot(out / "calibrated.urdf")}


def _yaw_deg(T):
    return float(np.degrees(np.arctan2(T[1, 0], T[0, 0])))


def test_nominal_tie_is_real_and_broken_towards_positive_yaw(paper_robot):
    """The two mirrored homes have the same actuation condition; the documented tie-break
    (smaller |yaw|, then positive) picks +40 deg: generate wrote it into the sidecar."""
    stored, searched = paper_robot.kin.mode, K.search_home(paper_robot)
    assert stored is not None                               # generated sidecars carry the mode
    assert np.allclose(stored.home_T_BA, searched.home_T_BA, atol=1e-12)
    assert np.allclose(stored.home_joints, searched.home_joints, atol=1e-12) and stored.branches == searched.branches
    plus, minus = K.search_home(paper_robot, yaw_deg=[40.0]), K.search_home(paper_robot, yaw_deg=[-40.0])
    c_plus = K.actuation_condition(paper_robot, plus.home_joints)
    c_minus = K.actuation_condition(paper_robot, minus.home_joints)
    assert abs(c_plus - c_minus) <= 1e-9 * c_plus           # an exact tie (mirror images)
    T, J = K.home_pose(paper_robot)
    assert _yaw_deg(T) == pytest.approx(40.0, abs=1e-9)
    assert np.all(J[paper_robot.active_mask] > 1.0)         # +1.61, +1.27, not the mirror -1.67, -1.22
    mode = K.working_mode(paper_robot)
    assert mode.branches == tuple(K.leg_branch_signs(paper_robot, J)[0]) and 0 not in mode.branches


@pytest.mark.parametrize("which", ["calibrated", "truth", "in_memory"])
def test_every_single_pose_validates(section5, which):
    """One-pose CSVs: each pose predicted from the working mode alone, 0 failed, and to the
    precision the same model gives for the whole file."""
    robot = section5["result"].model if which == "in_memory" else section5[which]
    R = section5["R"]
    whole = validate(robot, R)
    assert whole.failed == 0
    rms = []
    for i in range(R.shape[0]):
        one = validate(robot, R[i:i + 1])
        assert one.failed == 0, f"pose {i + 1}"
        rms.append(one.rms)
    assert max(rms) < 1e-6                                    # noise-free readings: the model is exact
    assert np.sqrt(np.mean(np.square(rms))) == pytest.approx(whole.rms, rel=1e-6, abs=1e-12)


def test_cli_validates_one_pose_files(section5):
    out, R, robot = section5["out"], section5["R"], section5["nominal"]
    for i in (0, 31, 59):
        csv = write_measurements(out / f"pose{i}.csv", robot, R[i:i + 1])
        for urdf in ("calibrated.urdf", "actual.urdf"):
            res = cli_run("validate", out / urdf, csv)
            assert res.exit_code == 0, res.output
            assert "0 of 1 poses failed" in res.output


def test_platform_ik_of_the_calibrated_robot_is_in_the_measured_mode(section5):
    nominal, R = section5["nominal"], section5["R"]
    poses, J_nom = K.sample_poses(nominal, 2000, seed=5)
    measured = K.leg_branch_signs(nominal, R)
    assert np.all(measured == measured[0])                  # the machine is in one mode
    for robot in (section5["calibrated"], section5["truth"]):
        J, ok = K.platform_ik_batch(robot, poses)
        assert ok.all()
        assert np.all(K.leg_branch_signs(robot, J) == measured[0])
        # the same assembly as the nominal IK at the same pose: millimetre-level model
        # errors move joints by < 0.1 rad; the mirror mode is ~3 rad away
        assert np.max(np.abs(J - J_nom)) < 0.1


def test_forward_displacement_on_truth_with_default_guesses(section5):
    truth, R, nominal = section5["truth"], section5["R"], section5["nominal"]
    act = truth.active_mask
    J, _, ok = K.forward_displacement_batch(truth, R[:, act])
    assert ok.all() and np.max(np.abs(J - R)) < 1e-9         # the readings the truth robot produced
    _, J_nom = K.sample_poses(nominal, 3000, seed=6)
    _, _, ok = K.forward_displacement_batch(truth, J_nom[:, act])
    assert ok.all()


def test_simulate_on_a_calibrated_model_samples_the_same_mode(section5):
    R, result = section5["R"], section5["result"]
    R2 = simulate(result.robot, 40, seed=3).readings
    assert np.all(K.leg_branch_signs(result.model, R2) == K.leg_branch_signs(result.model, R[:1]))
    assert np.max(np.abs(np.median(R2, axis=0) - np.median(R, axis=0))) < 0.2


def test_written_robots_keep_the_working_mode(section5):
    """The calibrated and truth URDFs carry the mode in their sidecars (beside Gepetto's keys);
    reading them back gives the mode of the in-memory robot, without a new search."""
    out, result = section5["out"], section5["result"]
    side = yaml.safe_load((out / "calibrated.yaml").read_text())
    assert {"closed_loop", "type", "name_mot", "legs", "platform", "working_mode"} <= set(side)
    back = section5["calibrated"]
    assert back.kin.mode is not None
    mem = K.working_mode(result.model)
    assert np.allclose(back.kin.mode.home_T_BA, mem.home_T_BA, atol=1e-12)
    assert np.allclose(back.kin.mode.home_joints, mem.home_joints, atol=1e-12)
    assert back.kin.mode.branches == mem.branches
    # the stored home closes the loops of the calibrated model: settling it changes nothing
    assert np.allclose(K.home_pose(back)[1], back.kin.mode.home_joints, atol=1e-10)
    assert _yaw_deg(K.home_pose(section5["truth"])[0]) == pytest.approx(40.0, abs=1e-9)


def _pinocchio_figures(robot, q):
    """Every frame placement, every frame Jacobian (LOCAL_WORLD_ALIGNED) and the stacked loop
    closure Jacobian of ``robot`` at Pinocchio's configuration ``q``."""
    import pinocchio as pin

    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    placements = np.array([data.oMf[f].homogeneous for f in range(len(model.frames))])
    jacobians = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
                          for f in range(len(model.frames))])
    rows = []
    for cm in robot.constraint_models:
        cd = cm.createData()
        cm.calc(model, data, cd)
        rows.append(cm.jacobian(model, data, cd))
    return placements, jacobians, np.vstack(rows)


@pytest.mark.parametrize("which", ["calibrated", "truth"])
def test_in_memory_robot_equals_the_written_one(section5, which):
    """with_kinematics edits a copy of the Pinocchio model in memory (joint and frame
    placements, loop closures); writing the robot and reading it back parses the spliced
    URDF instead. Both give the same frame placements, frame and closure Jacobians and
    inertias, for the calibrated and the simulated-actual robot; and the derived model is
    not the nominal one (a no-op edit would fail here)."""

    nominal, back = section5["nominal"], section5[which]
    mem = section5["result"].robot if which == "calibrated" else section5["sim"].actual
    assert mem.urdf_bytes is nominal.urdf_bytes and mem.edited_origins       # nothing parsed: edited in memory
    rng = np.random.default_rng(0)
    for _ in range(3):
        T = np.eye(4)
        T[:3, 3] = rng.uniform(-0.1, 0.1, 3) + [0.0, 0.0, 0.4]
        q = configuration(mem, rng.uniform(-1.0, 1.0, len(mem.joint_names)), T)
        got, want, before = (_pinocchio_figures(r, q) for r in (mem, back, nominal))
        for a, b, c in zip(got, want, before):
            assert a.shape == b.shape and np.max(np.abs(a - b)) < 1e-12
            assert np.max(np.abs(a - c)) > 1e-4                                  # and it moved
    for a, b in zip(mem.model.inertias, back.model.inertias):
        assert np.max(np.abs(a.matrix() - b.matrix())) < 1e-12
    # the geometry (viewer, collisions) is read from the nominal URDF text onto the edited model
    import pinocchio as pin

    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        g_mem, g_back = (pin.buildGeomFromUrdfString(r.model, r.urdf_text, kind) for r in (mem, back))
        assert len(g_mem.geometryObjects) == len(g_back.geometryObjects) > 0
        for a, b in zip(g_mem.geometryObjects, g_back.geometryObjects):
            assert a.name == b.name and np.max(np.abs(a.placement.homogeneous - b.placement.homogeneous)) < 1e-12
    # the edited model realises the kinematic model it carries: Pinocchio's leg ends are the POE ones
    J = rng.uniform(-1.0, 1.0, (1, len(mem.joint_names)))
    pin_ends = _pinocchio_figures(mem, configuration(mem, J[0]))[0][[leg.end_frame_id for leg in mem.legs], :3, 3]
    assert np.max(np.abs(pin_ends - K.leg_ends(mem, J)[0])) < 1e-12
    assert np.max(np.abs(mem.anchor_points - back.anchor_points)) < 1e-15
    # only joint origins differ from the nominal URDF (same lines, same count), besides the
    # header line that says what it was derived from
    a = nominal.urdf_bytes.splitlines()
    b = [ln for ln in back.urdf_bytes.splitlines() if b" by modular-pkm (nominal: " not in ln]
    assert len(b) == len(back.urdf_bytes.splitlines()) - 1
    assert len(a) == len(b)
    assert all(x == y or b"<origin" in x for x, y in zip(a, b))


def test_bad_working_mode_is_a_one_line_error(section5, tmp_path):
    robot = section5["calibrated"]
    path = write_robot(robot, tmp_path / "r.urdf")
    side = yaml.safe_load(path.with_suffix(".yaml").read_text())
    side["working_mode"]["branches"]["leg1"] = 3
    path.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    with pytest.raises(UserError, match=r"r\.yaml: working_mode branches"):
        load_robot(path)
    del side["working_mode"]["home"]["joints"][robot.joint_names[0]]
    side["working_mode"]["branches"]["leg1"] = 1
    path.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    with pytest.raises(UserError, match="home joints"):
        load_robot(path)


def test_derived_model_settles_the_parent_mode(paper_robot):
    """A corrected copy keeps its parent's working mode, settled on its own geometry: the same
    home pose and branches, home joints that close its own loops (no new search)."""
    shifted = K.with_geometry(paper_robot.kin, anchor_points=paper_robot.anchor_points * 1.001)
    T, J = K.home_pose(shifted)
    assert np.allclose(T, K.home_pose(paper_robot)[0])
    assert shifted.mode.branches == paper_robot.kin.mode.branches and shifted.mode.origin == "sidecar"
    P = K.anchors_in_base(shifted, T[None])[0]
    assert np.max(np.abs(K.leg_ends(shifted, J)[0] - P)) < 1e-9    # its own loops close at home
    stale = paper_robot.kin.replace(anchor_points=paper_robot.anchor_points * 1.001)   # plain replace: no settling
    assert stale.mode is paper_robot.kin.mode and not K.mode_fits(stale, stale.mode)
    ghost = with_kinematics(paper_robot, shifted)
    assert ghost.kin is shifted and np.allclose(ghost.anchor_points, shifted.anchor_points)


def test_a_model_cannot_be_made_without_a_mode(paper_robot):
    """The working mode is a required field: no model exists without one."""
    import dataclasses

    with pytest.raises(AttributeError):
        dataclasses.replace(paper_robot.kin, mode=None)
    legs = K.search_home.__globals__["LegSet"](name="x", source="x", legs=paper_robot.kin.legs)
    with pytest.raises(TypeError, match="without a working mode"):
        K.home_pose(legs)
    assert K.search_home(legs).branches == paper_robot.kin.mode.branches    # the search works on bare legs


def test_anchor_pairs_beyond_three_legs():
    assert anchor_pairs(3) == [(0, 1), (1, 2), (2, 0)] and anchor_pair_names(3) == ["a12", "a23", "a31"]
    p4 = anchor_pairs(4)
    assert len(p4) == 6 and len({frozenset(p) for p in p4}) == 6 and p4[:4] == [(0, 1), (1, 2), (2, 3), (3, 0)]


def test_anchor_distances_follow_the_pairs(paper_robot):
    P = paper_robot.anchor_points
    assert np.allclose(anchor_distances(paper_robot), [np.linalg.norm(P[j] - P[i]) for i, j in anchor_pairs(3)])


def test_no_round_trips_through_files():
    """Derived robots are built in memory: the computing modules neither make temp files nor
    read robots back; URDFs are written by robot.write_robot (and assembly.generate) only."""
    import modular_pkm

    pkg = __import__("pathlib").Path(modular_pkm.__file__).parent
    computing = [*sorted((pkg / "kinematics").glob("*.py")), *sorted((pkg / "calibration").glob("*.py")),
                 *sorted((pkg / "experiment").glob("*.py")), pkg / "model" / "kinematic_model.py"]
    for path in computing:
        text = path.read_text()
        assert "tempfile" not in text and ("load_robot(" not in text or path.name == "modes.py"), path.name
    # a derived robot's Pinocchio model is edited in memory (robot.with_kinematics); its URDF text is
    # spliced only where it is written (robot.written_urdf_bytes, for write_robot)
    assert [p.name for p in pkg.rglob("*.py") if "write_back(" in p.read_text() and p.name != "urdf.py"] == []
    assert sorted(str(p.relative_to(pkg)) for p in pkg.rglob("*.py")
                  if "splice_origins(" in p.read_text()) == ["io/urdf.py", "model/robot.py"]


def _listed_branch(model, mode, leg):
    """settle_mode's answer by the general route: every IK branch of the leg at the home
    pose, those on the mode's branch, the nearest the mode's home joints."""
    P = K.anchors_in_base(model, mode.home_T_BA[None])[0]
    ref = mode.home_joints[model.joint_slices[leg]]
    full = np.zeros(len(model.joint_names))
    cands = []
    for b in K.leg_ik(model, leg, P[leg], ref).branches:
        full[model.joint_slices[leg]] = b
        if K.leg_branch_signs(model, full)[0, leg] == mode.branches[leg]:
            cands.append(b)
    return min(cands, key=lambda b: float(np.sum((b - ref) ** 2)))


def test_settling_by_newton_picks_the_branch_listing_every_branch_picks(section5):
    """The calibrated model settles the nominal mode from its home joints by Newton steps;
    the answer is the one listing all IK branches (12 DLS starts on these non-closed-form
    legs) gives, and it closes the calibrated model's loops."""
    model, nominal = section5["result"].model, K.working_mode(section5["nominal"])
    assert not K.mode_fits(model, nominal)                  # the frames moved: the home joints must move
    settled = K.settle_mode(model, nominal)
    for i in range(3):
        q = settled.home_joints[model.joint_slices[i]]
        assert np.max(np.abs(q - _listed_branch(model, nominal, i))) < 1e-9
        assert 0.01 < np.linalg.norm(q - nominal.home_joints[model.joint_slices[i]]) < 0.5
    assert settled.branches == nominal.branches
    assert K.mode_fits(model, settled)


def test_a_sidecar_mode_that_closes_the_loops_is_used_as_it_is(section5, tmp_path):
    back = section5["calibrated"]
    assert K.mode_fits(back, back.kin.mode)
    assert K.working_mode(back) is back.kin.mode            # trusted: no IK
    # home joints off by 1e-3 rad: the loops do not close there, the mode is settled again
    path = write_robot(back, tmp_path / "r.urdf")
    side = yaml.safe_load(path.with_suffix(".yaml").read_text())
    joints = side["working_mode"]["home"]["joints"]
    for j in joints:
        joints[j] += 1e-3
    path.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    off = load_robot(path)                                  # settled once, where the model is made
    settled = off.kin.mode
    assert K.mode_fits(off, settled)
    assert np.allclose(settled.home_joints, back.kin.mode.home_joints, atol=1e-9)
    assert settled.branches == back.kin.mode.branches


def test_a_sidecar_home_the_robot_cannot_reach_is_a_clear_error(section5, tmp_path):
    path = write_robot(section5["calibrated"], tmp_path / "r.urdf")
    side = yaml.safe_load(path.with_suffix(".yaml").read_text())
    side["working_mode"]["home"]["xyz"][2] += 5.0           # 5 m above the legs' reach
    path.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    with pytest.raises(UserError, match=r"r\.urdf: leg leg1 cannot reach the working mode's home pose.*working_mode"):
        load_robot(path)
    csv = tmp_path / "m.csv"
    write_measurements(csv, section5["nominal"], section5["R"][:3])
    res = cli_run("validate", path, csv)
    one_error_line(res, "cannot reach the working mode's home pose", alone_on="output")
    assert res.output.count("\n") == 1


@pytest.mark.parametrize("ros", [False, True])
def test_generate_writes_the_nominal_working_mode(tmp_path, ros):
    """Plain folder and ROS package alike: the sidecar holds the mode search_home finds, so
    loading the robot searches nothing; find_home=False leaves it out."""
    from modular_pkm.description.modules import configs_dir
    from modular_pkm.design.generate import generate

    paths = generate(configs_dir() / "paper_rrrs.yaml", tmp_path / "g", ros_package="paper_description" if ros else None)
    robot = load_robot(paths["urdf"])
    assert "working_mode" in yaml.safe_load(paths["sidecar"].read_text())
    searched = K.search_home(robot)
    assert np.allclose(robot.kin.mode.home_T_BA, searched.home_T_BA, atol=1e-12)
    assert np.allclose(robot.kin.mode.home_joints, searched.home_joints, atol=1e-12)
    assert robot.kin.mode.branches == searched.branches
    assert K.working_mode(robot) is robot.kin.mode
    bare = generate(configs_dir() / "paper_rrrs.yaml", tmp_path / "b", find_home=False)
    assert "working_mode" not in yaml.safe_load(bare["sidecar"].read_text())


def _old_sidecar(robot, path):
    """``robot`` written at ``path`` with a sidecar from before working_mode (none)."""
    urdf = write_robot(robot, path)
    side = yaml.safe_load(urdf.with_suffix(".yaml").read_text())
    del side["working_mode"]
    urdf.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    return urdf


def test_a_sidecar_without_mode_takes_the_mode_its_readings_are_in(paper_robot, tmp_path):
    """An old sidecar (no working_mode): the search alone prefers the +40 deg home, branches
    (1,1,1); readings taken in the mirror mode (-40 deg, branches (-1,-1,-1)) make validate
    and calibrate take the homes on their branches instead, so the nominal robot predicts
    its own mirror-mode readings exactly."""
    mirror = K.search_home(paper_robot, yaw_deg=[-40.0])
    assert mirror.branches == (-1, -1, -1) and K.search_home(paper_robot).branches == (1, 1, 1)
    R = simulate(paper_robot.kin.replace(mode=mirror), 30, seed=2, errors="none").readings
    assert K.readings_branches(paper_robot, R) == (-1, -1, -1)

    urdf = _old_sidecar(paper_robot, tmp_path / "old.urdf")
    old = load_robot(urdf)
    assert old.kin.mode.origin == "search" and old.kin.mode.branches == (1, 1, 1)   # a guess
    v = validate(old, R)
    assert v.failed == 0 and v.rms < 1e-9
    assert old.kin.mode.branches == (1, 1, 1)              # models are immutable: nothing was cached on it
    with_readings = load_robot(urdf, readings=R)
    assert with_readings.kin.mode.branches == (-1, -1, -1) and with_readings.kin.mode.origin == "readings"
    assert _yaw_deg(K.home_pose(with_readings)[0]) == pytest.approx(-40.0, abs=1e-9)
    assert K.with_readings_mode(old, R).kin.mode.branches == (-1, -1, -1)
    # the calibrate command does the same before writing the calibrated robot's mode
    csv = tmp_path / "m.csv"
    write_measurements(csv, paper_robot, R)
    res = cli_run("calibrate", urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "r.json",
                  "--prior", "none")
    assert res.exit_code == 0, res.output
    assert load_robot(tmp_path / "c.urdf").kin.mode.branches == (-1, -1, -1)


def test_api_and_cli_calibrate_mirror_mode_readings_to_the_same_mode(paper_robot, tmp_path):
    """The bug of the old module cache: on a sidecar without working_mode and readings of the
    Table I robot taken in the mirror mode, ``calibrate(load_robot(u), readings).write(...)``
    wrote the other mode while the command got it right. Both now write the mirror mode,
    the same corrections, and every reading validates alone against the written robot."""
    import modular_pkm

    mirror = K.search_home(paper_robot, yaw_deg=[-40.0])
    R = simulate(paper_robot.kin.replace(mode=mirror), 40, seed=3).readings    # Table I errors, exact readings
    urdf = _old_sidecar(paper_robot, tmp_path / "old.urdf")
    api = tmp_path / "api.urdf"
    modular_pkm.calibrate(modular_pkm.load_robot(urdf), R).write(api)
    csv = tmp_path / "m.csv"
    write_measurements(csv, paper_robot, R)
    res = cli_run("calibrate", urdf, csv, "-o", tmp_path / "cli.urdf", "--report", tmp_path / "r.json")
    assert res.exit_code == 0, res.output
    by_api, by_cli = load_robot(api), load_robot(tmp_path / "cli.urdf")
    assert by_api.kin.mode.branches == by_cli.kin.mode.branches == (-1, -1, -1)
    assert np.allclose(by_api.kin.mode.home_joints, by_cli.kin.mode.home_joints, atol=1e-12)
    for a, b in zip(by_api.kin.chains, by_cli.kin.chains):
        assert np.allclose(np.array(a.frames), np.array(b.frames), atol=1e-12)
    for row in R[:10]:                                       # each reading on its own
        v = validate(by_api, row[None])
        assert v.failed == 0 and v.rms < 1e-8


@pytest.mark.parametrize("field", ["xyz", "joints"])
def test_an_absurd_sidecar_home_is_refused_or_resolved_without_numpy_warnings(section5, tmp_path, field):
    """A hostile home of 1e300: the pose is refused in one line; absurd joints at a good pose
    are solved again at that pose. Neither spills numpy overflow warnings on the user."""
    import warnings

    path = write_robot(section5["calibrated"], tmp_path / "r.urdf")
    side = yaml.safe_load(path.with_suffix(".yaml").read_text())
    home = side["working_mode"]["home"]
    if field == "xyz":
        home["xyz"] = [1e300, -1e300, 1e300]
    else:
        home["joints"] = {j: 1e300 for j in home["joints"]}
    path.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        if field == "xyz":
            with pytest.raises(UserError, match="cannot reach the working mode's home pose"):
                load_robot(path)
        else:
            mode = load_robot(path).kin.mode
            assert np.allclose(mode.home_joints, section5["calibrated"].kin.mode.home_joints, atol=1e-9)
