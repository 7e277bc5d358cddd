"""Gepetto round trip: our sidecar read the way Gepetto's completeRobotLoader reads it, and a
Gepetto-style robot.yaml (no legs, lower-case types) read by load_robot."""
import numpy as np
import pinocchio as pin
import pytest
import yaml

from conftest import cli_run, one_error_line
from modular_pkm.kinematics import home_pose, load_robot
from modular_pkm.model.robot import configuration, with_kinematics, write_robot


def gepetto_load(urdf, name_yaml=None):
    """What example_parallel_robots.loader_tools.completeRobotLoader builds from URDF + robot.yaml:
    the Pinocchio tree, one RigidConstraintModel per closed_loop pair (3D for '3D'/'3d',
    6D otherwise) in the LOCAL frame, and the actuated joint ids from name_mot. (It also
    rebuilds the model to apply joint_name/joint_type rewrites; with none it is the same tree.)"""
    content = yaml.safe_load((urdf.parent / name_yaml if name_yaml else urdf.with_suffix(".yaml")).read_text())
    model = pin.buildModelFromUrdf(str(urdf))
    assert content["joint_name"] == [] and content["joint_type"] == []   # Gepetto indexes both keys
    constraints = []
    for (name1, name2), ctype in zip(content["closed_loop"], content["type"]):
        id1, id2 = model.getFrameId(name1), model.getFrameId(name2)
        kind = pin.ContactType.CONTACT_3D if ctype in ("3D", "3d") else pin.ContactType.CONTACT_6D
        constraints.append(pin.RigidConstraintModel(kind, model, model.frames[id1].parentJoint,
                                                    model.frames[id1].placement, model.frames[id2].parentJoint,
                                                    model.frames[id2].placement, pin.ReferenceFrame.LOCAL))
    actuated = [model.getJointId(n) for n in content["name_mot"]]
    return model, constraints, actuated


def _residuals(model, constraints, q):
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    out = []
    for cm in constraints:
        cd = cm.createData()
        cm.calc(model, data, cd)
        out.append(np.array(cd.c1Mc2.translation if hasattr(cd, "c1Mc2") else cd.constraint_position_error))
    return np.array(out)


def _poses(robot):
    """Home (closed) and three open configurations."""
    T, J = home_pose(robot)
    rng = np.random.default_rng(3)
    return [configuration(robot, J, T)] + [configuration(robot, J + rng.normal(0, 0.2, J.size), T)
                                           for _ in range(3)]


@pytest.mark.parametrize("config", ["paper_rrrs", "rrrs_roll"])
def test_gepetto_loader_builds_our_constraints(generated, config):
    urdf = generated(config)
    robot = load_robot(urdf)
    model, constraints, actuated = gepetto_load(urdf)
    assert actuated == [robot.model.getJointId(j) for j in robot.active_names]
    assert len(constraints) == len(robot.constraint_models) == 3
    for g, ours in zip(constraints, robot.constraint_models):
        assert (g.joint1_id, g.joint2_id) == (ours.joint1_id, ours.joint2_id)
        assert g.joint1_placement.isApprox(ours.joint1_placement, 1e-15)
        assert g.joint2_placement.isApprox(ours.joint2_placement, 1e-15)
    for k, q in enumerate(_poses(robot)):
        theirs, mine = _residuals(model, constraints, q), _residuals(robot.model, robot.constraint_models, q)
        assert np.abs(theirs - mine).max() < 1e-14
        # and both are the leg-end/anchor gap (an independent route: frame placements)
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        gap = [np.linalg.norm(data.oMf[L.end_frame_id].translation - data.oMf[L.anchor_frame_id].translation)
               for L in robot.legs]
        assert np.allclose(np.linalg.norm(mine, axis=1), gap, atol=1e-14)
        assert (max(gap) < 1e-9) == (k == 0)


def _gepetto_style(src_urdf, dst_dir, **changes):
    """A copy of src with a Gepetto robot.yaml: closed_loop/type/name_mot only, lower-case 3d,
    the second pair written anchor-first."""
    side = yaml.safe_load(src_urdf.with_suffix(".yaml").read_text())
    loops = [list(p) for p in side["closed_loop"]]
    loops[1] = loops[1][::-1]
    gep = {"closed_loop": loops, "type": ["3d"] * len(loops), "name_mot": side["name_mot"],
           "joint_name": [], "joint_type": []}
    gep.update(changes)
    urdf = dst_dir / "robot.urdf"
    urdf.write_bytes(src_urdf.read_bytes())
    urdf.with_suffix(".yaml").write_text(yaml.safe_dump(gep, default_flow_style=None))
    return urdf


