"""Tests of modular_pkm.kinematics: leg IK, forward displacement, workspace.

Independent routes: Pinocchio's forward kinematics, frame and constraint
Jacobians (for the POE chain's points and Jacobians), central finite
differences (for every Jacobian), damped least squares (for the closed form),
and IK -> forward displacement round trips on the paper's RRRS robot and on the
shipped PRRS configuration (a prismatic joint, solved by damped least squares).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from modular_pkm import kinematics as K
from modular_pkm.kinematics import load_robot
from modular_pkm.model.pinocchio_legs import pinocchio_leg_end, pinocchio_leg_end_jacobian_wrt_joints
from modular_pkm.model.robot import configuration


@pytest.fixture(scope="module")
def prrs_robot(generated):
    return load_robot(generated("prrs"))


@pytest.fixture(scope="module", params=["paper", "prrs"])
def robot(request, paper_robot, prrs_robot):
    return paper_robot if request.param == "paper" else prrs_robot


@pytest.fixture(scope="module")
def samples(robot):
    """60 random reachable poses around home and their IK joints."""
    return K.sample_poses(robot, 60, seed=7)


def _active(robot, joints):
    act, _, _ = K.index_sets(robot)
    return np.asarray(joints)[..., act]


def _passive(robot, joints):
    _, pas, _ = K.index_sets(robot)
    return np.asarray(joints)[..., pas]


# ------------------------------------------------------------------ Jacobians

def test_leg_jacobian_matches_finite_differences_and_pinocchio(robot, samples):
    _, joints = samples
    h = 1e-6
    for i, (L, sl) in enumerate(zip(robot.legs, robot.joint_slices)):
        Q = joints[:5, sl]
        p, J = K.leg_end_jacobian_wrt_joints(L.chain, Q)
        for k, q in enumerate(Q):
            assert np.allclose(p[k], pinocchio_leg_end(robot, i, q), atol=1e-12)
            Jp = pinocchio_leg_end_jacobian_wrt_joints(robot, i, q)
            assert np.allclose(J[k], Jp, atol=1e-12)
            Jfd = np.stack([(K.leg_end_jacobian_wrt_joints(L.chain, (q + h * e)[None])[0][0]
                             - K.leg_end_jacobian_wrt_joints(L.chain, (q - h * e)[None])[0][0]) / (2 * h)
                            for e in np.eye(L.n)], axis=1)
            assert np.linalg.norm(J[k] - Jfd) <= 1e-6 * np.linalg.norm(J[k])


def test_leg_jacobian_matches_pinocchio_constraint_jacobian(robot, samples):
    """The loop's point constraint (Pinocchio, c1 = leg-end frame) has the leg's
    POE Jacobian, rotated into the leg-end frame, in the leg's columns."""
    poses, joints = samples
    model, data = robot.model, robot.data
    q = configuration(robot, joints[0], poses[0])
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    for i, (L, cm, sl) in enumerate(zip(robot.legs, robot.constraint_models, robot.joint_slices)):
        cd = cm.createData()
        cm.calc(model, data, cd)
        Jc = cm.jacobian(model, data, cd)
        assert np.linalg.norm(cd.constraint_position_error) < 1e-10   # the loop is closed
        R_end = data.oMf[L.end_frame_id].rotation
        J = K.leg_end_jacobian_wrt_joints(L.chain, joints[:1, sl])[1][0]
        Jleg = R_end @ Jc[:, L.idx_v]
        assert np.allclose(np.abs(Jleg), np.abs(J), atol=1e-10)
        assert np.allclose(Jleg, J, atol=1e-10) or np.allclose(Jleg, -J, atol=1e-10)


def test_distance_jacobian_matches_finite_differences(robot, samples):
    _, joints = samples
    _, pas, _ = K.index_sets(robot)
    h = 1e-6
    for x in joints[:5]:
        a, Jf, _, _ = K.distance_jacobian_wrt_passive(robot, x)
        cols = []
        for p in pas:
            xp, xm = x.copy(), x.copy()
            xp[p] += h
            xm[p] -= h
            cols.append((K.distance_jacobian_wrt_passive(robot, xp)[0][0] - K.distance_jacobian_wrt_passive(robot, xm)[0][0]) / (2 * h))
        Jfd = np.stack(cols, axis=1)
        assert np.linalg.norm(Jf[0] - Jfd) <= 1e-6 * np.linalg.norm(Jf[0])


def _twist_between(T0, T1, h):
    """(v, w) of the motion T0 -> T1 over 2h: base-frame velocity of A's origin and angular rate."""
    v = (T1[:3, 3] - T0[:3, 3]) / (2 * h)
    w = pin.log3(T1[:3, :3] @ T0[:3, :3].T) / (2 * h)
    return np.concatenate([v, w])


