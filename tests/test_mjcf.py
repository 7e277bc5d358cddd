"""MJCF export: the closed-loop robot in MuJoCo, checked against Pinocchio.

The MuJoCo tests are skipped when ``mujoco`` is not installed (it is in the
``test`` extra, so CI runs them).
"""
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml
from lxml import etree

from conftest import cli_run, one_error_line
from modular_pkm.export.mjcf import robot_to_mjcf
from modular_pkm.kinematics import home_pose, load_robot
from modular_pkm.model.robot import configuration

CONFIGS = ["paper_rrrs", "prrs", "rrrs_roll"]


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco")


@pytest.fixture(scope="module", params=CONFIGS)
def exported(request, generated, mujoco):
    """(robot, home, MjModel) for a shipped configuration."""
    robot = load_robot(generated(request.param))
    home = home_pose(robot)
    text, notes = robot_to_mjcf(robot, home=home)
    assert notes == []                                 # every shipped module is a primitive
    return robot, home, mujoco.MjModel.from_xml_string(text)


def _closure_gaps(mujoco, robot, m, d):
    return np.array([np.linalg.norm(d.site(L.end_link).xpos - d.site(L.anchor_link).xpos) for L in robot.legs])


def test_mjcf_has_the_loops_actuators_and_home(exported, mujoco):
    robot, _, m = exported
    assert m.neq == len(robot.legs)
    assert all(t == mujoco.mjtEq.mjEQ_CONNECT for t in m.eq_type)
    assert m.nu == len(robot.active_names)
    assert [m.joint(m.actuator_trnid[k][0]).name for k in range(m.nu)] == robot.active_names
    assert m.nkey == 1 and m.key(0).name == "home"
    # one free body (the platform), on a child of the world
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    assert [m.body(m.jnt_bodyid[j]).name for j in free] == [robot.platform_link]
    # masses: MuJoCo's total is the URDF's (Pinocchio's) total
    assert abs(m.body_subtreemass[0] - sum(I.mass for I in robot.model.inertias)) < 1e-9
    # joint damping and friction: the URDF's <dynamics> as Pinocchio read it
    for j in robot.joint_names:
        jid, dof = robot.model.getJointId(j), m.joint(j).dofadr[0]
        assert m.dof_damping[dof] == robot.model.damping[robot.model.joints[jid].idx_v]
        assert m.dof_frictionloss[dof] == robot.model.friction[robot.model.joints[jid].idx_v]


def test_home_keyframe_matches_pinocchio_and_closes_the_loops(exported, mujoco):
    """At the home keyframe, every MuJoCo joint anchor/axis and leg end agrees with Pinocchio's
    forward kinematics of the same joint values, and the connect points coincide."""
    robot, (T, joints), m = exported
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_kinematics(m, d)
    model, data = robot.model, robot.data
    q = configuration(robot, joints, T)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for leg in robot.legs:
        for jname in leg.joint_names:
            jid = model.getJointId(jname)
            J = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)[:, model.joints[jid].idx_v]
            axis = J[3:] if np.linalg.norm(J[3:]) > 0.5 else J[:3]      # revolute: angular; prismatic: linear
            body = d.body(m.jnt_bodyid[m.joint(jname).id])      # the joint's child link, moved
            assert np.abs(body.xpos - data.oMi[jid].translation).max() < 1e-9
            assert np.abs(body.xmat.reshape(3, 3) - data.oMi[jid].rotation).max() < 1e-9
            assert np.abs(d.joint(jname).xaxis - axis).max() < 1e-9
        end = data.oMf[leg.end_frame_id].translation
        assert np.abs(d.site(leg.end_link).xpos - end).max() < 1e-9
        assert np.abs(d.site(leg.anchor_link).xpos - data.oMf[leg.anchor_frame_id].translation).max() < 1e-9
    assert _closure_gaps(mujoco, robot, m, d).max() < 1e-6
    mujoco.mj_forward(m, d)
    assert np.abs(d.efc_pos[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]).max() < 1e-6


def test_two_seconds_under_gravity_the_loops_hold(exported, mujoco):
    """Position actuators hold home for 2 s under gravity: the loops stay closed (< 1e-3 m,
    every step) and the platform stays put; with the connects switched off it falls."""
    robot, _, m = exported
    assert np.allclose(m.opt.gravity, [0, 0, -9.81])
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    start = d.body(robot.platform_link).xpos.copy()
    worst = 0.0
    while d.time < 2.0:
        mujoco.mj_step(m, d)
        worst = max(worst, _closure_gaps(mujoco, robot, m, d).max())
    assert np.all(np.isfinite(d.qpos))
    assert worst < 1e-3
    assert np.linalg.norm(d.body(robot.platform_link).xpos - start) < 0.02
    # control: without the closures nothing holds the platform
    m.eq_active0[:] = 0
    mujoco.mj_resetDataKeyframe(m, d, 0)
    while d.time < 0.5:
        mujoco.mj_step(m, d)
    assert start[2] - d.body(robot.platform_link).xpos[2] > 0.5 * 0.5 * 9.81 * 0.5 ** 2


def test_export_command_writes_mjcf_and_refuses_its_input(paper_urdf, tmp_path):
    out = tmp_path / "robot.xml"
    res = cli_run("export", paper_urdf, "--mjcf", out)
    assert res.exit_code == 0, res.output
    doc = etree.parse(str(out)).getroot()
    assert doc.tag == "mujoco"
    assert [c.get("site1") for c in doc.iter("connect")] == ["leg1_end", "leg2_end", "leg3_end"]
    assert doc.find("keyframe/key").get("name") == "home"
    one_error_line(cli_run("export", paper_urdf, "--mjcf", paper_urdf), "input")
    one_error_line(cli_run("export", paper_urdf))


def test_names_from_files_are_escaped(paper_urdf, tmp_path):
    """A robot name with XML specials in the sidecar ends up as text, not markup."""
    urdf = tmp_path / "robot.urdf"
    urdf.write_bytes(paper_urdf.read_bytes())
    side = yaml.safe_load(paper_urdf.with_suffix(".yaml").read_text())
    side["name"] = 'x"/><evil a="&amp;<'
    urdf.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    robot = load_robot(urdf)
    text, _ = robot_to_mjcf(robot, home=home_pose(load_robot(paper_urdf)))
    doc = etree.fromstring(text.encode())
    assert doc.get("model") == side["name"]
    assert doc.find(".//evil") is None
    assert doc.find("custom/text").get("data") == "robot.urdf"


def test_meshes_are_left_out_with_a_note(paper_urdf, paper_robot, tmp_path):
    text = re.sub(r'<sphere radius="[^"]*"/>', '<mesh filename="ball.stl"/>', paper_urdf.read_text(), count=1)
    assert "ball.stl" in text
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(text)
    urdf.with_suffix(".yaml").write_bytes(paper_urdf.with_suffix(".yaml").read_bytes())
    out, notes = robot_to_mjcf(load_robot(urdf), home=home_pose(paper_robot))
    assert len(notes) == 1 and "not a box/cylinder/sphere" in notes[0]
    assert "ball.stl" not in out
    one_error_line(cli_run("export", paper_urdf, "--mjcf", tmp_path / "a.xml", "--kp", "-1"), "kp")
    assert not (tmp_path / "a.xml").exists()
