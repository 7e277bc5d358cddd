"""Tests of modular_pkm.model.poe and poe_urdf: local POE kinematics (Yang, Chen et al. eq. 1-8, 12).

Forward kinematics is checked against Pinocchio's URDF parser and kinematics
(an independent implementation) on example-robot-data arms and on a
hand-written URDF with unaligned, non-unit axes and fixed joints between
moving joints; the paper's worked example is checked against a direct 4x4
product with scipy.linalg.expm.
"""

from __future__ import annotations

import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from lxml import etree

from modular_pkm.io.urdf import origin_to_xyz_rpy, xyz_rpy_to_origin
from modular_pkm.model.poe import (
    Chain,
    chain_fk,
    chain_frames,
    chain_points,
    inv_se3,
    replace_chain,
    skew,
    twist_exp,
    twist_exp_batch,
    twist_hat,
)
from modular_pkm.model.poe_urdf import chain_from_urdf, chain_joint_origins
from modular_pkm.support.errors import UserError

ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"

# (id, relative URDF path, root (None = URDF root), tip link)
ARMS = [
    ("ur5", "ur_description/urdf/ur5_robot.urdf", None, "tool0"),
    ("ur5-base", "ur_description/urdf/ur5_robot.urdf", "base_link", "ee_link"),
    ("ur3", "ur_description/urdf/ur3_robot.urdf", None, "tool0"),
    ("ur10", "ur_description/urdf/ur10_robot.urdf", None, "tool0"),
    ("panda-tcp", "panda_description/urdf/panda.urdf", None, "panda_hand_tcp"),
    # prismatic finger, two fixed joints (joint8, hand) between joint7 and the finger joint
    ("panda-finger", "panda_description/urdf/panda.urdf", "panda_link0", "panda_leftfinger"),
    # fixed joint gripperStator between joint6 and jointGripper
    ("z1", "z1_description/urdf/z1.urdf", None, "gripperMover"),
    ("so101", "so_arm_description/urdf/so101.urdf", None, "gripper_frame_link"),
    ("so100", "so_arm_description/urdf/so100.urdf", None, "jaw"),
    # continuous joints (Pinocchio: nq = 2, cos/sin)
    ("kinova", "kinova_description/robots/kinova.urdf", None, "j2s6s200_end_effector"),
    ("xarm7", "xarm_description/urdf/xarm7.urdf", None, "link_eef"),
]

