"""Calibration under encoder noise (issue 11): the errors-in-variables MAP fit, the trust checks,
uncertainty and outliers.

Independent routes: the joint Jacobian against central differences of the leg-end
distances; the prior's adjoint against pin.exp6 products; the predicted standard
deviations against the scatter of fits over noise realisations (Monte Carlo); the
calibrated robots judged by the forward displacement (kinematics) on held-out,
noise-free poses of the simulated truth.
"""
from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from conftest import cli_run, one_error_line
from modular_pkm import calibration as cal
from modular_pkm.calibration.noise import OUTLIER_SIGMAS
from modular_pkm.experiment.simulation import simulate
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances, as_model


@pytest.fixture(scope="module")
def roll_robot(generated):
    from modular_pkm.kinematics import load_robot
    return load_robot(generated("rrrs_roll"))


@pytest.fixture(scope="module")
def paper_clean(paper_robot):
    """90 noise-free readings of the Table I actual paper robot: 60 to fit, 30 held out."""
    return simulate(paper_robot, 90, seed=1).readings


@pytest.fixture(scope="module")
def roll_clean(roll_robot):
    return simulate(roll_robot, 90, seed=1).readings


def noisy(M, sigma, seed=0):
    return M + np.random.default_rng(seed).normal(0.0, sigma, M.shape)


def heldout_error(robot, result, clean):
    """Passive-joint RMS (rad) of the calibrated model on the 30 unseen noise-free poses."""
    held = clean[60:]
    return predict_passive(result.robot, held).rms


def nominal_error(robot, clean):
    held = clean[60:]
    return predict_passive(robot, held).rms


# ---------------------------------------------------------------- the noise model's pieces

def test_joint_jacobian_matches_finite_differences(paper_robot, paper_clean):
    chains = [leg.chain for leg in paper_robot.legs]
    M = paper_clean[:5]
    Qs = [M[:, sl] for sl in paper_robot.joint_slices]
    d, _, Jq = cal.distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    h = 1e-6
    for j in range(M.shape[1]):
        dM = np.zeros_like(M)
        dM[:, j] = h
        plus = cal.leg_end_distances(chains, [(M + dM)[:, sl] for sl in paper_robot.joint_slices])
        minus = cal.leg_end_distances(chains, [(M - dM)[:, sl] for sl in paper_robot.joint_slices])
        assert np.allclose(Jq[:, :, j], (plus - minus) / (2 * h), atol=1e-8)


def test_tolerance_prior_is_a_right_error_seen_on_the_left(paper_robot):
    """exp(x) T = T exp(e) with L x = e / tau, per frame (pin.exp6 as the independent route)."""
    prior = cal.tolerance_prior(paper_robot)
    tol = cal.catalogue_tolerances()
    assert all(all(v["source"][key] for key in v if key != "source") for v in tol.values())
    chains = [leg.chain for leg in paper_robot.legs]
    rng = np.random.default_rng(0)
    T = chains[1].frames[2]
    e = rng.normal(0, 1e-3, 6)
    x = pin.log6(pin.SE3(T @ pin.exp6(e).homogeneous @ poe.inv_se3(T))).vector
    layout = cal.ParameterLayout(tuple(c.n for c in chains))
    full = np.zeros(layout.n)
    sl = slice(layout.leg_offsets[1] + 12, layout.leg_offsets[1] + 18)
    full[sl] = x
    t = tol["passive_joint"]
    assert np.allclose(prior.whitened(full)[sl], e / np.array([t["position"]] * 3 + [t["angle"]] * 3), rtol=1e-5)
    assert np.count_nonzero(np.abs(prior.whitened(full)) > 1e-12) == 6


# ---------------------------------------------------------------- never call a degenerate fit converged

