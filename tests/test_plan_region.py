"""plan-poses --region (issue 21): candidates and the held-out check drawn over where the robot
will work; --noise with its unit (issue 25); calibrate --noise per joint from the command line."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import cli_run, one_error_line
from modular_pkm import calibration as cal
from modular_pkm.calibration.planning import Region, plan_poses


def test_a_wider_box_gives_candidates_and_held_out_poses_from_it(paper_robot):
    """The candidates of a +-60 mm / 10 deg box reach further than the default +-30 mm, 5 deg;
    the plan beats random poses on held-out poses of that box (first-order figures)."""
    narrow = plan_poses(paper_robot, n=16, candidates=150, seed=2)
    wide = plan_poses(paper_robot, n=16, candidates=150, seed=2, region=Region(0.06, 10.0))
    spread = [np.ptp(p.joints[:, paper_robot.kin.active_mask], axis=0).mean() for p in (narrow, wide)]
    assert spread[1] > 1.3 * spread[0]
    assert wide.region == "box +-60 mm, +-10 deg around home"
    assert wide.heldout_passive_rms < wide.heldout_random_passive_rms


def test_a_region_of_given_poses_plans_among_them(paper_robot):
    from modular_pkm.kinematics import home_pose, sample_poses
    _, J = sample_poses(paper_robot, 40, seed=5, home=home_pose(paper_robot))
    plan = plan_poses(paper_robot, n=15, candidates=5000, seed=1, region=Region(joints=J))
    assert plan.n_candidates == 40 and plan.region == "40 given poses"
    assert all(any(np.allclose(row, j) for j in J) for row in plan.joints)


def test_cli_region_box_csv_and_mistakes(paper_robot, tmp_path):
    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.io.measurements import write_measurements

    out = tmp_path / "plan.csv"
    r = cli_run("plan-poses", paper_robot.urdf_path, "-n", "16", "-o", out, "--candidates", "150",
                "--region", "0.05,8")
    assert r.exit_code == 0, r.output
    assert "noise 0.0001 rad" in r.output and "held-out check over the region (box +-50 mm, +-8 deg" in r.output
    write_measurements(tmp_path / "where.csv", paper_robot, simulate(paper_robot, 30, seed=2).readings)
    r = cli_run("plan-poses", paper_robot.urdf_path, "-n", "16", "-o", tmp_path / "p2.csv",
                "--region", tmp_path / "where.csv")
    assert r.exit_code == 0, r.output
    assert "chosen from 30 given poses" in r.output
    for bad, words in (("0.05", "TRANSLATION_M,ROTATION_DEG"), ("2,5", "translation <= 1 m"),
                       (str(tmp_path / "none.csv"), "none.csv")):
        one_error_line(cli_run("plan-poses", paper_robot.urdf_path, "-n", "16", "-o", tmp_path / "p3.csv",
                               "--region", bad), *words.split(","))
    assert not (tmp_path / "p3.csv").exists()


@pytest.mark.parametrize("spec, ok", [("active=1e-7,passive=1e-4", True), ("leg9_q1=1e-4", False)])
def test_cli_noise_per_kind(paper_robot, tmp_path, spec, ok):
    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.io.measurements import write_measurements

    sim = simulate(paper_robot, 50, seed=3)
    act = paper_robot.kin.active_mask
    M = sim.readings.copy()
    M[:, ~act] += np.random.default_rng(0).normal(0.0, 1e-4, (50, int((~act).sum())))
    write_measurements(tmp_path / "m.csv", paper_robot, M)
    r = cli_run("calibrate", paper_robot.urdf_path, tmp_path / "m.csv", "-o", tmp_path / "c.urdf",
                "--report", tmp_path / "c.json", "--noise", spec)
    if ok:
        assert r.exit_code == 0, r.output
    else:
        one_error_line(r, "unknown joint or kind", "leg9_q1")
        assert not (tmp_path / "c.json").exists()


# ------------------------------------------------- the planner's design (issue 21, >= 30 % over random)

def test_candidates_half_uniform_half_on_the_bounds(paper_robot):
    """Region.candidates: the first u are simulate's uniform draws (no coordinate on a bound), the
    rest have coordinates on the box's faces; all inside the box."""
    from modular_pkm.calibration.planning import Region
    from modular_pkm.kinematics import home_pose

    T, J, u = Region(0.04, 6.0).candidates(paper_robot, 60, seed=3)
    assert T.shape == (60, 4, 4) and J.shape == (60, 9) and u == 30
    dp = np.abs(T[:, :3, 3] - home_pose(paper_robot)[0][:3, 3])
    assert dp.max() <= 0.04 + 1e-12
    on_bound = np.isclose(dp, 0.04, rtol=0, atol=1e-12)
    assert not on_bound[:u].any() and on_bound[u:].mean() > 0.3     # P(on a bound) = 0.5 per coordinate
    # a CSV region's candidates are its poses, all of them "uniform" (they weigh the criterion)
    _, J2, u2 = Region(joints=J[:20]).candidates(paper_robot, 5000, seed=0)
    assert u2 == 20 and np.array_equal(J2, J[:20])