# A hand-written URDF: fixed joints before the first, between and after the
# moving joints, non-unit/unaligned axes, continuous and prismatic joints,
# missing <origin>, missing rpy, missing <axis>, a side branch.
HAND_URDF = """<?xml version="1.0"?>
<robot name="hand">
  <link name="world"/><link name="base"/><link name="l1"/><link name="l1a"/><link name="l1b"/>
  <link name="l2"/><link name="l3"/><link name="l4"/><link name="l5"/><link name="tool"/><link name="side"/>
  <joint name="w2b" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.1 0.2 -0.3"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.4"/><axis xyz="0 0 2"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="f1" type="fixed"><parent link="l1"/><child link="l1a"/>
    <origin xyz="0.05 0 0" rpy="0.3 -0.2 0.1"/></joint>
  <joint name="f2" type="fixed"><parent link="l1a"/><child link="l1b"/>
    <origin xyz="0 0.02 0"/></joint>
  <joint name="j2" type="continuous"><parent link="l1b"/><child link="l2"/>
    <origin rpy="0.5 0 -1.2"/><axis xyz="1 1 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>
    <axis xyz="0.3 -2 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.2 0.1 0" rpy="1.5707963267948966 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="f3" type="fixed"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.07" rpy="0 0.3 0"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l5"/><child link="tool"/>
    <origin xyz="0.01 0.02 0.03" rpy="-0.4 0.5 0.6"/></joint>
  <joint name="jside" type="revolute"><parent link="l2"/><child link="side"/>
    <origin xyz="1 1 1"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


# ---------------------------------------------------------------------------
# helpers: Pinocchio as the reference
# ---------------------------------------------------------------------------


def pin_q(model, chain, qc):
    """Pinocchio configuration with chain joint values ``qc`` (others neutral).
    Continuous joints are RevoluteUnbounded in Pinocchio: nq = 2, (cos, sin)."""
    q = pin.neutral(model)
    for name, v in zip(chain.joint_names, qc):
        assert model.existJointName(name), name
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 2:
            q[jm.idx_q : jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            assert jm.nq == 1
            q[jm.idx_q] = v
    return q


def pin_pose(model, data, chain, qc, frame=None):
    """T_{root, frame}(q) from Pinocchio (frame defaults to the tip link)."""
    pin.forwardKinematics(model, data, pin_q(model, chain, qc))
    pin.updateFramePlacements(model, data)
    root = data.oMf[model.getFrameId(chain.root, pin.BODY)]
    tip = data.oMf[model.getFrameId(frame or chain.tip_link, pin.BODY)]
    return (root.inverse() * tip).homogeneous


def random_q(chain, rng):
    lim = np.where(np.array(chain.joint_types) == "prismatic", 0.3, np.pi)
    return rng.uniform(-lim, lim)


def assert_fk_matches_pinocchio(model, chain, n_poses=20, seed=0):
    data = model.createData()
    rng = np.random.default_rng(seed)
    for _ in range(n_poses):
        qc = random_q(chain, rng)
        T_ref = pin_pose(model, data, chain, qc)
        T = chain_fk(chain, qc)
        np.testing.assert_allclose(T[:3, 3], T_ref[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], T_ref[:3, :3], rtol=0, atol=1e-12)
        # every joint frame after its motion equals Pinocchio's oMi (joint frame)
        frames = chain_frames(chain, qc)
        oM_root = data.oMf[model.getFrameId(chain.root, pin.BODY)]
        for j, name in enumerate(chain.joint_names):
            ref = (oM_root.inverse() * data.oMi[model.getJointId(name)]).homogeneous
            np.testing.assert_allclose(frames[j], ref, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------
# forward kinematics vs Pinocchio
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("arm", ARMS, ids=[a[0] for a in ARMS])
def test_fk_matches_pinocchio_on_example_robot_data(arm):
    _, rel, root, tip = arm
    path = ERD / rel
    assert path.is_file(), path
    chain = chain_from_urdf(path, tip, root)
    model = pin.buildModelFromUrdf(str(path))
    assert chain.n >= 5
    assert_fk_matches_pinocchio(model, chain)


def test_erd_arm_set_covers_prismatic_and_fixed_between_moving():
    panda = chain_from_urdf(ERD / "panda_description/urdf/panda.urdf", "panda_leftfinger", "panda_link0")
    assert panda.joint_types[-1] == "prismatic"
    np.testing.assert_allclose(panda.twists[-1], [0, 1, 0, 0, 0, 0])
    # joint8 (0.107 along z) and the hand joint (rotation -pi/4 about z) are folded in
    assert not np.allclose(panda.fixed_before[-1], np.eye(4))
    np.testing.assert_allclose(panda.fixed_before[-1][:3, 3], [0, 0, 0.107], atol=1e-12)
    assert panda.tip_joint is None
    np.testing.assert_array_equal(panda.tip, np.eye(4))
    z1 = chain_from_urdf(ERD / "z1_description/urdf/z1.urdf", "gripperMover")
    assert z1.root == "world"
    assert not np.allclose(z1.fixed_before[-1], np.eye(4))  # gripperStator
    kinova = chain_from_urdf(ERD / "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector")
    assert kinova.joint_types == ("revolute",) * 6  # three of them are URDF 'continuous'
    assert kinova.tip_joint == "j2s6s200_joint_end_effector"


def test_hand_urdf_matches_pinocchio_and_structure():
    chain = chain_from_urdf(HAND_URDF, "tool")
    model = pin.buildModelFromXML(HAND_URDF)
    assert_fk_matches_pinocchio(model, chain, n_poses=20, seed=3)

    assert chain.root == "world" and chain.tip_link == "tool"
    assert chain.joint_names == ("j1", "j2", "j3", "j4")
    assert chain.joint_types == ("revolute", "revolute", "prismatic", "revolute")
    # axes normalised: revolute (0, w), prismatic (v, 0), default axis (1, 0, 0)
    np.testing.assert_allclose(chain.twists[0], [0, 0, 0, 0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(chain.twists[1], [0, 0, 0, 2**-0.5, 2**-0.5, 0], atol=1e-15)
    np.testing.assert_allclose(chain.twists[2], np.r_[np.array([0.3, -2, 1]) / np.linalg.norm([0.3, -2, 1]), 0, 0, 0])
    np.testing.assert_allclose(chain.twists[3], [0, 0, 0, 1, 0, 0])

    X = xyz_rpy_to_origin
    w2b = X([0.1, -0.2, 0.3], [0.1, 0.2, -0.3])
    o1 = X([0, 0, 0.1], [0, 0, 0.4])
    f1, f2 = X([0.05, 0, 0], [0.3, -0.2, 0.1]), X([0, 0.02, 0], [0, 0, 0])
    o2 = X([0, 0, 0], [0.5, 0, -1.2])
    o4 = X([0.2, 0.1, 0], [np.pi / 2, 0, 0])
    f3, tj = X([0, 0, 0.07], [0, 0.3, 0]), X([0.01, 0.02, 0.03], [-0.4, 0.5, 0.6])
    # eq. (12): T_{B,1}(0) = T_{B,0} T_{0,1}(0)
    np.testing.assert_allclose(chain.frames[0], w2b @ o1, atol=1e-15)
    np.testing.assert_allclose(chain.fixed_before[0], w2b, atol=1e-15)
    np.testing.assert_allclose(chain.frames[1], f1 @ f2 @ o2, atol=1e-15)
    np.testing.assert_allclose(chain.fixed_before[1], f1 @ f2, atol=1e-15)
    np.testing.assert_array_equal(chain.frames[2], np.eye(4))  # no <origin>
    np.testing.assert_array_equal(chain.fixed_before[2], np.eye(4))
    np.testing.assert_allclose(chain.frames[3], o4, atol=1e-15)
    np.testing.assert_allclose(chain.tip, f3 @ tj, atol=1e-15)
    assert chain.tip_joint == "tool_joint"
    np.testing.assert_allclose(chain.tip_fixed_before, f3, atol=1e-15)
    np.testing.assert_allclose(chain.end_point, (f3 @ tj)[:3, 3], atol=1e-15)
    for j in range(chain.n):
        np.testing.assert_allclose(chain.frames[j], chain.fixed_before[j] @ chain_joint_origins(chain)[chain.joint_names[j]], atol=1e-15)


def test_hand_urdf_side_branch_and_explicit_root():
    chain = chain_from_urdf(HAND_URDF, "side", root="l1")
    assert chain.joint_names == ("j2", "jside")
    model = pin.buildModelFromXML(HAND_URDF)
    assert_fk_matches_pinocchio(model, chain, n_poses=5, seed=4)


# ---------------------------------------------------------------------------
# exponentials
# ---------------------------------------------------------------------------


def test_twist_exp_equals_matrix_exponential():
    rng = np.random.default_rng(1)
    cases = [np.r_[0, 0, 0, 0, 0, 1], np.r_[1, 0, 0, 0, 0, 0]]
    w = rng.normal(size=3)
    cases.append(np.r_[0, 0, 0, w / np.linalg.norm(w)])  # unit revolute
    v = rng.normal(size=3)
    cases.append(np.r_[v / np.linalg.norm(v), 0, 0, 0])  # unit prismatic
    cases.append(rng.normal(size=6))  # general twist, non-unit w
    cases.append(np.r_[rng.normal(size=3), 0, 0, 0])  # non-unit translation
    for s in cases:
        for q in rng.uniform(-4, 4, 5):
            ref = scipy.linalg.expm(twist_hat(s) * q)
            np.testing.assert_allclose(twist_exp(s, q), ref, rtol=0, atol=1e-12)
    s = cases[4]
    qs = rng.uniform(-4, 4, 7)
    batch = twist_exp_batch(s, qs)
    assert batch.shape == (7, 4, 4)
    for k, q in enumerate(qs):
        np.testing.assert_allclose(batch[k], scipy.linalg.expm(twist_hat(s) * q), rtol=0, atol=1e-12)


def test_eq6_rodrigues_and_eq5_translation():
    w = np.array([2.0, -1.0, 2.0]) / 3.0
    q = 0.7
    W = skew(w)
    T = twist_exp(np.r_[0, 0, 0, w], q)
    np.testing.assert_allclose(T[:3, :3], np.eye(3) + W * np.sin(q) + W @ W * (1 - np.cos(q)), atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], 0, atol=1e-15)
    T = twist_exp(np.r_[w, 0, 0, 0], q)
    np.testing.assert_array_equal(T[:3, :3], np.eye(3))
    np.testing.assert_allclose(T[:3, 3], w * q, atol=1e-15)
    np.testing.assert_allclose(skew(w) @ np.array([1.0, 2, 3]), np.cross(w, [1.0, 2, 3]))


def test_inv_se3():
    rng = np.random.default_rng(2)
    T = pin.exp6(pin.Motion(rng.normal(size=6))).homogeneous
    np.testing.assert_allclose(inv_se3(T) @ T, np.eye(4), atol=1e-14)


# ---------------------------------------------------------------------------
# the paper's worked example (section 5, leg 1)
# ---------------------------------------------------------------------------

S3 = np.sqrt(3.0)
MM = 1e-3
T_B10 = np.array([[0.5, -S3 / 2, 0, -250 * MM], [S3 / 2, 0.5, 0, -250 * S3 * MM], [0, 0, 1, 90 * MM], [0, 0, 0, 1]])
T_10_11 = np.array([[0, 0, 1, 90 * MM], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
T_11_12 = np.array([[0, 0, -1, -330 * MM], [0, -1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
T_12_13 = np.array([[0, 1, 0, 0], [0, 0, -1, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
P_PRIME = np.array([0, -330 * MM, 0])
S_Z = np.array([0, 0, 0, 0, 0, 1.0])


def paper_leg1_chain():
    tip = np.eye(4)
    tip[:3, 3] = P_PRIME
    return Chain(
        root="B",
        tip_link="A1",
        joint_names=("q11", "q12", "q13"),
        joint_types=("revolute",) * 3,
        frames=np.array([T_B10 @ T_10_11, T_11_12, T_12_13]),  # eq. (12)
        twists=np.array([S_Z, S_Z, S_Z]),
        tip=tip,
    )


def eq8_direct(q):
    """Eq. (8) literally, with scipy's matrix exponential of the twist matrix."""
    S = np.zeros((4, 4))
    S[0, 1], S[1, 0] = -1.0, 1.0  # s^ for s = (0,0,0,0,0,1)
    return (
        T_B10 @ T_10_11 @ scipy.linalg.expm(S * q[0]) @ T_11_12 @ scipy.linalg.expm(S * q[1])
        @ T_12_13 @ scipy.linalg.expm(S * q[2]) @ np.r_[P_PRIME, 1.0]
    )[:3]