@pytest.mark.parametrize("prior", ["catalogue", "none"])
def test_random_and_foreign_readings_fail(paper_robot, paper_clean, roll_clean, prior):
    rng = np.random.default_rng(3)
    kin = as_model(paper_robot)
    uniform = rng.uniform(np.maximum(kin.lower, -np.pi), np.minimum(kin.upper, np.pi), paper_clean[:60].shape)
    for M in (uniform, roll_clean[:60]):
        res = cal.calibrate(paper_robot, M, prior=prior)
        assert not res.converged
        assert res.report["failed_checks"] and "not trustworthy" in res.report["reason"]
        with pytest.raises(Exception, match="did not converge"):
            res.write("/nonexistent/never.urdf")
    # the plain method's degenerate fit is the collapse the issue describes: caught by rank and mobility
    if prior == "none":
        failed = set(res.report["failed_checks"])
        assert {"rank", "mobility"} <= failed


def test_noise_far_below_or_above_the_stated_noise_fails(paper_robot, paper_clean):
    M = noisy(paper_clean[:60], 1e-4)
    assert cal.calibrate(paper_robot, M, noise=1e-4).converged
    low = cal.calibrate(paper_robot, paper_clean[:60], noise=1e-4)   # exact readings, 1e-4 stated
    assert not low.converged and "far below the stated noise" in low.report["reason"]
    high = cal.calibrate(paper_robot, M, noise=1e-5)
    assert not high.converged and "far above the stated noise" in high.report["reason"]


def test_cli_refuses_random_readings(paper_robot, tmp_path):
    from modular_pkm.io.measurements import write_measurements
    kin = as_model(paper_robot)       # uniformly random readings within every joint's limits
    M = np.random.default_rng(5).uniform(np.maximum(kin.lower, -np.pi), np.minimum(kin.upper, np.pi), (60, 9))
    csv = write_measurements(tmp_path / "random.csv", paper_robot, M)
    out, rep = tmp_path / "cal.urdf", tmp_path / "cal.json"
    r = cli_run("calibrate", paper_robot.urdf_path, csv, "-o", out, "--report", rep)
    assert r.exit_code == 1, r.output
    assert not out.exists() and rep.exists()
    report = json.loads(rep.read_text())
    assert report["converged"] is False and "noise" in report["failed_checks"]
    assert "FAILED check noise" in r.output


# ---------------------------------------------------------------- right under noise

def test_noisy_rrrs_roll_does_not_collapse(roll_robot, roll_clean):
    """sigma = 1e-3: the plain method collapses (rank 21 of 41); the default fit predicts unseen
    poses to about the noise and at least 3x better than the nominal model."""
    M = noisy(roll_clean[:60], 1e-3)
    plain = cal.calibrate(roll_robot, M, prior="none")
    assert not plain.converged and "rank" in plain.report["failed_checks"]
    res = cal.calibrate(roll_robot, M)
    assert res.converged, res.report["reason"]
    err, nom = heldout_error(roll_robot, res, roll_clean), nominal_error(roll_robot, roll_clean)
    assert err < 2e-3 and 3 * err < nom
    assert res.report["uncertainty"]["sigma"] == pytest.approx(1e-3, rel=0.25)


def test_paper_robot_at_1e3_no_triangle_error(paper_robot, paper_clean):
    """The plain method's anchor distances at 1e-3 rad formed no triangle (exit 2 before): now a
    failed calibration with the reason; the default fit converges."""
    M = noisy(paper_clean[:60], 1e-3)
    plain = cal.calibrate(paper_robot, M, prior="none")
    assert not plain.converged and plain.report["failed_checks"]
    assert cal.calibrate(paper_robot, M).converged


def test_heldout_error_grows_linearly_with_noise(paper_robot, paper_clean):
    errs = []
    for sigma in (1e-4, 1e-3):
        res = cal.calibrate(paper_robot, noisy(paper_clean[:60], sigma))
        assert res.converged, res.report["reason"]
        errs.append(heldout_error(paper_robot, res, paper_clean))
    assert errs[1] / errs[0] <= 15
    assert 3 * errs[1] < nominal_error(paper_robot, paper_clean)


def test_noise_free_stays_exact(paper_robot, paper_clean):
    res = cal.calibrate(paper_robot, paper_clean[:60])
    assert res.converged and heldout_error(paper_robot, res, paper_clean) < 1e-10


# ---------------------------------------------------------------- uncertainty