@pytest.mark.parametrize("config", ["paper_rrrs", "rrrs_roll"])
def test_gepetto_yaml_without_legs_loads_as_the_same_robot(generated, tmp_path, config):
    full = load_robot(generated(config))
    inferred = load_robot(_gepetto_style(generated(config), tmp_path))
    assert [L.joint_names for L in inferred.legs] == [L.joint_names for L in full.legs]
    assert [L.active for L in inferred.legs] == [L.active for L in full.legs]
    assert [(L.end_link, L.anchor_link) for L in inferred.legs] == [(L.end_link, L.anchor_link) for L in full.legs]
    assert inferred.platform_link == full.platform_link
    assert np.abs(inferred.anchor_points - full.anchor_points).max() == 0.0
    for a, b in zip(inferred.constraint_models, full.constraint_models):
        assert (a.joint1_id, a.joint2_id) == (b.joint1_id, b.joint2_id)
        assert a.joint1_placement.isApprox(b.joint1_placement) and a.joint2_placement.isApprox(b.joint2_placement)
    res = cli_run("info", tmp_path / "robot.urdf")
    assert res.exit_code == 0 and "3 point closures" in res.output


def test_lower_case_3d_in_a_full_sidecar(paper_urdf, tmp_path):
    side = yaml.safe_load(paper_urdf.with_suffix(".yaml").read_text())
    side["type"] = ["3d", "3D", "3d"]
    urdf = tmp_path / "robot.urdf"
    urdf.write_bytes(paper_urdf.read_bytes())
    urdf.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    assert len(load_robot(urdf).constraint_models) == 3


@pytest.mark.parametrize("changes, words", [
    ({"type": ["3d", "6D", "3d"]}, "6D loop closures"),
    ({"type": ["3d", "6d", "3d"]}, "6D loop closures"),
    ({"type": ["3d", "2D", "3d"]}, "'2D' is not 3D"),
    ({"type": ["3d"]}, "one entry per closed_loop pair"),
    ({"joint_name": ["leg1_q3"], "joint_type": ["SPHERICAL"]}, "joint_name/joint_type"),
    ({"name_mot": ["leg1_q1", "nope"]}, "name_mot names ['nope']"),
    ({"closed_loop": [["leg1_end", "anchor1"], ["leg2_end", "leg3_end"]]}, "cannot tell the platform"),
    ({"closed_loop": [["leg1_end", "anchor9"]]}, "frame 'anchor9'"),
])
def test_bad_gepetto_yaml_is_one_line_error(paper_urdf, tmp_path, changes, words):
    if "closed_loop" in changes and "type" not in changes:
        changes["type"] = ["3d"] * len(changes["closed_loop"])
    urdf = _gepetto_style(paper_urdf, tmp_path, **changes)
    one_error_line(cli_run("info", urdf), words, "robot.yaml", alone_on="output")


def test_written_robot_names_its_files_for_gepetto(paper_robot, tmp_path):
    """A written (e.g. calibrated) robot C.urdf + C.yaml says name_urdf/name_yaml, and loading
    the folder by those names, as completeRobotLoader(path, name_urdf, name_yaml) does, gives
    its constraints."""
    anchors = paper_robot.anchor_points * 1.01
    moved = with_kinematics(paper_robot, paper_robot.kin.replace(anchor_points=anchors))
    out = write_robot(moved, tmp_path / "C.urdf")
    side = yaml.safe_load(out.with_suffix(".yaml").read_text())
    assert (side["name_urdf"], side["name_yaml"]) == ("C.urdf", "C.yaml")
    model, constraints, _ = gepetto_load(tmp_path / side["name_urdf"], side["name_yaml"])
    robot = load_robot(out)
    for g, ours in zip(constraints, robot.constraint_models):
        assert g.joint2_placement.isApprox(ours.joint2_placement, 1e-15)
    assert abs(constraints[0].joint2_placement.translation - anchors[0]).max() < 1e-12
