"""A model that says when it does not fit (issue 21): the 'model' trust check on reading errors
calibration cannot absorb, per-joint noise, and the noise check's diagnosis."""
from __future__ import annotations

import numpy as np
import pytest

import modular_pkm as mp
from modular_pkm.support.errors import UserError

SIGMA = 1e-4


@pytest.fixture(scope="module")
def clean(paper_robot):
    return mp.simulate(paper_robot, 60, seed=1).readings


def _noisy(clean, seed=0, sigma=SIGMA):
    return clean + np.random.default_rng(seed).normal(0.0, sigma, clean.shape)


def _check(result, name):
    return next(c for c in result.trust_checks if c.name == name)


def test_a_correct_model_passes_the_model_check(paper_robot, clean):
    res = mp.calibrate(paper_robot, _noisy(clean))
    check = _check(res, "model")
    assert res.converged and check.ok and check.figures["tests"] > 100


def test_a_cyclic_encoder_error_is_named(paper_robot, clean):
    """0.1 deg, 100 cycles per turn (a 1:100 gear's motor-side error) on leg 2's first joint, the
    noise estimated: not converged, the joint and a cycle near 100 per turn named, its size about
    the 1.75 mrad put in."""
    R = _noisy(clean)
    R[:, 3] += np.deg2rad(0.1) * np.sin(100 * clean[:, 3] + 0.4)
    res = mp.calibrate(paper_robot, R)
    assert not res.converged and "model" in res.failed_checks
    top = _check(res, "model").figures["findings"][0]
    assert top["joint"] == "leg2_q1" and top["shape"].startswith("periodic-")
    assert 90 <= float(top["shape"].split("-")[1]) <= 110
    assert 0.5 < top["amplitude"] / np.deg2rad(0.1) < 1.5
    assert "leg2_q1" in res.reason


def test_a_deflection_growing_with_a_reading_is_named(paper_robot, clean):
    """A deflection of one joint growing with the square of its own reading (a spring loaded
    more the further it turns) is named as that joint's curvature."""
    R = _noisy(clean)
    c = clean[:, 4] - clean[:, 4].mean()
    R[:, 4] += 0.3 * c ** 2
    res = mp.calibrate(paper_robot, R)
    assert not res.converged
    top = _check(res, "model").figures["findings"][0]
    assert (top["joint"], top["shape"]) == ("leg2_q2", "curvature")


def test_passive_only_noise_is_not_called_degenerate(paper_robot, clean):
    """Noise on the passive joints only, stated as 1e-4 on every joint: the residual is below it,
    and the check says some joints are quieter than stated (not 'degenerate'); stated per kind,
    the fit passes with that noise."""
    act = paper_robot.kin.active_mask
    e = np.random.default_rng(2).normal(0.0, SIGMA, clean.shape)
    e[:, act] = 0.0
    R = clean + e
    res = mp.calibrate(paper_robot, R, noise=SIGMA)
    text = _check(res, "noise").text
    assert not res.converged and "less noisy than stated" in text and "degenerate" not in text
    assert "per kind" in text and "passive" in text
    ok = mp.calibrate(paper_robot, R, noise="active=1e-7,passive=1e-4")
    assert ok.converged and ok.noise == pytest.approx(SIGMA)
    assert ok.details["estimator"]["noise"]["per_joint"]["leg1_q3"] == pytest.approx(SIGMA)


def test_per_joint_noise_changes_the_whitening_as_stated(paper_robot, clean):
    """A joint 30x noisier than the others, stated so, weighs less: that fit passes every check;
    stated at the common value for every joint, most poses look like outliers."""
    e = np.random.default_rng(4).normal(0.0, SIGMA, clean.shape)
    e[:, 0] *= 30.0                             # leg1_q1 is 30x noisier
    R = clean + e
    stated = mp.calibrate(paper_robot, R, noise=f"{SIGMA},leg1_q1={30 * SIGMA}")
    assert stated.converged and _check(stated, "noise").ok
    common = mp.calibrate(paper_robot, R, noise=SIGMA)
    assert not common.converged and "outliers" in common.failed_checks


