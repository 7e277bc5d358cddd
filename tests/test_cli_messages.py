"""Messages that name what the user typed (QA pass, 2026-12-16): the option (calibrate's
--holdout, --known-distance, --max-iter), plan-poses' criterion as a figure with its meaning,
and simulate's doubtful --noise.  The Python API names its parameters instead (no "--")."""
from __future__ import annotations

import dataclasses
import math
import re
import warnings

import numpy as np
import pytest

from conftest import cli_run, one_error_line
from modular_pkm.io.measurements import read_measurements
from modular_pkm.kinematics import load_robot
from modular_pkm.support.errors import UserError


def warning_lines(result) -> list[str]:
    return [ln for ln in result.output.splitlines() if ln.startswith("modular-pkm: warning: ")]


@pytest.fixture(scope="module")
def files(paper_urdf, tmp_path_factory):
    """The paper robot and 30 of its simulated poses."""
    csv = tmp_path_factory.mktemp("meas") / "m.csv"
    r = cli_run("simulate", paper_urdf, "--poses", "30", "-o", csv)
    assert r.exit_code == 0, r.output
    return paper_urdf, csv


# ---------------------------------------------------------------- calibrate: name the option

@pytest.mark.parametrize("k", [30, 31])
def test_holdout_of_every_pose_names_the_option(files, tmp_path, k):
    """Was 'holdout 30: must be between 0 and ...' (calibrate()'s text) on the command line."""
    urdf, csv = files
    line = one_error_line(cli_run("calibrate", urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "r.json",
                          "--holdout", k), f"--holdout {k}", "30 poses", "at most 29")
    assert "m.csv" in line
    assert not list(tmp_path.iterdir())


def test_holdout_in_the_api_names_its_parameter(paper_robot, files):
    from modular_pkm.calibration import calibrate

    M = read_measurements(files[1], paper_robot)
    with pytest.raises(UserError) as exc:
        calibrate(paper_robot, M, holdout=30)
    assert str(exc.value).startswith("holdout=30:") and "(29)" in str(exc.value) and "--" not in str(exc.value)


def test_unknown_anchor_distance_names_the_option_and_the_names(files, tmp_path):
    """Was "unknown anchor distance 'a13': use one of ..." without the option it came from."""
    urdf, csv = files
    one_error_line(cli_run("calibrate", urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "r.json",
                   "--known-distance", "a13=0.7"),
               "--known-distance 'a13=0.7'", "unknown anchor distance 'a13'", "a12, a23, a31")
    one_error_line(cli_run("calibrate", urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "r.json",
                   "--known-distance", "a12=1e-300"), "--known-distance 'a12=1e-300'", "between 0.001 m and 100 m")
    assert not list(tmp_path.iterdir())


def test_unknown_anchor_distance_in_the_api(paper_robot, files):
    from modular_pkm.calibration import calibrate

    M = read_measurements(files[1], paper_robot)
    with pytest.raises(UserError) as exc:
        calibrate(paper_robot, M, known_distances={"a13": 0.7})
    text = str(exc.value)
    assert text.startswith("known_distances:") and "'a13'" in text and "a12, a23, a31" in text and "--" not in text


def test_no_convergence_names_max_iter_in_the_singular(files, tmp_path):
    """Was 'not converged (no convergence in 1 iterations)': plural, and no hint of --max-iter.
    Not a user error: exit 1 with the report written (as documented)."""
    urdf, csv = files
    r = cli_run("calibrate", urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "r.json", "--max-iter", 1)
    assert r.exit_code == 1, r.output
    line = [ln for ln in r.output.splitlines() if ln.startswith("not converged")]
    assert line == [f"not converged (no convergence in 1 iteration, the --max-iter limit): wrote "
                    f"{tmp_path / 'r.json'} only, no URDF"], r.output
    assert (tmp_path / "r.json").exists() and not (tmp_path / "c.urdf").exists()


def test_no_convergence_reason_counts_iterations(paper_robot, files):
    from modular_pkm.calibration import calibrate

    M = read_measurements(files[1], paper_robot)
    for prior in ("catalogue", "none"):
        res = calibrate(paper_robot, M, max_iter=2, prior=prior)
        if not res.converged:
            assert res.report["reason"] == "no convergence in 2 iterations", res.report["reason"]
        res = calibrate(paper_robot, M, max_iter=1, prior=prior)
        assert not res.converged and res.report["reason"] == "no convergence in 1 iteration"


# ---------------------------------------------------------------- plan-poses: the criterion in words

def _planned(robot, csv, candidates, seed):
    """(candidate joints, indices of the CSV's poses among them, how many of the candidates are the
    region's uniform ones)."""
    from modular_pkm.calibration.planning import Region

    _, cand, u = Region().candidates(robot, candidates, seed)
    J = read_measurements(csv, robot)
    idx = [int(np.argmin(np.abs(cand - q).max(axis=1))) for q in J]
    assert np.allclose(cand[idx], J, atol=1e-9)            # the plan is made of candidates
    return cand, idx, u


