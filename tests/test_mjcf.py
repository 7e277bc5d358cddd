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
    # the platform: a body in the base with three slides and a ball (6 DOF in the base frame)
    plat = m.body(robot.platform_link)
    assert m.body(plat.parentid[0]).name == robot.base_link
    kinds = [m.jnt_type[j] for j in range(m.njnt) if m.jnt_bodyid[j] == plat.id]
    assert kinds == [mujoco.mjtJoint.mjJNT_SLIDE] * 3 + [mujoco.mjtJoint.mjJNT_BALL]
    assert not any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for j in range(m.njnt))
    # actuator stiffness from the effort limits: the full effort at 1 mrad (hinge) / 0.1 mm (slide)
    for k in range(m.nu):
        jid = robot.model.getJointId(m.actuator(k).name)
        effort = robot.model.effortLimit[robot.model.joints[jid].idx_v]
        slide = m.jnt_type[m.actuator_trnid[k][0]] == mujoco.mjtJoint.mjJNT_SLIDE
        assert m.actuator_gainprm[k][0] == pytest.approx(effort / (1e-4 if slide else 1e-3))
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


def _platform_in_base(robot, d):
    base, plat = d.body(robot.base_link), d.body(robot.platform_link)
    return base.xmat.reshape(3, 3).T @ (plat.xpos - base.xpos)


@pytest.mark.parametrize("base_pos, base_quat", [(None, None), ("1 0.5 0.2", "0.9 0.1 0.2 0.3")])
def test_two_seconds_under_gravity_the_home_keyframe_holds(exported, mujoco, base_pos, base_quat):
    """Position actuators hold home for 2 s under gravity: the loops stay closed (< 1e-5 m at
    the end, < 1e-3 m every step) and the platform stays within 0.1 mm of home in the base
    frame, with the base where it was exported and attached 1.1 m away, tilted (the keyframe is
    in the base frame); with the connects switched off it falls."""
    robot, (T, joints), m = exported
    if base_pos is not None:
        m = _with_base_at(mujoco, robot, (T, joints), base_pos, base_quat)
    assert np.allclose(m.opt.gravity, [0, 0, -9.81])
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    assert np.abs(_platform_in_base(robot, d) - T[:3, 3]).max() < 1e-9
    assert _closure_gaps(mujoco, robot, m, d).max() < 1e-9
    worst = 0.0
    while d.time < 2.0:
        mujoco.mj_step(m, d)
        worst = max(worst, _closure_gaps(mujoco, robot, m, d).max())
    assert np.all(np.isfinite(d.qpos))
    assert worst < 1e-3 and _closure_gaps(mujoco, robot, m, d).max() < 1e-5
    assert np.linalg.norm(_platform_in_base(robot, d) - T[:3, 3]) < 1e-4
    assert np.abs(d.qvel).max() < 1e-6                  # at rest, not ringing
    start = d.body(robot.platform_link).xpos.copy()
    # control: without the closures nothing holds the platform
    m.eq_active0[:] = 0
    mujoco.mj_resetDataKeyframe(m, d, 0)
    while d.time < 0.5:
        mujoco.mj_step(m, d)
    assert start[2] - d.body(robot.platform_link).xpos[2] > 0.5 * 0.5 * 9.81 * 0.5 ** 2
    m.eq_active0[:] = 1


def _with_base_at(mujoco, robot, home, pos, quat):
    """The exported model with its base body moved to ``pos`` and turned by ``quat`` (as a
    user attaches it in a scene), the keyframe untouched."""
    text, _ = robot_to_mjcf(robot, home=home)
    doc = etree.fromstring(text.split("\n", 1)[1].encode())
    base = doc.find("worldbody/body")
    assert base.get("name") == robot.base_link
    base.set("pos", pos)
    base.set("quat", quat)
    return mujoco.MjModel.from_xml_string(etree.tostring(doc, encoding="unicode"))


def test_the_default_gains_were_too_soft_for_a_slide(generated, mujoco):
    """The old uniform 20000 (N m/rad = N/m) lets prrs's platform sag millimetres; the gains
    from the efforts hold it within 0.1 mm: the test above is not passing by chance."""
    robot = load_robot(generated("prrs"))
    home = home_pose(robot)
    sags = []
    for kp in (20000.0, None):
        m = mujoco.MjModel.from_xml_string(robot_to_mjcf(robot, home=home, kp=kp)[0])
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        while d.time < 1.0:
            mujoco.mj_step(m, d)
        sags.append(np.linalg.norm(_platform_in_base(robot, d) - home[0][:3, 3]))
    assert sags[0] > 1e-3 > 1e-4 > sags[1]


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
