"""Tests of modular_pkm.calibration.batch (all legs at once) and the fast kernels of the fit.

Independent routes: the leg ends by poe.chain_points leg by leg; every Jacobian against
central finite differences of leg_end_distances / chain_points with the corrections applied
frame by frame through pinocchio.exp6; the closed-form 3x3 whitening against numpy's
Cholesky and inverse; the tree QR against numpy's QR; the batched joint exponentials
against pinocchio.exp6.  Legs of different joint counts (padded) are covered by a robot
whose first leg gets an extra joint.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from modular_pkm import calibration as cal
from modular_pkm.calibration import batch as legs
from modular_pkm.calibration import identification, noise
from modular_pkm.kinematics.legs import jacobian_wrt_joints_from_frames, leg_end_jacobian_wrt_joints, leg_ends_from_frames
from modular_pkm.model import poe


def _with_extra_joint(chain: poe.Chain) -> poe.Chain:
    """The chain with a revolute joint (axis y, 5 cm along x) inserted after its first joint."""
    extra = np.eye(4)
    extra[:3, 3] = (0.05, 0.0, 0.0)
    return poe.Chain(root=chain.root, tip_link=chain.tip_link,
                     joint_names=(chain.joint_names[0], "extra", *chain.joint_names[1:]),
                     joint_types=(chain.joint_types[0], "revolute", *chain.joint_types[1:]),
                     frames=np.concatenate([chain.frames[:1], extra[None], chain.frames[1:]]),
                     twists=np.concatenate([chain.twists[:1], [[0, 0, 0, 0, 1, 0]], chain.twists[1:]]),
                     tip=chain.tip)


@pytest.fixture(scope="module", params=["equal", "padded"])
def legs_and_readings(request, paper_robot):
    rng = np.random.default_rng(3)
    chains = [leg.chain for leg in paper_robot.legs]
    if request.param == "padded":
        chains = [_with_extra_joint(chains[0])] + chains[1:]
    Qs = [rng.uniform(-1.0, 1.0, (7, c.n)) for c in chains]
    return chains, Qs


def _corrected_points(chains, Qs, x, layout):
    """Leg ends after the correction x, applied frame by frame with pinocchio.exp6 (eq. 30)."""
    out = []
    for i, c in enumerate(chains):
        xi = x[layout.leg_slice(i)]
        frames = np.array([pin.exp6(xi[6 * j:6 * j + 6]).homogeneous @ c.frames[j] for j in range(c.n)])
        tip = c.tip.copy()
        tip[:3, 3] += xi[6 * c.n:]
        out.append(poe.chain_points(poe.replace_chain(c, frames=frames, tip=tip), Qs[i]))
    return out


def test_leg_ends_match_chain_points(legs_and_readings):
    chains, Qs = legs_and_readings
    model, motion = legs.leg_arrays(chains, np.zeros(3)), legs.joint_motion(chains, Qs)
    P = legs.leg_ends_by_leg(model, motion)
    P2 = leg_ends_from_frames(legs.leg_frames(model, motion)[-1], model.tips[:, None, :])
    for i, (c, Q) in enumerate(zip(chains, Qs)):
        assert np.allclose(P[i], poe.chain_points(c, Q), atol=1e-14)
        assert np.allclose(P2[i], poe.chain_points(c, Q), atol=1e-14)
    assert np.allclose(legs.pair_distances(P), cal.leg_end_distances(chains, Qs), atol=1e-14)


def test_distance_and_leg_jacobians_match_finite_differences(legs_and_readings):
    chains, Qs = legs_and_readings
    layout = cal.ParameterLayout(tuple(c.n for c in chains))
    d, Jd, Jq = cal.distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    assert np.allclose(d, cal.leg_end_distances(chains, Qs), atol=1e-14)
    assert Jd.shape == (7, 3, layout.n_frame) and Jq.shape == (7, 3, sum(c.n for c in chains))
    h = 1e-6
    for col in range(layout.n_frame):
        x = np.zeros(layout.n)
        x[col] = h
        plus, minus = _corrected_points(chains, Qs, x, layout), _corrected_points(chains, Qs, -x, layout)
        dd = [np.linalg.norm(plus[k] - plus[i], axis=1) - np.linalg.norm(minus[k] - minus[i], axis=1)
              for i, k in ((0, 1), (1, 2), (2, 0))]
        assert np.allclose(Jd[:, :, col], np.stack(dd, axis=1) / (2 * h), atol=1e-8), col
        leg = next(i for i in range(3) if layout.leg_slice(i).start <= col < layout.leg_slice(i).stop)
        _, J = cal.leg_end_jacobian_wrt_parameters(chains[leg], Qs[leg])
        assert np.allclose(J[:, :, col - layout.leg_slice(leg).start], (plus[leg] - minus[leg]) / (2 * h), atol=1e-8)
    M = np.concatenate(Qs, axis=1)
    cuts = np.cumsum([0] + [c.n for c in chains])
    for j in range(M.shape[1]):
        dM = np.zeros_like(M)
        dM[:, j] = h
        split = [lambda A, a=a, b=b: A[:, a:b] for a, b in zip(cuts[:-1], cuts[1:])]
        plus = cal.leg_end_distances(chains, [s(M + dM) for s in split])
        minus = cal.leg_end_distances(chains, [s(M - dM) for s in split])
        assert np.allclose(Jq[:, :, j], (plus - minus) / (2 * h), atol=1e-8), j


def test_stacked_leg_jacobians_are_the_per_chain_ones(legs_and_readings):
    chains, Qs = legs_and_readings
    model, motion = legs.leg_arrays(chains, np.zeros(3)), legs.joint_motion(chains, Qs)
    T = legs.leg_frames(model, motion)
    P, J = legs.leg_end_jacobians_wrt_parameters(T, model)
    # the joint Jacobians of the distance rows come from the same padded frames
    Jq = jacobian_wrt_joints_from_frames(T[1:], motion.twists[:, :, None, :], P)
    for i, (c, Q) in enumerate(zip(chains, Qs)):
        p, Ji = cal.leg_end_jacobian_wrt_parameters(c, Q)
        assert np.array_equal(legs.per_leg(J, motion.joints)[i], Ji) and np.array_equal(P[i], p)
        _, Jqi = leg_end_jacobian_wrt_joints(c, Q)
        assert np.allclose(Jq[i][..., :c.n], Jqi, atol=1e-15) and not Jq[i][..., c.n:].any()


def test_corrected_matches_frame_by_frame_exp6(legs_and_readings):
    chains, Qs = legs_and_readings
    layout = cal.ParameterLayout(tuple(c.n for c in chains))
    x = np.random.default_rng(5).normal(0.0, 0.05, layout.n)
    new, a = cal.apply_correction(chains, np.ones(3), x, layout)
    assert np.allclose(a, 1.0 + x[layout.distance_slice])
    for P, c, Q in zip(_corrected_points(chains, Qs, x, layout), new, Qs):
        assert np.allclose(P, poe.chain_points(c, Q), atol=1e-14)


def test_twist_exp_batch_of_many_twists_is_pinocchio_exp6():
    rng = np.random.default_rng(1)
    twists = np.concatenate([np.c_[np.zeros((3, 3)), rng.normal(size=(3, 3))],          # revolute, any |w|
                             np.c_[rng.normal(size=(2, 3)), np.zeros((2, 3))],          # prismatic
                             rng.normal(size=(2, 6))])                                  # with pitch
    Q = rng.uniform(-3.0, 3.0, (len(twists), 4))
    E = poe.twist_exp_batch(twists, Q)
    assert E.shape == (len(twists), 4, 4, 4)
    for i, s in enumerate(twists):
        for k, q in enumerate(Q[i]):
            assert np.allclose(E[i, k], pin.exp6(s * q).homogeneous, atol=1e-13)
        assert np.array_equal(E[i], poe.twist_exp_batch(s, Q[i]))


def test_joint_exp_terms_sum_to_pinocchio_exp6():
    """exp(s^ q) = I + sum_t c_t K_t, the form leg_frames and leg_ends_by_leg use."""
    rng = np.random.default_rng(7)
    twists = [np.r_[0, 0, 0, rng.normal(size=3)], np.r_[rng.normal(size=3), 0, 0, 0], rng.normal(size=6)]
    q = rng.uniform(-3.0, 3.0, 5)
    for s in twists:
        E = np.eye(4) + sum(c[:, None, None] * K for c, K in poe.joint_exp_terms(s, q))
        for k in range(len(q)):
            assert np.allclose(E[k], pin.exp6(s * q[k]).homogeneous, atol=1e-13)


def test_closed_form_whitening_is_the_inverse_cholesky_factor():
    rng = np.random.default_rng(2)
    Jq = rng.normal(size=(40, 3, 9))
    Jq[0] = 0.0                                   # a pose that does not move: still finite
    W = noise.whitening(Jq)
    S = Jq @ Jq.transpose(0, 2, 1) + 1e-18 * np.eye(3)
    assert np.all(np.isfinite(W))
    assert np.allclose(W, np.linalg.inv(np.linalg.cholesky(S)), rtol=1e-12, atol=0)
    assert np.allclose(W[1:] @ S[1:] @ W[1:].transpose(0, 2, 1), np.eye(3), atol=1e-12)


def test_column_medians_are_numpy_medians():
    X = np.random.default_rng(4).normal(size=(11, 3))
    assert np.allclose(noise.column_medians(X), np.median(X, axis=0))
    assert np.allclose(noise.column_medians(X[:10]), np.median(X[:10], axis=0))
    assert noise.median(X) == pytest.approx(float(np.median(X)))


def test_tree_qr_has_the_same_r_up_to_row_signs():
    rng = np.random.default_rng(6)
    A = rng.normal(size=(3000, 20))
    R = identification.tall_qr_r(A)
    assert R.shape == (20, 20) and np.allclose(np.abs(R), np.abs(np.linalg.qr(A, mode="r")), atol=1e-10)
    A[:, 5] = A[:, 3] - A[:, 4]                  # rank deficient, as the calibration's matrices are
    R = identification.tall_qr_r(A)
    assert np.allclose(R.T @ R, A.T @ A, rtol=1e-12, atol=1e-9)
    s, s0 = np.linalg.svd(R, compute_uv=False), np.linalg.svd(A, compute_uv=False)
    assert np.allclose(s, s0, atol=1e-10) and s[-1] < 1e-12 * s[0]


def test_linearisation_by_blocks_of_poses_is_the_whole(legs_and_readings, monkeypatch):
    from modular_pkm.calibration import fit

    chains, Qs = legs_and_readings
    model, motion = legs.leg_arrays(chains, np.ones(3)), legs.joint_motion(chains, Qs)
    whole, J = fit.linearise(model, motion, joints=True), fit.per_leg_jacobians_wrt_parameters(model, motion)
    monkeypatch.setattr(legs, "POSE_BLOCK", 3)                   # 7 poses: blocks of 3, 3, 1
    assert legs.pose_blocks(7) == [slice(0, 3), slice(3, 6), slice(6, 7)]
    for a, b in zip(whole, fit.linearise(model, motion, joints=True)):
        assert a.shape == b.shape and np.allclose(a, b, atol=1e-15)
    for a, b in zip(J, fit.per_leg_jacobians_wrt_parameters(model, motion)):
        assert a.shape == b.shape and np.allclose(a, b, atol=1e-15)