@pytest.mark.parametrize("criterion", ["I", "D"])
def test_exchanges_never_worsen_the_criterion(paper_robot, criterion):
    """Each exchange improves the Bayesian criterion (prior information M0 added): the value after
    k exchanges is non-decreasing in k, above the greedy start, and equals the criterion recomputed
    from the chosen poses with numpy's inverse / slogdet."""
    from modular_pkm.calibration.planning import Region, greedy_exchange, information_rows, prior_information

    _, J, u = Region().candidates(paper_robot, 200, seed=1)
    G, V, cs, Q, N = information_rows(paper_robot, J, targets=J[:u])
    M0 = prior_information(paper_robot, V, cs, 1e-4, N)
    values = []
    for k in (0, 1, 2, 4, 200):
        chosen, value, done = greedy_exchange(G, 20, criterion, max_exchanges=k, Q=Q, M0=M0)
        assert done <= k and len(set(chosen.tolist())) == 20
        M = np.einsum("mki,mkj->ij", G[chosen], G[chosen]) + M0
        direct = -np.trace(np.linalg.inv(M) @ Q) if criterion == "I" else np.linalg.slogdet(M)[1]
        assert value == pytest.approx(direct, rel=1e-6)
        values.append(value)
    assert all(b >= a for a, b in zip(values, values[1:])), values
    if criterion == "I":                       # the greedy start picks by the D gain: I exchanges find more
        assert values[-1] > values[0]


def test_predicted_error_is_the_scatter_of_real_calibrations(paper_robot):
    """The planner's matrices against real fits (independent route: Pinocchio forward displacement,
    calibrate's MAP fit, 45 poses, 16 noise draws, the nominal robot as the truth so the prior adds no bias):
    the held-out passive RMS of sigma^2 tr(Q A M A) / 3, A = (M + M0)^-1, is the Monte Carlo's
    within 10 % (its own sd ~3.5 %); the prior restricted to the identifiable coordinates (the
    conditional, not the marginal of prior_information) was 12 % off (1.03 vs 1.12)."""
    from modular_pkm.calibration.planning import Region, information_rows, prior_information
    from modular_pkm.calibration.prior import tolerance_prior
    from modular_pkm.experiment.simulation import simulate_at
    from modular_pkm.experiment.validation import predict_passive

    sigma = 1e-4
    _, J = Region().sample(paper_robot, 45, seed=3)
    _, H = Region().sample(paper_robot, 60, seed=8)
    G, V, cs, Q, N = information_rows(paper_robot, J, targets=H)
    M = np.einsum("mki,mkj->ij", G, G)

    def predicted(M0):
        A = np.linalg.inv(M + M0)
        return sigma * np.sqrt(np.trace(Q @ A @ M @ A) / 3)

    squares = []
    for s in range(16):
        readings, ok = simulate_at(paper_robot, J, noise=sigma, errors="none", seed=s)
        assert ok.all()
        fit = cal.calibrate(paper_robot, readings, noise=sigma, robust="none")
        squares.append(np.mean(predict_passive(fit.robot, H).errors ** 2))
    measured = np.sqrt(np.mean(squares))
    marginal = measured / predicted(prior_information(paper_robot, V, cs, sigma, N))
    Lv = tolerance_prior(paper_robot).sqrt_info @ (cs[:, None] * V)
    restricted = measured / predicted(sigma ** 2 * Lv.T @ Lv)
    assert 0.9 < marginal < 1.1, (marginal, restricted)
    assert abs(restricted - 1) > 2 * abs(marginal - 1), (marginal, restricted)


def test_the_plan_says_which_gains_its_poses_will_not_show(paper_robot, tmp_path):
    """A plan states each joint's gain limit for its poses; calibrating readings at those poses
    (the Table I robot's, 1e-4 rad) finds a gain of twice the smallest limit and names its joint
    nearly always, and half of it almost never. The CLI prints the plan's and random poses' range."""
    import modular_pkm as mp
    from modular_pkm.experiment.simulation import simulate_at

    plan = plan_poses(paper_robot, n=50, candidates=1000, seed=0)
    assert set(plan.gain_limits) == set(paper_robot.joint_names)
    joint = min(plan.gain_limits, key=plan.gain_limits.get)
    limit = plan.gain_limits[joint]
    assert 0.005 < limit < 0.2
    clean, ok = simulate_at(paper_robot, plan.joints, seed=1)
    j = list(paper_robot.joint_names).index(joint)

    def found(factor):
        n = 0
        for seed in range(6):
            R = clean[ok] + np.random.default_rng(seed).normal(0.0, 1e-4, clean[ok].shape)
            R[:, j] *= 1.0 + factor * limit
            check = next(c for c in mp.calibrate(paper_robot, R).trust_checks if c.name == "model")
            n += (not check.ok) and check.figures["findings"][0]["joint"].startswith(joint)
        return n

    assert found(2.0) >= 5 and found(0.5) <= 1
    r = cli_run("plan-poses", paper_robot.urdf_path, "-n", "50", "-o", tmp_path / "p.csv", "--candidates", "1000")
    assert r.exit_code == 0, r.output
    line = next(ln for ln in r.output.splitlines() if ln.startswith("model check on these poses"))
    assert f"below {100 * limit:.2g} % ({joint})" in line and "random poses of the region" in line