@pytest.mark.parametrize("spec, words", [("leg9_q1=1e-4", "unknown joint or kind"),
                                         ("active=1e-4", "no noise for leg1_q3"),
                                         ("passive=-1", "positive"), ("abc", "a reading noise in rad")])
def test_bad_noise_statements_are_user_errors(paper_robot, clean, spec, words):
    with pytest.raises(UserError, match=words):
        mp.calibrate(paper_robot, clean[:40], noise=spec)


def test_many_poses_are_checked_on_an_evenly_spaced_subset(paper_robot, clean, monkeypatch):
    """Beyond ADEQUACY_MAX_POSES the check tests an evenly spaced subset (bounded memory for a
    streamed fit): the cyclic error is still named, and the text says how many poses it saw."""
    from modular_pkm.calibration import trust

    monkeypatch.setattr(trust, "ADEQUACY_MAX_POSES", 45)
    R = _noisy(clean)
    R[:, 3] += np.deg2rad(0.1) * np.sin(100 * clean[:, 3] + 0.4)
    check = _check(mp.calibrate(paper_robot, R), "model")
    assert not check.ok and check.figures["findings"][0]["joint"] == "leg2_q1"
    assert "on 45 of 60 poses, evenly spaced" in check.text
    clean_check = _check(mp.calibrate(paper_robot, _noisy(clean)), "model")
    assert clean_check.ok and "on 45 of 60 poses" in clean_check.text


def _gauge(robot):
    from modular_pkm.calibration.identification import Gauge
    from modular_pkm.model.kinematic_model import anchor_distances

    a = anchor_distances(robot)
    return a, Gauge("perimeter", perimeter_m=float(a.sum()))


def _box_readings(robot, n, translation, rotation_deg):
    """Noise-free readings of the Table I actual robot at n poses of a box around home."""
    from modular_pkm.experiment.simulation import simulate_at
    from modular_pkm.kinematics import sample_poses

    _, J = sample_poses(robot, 2 * n, seed=1, translation=translation, rotation_deg=rotation_deg)
    R, ok = simulate_at(robot, J, seed=1)
    return R[ok][:n]


def test_the_gain_test_is_the_trend_and_a_zero_error_is_absorbed(paper_robot, clean):
    """A gain counted from the joint's zero is its trend plus a zero error: the geometry absorbs
    the zero error exactly (an offset leaves nothing), so the gain and the centred trend leave the
    same part; that part, computed to first order, matches the finite difference of the distances
    (the effect of the gain on the leg-end distances, taken out of the geometry's span)."""
    from modular_pkm.calibration.adequacy import _whitened, unabsorbed
    from modular_pkm.calibration.error_model import leg_end_distances

    a, gauge = _gauge(paper_robot)
    chains, slices = paper_robot.kin.chains, paper_robot.joint_slices
    Qs = [clean[:, sl] for sl in slices]
    q = clean[:, 0]
    E = np.zeros_like(clean)
    E[:, 0] = 1e-3
    assert unabsorbed(chains, a, Qs, gauge, E)[0] < 1e-7
    E[:, 0] = 0.01 * q
    left, chi2 = unabsorbed(chains, a, Qs, gauge, E)
    E[:, 0] = 0.01 * (q - q.mean())
    assert unabsorbed(chains, a, Qs, gauge, E)[1] == pytest.approx(chi2, rel=1e-6)
    _, U, cols = _whitened(chains, a, Qs, gauge)
    h = 1e-3                                         # a 0.1 % gain, finite difference of the distances
    G = clean.copy()
    G[:, 0] *= 1 + h
    dd = leg_end_distances(chains, [G[:, sl] for sl in slices]) - leg_end_distances(chains, Qs)
    from modular_pkm.calibration import noise as nz
    from modular_pkm.calibration.uncertainty import prediction_rows

    W = nz.whitening(prediction_rows(chains, Qs)[1], None)
    e = (W @ dd[..., None])[..., 0].reshape(-1) * (0.01 / h)
    fd = e - U @ (U.T @ e)
    assert float(fd @ fd) == pytest.approx(chi2, rel=0.05)
    assert 1e-4 < left < 1e-2                        # absorbed but for a few thousandths here