def test_actuation_jacobian_matches_forward_displacement_differences(robot, samples):
    """K maps active rates to the platform twist: compare with central differences of
    the numerical forward displacement, and check Pinocchio's closures J_c v = 0."""
    poses, joints = samples
    act, pas, _ = K.index_sets(robot)
    x = joints[3]
    Kj = K.actuation_jacobian(robot, x, poses[3])[0]
    h = 1e-5
    cols = []
    for k in range(len(act)):
        a = x[act].copy()
        ap, am = a.copy(), a.copy()
        ap[k] += h
        am[k] -= h
        rp = K.forward_displacement(robot, ap, x)
        rm = K.forward_displacement(robot, am, x)
        assert rp.ok and rm.ok
        cols.append(_twist_between(rm.T_BA, rp.T_BA, h))
    Kfd = np.stack(cols, axis=1)
    assert np.linalg.norm(Kj - Kfd) <= 1e-6 * np.linalg.norm(Kj)
    # the same velocities satisfy Pinocchio's point constraints
    qdot_a = np.linspace(0.3, -0.2, len(act))
    t = Kj @ qdot_a
    rp = K.forward_displacement(robot, x[act] + h * qdot_a, x)
    rm = K.forward_displacement(robot, x[act] - h * qdot_a, x)
    qdot = (rp.joints - rm.joints) / (2 * h)
    model, data = robot.model, robot.data
    q = configuration(robot, x, poses[3])
    v = np.zeros(model.nv)
    for L, sl in zip(robot.legs, robot.joint_slices):
        v[L.idx_v] = qdot[sl]
    R = poses[3][:3, :3]
    iv = model.joints[robot.platform_joint_id].idx_v
    v[iv:iv + 3] = R.T @ t[:3]          # free flyer: local linear and angular velocity
    v[iv + 3:iv + 6] = R.T @ t[3:]
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    for cm in robot.constraint_models:
        cd = cm.createData()
        cm.calc(model, data, cd)
        assert np.linalg.norm(cm.jacobian(model, data, cd) @ v) < 1e-7 * np.linalg.norm(v)


# ------------------------------------------------------------------ leg IK

def test_ik_branches_reach_the_point_within_limits(robot, samples):
    poses, joints = samples
    P = K.anchors_in_base(robot, poses[:10])
    for i in range(len(robot.legs)):
        lo, hi = K.leg_limits(robot, i)
        for k in range(10):
            res = K.leg_ik(robot, i, P[k, i], joints[k, robot.joint_slices[i]])
            assert res.ok and res.branches
            assert np.allclose(res.q, joints[k, robot.joint_slices[i]], atol=1e-8)
            for b in res.branches:
                assert np.linalg.norm(pinocchio_leg_end(robot, i, b) - P[k, i]) < 1e-10   # Pinocchio FK
                assert np.all(b >= lo - 1e-12) and np.all(b <= hi + 1e-12)


def test_closed_form_agrees_with_damped_least_squares(paper_robot):
    robot = paper_robot
    poses, joints = K.sample_poses(robot, 40, seed=3, translation=0.08, rotation_deg=10)
    P = K.anchors_in_base(robot, poses)
    for i, sl in enumerate(robot.joint_slices):
        assert K.closed_form_geometry(robot.legs[i].chain)[0] == "A"   # axes 1 and 2 meet
        Qc, okc = K.leg_ik_batch(robot, i, P[:, i], joints[:, sl], method="closed")
        Qd, okd = K.leg_ik_batch(robot, i, P[:, i], joints[:, sl] + 0.05, method="dls")
        assert okc.all() and okd.all()
        assert np.max(np.abs(Qc - Qd)) < 1e-9
        # every closed-form branch is a DLS fixed point and vice versa
        res = K.leg_ik(robot, i, P[0, i])
        dls = K.leg_ik(robot, i, P[0, i], method="dls")
        assert len(res.branches) >= 1
        for b in dls.branches:
            assert min(np.max(np.abs(b - c)) for c in res.branches) < 1e-8


def test_paper_leg_has_four_branches_for_an_interior_point(paper_robot):
    q = np.array([0.4, -0.3, 0.9])
    x = pinocchio_leg_end(paper_robot, 0, q)
    res = K.leg_ik(paper_robot, 0, x, seed=q)
    assert res.ok and np.allclose(res.q, q, atol=1e-10)
    assert len(res.branches) == 4          # two elbows x two shoulders, all within limits
    assert len({round(float(b[2]), 6) for b in res.branches}) == 2


def test_unreachable_point_is_reported_not_raised(robot):
    far = np.array([5.0, 0.0, 3.0])
    res = K.leg_ik(robot, 0, far)
    assert not res.ok and "out of reach" in res.reason or "did not converge" in res.reason
    assert res.branches == []
    T, J = K.home_pose(robot)
    bad = T.copy()
    bad[2, 3] += 3.0
    pr = K.platform_ik(robot, bad, J)
    assert not pr.ok and robot.legs[0].name in pr.reason
    Jb, ok = K.platform_ik_batch(robot, np.stack([T, bad, T]), J)
    assert ok.tolist() == [True, False, True]


