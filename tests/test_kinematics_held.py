"""The batched fast paths of modular_pkm.kinematics checked against the general routes.

* held legs (:mod:`modular_pkm.kinematics.held`) against the full-chain POE
  points and Jacobians (``leg_end_jacobian_wrt_joints``), for every choice of passive
  joint on every shipped leg kind (revolute and prismatic, first, middle, last);
* the 3x3 helpers against numpy.linalg;
* the closed-form three-point platform fit against the SVD (Kabsch) fit, with
  noise large enough to need the mirrored side;
* the batch IK, which checks only the branch nearest the seed, against the
  single-point IK, which lists and checks every branch;
* the forward displacement from one broadcast guess against one guess per row.
"""
from __future__ import annotations

import numpy as np
import pytest

from modular_pkm import kinematics as K
from modular_pkm.kinematics import forward, held, load_robot, vec3


@pytest.fixture(scope="module", params=["paper_rrrs", "prrs", "rrrs_roll"])
def any_robot(request, generated):
    return load_robot(generated(request.param))


def _random_joints(robot, leg, m, seed):
    lo, hi = K.leg_limits(robot, leg)
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    return lo + np.random.default_rng(seed).random((m, lo.size)) * (hi - lo)


def test_held_leg_matches_the_full_chain_for_every_passive_joint(any_robot):
    for leg, L in enumerate(any_robot.legs):
        Q = _random_joints(any_robot, leg, 40, seed=leg)
        p_ref, J_ref = K.leg_end_jacobian_wrt_joints(L.chain, Q)
        for j in range(L.n):
            H = held.hold_actives(L.chain, [j], np.where(np.arange(L.n) == j, 9.9, Q))  # column j ignored
            assert H.circle is not None                   # one passive joint: the circle / line
            p, J = H.jacobian(Q[:, j:j + 1])
            np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-13)
            np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
            p1, dp = H.end(Q[:, j:j + 1])
            np.testing.assert_allclose(p1, p_ref, rtol=0, atol=1e-13)
            np.testing.assert_allclose(dp, J_ref[:, :, j:j + 1], rtol=0, atol=1e-12)
            sub = H.take(np.arange(0, 40, 3))
            np.testing.assert_allclose(sub.end(Q[::3, j:j + 1])[0], p_ref[::3], rtol=0, atol=1e-13)
            np.testing.assert_allclose(sub.end(Q[::3, j:j + 1])[1], J_ref[::3, :, j:j + 1], rtol=0, atol=1e-12)


def test_held_chain_with_two_passive_joints_matches_the_full_chain(any_robot):
    L = any_robot.legs[0]
    Q = _random_joints(any_robot, 0, 30, seed=5)
    H = held.hold_actives(L.chain, [0, 2], Q)
    assert H.circle is None and H.exps is not None
    p_ref, J_ref = K.leg_end_jacobian_wrt_joints(L.chain, Q)
    p, dp = H.end(Q[:, [0, 2]])
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(dp, J_ref[:, :, [0, 2]], rtol=0, atol=1e-12)
    sub = H.take(np.arange(0, 30, 4))
    np.testing.assert_allclose(sub.end(Q[::4][:, [0, 2]])[1], J_ref[::4][:, :, [0, 2]], rtol=0, atol=1e-12)