def test_predicted_std_matches_monte_carlo(paper_robot, paper_clean):
    """The reported std of the leg-end distance errors (gauge-free: a - d at the fit poses)
    against their scatter over 12 noise draws of the same poses."""
    sigma = 3e-4
    M = paper_clean[:60]
    Qs = [M[:, sl] for sl in paper_robot.joint_slices]
    fits = [cal.calibrate(paper_robot, noisy(M, sigma, seed=s)) for s in range(12)]
    assert all(f.converged for f in fits)
    e = np.array([f.distances[None] - cal.leg_end_distances(f.chains, Qs) for f in fits])   # (12, m, 3)
    scatter = np.sqrt(np.mean(e.std(axis=0, ddof=1) ** 2, axis=0))
    u = fits[0].report["uncertainty"]
    predicted = np.array(list(u["distance_std_m"].values()))
    assert np.all(scatter > 0.6 * predicted) and np.all(scatter < 1.5 * predicted), (scatter, predicted)
    assert np.mean([f.fit.sigma for f in fits]) == pytest.approx(sigma, rel=0.15)
    assert len(u["leg_end_position_std_m"]) == 3 and all(0 < v < 1e-2 for v in u["leg_end_position_std_m"])
    assert all(abs(c["correlation"]) > 0.9 for c in u["correlations_above_0.9"])



def test_final_figures_from_the_last_step_rows_match_the_final_model(paper_robot, paper_clean):
    """A fit that ends on a step below MAP_STEP_TOL std keeps the rows that step came from for its
    final figures: the data covariance against sigma^2 (B^T B)^+ recomputed at the final model
    (:func:`.uncertainty.data_covariance`, no robust weights so the two are the same matrix)."""
    from modular_pkm.calibration.uncertainty import data_covariance
    M = noisy(paper_clean[:60], 1e-4)
    res = cal.calibrate(paper_robot, M, robust="none")
    assert res.converged and res.fit.reason.startswith("step ")
    Qs = [M[:, sl] for sl in paper_robot.joint_slices]
    gauge = cal.choose_gauge(as_model(paper_robot).chains, Qs, anchor_distances(paper_robot), {})
    again = data_covariance(res.chains, res.distances, Qs, gauge, res.fit.sigma, cal.RANK_RTOL)
    std, std_again = np.sqrt(np.diag(res.fit.covariance_data)), np.sqrt(np.diag(again))
    live = std_again > 1e-9 * std_again.max()
    assert live.sum() >= 40
    assert np.max(np.abs(std[live] / std_again[live] - 1.0)) < 1e-4     # ~1e-6 measured


def test_shared_first_linearisation_changes_nothing(paper_robot, paper_clean):
    """calibrate() linearises the nominal model once for the gauge and the fit's first iteration:
    the same gauge and the same fit as computing each on its own."""
    from modular_pkm.calibration.linearisation import nominal_linearisation
    M = noisy(paper_clean[:60], 1e-4)
    Qs = [M[:, sl] for sl in paper_robot.joint_slices]
    chains, a0 = as_model(paper_robot).chains, anchor_distances(paper_robot)
    start = nominal_linearisation(chains, a0, Qs)
    g0, g1 = cal.choose_gauge(chains, Qs, a0, {}), cal.choose_gauge(chains, Qs, a0, {}, rows=start.distance_rows)
    assert (g0.kind, g0.perimeter_m) == (g1.kind, g1.perimeter_m)
    assert g1.scale_visibility == pytest.approx(g0.scale_visibility, abs=1e-14)
    prior = cal.tolerance_prior(paper_robot)
    f0, f1 = cal.fit_map(chains, a0, Qs, g0, prior=prior), cal.fit_map(chains, a0, Qs, g0, prior=prior, start=start)
    assert f0.iterations == f1.iterations and np.array_equal(f0.correction, f1.correction)


# ---------------------------------------------------------------- outliers

