"""``validate --report``: the intervals a calibration report puts on new readings (issue 21),
the same as the API's ``result.validate``, and a report that does not belong refused in one line."""
from __future__ import annotations

import json

import numpy as np
import pytest

import modular_pkm as mp
from conftest import cli_run, one_error_line
from modular_pkm.calibration.uncertainty import passive_reading_std
from modular_pkm.io.measurements import write_readings

SIGMA = 1e-4


@pytest.fixture(scope="module")
def calibrated(paper_urdf, paper_robot, tmp_path_factory):
    """A calibration written by the command (URDF + report), the API's result of the same fit,
    and new readings of the same actual robot with an offset planted on one passive reading."""
    d = tmp_path_factory.mktemp("validate_report")
    sim = mp.simulate(paper_robot, 90, seed=21, noise=SIGMA)
    write_readings(d / "fit.csv", paper_robot, sim.readings[:60])
    new = sim.readings[60:].copy()
    passive = np.flatnonzero(~paper_robot.kin.active_mask)
    new[4, passive[1]] += 0.02                                  # pose 5, the second passive joint
    write_readings(d / "new.csv", paper_robot, new)
    r = cli_run("calibrate", str(paper_urdf), str(d / "fit.csv"), "-o", str(d / "cal.urdf"), "--report", str(d / "cal.json"))
    assert r.exit_code == 0, r.output
    result = mp.calibrate(paper_robot, sim.readings[:60])
    return d, result, new, paper_robot.kin.joint_names[passive[1]]


def test_validate_report_gives_the_apis_intervals_and_names_the_planted_error(calibrated):
    d, result, new, planted = calibrated
    r = cli_run("validate", str(d / "cal.urdf"), str(d / "new.csv"), "--report", str(d / "cal.json"))
    assert r.exit_code == 0, r.output
    v = result.validate(new)
    n = int(v.ok.sum()) * v.errors.shape[1]
    assert f"inside their 95 % intervals ({d / 'cal.json'}): {int(v.within[v.ok].sum())} of {n} " in r.output
    outside = r.output.split("outside: ", 1)[1]
    assert outside.startswith(f"pose 5 {planted} -0.02")         # predicted - read: the planted error, largest first
    z = float(outside.split("(", 1)[1].split(" std")[0])
    assert z == pytest.approx(0.02 / result.prediction_std(new)[4, 1], rel=0.02)
    assert 0.85 < v.coverage <= 1.0                             # the rest: about 95 %


def test_per_joint_noise_reaches_the_intervals(paper_robot):
    """A noise stated per kind is the one the intervals carry (not the largest for every joint)."""
    sim = mp.simulate(paper_robot, 60, seed=5, noise=SIGMA)
    result = mp.calibrate(paper_robot, sim.readings[:50], noise="active=2e-5,passive=1e-4")
    scale = np.where(paper_robot.kin.active_mask, 0.2, 1.0)
    cov = result.uncertainty.covariance_recommended
    expected = passive_reading_std(result.model, sim.readings[50:], cov, 1e-4, scale)
    np.testing.assert_allclose(result.prediction_std(sim.readings[50:]), expected, rtol=1e-12)
    assert not np.allclose(expected, passive_reading_std(result.model, sim.readings[50:], cov, 1e-4), rtol=1e-3)


def _tampered(d, name, edit):
    report = json.loads((d / "cal.json").read_text())
    edit(report)
    (d / name).write_text(json.dumps(report))
    return d / name


@pytest.mark.parametrize("case, words", [
    ("nominal", ["another calibration", "leg-end distances"]),
    ("negative", ["not a covariance"]),
    ("missing", ["has no covariance", "re-run calibrate --report"]),
    ("nan", ["is not JSON", "NaN"]),
    ("names", ["another robot"]),
    ("csv", ["is not JSON"]),
])
def test_a_report_that_does_not_belong_is_refused_in_one_line(calibrated, paper_urdf, case, words):
    d, *_ = calibrated
    urdf = d / "cal.urdf"

    def negative(rep):
        rep["uncertainty"]["covariance_recommended"][0][0] = -1.0

    def missing(rep):
        del rep["uncertainty"]["covariance_recommended"]

    def names(rep):
        rep["uncertainty"]["parameter_names"][0] = "leg9/0-1/dw_x"

    if case == "nominal":
        report, urdf = d / "cal.json", paper_urdf
    elif case == "nan":
        report = d / "nan.json"
        report.write_text((d / "cal.json").read_text().replace('"sigma": ', '"sigma": NaN, "was": ', 1))
    elif case == "csv":
        report = d / "new.csv"
    else:
        report = _tampered(d, f"{case}.json", {"negative": negative, "missing": missing, "names": names}[case])
    before = sorted(p.name for p in d.iterdir())
    r = cli_run("validate", str(urdf), str(d / "new.csv"), "--report", str(report))
    line = one_error_line(r, str(report), *words)
    assert "Traceback" not in r.output, line
    assert sorted(p.name for p in d.iterdir()) == before


def test_a_tracker_calibration_keeps_its_intervals(paper_urdf, paper_robot, tmp_path):
    """With --tracker the URDF is the mechanism times the tracker's scale: its report still fits
    it, and the passive stds equal the self-calibration's own (angles do not see a scale: a second
    route), however the lengths were scaled."""
    from modular_pkm.calibration.report_intervals import read_report_intervals
    from modular_pkm.kinematics import load_robot

    r = cli_run("simulate", paper_urdf, "--poses", "45", "--noise", "1e-4", "--seed", "3", "-o", tmp_path / "m.csv",
                "--tracker", tmp_path / "t.csv", "--tracker-noise", "5e-5")
    assert r.exit_code == 0, r.output
    r = cli_run("calibrate", paper_urdf, tmp_path / "m.csv", "-o", tmp_path / "cal.urdf", "--report",
                tmp_path / "cal.json", "--tracker", tmp_path / "t.csv")
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "cal.json").read_text())
    assert report["end_effector"]["scale"]["identified"] and report["end_effector"]["scale"]["value"] != 1.0
    new = mp.simulate(paper_robot, 10, seed=8, noise=SIGMA).readings
    cal = load_robot(tmp_path / "cal.urdf")
    got = read_report_intervals(tmp_path / "cal.json", cal.kin).passive_std(cal.kin, new)
    result = mp.calibrate(paper_robot, mp.read_readings(tmp_path / "m.csv", paper_robot))
    np.testing.assert_allclose(got, result.prediction_std(new), rtol=1e-6)
    write_readings(tmp_path / "new.csv", paper_robot, new)
    v = cli_run("validate", str(tmp_path / "cal.urdf"), str(tmp_path / "new.csv"), "--report", str(tmp_path / "cal.json"))
    assert v.exit_code == 0 and "inside their 95 % intervals" in v.output, v.output


def test_noise_free_holdout_says_round_off_not_a_coverage(paper_urdf, paper_robot, tmp_path):
    """Exact readings: the held-out errors and their intervals are both round-off, so calibrate
    says so instead of a coverage that is chance (the demo printed "10 of 30 (33 %)")."""
    sim = mp.simulate(paper_robot, 40, seed=2)
    write_readings(tmp_path / "exact.csv", paper_robot, sim.readings)
    r = cli_run("calibrate", str(paper_urdf), str(tmp_path / "exact.csv"), "-o", str(tmp_path / "c.urdf"),
                "--report", str(tmp_path / "c.json"), "--holdout", "5")
    assert r.exit_code == 0, r.output
    assert "round-off of noise-free readings (no intervals to check)" in r.output
    assert "inside their 95 % intervals" not in r.output