def test_three_by_three_helpers_match_numpy():
    rng = np.random.default_rng(3)
    J, e = rng.normal(size=(200, 3, 3)), rng.normal(size=(200, 3))
    np.testing.assert_allclose(vec3.det3(J), np.linalg.det(J), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(vec3.solve3(J, e), np.linalg.solve(J, e[..., None])[..., 0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(vec3.solve3(np.diag([2.0, 4.0, 8.0])[None], np.array([[2.0, 4.0, 8.0]])), [[1, 1, 1]])
    assert not np.isfinite(vec3.solve3(np.ones((1, 3, 3)), np.ones((1, 3)))).all()
    np.testing.assert_allclose(vec3.cross(J[:, 0], J[:, 1]), np.cross(J[:, 0], J[:, 1]), atol=1e-15)
    x = rng.normal(size=(200, 3))
    np.testing.assert_allclose(vec3.matvec(J, x), np.einsum("mij,mj->mi", J, x), atol=1e-14)
    np.testing.assert_allclose(vec3.vecmat(x, J), np.einsum("mi,mij->mj", x, J), atol=1e-14)


@pytest.mark.parametrize("noise", [0.0, 1e-4, 0.05, 0.5])
def test_three_point_fit_equals_the_svd_fit(paper_robot, noise):
    A = paper_robot.anchor_points
    rng = np.random.default_rng(11)
    R = K.rotvec_to_matrix(rng.normal(0, 2.0, (500, 3)))
    P = np.einsum("mij,kj->mki", R, A) + rng.normal(0, 1.0, (500, 1, 3)) + rng.normal(0, noise, (500, 3, 3))
    T, rms = K.fit_platform(A, P)
    ca, cp = A.mean(axis=0), P.mean(axis=1)
    R_svd = forward._kabsch(A - ca, P - cp[:, None, :])
    np.testing.assert_allclose(T[:, :3, :3], R_svd, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.linalg.det(T[:, :3, :3]), 1.0, atol=1e-12)
    if noise == 0.0:
        np.testing.assert_allclose(T[:, :3, :3], R, rtol=0, atol=1e-12)
        assert rms.max() < 1e-12


def test_three_point_fit_falls_back_to_the_svd_for_collinear_points(paper_robot):
    A = paper_robot.anchor_points
    P = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    _, good = forward._fit_rotation_three(A - A.mean(axis=0), P - P.mean(axis=1)[:, None])
    assert not good.any()
    T, _ = K.fit_platform(A, P)
    R_svd = forward._kabsch(A - A.mean(axis=0), P - P.mean(axis=1)[:, None])
    np.testing.assert_allclose(T[0, :3, :3], R_svd[0], atol=1e-12)


def test_batch_ik_picks_the_branch_the_single_point_ik_picks(paper_robot):
    """leg_ik lists every checked branch and takes the one nearest the seed; the batch IK
    checks only the nearest (and the next where that fails): same answer."""
    T0, J0 = K.home_pose(paper_robot)
    rng = np.random.default_rng(2)
    poses = np.broadcast_to(T0, (40, 4, 4)).copy()
    poses[:, :3, 3] += rng.uniform(-0.05, 0.05, (40, 3))
    P = K.anchors_in_base(paper_robot, poses)
    for leg, sl in enumerate(paper_robot.joint_slices):
        seeds = rng.uniform(-2.5, 2.5, (40, 3))
        Q, ok = K.leg_ik_batch(paper_robot, leg, P[:, leg], seeds)
        for k in range(40):
            single = K.leg_ik(paper_robot, leg, P[k, leg], seeds[k])
            assert ok[k] == single.ok
            if ok[k]:
                np.testing.assert_allclose(Q[k], single.q, rtol=0, atol=1e-9)
    assert ok.any()


def test_forward_displacement_one_guess_equals_a_guess_per_row(paper_robot):
    T0, J0 = K.home_pose(paper_robot)
    _, joints = K.sample_poses(paper_robot, 30, seed=4, home=(T0, J0))
    act, _, _ = K.index_sets(paper_robot)
    X1, T1, ok1 = K.forward_displacement_batch(paper_robot, joints[:, act], J0)
    Xm, Tm, okm = K.forward_displacement_batch(paper_robot, joints[:, act], np.tile(J0, (30, 1)))
    assert ok1.all() and (ok1 == okm).all()
    np.testing.assert_allclose(X1, Xm, rtol=0, atol=1e-15)
    np.testing.assert_allclose(X1, joints, rtol=0, atol=1e-10)


def test_leg_branches_batch_lists_what_leg_ik_lists(any_robot):
    """search_home lists every yaw's branches in one batch: the same lists as one leg_ik per point."""
    from modular_pkm.kinematics.ik import leg_branches_batch

    T0, _ = K.home_pose(any_robot)
    rng = np.random.default_rng(8)
    poses = np.broadcast_to(T0, (6, 4, 4)).copy()
    poses[:, :3, 3] += rng.uniform(-0.04, 0.04, (6, 3))
    P = K.anchors_in_base(any_robot, poses)
    for leg in range(len(any_robot.legs)):
        batch = leg_branches_batch(any_robot, leg, P[:, leg])
        for k in range(6):
            single = K.leg_ik(any_robot, leg, P[k, leg]).branches
            assert len(batch[k]) == len(single) >= 1
            for a, b in zip(batch[k], single):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