def test_paper_worked_example_leg1():
    chain = paper_leg1_chain()
    for R in (T_B10, T_10_11, T_11_12, T_12_13):  # the paper's matrices are proper rotations
        np.testing.assert_allclose(R[:3, :3] @ R[:3, :3].T, np.eye(3), atol=1e-15)
        assert np.isclose(np.linalg.det(R[:3, :3]), 1.0)
    # worked by hand at q = 0: p = (-40, -40 sqrt3, 420) mm
    np.testing.assert_allclose(chain_fk(chain, [0, 0, 0])[:3, 3], np.array([-40, -40 * S3, 420]) * MM, atol=1e-15)
    np.testing.assert_allclose(eq8_direct([0, 0, 0]), np.array([-40, -40 * S3, 420]) * MM, atol=1e-15)
    rng = np.random.default_rng(5)
    Q = rng.uniform(-np.pi, np.pi, (20, 3))
    pts = chain_points(chain, Q)
    for q, p in zip(Q, pts):
        ref = eq8_direct(q)
        np.testing.assert_allclose(chain_fk(chain, q)[:3, 3], ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(chain.end_point, P_PRIME)


def test_paper_example_chain_frames_are_T_Bij():
    chain = paper_leg1_chain()
    q = np.array([0.3, -1.1, 2.0])
    E = [twist_exp(S_Z, v) for v in q]
    F = chain_frames(chain, q)
    assert F.shape == (4, 4, 4)
    np.testing.assert_allclose(F[0], T_B10 @ T_10_11 @ E[0], atol=1e-15)
    np.testing.assert_allclose(F[1], F[0] @ T_11_12 @ E[1], atol=1e-15)
    np.testing.assert_allclose(F[2], F[1] @ T_12_13 @ E[2], atol=1e-15)
    np.testing.assert_allclose(F[3], F[2] @ chain.tip, atol=1e-15)


# ---------------------------------------------------------------------------
# batch points
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["ur5", "panda-finger", "hand"])
def test_chain_points_equals_per_pose_fk(which):
    if which == "hand":
        chain = chain_from_urdf(HAND_URDF, "tool")
    else:
        _, rel, root, tip = next(a for a in ARMS if a[0] == which)
        chain = chain_from_urdf(ERD / rel, tip, root)
    rng = np.random.default_rng(7)
    Q = np.array([random_q(chain, rng) for _ in range(50)])
    pts = chain_points(chain, Q)
    assert pts.shape == (50, 3)
    ref = np.array([chain_fk(chain, q)[:3, 3] for q in Q])
    np.testing.assert_allclose(pts, ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(chain_points(chain, Q[0]), ref[:1], rtol=0, atol=1e-13)
    with pytest.raises(ValueError):
        chain_points(chain, Q[:, :-1])
    with pytest.raises(ValueError):
        chain_fk(chain, Q[0, :-1])


# ---------------------------------------------------------------------------
# Chain record, origins
# ---------------------------------------------------------------------------


def test_chain_is_immutable_and_copies_inputs():
    frames = np.array([np.eye(4)])
    c = Chain("a", "b", ("j",), ("revolute",), frames, np.array([S_Z]))
    frames[0, 0, 3] = 5.0
    assert c.frames[0, 0, 3] == 0.0
    with pytest.raises(ValueError):
        c.frames[0, 0, 3] = 1.0
    with pytest.raises(Exception):
        c.root = "x"
    np.testing.assert_array_equal(c.fixed_before, np.eye(4)[None])
    assert c.n == 1 and c.tip_joint is None
    with pytest.raises(ValueError):
        Chain("a", "b", ("j",), ("spherical",), frames, np.array([S_Z]))
    with pytest.raises(ValueError):
        Chain("a", "b", ("j",), ("revolute",), np.eye(4), np.array([S_Z]))
    c2 = replace_chain(c, tip=xyz_rpy_to_origin([1, 2, 3], [0, 0, 0]))
    np.testing.assert_array_equal(c2.end_point, [1, 2, 3])
    np.testing.assert_array_equal(c.end_point, [0, 0, 0])


def test_xyz_rpy_convention_and_round_trip():
    r, p, y = 0.3, -0.7, 1.9
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    T = xyz_rpy_to_origin([1, 2, 3], [r, p, y])
    np.testing.assert_allclose(T[:3, :3], Rz @ Ry @ Rx, atol=1e-15)
    xyz, rpy = origin_to_xyz_rpy(T)
    np.testing.assert_allclose(xyz, [1, 2, 3])
    np.testing.assert_allclose(rpy, [r, p, y], atol=1e-14)
    rng = np.random.default_rng(8)
    for pitch in (np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, 0.0):
        T = xyz_rpy_to_origin(rng.normal(size=3), [rng.uniform(-3, 3), pitch, rng.uniform(-3, 3)])
        np.testing.assert_allclose(xyz_rpy_to_origin(*origin_to_xyz_rpy(T)), T, atol=1e-14)


def test_chain_joint_origins_reproduce_urdf_origins():
    chain = chain_from_urdf(ERD / "panda_description/urdf/panda.urdf", "panda_hand_tcp")
    origins = chain_joint_origins(chain)
    assert set(origins) == set(chain.joint_names) | {"panda_hand_tcp_joint"}
    robot = etree.parse(str(ERD / "panda_description/urdf/panda.urdf")).getroot()
    for j in robot.findall("joint"):
        if j.get("name") in origins:
            o = j.find("origin")
            ref = xyz_rpy_to_origin([float(t) for t in o.get("xyz").split()], [float(t) for t in o.get("rpy", "0 0 0").split()])
            np.testing.assert_allclose(origins[j.get("name")], ref, atol=1e-15)


def test_chain_joint_origins_refuses_tip_without_fixed_joint():
    chain = chain_from_urdf(ERD / "panda_description/urdf/panda.urdf", "panda_leftfinger", "panda_link0")
    chain_joint_origins(chain)  # unchanged tip: fine
    moved = replace_chain(chain, tip=xyz_rpy_to_origin([0, 0, 1e-3], [0, 0, 0]))
    with pytest.raises(UserError, match="panda_leftfinger"):
        chain_joint_origins(moved)


# ---------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------


def _urdf_with(joint_xml):
    return f"""<robot name="e"><link name="a"/><link name="b"/><link name="c"/>
    <joint name="ja" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
    {joint_xml}</robot>"""


@pytest.mark.parametrize(
    "joint_xml, tip, root, match",
    [
        ("", "nowhere", None, "unknown tip link 'nowhere'"),
        ("", "b", "nowhere", "unknown root link 'nowhere'"),
        ('<joint name="jc" type="revolute"><parent link="a"/><child link="c"/></joint>', "c", "b", "not below root"),
        ('<joint name="jc" type="floating"><parent link="b"/><child link="c"/></joint>', "c", None, "'floating'"),
        ('<joint name="jc" type="planar"><parent link="b"/><child link="c"/></joint>', "c", None, "'planar'"),
        ('<joint name="jc" type="revolute"><parent link="b"/><child link="c"/><mimic joint="ja"/></joint>', "c", None, "mimic"),
        ('<joint name="jc" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="0 0 0"/></joint>', "c", None, "zero <axis>"),
        ('<joint name="jc" type="revolute"><parent link="b"/><child link="c"/><origin xyz="1 2"/></joint>', "c", None, "3 finite numbers"),
        ('<joint name="jc" type="revolute"><parent link="b"/><child link="c"/><origin rpy="a b c"/></joint>', "c", None, "not numbers"),
        ("", "a", None, "no moving joint"),
    ],
)
def test_chain_from_urdf_errors(tmp_path, joint_xml, tip, root, match):
    path = tmp_path / "bad_robot.urdf"
    path.write_text(_urdf_with(joint_xml))
    with pytest.raises(UserError, match=match) as exc:
        chain_from_urdf(path, tip, root)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg
    with pytest.raises(UserError, match=match) as exc:  # same from an XML string
        chain_from_urdf(_urdf_with(joint_xml), tip, root)
    assert str(exc.value).startswith("<urdf string>: ")
    with pytest.raises(UserError, match=match) as exc:  # ... named by source=
        chain_from_urdf(path.read_text(), tip, root, source=path)
    assert str(exc.value).startswith(f"{path}: ")


def test_chain_from_urdf_malformed_and_missing_file(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(UserError, match="broken.urdf: malformed XML") as exc:
        chain_from_urdf(bad, "a")
    assert "\n" not in str(exc.value)
    with pytest.raises(UserError, match="missing.urdf: file not found"):
        chain_from_urdf(tmp_path / "missing.urdf", "a")
    with pytest.raises(UserError, match="malformed XML"):
        chain_from_urdf("<robot><link name='a'></robot>", "a")
    notrobot = tmp_path / "sdf.urdf"
    notrobot.write_text("<sdf/>")
    with pytest.raises(UserError, match="sdf.urdf: root element is <sdf>"):
        chain_from_urdf(notrobot, "a")


def test_fixed_joint_with_zero_axis_is_fine():
    # kinova has <axis xyz="0 0 0"/> on fixed joints: only moving joints need an axis
    chain = chain_from_urdf(_urdf_with('<joint name="jc" type="fixed"><parent link="b"/><child link="c"/><axis xyz="0 0 0"/></joint>'), "c")
    assert chain.joint_names == ("ja",) and chain.tip_joint == "jc"