def test_plan_poses_prints_the_i_criterion_as_a_variance(paper_urdf, tmp_path):
    """Was 'criterion I = -2.113': now the passive joints' mean predicted variance in sigma^2,
    recomputed here from the CSV's poses (their stacked whitened rows and the prior's information),
    the RMS line agreeing with it, and the random poses' figures worse."""
    from modular_pkm.calibration.planning import information_rows, prior_information

    robot = load_robot(paper_urdf)
    out = tmp_path / "plan.csv"
    sigma = 2e-4
    r = cli_run("plan-poses", paper_urdf, "-n", 20, "--candidates", 300, "--noise", sigma, "--seed", 3, "-o", out)
    assert r.exit_code == 0, r.output
    m = re.search(r"^criterion I: the passive joints' predicted variance \(sum over the joints, mean over the "
                  r"region's poses, the catalogue prior's included\) in units of the reading noise's sigma\^2: "
                  r"([0-9.e+-]+) sigma\^2 \(20 random poses of the region: ([0-9.e+-]+) sigma\^2; smaller is better\)$",
                  r.output, re.M)
    assert m, r.output
    planned, random = float(m.group(1)), float(m.group(2))
    cand, idx, u = _planned(robot, out, 300, 3)
    G, V, cs, Q, N = information_rows(robot, cand, targets=cand[:u])     # weighed by the region's uniform poses
    B = G[idx].reshape(-1, G.shape[2])
    Minv = np.linalg.inv(B.T @ B + prior_information(robot, V, cs, sigma, N))
    assert planned == pytest.approx(np.trace(Minv @ Q), rel=1e-3)
    assert random > planned > 0
    m = re.search(r"region's candidates: ([0-9.e+-]+) rad = ([0-9.e+-]+) x the noise "
                  r"\(20 random poses of the region: ([0-9.e+-]+) rad\)$", r.output, re.M)
    assert m, r.output
    rms, ratio, rms_random = map(float, m.groups())
    assert rms == pytest.approx(sigma * math.sqrt(planned / 3), rel=5e-3)    # 3 passive joints
    assert ratio == pytest.approx(rms / sigma, rel=5e-3)
    assert rms_random == pytest.approx(sigma * math.sqrt(random / 3), rel=5e-3)


def test_plan_poses_prints_the_d_criterion_as_log_det(paper_urdf, tmp_path):
    """--prior none: the poses' own information (calibrate --prior none's)."""
    from modular_pkm.calibration.planning import information_rows

    robot = load_robot(paper_urdf)
    out = tmp_path / "plan.csv"
    r = cli_run("plan-poses", paper_urdf, "-n", 20, "--candidates", 300, "--criterion", "D", "--prior", "none",
                "-o", out)
    assert r.exit_code == 0, r.output
    m = re.search(r"^criterion D: log det of the information matrix \(noise-whitened, identifiable subspace\): "
                  r"([0-9.e+-]+) \(20 random poses of the region: ([0-9.e+-]+); larger is better\)$", r.output, re.M)
    assert m, r.output
    planned, random = float(m.group(1)), float(m.group(2))
    cand, idx, _ = _planned(robot, out, 300, 0)
    G = information_rows(robot, cand)[0]
    sign, logdet = np.linalg.slogdet(np.einsum("mki,mkj->ij", G[idx], G[idx]))
    assert sign > 0 and planned == pytest.approx(logdet, abs=0.05 + 1e-3 * abs(logdet))
    assert planned > random


# ---------------------------------------------------------------- simulate: a doubtful --noise

def test_simulate_warns_about_a_noise_no_encoder_has(paper_urdf, tmp_path):
    """`simulate --noise 0.5` (rad) was accepted without comment."""
    r = cli_run("simulate", paper_urdf, "--poses", 3, "--noise", 0.5, "-o", tmp_path / "a.csv")
    assert r.exit_code == 0, r.output
    assert warning_lines(r) == ["modular-pkm: warning: noise 0.5 rad on the revolute joints is more than 0.05 rad: "
                                "no encoder is that noisy (a value in degrees or mm, or a typo?)"], r.output
    assert (tmp_path / "a.csv").exists()               # a warning, not a refusal
    r = cli_run("simulate", paper_urdf, "--poses", 3, "--noise", 1e-3, "-o", tmp_path / "b.csv")
    assert r.exit_code == 0 and warning_lines(r) == [], r.output


def test_simulate_warns_about_prismatic_noise(generated, tmp_path):
    r = cli_run("simulate", generated("prrs"), "--poses", 3, "--noise", 0.02, "-o", tmp_path / "a.csv")
    assert r.exit_code == 0, r.output
    lines = warning_lines(r)
    assert len(lines) == 1 and "0.02 m on the prismatic joints is more than 0.01 m" in lines[0], r.output


@pytest.mark.parametrize("value", ["-0.001", "nan", "inf", "-inf"])
def test_simulate_refuses_a_negative_or_non_finite_noise(paper_urdf, tmp_path, value):
    one_error_line(cli_run("simulate", paper_urdf, "--poses", 3, "--noise", value, "-o", tmp_path / "a.csv"), "--noise")
    assert not list(tmp_path.iterdir())


def test_noise_check_against_the_smallest_joint_range(paper_robot):
    """A tenth of the smallest limited range of a kind, when that is below 0.05 rad / 0.01 m."""
    from modular_pkm.experiment.simulation import NoiseWarning, check_noise, simulate_at
    from modular_pkm.model.kinematic_model import as_model

    model = as_model(paper_robot)
    leg = model.legs[1]
    lower, upper = np.array(leg.lower, dtype=float), np.array(leg.upper, dtype=float)
    lower[0], upper[0] = -0.1, 0.1                      # leg2's first joint: a 0.2 rad range
    narrow = dataclasses.replace(model, legs=(model.legs[0], dataclasses.replace(leg, lower=lower, upper=upper),
                                              model.legs[2]))
    with pytest.warns(NoiseWarning, match=r"noise 0.03 rad .* a tenth of the smallest revolute joint range "
                                          r"\(leg2_q1: 0.2 rad\)"):
        check_noise(narrow, 0.03)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_noise(model, 0.03)                        # 0.03 < 0.05 rad and < a tenth of 5.2 rad
        check_noise(narrow, 0.019)
    with pytest.raises(UserError, match="finite number >= 0"):
        simulate_at(model, np.zeros((1, 9)), noise=-1.0)   # simulate_at checked nothing before