def test_gross_errors_are_flagged_and_do_not_spoil_the_fit(paper_robot, paper_clean):
    clean_fit = cal.calibrate(paper_robot, noisy(paper_clean[:60], 1e-4))
    M = noisy(paper_clean[:60], 1e-4)
    bad = [4, 17, 41]                                   # 5 % of 60 poses
    M[bad, [0, 5, 7]] += 1e-2
    res = cal.calibrate(paper_robot, M)
    assert res.converged
    assert set(np.array(bad) + 1) <= set(res.report["outliers"]["flagged_poses"])
    assert res.report["outliers"]["threshold_sigmas"] == pytest.approx(OUTLIER_SIGMAS)
    e_clean, e_bad = heldout_error(paper_robot, clean_fit, paper_clean), heldout_error(paper_robot, res, paper_clean)
    assert e_bad < 1.5 * e_clean
    # without the robust loss the same readings do worse
    plain = cal.calibrate(paper_robot, M, robust="none")
    assert heldout_error(paper_robot, plain, paper_clean) > e_bad


# ---------------------------------------------------------------- pose planning

def test_planned_poses_beat_random_ones(paper_robot):
    """sigma = 1e-4, 50 poses: the Bayesian I-optimal plan from 1,000 candidates of the default
    region (half on its bounds) against 50 poses drawn from the region by simulate's sampler, both
    measured on the Table I truth with the same noise seeds, calibrated by the default fit and
    judged on 100 unseen noise-free poses of the region (6 noise seeds): lower by at least 0.6x the
    first-order held-out gain the plan predicts (40 % predicted, 32 % measured here; the >= 30 % of
    issue 21 is measured by benchmarks/plan_poses.py: 5,000 candidates, 300 held-out poses, 100 runs)."""
    from modular_pkm.calibration.planning import Region, plan_poses
    from modular_pkm.experiment.simulation import simulate_at

    plan = plan_poses(paper_robot, n=50, candidates=1000, criterion="I", sigma=1e-4, seed=4)
    assert plan.joints.shape == (50, 9) and len(set(plan.chosen.tolist())) == 50
    assert plan.rank == 41 and np.all(plan.predicted_std >= 0)
    _, cand, u = Region().candidates(paper_robot, 1000, seed=4)
    assert np.allclose(cand[plan.chosen], plan.joints)    # the plan is made of reachable candidates
    assert (plan.chosen >= u).sum() > 10                  # ... many of them on the region's bounds
    errs = {"planned": [], "random": []}
    held = simulate_at(paper_robot, Region().sample(paper_robot, 100, seed=99)[1])[0]
    for s in range(6):
        for kind, J in (("planned", plan.joints), ("random", Region().sample(paper_robot, 50, seed=100 + s)[1])):
            M, ok = simulate_at(paper_robot, J, noise=1e-4, seed=s)
            assert ok.all()
            errs[kind].append(predict_passive(cal.calibrate(paper_robot, M).robot, held).rms)
    predicted_gain = 1 - plan.heldout_passive_rms / plan.heldout_random_passive_rms
    assert predicted_gain > 0.3
    assert 1 - np.mean(errs["planned"]) / np.mean(errs["random"]) > 0.6 * predicted_gain, errs
    # the plan's own prediction of that error (sigma^2 tr((M0 + M)^-1 Q), first order) is about right
    assert 0.7 < np.mean(errs["planned"]) / plan.predicted_passive_rms < 1.4


def test_criterion_figures_are_the_quantities_they_name(paper_robot):
    """criterion_figure (what plan-poses prints) undoes criterion_value (larger is better, from the
    eigenvalues of M): checked against the singular values s of the stacked rows B (M = B^T B)."""
    from modular_pkm.calibration.planning import criterion_figure, criterion_value, information_rows
    from modular_pkm.kinematics import home_pose, sample_poses

    _, J = sample_poses(paper_robot, 40, seed=2, home=home_pose(paper_robot))
    G, _, _, Q, _ = information_rows(paper_robot, J)
    m, B = G.shape[0], G.reshape(-1, G.shape[2])
    s = np.linalg.svd(B, compute_uv=False)
    M = B.T @ B

    def figure(criterion):
        return criterion_figure(criterion, criterion_value(M, criterion, m, Q))

    assert figure("O1") == pytest.approx(np.exp(np.mean(np.log(s))) / np.sqrt(m), rel=1e-6)
    assert figure("cond") == pytest.approx(s[0] / s[-1], rel=1e-6)
    assert figure("D") == pytest.approx(2 * np.sum(np.log(s)), rel=1e-6)
    assert figure("I") == pytest.approx(np.trace(np.linalg.pinv(B) @ np.linalg.pinv(B).T @ Q), rel=1e-6)
    with pytest.raises(ValueError, match="unknown criterion"):
        criterion_figure("E", 1.0)


