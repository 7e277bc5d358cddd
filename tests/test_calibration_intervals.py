"""Intervals that cover: the MAP fit's posterior and sandwich covariances, per-pose prediction
std of passive joints and distances, and validate's 95 % intervals (issue 21)."""
from __future__ import annotations

import numpy as np
import pytest

import modular_pkm as mp
from modular_pkm.calibration.error_model import leg_end_distances
from modular_pkm.calibration.uncertainty import passive_prediction_std, prediction_rows
from modular_pkm.experiment.validation import predict_passive

N_FIT, N_HELD, DRAWS, SIGMA = 50, 15, 8, 1e-4


@pytest.fixture(scope="module")
def draws(paper_robot):
    """A few calibrations of the same robot from independently noisy readings, and the truth."""
    sim = mp.simulate(paper_robot, N_FIT + N_HELD, seed=11)
    clean = sim.readings
    rng = np.random.default_rng(3)
    results = [mp.calibrate(paper_robot, clean[:N_FIT] + rng.normal(0.0, SIGMA, (N_FIT, clean.shape[1])))
               for _ in range(DRAWS)]
    return sim, clean, results


def test_sandwich_matches_the_scatter_of_repeated_fits(draws, paper_robot):
    """The sandwich covariance is how the estimate scatters over repeated readings: the held-out
    distances the fits predict scatter around their mean by about the sandwich std (few draws:
    loosely), the posterior is wider, and the sandwich sits inside it (H^-1 - sandwich = H^-1 Hp H^-1 >= 0)."""
    sim, clean, results = draws
    held = clean[N_FIT:]
    Qs = [held[:, sl] for sl in paper_robot.kin.joint_slices]
    pred = np.array([r.distances[None] - leg_end_distances(r.model.chains, Qs) for r in results])   # (draws, m, k)
    A, Jq = prediction_rows(results[0].model.chains, Qs)
    s_sand = np.sqrt(np.einsum("mkn,nj,mkj->mk", A, results[0].fit.covariance_sandwich, A))
    s_post = np.sqrt(np.einsum("mkn,nj,mkj->mk", A, results[0].fit.covariance, A))
    ratio = float(np.sqrt(np.mean(pred.std(axis=0, ddof=1) ** 2 / s_sand ** 2)))
    assert 0.7 < ratio < 1.4, ratio
    assert np.all(s_post >= s_sand * (1 - 1e-9))
    gap = results[0].fit.covariance - results[0].fit.covariance_sandwich
    assert np.linalg.eigvalsh(0.5 * (gap + gap.T)).min() > -1e-12 * np.abs(gap).max()


def test_held_out_passive_errors_fall_in_their_intervals(draws, paper_robot):
    """Against the noise-free truth, the calibrated passive predictions of held-out poses are
    within 1.96 std of the recommended covariance about 95 % of the time (8 x 15 x 3 errors)."""
    sim, clean, results = draws
    held = clean[N_FIT:]
    Qs = [held[:, sl] for sl in paper_robot.kin.joint_slices]
    passive = ~paper_robot.kin.active_mask
    inside = []
    for r in results:
        assert r.uncertainty.recommended == "posterior"
        v = predict_passive(r.model, held)
        A, Jq = prediction_rows(r.model.chains, Qs)
        std, _ = passive_prediction_std(A, Jq, passive, r.uncertainty.covariance_recommended, 0.0)
        inside.append(np.abs(v.errors[v.ok]) <= 1.96 * std[v.ok])
    coverage = float(np.mean(np.concatenate(inside)))
    assert 0.85 <= coverage <= 1.0, coverage


def test_validate_says_which_errors_are_inside(paper_robot, draws):
    """result.validate: noisy held-out readings, each error with its interval (noise included);
    a robot whose readings were shifted by 20 mrad on one passive joint has that joint outside."""
    sim, clean, results = draws
    noisy = clean[N_FIT:] + np.random.default_rng(8).normal(0.0, SIGMA, clean[N_FIT:].shape)
    v = results[0].validate(noisy)
    assert v.std.shape == v.errors.shape == (N_HELD, 3)
    assert v.coverage >= 0.8
    # the noise the std includes: it exceeds the model-only std
    Qs = [noisy[:, sl] for sl in paper_robot.kin.joint_slices]
    A, Jq = prediction_rows(results[0].model.chains, Qs)
    model_only, _ = passive_prediction_std(A, Jq, ~paper_robot.kin.active_mask,
                                           results[0].uncertainty.covariance_recommended, 0.0)
    assert np.all(v.std > model_only)
    shifted = noisy.copy()
    shifted[:, 2] += 0.02                       # leg1's elbow (passive) read 20 mrad off
    w = results[0].validate(shifted)
    assert not w.within[:, 0].any() and w.within[:, 1:].mean() >= 0.8


def test_the_report_carries_both_covariances_and_the_held_out_intervals(paper_robot):
    sim = mp.simulate(paper_robot, 60, seed=12, noise=1e-4)
    res = mp.calibrate(paper_robot, sim.readings, holdout=10)
    u = res.report["uncertainty"]
    assert u["recommended"] == "posterior" and "sandwich" in u["note"]
    assert np.all(np.array(u["parameter_std_sandwich"]) <= np.array(u["parameter_std"]) * (1 + 1e-9))
    assert np.array(u["pose_passive_std"]).shape == (50, 3) and np.array(u["pose_distance_std_m"]).shape == (50, 3)
    h = res.report["heldout_passive_rms_rad"]
    assert np.array(h["std"]).shape == (10, 3) and 0.7 <= h["coverage_95"] <= 1.0


def test_poses_toward_a_passive_singularity_are_refused_not_answered_on_another_branch(paper_robot):
    """Active joints on a ray from home into the folded self-motion (every actuator +1.5 rad):
    validate either predicts a pose as a fine-stepped sweep along the ray does (the working
    mode's branch, an independent route) or refuses it; near the fold it refuses, and its
    intervals grow as the passive Jacobian degenerates before that."""
    from modular_pkm.kinematics import forward_displacement

    kin = paper_robot.kin
    act = kin.active_mask
    home = kin.mode.home_joints
    ts = np.linspace(0.0, 1.5, 16)
    truth, guess, reached = [], home, []
    for t in np.linspace(0.0, 1.5, 301):                       # the sweep: 5 mrad steps
        fd = forward_displacement(paper_robot, home[act] + t, guess)
        if not fd.ok:
            break
        guess = fd.joints
        if np.any(np.isclose(t, ts)):
            truth.append(fd.joints)
            reached.append(t)
    M = np.tile(home, (len(ts), 1))
    M[:, act] += ts[:, None]
    M[:len(truth), ~act] = np.array(truth)[:, ~act]            # passive "readings" where the branch exists
    v = predict_passive(paper_robot, M)
    assert len(truth) < len(ts) and not v.ok[-1]                # the fold is reached and refused
    assert np.all(np.abs(v.errors[:len(truth)][v.ok[:len(truth)]]) < 1e-8)
    A, Jq = prediction_rows(kin.chains, [M[:len(truth), sl] for sl in kin.joint_slices])
    _, std = passive_prediction_std(A, Jq, ~act, np.zeros((66, 66)), 1e-4)
    assert std[-1].max() > 3 * std[0].max()
