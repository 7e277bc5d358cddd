"""plan-poses --region (issue 21): candidates and the held-out check drawn over where the robot
will work; --noise with its unit (issue 25); calibrate --noise per joint from the command line."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import cli_run, one_error_line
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