def test_a_gain_is_named_where_the_region_shows_it(paper_robot):
    """A 1 % gain on leg 1's first encoder: over a box of +-100 mm, +-20 deg its unabsorbed part is
    several times the check's threshold at 1e-4 rad, and the check names the joint and a gain of
    about 1 %; over simulate's box (+-30 mm, +-5 deg) the geometry absorbs it (the part left is
    below the noise) and the check passes, claiming nothing."""
    from modular_pkm.calibration.adequacy import unabsorbed

    a, gauge = _gauge(paper_robot)
    wide = _box_readings(paper_robot, 60, 0.1, 20.0)
    E = np.zeros_like(wide)
    E[:, 0] = 0.01 * wide[:, 0]
    chi2 = unabsorbed(paper_robot.kin.chains, a, [wide[:, sl] for sl in paper_robot.joint_slices], gauge, E)[1]
    assert chi2 / SIGMA ** 2 > 100
    R = _noisy(wide) + E
    res = mp.calibrate(paper_robot, R)
    assert not res.converged and "model" in res.failed_checks
    top = _check(res, "model").figures["findings"][0]
    assert (top["joint"], top["shape"]) == ("leg1_q1", "gain")
    assert 0.6 < top["amplitude"] / 0.01 < 1.4
    narrow = mp.simulate(paper_robot, 60, seed=1).readings
    R = _noisy(narrow)
    R[:, 0] *= 1.01
    assert _check(mp.calibrate(paper_robot, R), "model").ok


def test_a_gain_on_every_encoder_of_a_leg_is_named_as_the_legs(generated):
    """rrrs_roll, a 1 % gain on all three of leg 1's encoders over +-100 mm, +-20 deg: the three
    effects partly cancel in the leg-end distances, so no single joint's test (nor a load) holds
    most of it; the leg's own test, one gain per encoder, names the leg, and its gains are about
    the 1 % put in. The same readings without the gain pass."""
    robot = mp.load_robot(generated("rrrs_roll"))
    wide = _box_readings(robot, 60, 0.1, 20.0)
    leg1 = robot.kin.joint_slices[0]
    R = _noisy(wide)
    assert _check(mp.calibrate(robot, R), "model").ok
    R[:, leg1] *= 1.01
    res = mp.calibrate(robot, R)
    top = _check(res, "model").figures["findings"][0]
    names = ", ".join(robot.joint_names[leg1])
    assert not res.converged and (top["joint"], top["shape"]) == (names, "leg-gain")
    assert 0.5 < top["amplitude"] / (0.01 * np.sqrt(3)) < 1.5     # |theta| of three gains of 1 %


def test_a_load_on_every_actuator_is_named_as_the_platforms_height(generated):
    """A deflection of every active joint growing with the platform's height (0.05 rad per m, a
    load) is named as the active joints following the height; no single joint's shape explains it."""
    robot = mp.load_robot(generated("prrs"))
    sim = mp.simulate(robot, 60, seed=1)
    R = _noisy(sim.readings)
    z = sim.actual_poses[:, 2, 3]
    R[:, robot.kin.active_mask] += 0.05 * (z - z.mean())[:, None]
    res = mp.calibrate(robot, R)
    top = _check(res, "model").figures["findings"][0]
    assert not res.converged and (top["joint"], top["shape"]) == ("the active joints", "height")
    assert "the active joints" in res.reason


def test_a_clean_calibration_at_large_noise_passes(paper_robot, clean):
    """At 1e-3 rad a regressor built on the readings as read shares their noise with the residual
    (errors in the variables): these two draws had a leg2_q1 curvature and gain significant at the
    check's p, taking 0.19 and 0.21 of the residual, with nothing but noise in the readings. On the
    readings moved onto the model (adequacy.adjusted_readings) they are not significant."""
    for seed in (30, 34):
        check = _check(mp.calibrate(paper_robot, _noisy(clean, seed=seed, sigma=1e-3)), "model")
        assert check.ok, check.text