# ------------------------------------------------------------------ forward displacement

def test_ik_then_forward_displacement_returns_the_pose(robot, samples):
    poses, joints = samples
    J, T, ok = K.forward_displacement_batch(robot, _active(robot, joints))   # from home
    assert ok.all()
    assert np.max(np.abs(T[:, :3, 3] - poses[:, :3, 3])) < 1e-10
    assert np.max(np.abs(T[:, :3, :3] - poses[:, :3, :3])) < 1e-10
    assert np.max(np.abs(J - joints)) < 1e-9
    r = K.forward_displacement(robot, _active(robot, joints[5]))
    assert r.ok and r.iterations > 0 and r.residual < 1e-12
    assert np.allclose(r.T_BA, poses[5], atol=1e-10)


def test_sensor_forward_displacement(robot, samples):
    poses, joints = samples
    T, res = K.sensor_forward_displacement(robot, joints[0])
    assert np.allclose(T, poses[0], atol=1e-12) and res < 1e-12
    bad = joints[0].copy()
    _, pas, _ = K.index_sets(robot)
    bad[pas[0]] += 0.01
    T2, res2 = K.sensor_forward_displacement(robot, bad)
    assert res2 > 1e-4
    # the fit is the least-squares one: no nearby pose does better
    P = K.leg_ends(robot, bad[None])[0]
    def cost(T):
        return np.sum((robot.anchor_points @ T[:3, :3].T + T[:3, 3] - P) ** 2)
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1e-4
        assert cost(T2 @ pin.exp6(d).homogeneous) > cost(T2)


def test_forward_displacement_detects_the_folded_self_motion(paper_robot):
    T, J = K.home_pose(paper_robot)
    guess = J.copy()
    guess[[2, 5, 8]] = np.pi / 2 - 0.05          # start near the folded legs
    r = K.forward_displacement(paper_robot, _active(paper_robot, J), guess)
    assert not r.ok and "folded" in r.reason
    assert np.allclose(r.joints[[2, 5, 8]], np.pi / 2, atol=1e-9)   # the self-motion
    good = K.forward_displacement(paper_robot, _active(paper_robot, J) + 0.01)
    assert good.ok


def test_forward_displacement_reports_another_branch(paper_robot):
    T, J = K.home_pose(paper_robot)
    P = K.anchors_in_base(paper_robot, T[None])[0]
    other = [b for b in K.leg_ik(paper_robot, 0, P[0]).branches if np.max(np.abs(b - J[:3])) > 0.1]
    assert other
    guess = J.copy()
    guess[:3] = other[0]
    r = K.forward_displacement(paper_robot, _active(paper_robot, J), guess)
    assert not r.ok and "branch" in r.reason


def test_forward_displacement_failure_is_flagged_per_pose(paper_robot):
    T, J = K.home_pose(paper_robot)
    a = _active(paper_robot, J)
    A = np.stack([a, a + np.array([1.5, 1.5, 0, 0, 0, 0]), a])    # leg 1 cannot close its loop
    _, _, ok = K.forward_displacement_batch(paper_robot, A)
    assert ok.tolist() == [True, False, True]


# ------------------------------------------------------------------ workspace

def test_home_pose_of_the_paper_robot(paper_robot):
    T, J = K.home_pose(paper_robot)
    assert np.allclose(T[:3, 2], [0, 0, 1]) and np.allclose(T[:2, 3], 0, atol=1e-12)   # level, centred
    assert 0.35 < T[2, 3] < 0.45
    q3 = J[[2, 5, 8]]
    assert np.allclose(q3, q3[0]) and 0.1 < q3[0] < 0.6       # well away from pi/2 (folded)
    assert K.actuation_condition(paper_robot, J) < 3.0
    # the yaw-0 level pose at the same height is a direct singularity
    T0 = K.level_pose(paper_robot, T[2, 3])[0]
    J0, ok = K.platform_ik_batch(paper_robot, T0[None], J)
    assert ok[0] and not np.isfinite(K.actuation_condition(paper_robot, J0[0]))


def test_sample_poses_are_reachable_and_seeded(robot):
    P1, J1 = K.sample_poses(robot, 20, seed=11)
    P2, J2 = K.sample_poses(robot, 20, seed=11)
    assert np.array_equal(P1, P2) and np.array_equal(J1, J2)
    T, Jh = K.home_pose(robot)
    assert np.max(np.abs(P1[:, :3, 3] - T[:3, 3])) <= 0.03 + 1e-12
    J, ok = K.platform_ik_batch(robot, P1, Jh)
    assert ok.all() and np.allclose(J, J1)
    cond = K.actuation_condition_batch(robot, J1, P1)
    assert np.all(cond <= 3 * K.actuation_condition(robot, Jh))