def test_predicted_std_by_kind_splits_metres_from_radians(paper_robot):
    """The translation / rotation split of plan-poses' std line follows the parameters' units
    (ParameterLayout.labels), over the identifiable ones only (std > 0)."""
    from modular_pkm.calibration.parameters import ParameterLayout
    from modular_pkm.calibration.planning import plan_poses, predicted_std_by_kind

    plan = plan_poses(paper_robot, n=20, candidates=200, seed=1)
    legs = paper_robot.legs
    units = np.array([p["unit"] for p in ParameterLayout(tuple(leg.n for leg in legs)).labels(
        [leg.name for leg in legs], [leg.joint_names for leg in legs])])
    got = predicted_std_by_kind(plan, paper_robot)
    assert set(got) == {"translation", "rotation"}
    for kind, unit in (("translation", "m"), ("rotation", "rad")):
        std = plan.predicted_std[units == unit]
        assert len(std) == {"m": 39, "rad": 27}[unit]   # 3 legs x (3 joints x 3 dv + 3 dp) + 3 distances; 3 x 3 x 3 dw
        assert got[kind] == pytest.approx((np.median(std[std > 0]), np.max(std)), rel=1e-12)


def test_cli_plan_poses(paper_robot, tmp_path):
    from modular_pkm.io.measurements import read_measurements
    out = tmp_path / "poses.csv"
    r = cli_run("plan-poses", paper_robot.urdf_path, "-n", "20", "-o", out, "--candidates", "300",
                "--criterion", "cond")
    assert r.exit_code == 0, r.output
    M = read_measurements(out, paper_robot)
    assert M.shape == (20, 9) and "predicted parameter std" in r.output
    one_error_line(cli_run("plan-poses", paper_robot.urdf_path, "-n", "5", "-o", out, "--candidates", "300"),
                   "cannot identify")


def test_cli_summary_gives_the_gauge_free_distance_std(paper_robot, tmp_path):
    """calibrate's summary line quotes the predicted distance std of each anchor pair (the
    gauge-free figure) with its unit, the report's own numbers, and the reading noise with its
    unit, not the leg-end position std that the gauge leaves at the prior's size."""
    import json
    import re

    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.io.measurements import write_measurements

    M = simulate(paper_robot, 40, seed=3, errors="table1", noise=1e-4).readings
    write_measurements(tmp_path / "m.csv", paper_robot, M)
    r = cli_run("calibrate", paper_robot.urdf_path, tmp_path / "m.csv", "-o", tmp_path / "c.urdf",
                "--report", tmp_path / "c.json")
    assert r.exit_code == 0, r.output
    line = next(ln for ln in r.output.splitlines() if "predicted leg-end distance std" in ln)
    shown = {k: (float(v), unit) for k, v, unit in
             re.findall(r"(a\d\d) ([0-9.e+-]+) (\u00b5m|mm)", line.split("distance std", 1)[1])}
    want = json.loads((tmp_path / "c.json").read_text())["uncertainty"]["distance_std_m"]
    assert set(shown) == set(want) and len(want) == 3
    for k, v in want.items():
        assert shown[k][0] * {"\u00b5m": 1e-6, "mm": 1e-3}[shown[k][1]] == pytest.approx(v, rel=5e-3)
    assert re.search(r"reading noise [0-9.e+-]+ rad", line)
    assert "position std" not in r.output
    # what the passed model check cannot see, as the report has it
    limits = next(c for c in json.loads((tmp_path / "c.json").read_text())["trust_checks"]
                  if c["check"] == "model")["gain_limits"]
    lo = min(limits, key=limits.get)
    seen = re.search(r"model check passed \(\d+ tests\); an encoder gain below ([0-9.]+) % \((\w+)\)", r.output)
    assert seen and seen[2] == lo and float(seen[1]) == pytest.approx(100 * limits[lo], rel=0.05)