def test_passive_only_noise_estimated_is_said_to_be_on_the_passive_joints(generated):
    """rrrs_roll, 1e-4 rad on the passive joints only, the noise estimated: the fit passes, and the
    noise check and a warning say the noise is on the passive joints (the per-kind estimate tells
    the kinds apart there); the same noise on every joint is not said to be on one kind."""
    from modular_pkm.calibration.procedure import CalibrationWarning

    robot = mp.load_robot(generated("rrrs_roll"))
    clean = mp.simulate(robot, 60, seed=1).readings
    e = np.random.default_rng(0).normal(0.0, SIGMA, clean.shape)
    common = mp.calibrate(robot, clean + e)
    assert "kinds_differ" not in _check(common, "noise").figures
    e[:, robot.kin.active_mask] = 0.0
    with pytest.warns(CalibrationWarning, match="on the passive joints"):
        res = mp.calibrate(robot, clean + e)
    check = _check(res, "noise")
    assert res.converged and "the reading noise is on the passive joints" in check.text
    kinds = check.figures["per_kind"]
    assert kinds["passive"]["sigma"] > 3 * kinds["active"]["sigma"]
    # the --noise it suggests is one calibrate takes (an active estimate of 0 is stated at its
    # resolution, not as 0), and with it the noise is what was put on the passive joints
    import re

    spec = re.search(r"--noise (active=[0-9.e+-]+,passive=[0-9.e+-]+)", check.text)[1]
    stated = mp.calibrate(robot, clean + e, noise=spec)
    assert stated.details["estimator"]["noise"]["per_joint"]["leg1_q3"] == pytest.approx(SIGMA, rel=0.3)


def test_the_gain_limit_says_which_gains_pass_unseen(paper_robot, clean):
    """The model check states, per joint, the encoder gain below which it cannot tell it from
    geometry in these poses. Checked by its definition on a second route (the chi-square
    ``adequacy.unabsorbed`` gives a gain of that size reaches the check's threshold) and by
    calibrating: at twice leg 1's actuator limit the gain is found and named nearly always, at
    half of it almost never; a 1 % gain there is below it, as benchmarks/intervals.py finds."""
    from modular_pkm.calibration import adequacy

    res = mp.calibrate(paper_robot, _noisy(clean))
    check = _check(res, "model")
    limits = check.figures["gain_limits"]
    assert check.ok and set(limits) == set(paper_robot.joint_names)
    assert "passes as geometry in these poses" in check.text
    limit = limits["leg1_q1"]
    assert 0.01 < limit < 0.2

    # second route, without the fit's robust pose weights (unabsorbed takes none): the chi-square a
    # gain of the limit's size leaves is what a finding needs
    _, gauge = _gauge(paper_robot)
    Qs = [clean[:, sl] for sl in paper_robot.joint_slices]
    plain = adequacy.residual_structure(res.fit.chains, res.fit.a, Qs, gauge, res.noise,
                                        list(paper_robot.joint_names), estimated=True,
                                        active=paper_robot.kin.active_mask)
    threshold = adequacy.chi2_critical(adequacy.ADEQUACY_P / plain.tests) - 1.0
    assert plain.needed >= threshold * (1 - 1e-9)
    E = np.zeros_like(clean)
    E[:, 0] = plain.gain_limits["leg1_q1"] * (clean[:, 0] - clean[:, 0].mean())
    _, chi2 = adequacy.unabsorbed(res.fit.chains, res.fit.a, Qs, gauge, E)
    # (the check works at the readings moved onto the fitted model: a 1e-4 change of them)
    assert chi2 / res.noise ** 2 == pytest.approx(plain.needed, rel=0.01)

    def found(factor):
        n = 0
        for seed in range(8):
            R = _noisy(clean, seed=10 + seed)
            R[:, 0] *= 1.0 + factor * limit
            c = _check(mp.calibrate(paper_robot, R), "model")
            n += (not c.ok) and c.figures["findings"][0]["joint"] == "leg1_q1"
        return n

    assert found(2.0) >= 6 and found(0.5) <= 1


def test_per_joint_noise_keeps_a_findings_size_in_the_readings_units(paper_robot, clean):
    """With leg 2's first joint stated 3x noisier, its cyclic error is still sized in rad."""
    e = np.random.default_rng(6).normal(0.0, SIGMA, clean.shape)
    e[:, 3] *= 3.0
    R = clean + e
    R[:, 3] += np.deg2rad(0.1) * np.sin(100 * clean[:, 3] + 0.4)
    res = mp.calibrate(paper_robot, R, noise=f"{SIGMA},leg2_q1={3 * SIGMA}")
    top = _check(res, "model").figures["findings"][0]
    assert top["joint"] == "leg2_q1" and 0.6 < top["amplitude"] / np.deg2rad(0.1) < 1.4


def test_regressors_of_the_adjusted_readings_carry_no_score_mean(paper_robot):
    """At the true model, 1e-3 rad of noise: a gain regressor of an actuator's reading as read
    shares that reading's noise with the residual, and its score z has a mean far from 0 over
    noise draws (errors in the variables); built on the readings moved onto the model
    (adequacy.adjusted_readings) it has none."""
    from modular_pkm.calibration import adequacy

    a, gauge = _gauge(paper_robot)
    chains = paper_robot.kin.chains
    clean = mp.simulate(paper_robot, 60, seed=1, errors="none").readings
    split = lambda Q: [Q[:, sl] for sl in paper_robot.joint_slices]    # noqa: E731
    z = {"read": [], "adjusted": []}
    for seed in range(30):
        R = clean + np.random.default_rng(seed).normal(0.0, 1e-3, clean.shape)
        y = adequacy._whitened(chains, a, split(R), gauge)[0].reshape(-1) / 1e-3
        for key, Qs in (("read", split(R)), ("adjusted", adequacy.adjusted_readings(chains, a, split(R)))):
            _, U, cols = adequacy._whitened(chains, a, Qs, gauge)
            r = y - U @ (U.T @ y)
            q = np.concatenate(Qs, axis=1)[:, 0]
            C = (cols[:, :, 0] * (q - q.mean())[:, None]).reshape(-1)
            C = C - U @ (U.T @ C)
            z[key].append(C @ r / np.sqrt(C @ C))
    t = {key: np.mean(v) / (np.std(v) / np.sqrt(len(v))) for key, v in z.items()}
    assert t["read"] < -8 and abs(t["adjusted"]) < 3, t


def test_large_noise_and_many_poses_name_a_load_and_pass_clean_readings(generated):
    """prrs at 1e-3 rad with 240 poses: clean readings pass the model check (regressors of the
    readings as read failed 4 of 10 such calibrations on a passive joint's gain); the paper
    robot's actuators deflecting with the height are named."""
    robot = mp.load_robot(generated("prrs"))
    clean = mp.simulate(robot, 240, seed=1).readings
    for seed in (0, 1):
        check = _check(mp.calibrate(robot, _noisy(clean, seed=seed, sigma=1e-3)), "model")
        assert check.ok, check.text
    paper = mp.load_robot(generated("paper_rrrs"))
    sim = mp.simulate(paper, 240, seed=1)
    R = _noisy(sim.readings, seed=2, sigma=1e-3)
    z = sim.actual_poses[:, 2, 3]
    R[:, paper.kin.active_mask] += 0.05 * (z - z.mean())[:, None]
    top = _check(mp.calibrate(paper, R), "model").figures["findings"][0]
    assert (top["joint"], top["shape"]) == ("the active joints", "height")


def test_the_cyclic_limit_says_which_cycles_pass_as_noise(paper_robot, clean):
    """A passed check states per joint the cyclic error it cannot tell from noise (the median
    over the frequencies tested): a cycle of 100 per turn on leg 1's second joint at twice that
    amplitude is found and named nearly always, at half of it almost never."""
    res = mp.calibrate(paper_robot, _noisy(clean, seed=99))
    check = _check(res, "model")
    limit = check.figures["cyclic_limits"]["leg1_q2"]
    assert check.ok and 1e-5 < limit < np.deg2rad(0.1)       # the 0.1 deg the docs' example finds
    assert "a cyclic error below" in check.text

    def found(factor):
        n = 0
        for seed in range(8):
            R = _noisy(clean, seed=seed)
            R[:, 1] += factor * limit * np.sin(100 * clean[:, 1] + 0.3 + seed)
            c = _check(mp.calibrate(paper_robot, R), "model")
            n += (not c.ok) and c.figures["findings"][0]["joint"] == "leg1_q2"
        return n

    assert found(2.0) >= 7 and found(0.5) <= 1
