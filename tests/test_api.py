"""The public API: ``import modular_pkm as mp`` gives the workflow with real signatures, typed
results with short reprs, and no library function that writes a file it was not asked to.

Independent routes: the CSV path and the array give the same calibration; the report read
back from JSON holds the typed fields' values; the typed figures are recomputed from the
arrays they summarise.
"""
from __future__ import annotations

import inspect
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import modular_pkm as mp
from modular_pkm.io.measurements import write_measurements
from modular_pkm.support.errors import MeasurementError

#: the names the user documentation is written against (README, docs site)
PUBLIC = ["generate", "load_robot", "read_readings", "write_readings", "simulate", "calibrate", "validate",
          "write_robot", "view", "Viewer", "Robot", "KinematicModel", "WorkingMode", "CalibrationResult", "Simulation",
          "Validation", "UserError", "__version__", "calibrate_tool", "ToolCalibration"]


@pytest.fixture(scope="module")
def sim(paper_robot):
    return mp.simulate(paper_robot, 50, seed=4, noise=1e-4)


@pytest.fixture(scope="module")
def result(paper_robot, sim):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mp.calibrate(paper_robot, sim.readings, holdout=8)


def test_the_public_names_are_exactly_the_documented_ones():
    assert sorted(mp.__all__) == sorted(PUBLIC)
    assert set(PUBLIC) <= set(dir(mp))
    for name in PUBLIC:
        assert getattr(mp, name) is not None, name


def test_importing_the_package_or_generate_loads_no_pinocchio():
    code = ("import sys, modular_pkm as mp\n"
            "assert callable(mp.generate) and mp.UserError and mp.__version__\n"
            "print('pinocchio' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_names_are_the_functions_themselves():
    from modular_pkm.calibration.procedure import calibrate
    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.experiment.validation import validate
    from modular_pkm.model.robot import write_robot
    from modular_pkm.viz.scene import show
    from modular_pkm.viz.viewer import Viewer

    assert mp.calibrate is calibrate and mp.simulate is simulate and mp.validate is validate
    assert mp.write_robot is write_robot and mp.view is show and mp.Viewer is Viewer


@pytest.mark.parametrize("name", ["generate", "load_robot", "read_readings", "write_readings", "simulate",
                                  "calibrate", "validate", "write_robot"])
def test_options_are_keyword_only_and_nothing_is_passed_through(name):
    params = inspect.signature(getattr(mp, name)).parameters.values()
    assert not [p for p in params if p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL)]
    positional = [p.name for p in params if p.kind == p.POSITIONAL_OR_KEYWORD]
    documented = {"generate": ["config", "out_dir"], "load_robot": ["urdf"], "read_readings": ["csv", "robot"],
                  "write_readings": ["csv", "robot", "readings"], "simulate": ["robot", "n_poses"],
                  "calibrate": ["robot", "readings"], "validate": ["robot", "readings"],
                  "write_robot": ["robot", "path"]}
    assert positional == documented[name]


def test_calibrate_options_have_the_documented_defaults():
    p = inspect.signature(mp.calibrate).parameters
    assert {k: p[k].default for k in ("known_distances", "holdout", "noise", "prior", "robust")} == {
        "known_distances": None, "holdout": 0, "noise": None, "prior": "catalogue", "robust": "cauchy"}
    assert p["max_iter"].default >= 10


def test_short_reprs_say_the_key_facts(paper_robot, sim, result):
    checks = {
        repr(paper_robot): ["paper_rrrs", "robot.urdf", "3 legs", "9 joints (6 active)", "mode from sidecar"],
        repr(paper_robot.kin): ["paper_rrrs", "3 legs", "9 joints", "mode from sidecar"],
        repr(paper_robot.kin.mode): ["branches=(1, 1, 1)", "sidecar"],
        repr(sim): ["50 poses", "table1", "seed=4", "noise 0.0001"],
        repr(result): ["converged", f"{result.iterations} iterations", "rank 41 of 66", "42 poses"],
        repr(mp.validate(paper_robot, sim.readings[:3])): ["3 poses", "rad", "0 failed"],
    }
    for text, facts in checks.items():
        assert len(text) < 300, text
        assert "\n" not in text and "<?xml" not in text, text
        for fact in facts:
            assert fact in text, (fact, text)


def test_the_report_is_the_serialisation_of_the_typed_fields(result):
    back = json.loads(result.to_json())
    assert back == json.loads(json.dumps(result.report))
    assert back["converged"] is result.converged and back["reason"] == result.reason
    assert back["rms_history_m"] == list(result.rms_history) and back["iterations"] == result.iterations
    assert back["rank"] == result.rank and back["rank_gauged"] == result.rank_gauged == 41
    assert back["n_poses_fit"] == result.n_poses == 42 and back["n_poses_heldout"] == result.n_heldout == 8
    assert back["leg_end_distances_m"] == dict(zip(result.distance_names, result.distances.tolist()))
    assert back["uncertainty"]["sigma"] == result.noise
    assert back["outliers"]["flagged_poses"] == list(result.flagged_poses)
    assert [c["check"] for c in back["trust_checks"]] == [c.name for c in result.trust_checks]
    assert back["heldout_passive_rms_rad"]["after"] == result.heldout.calibrated_rms
    assert back["gauge"]["kind"] == result.gauge == "perimeter" and back["estimator"]["kind"] == result.estimator


def test_typed_figures_agree_with_the_arrays_they_summarise(paper_robot, sim, result):
    # the RMS of eq. (31) at the calibrated model, from its own leg ends
    from modular_pkm.calibration.error_model import leg_end_distances

    fit = sim.readings[:42]
    d = leg_end_distances(result.chains, [fit[:, sl] for sl in paper_robot.joint_slices])
    assert np.sqrt(np.mean((result.distances[None] - d) ** 2)) == pytest.approx(result.rms, rel=1e-6)
    # the reading noise is what the simulation put there (1e-4 rad), estimated within 25 %
    assert result.noise == pytest.approx(1e-4, rel=0.25) and not result.uncertainty.sigma_given
    # the held-out figures are validate()'s on the held-out rows
    held = sim.readings[42:]
    assert result.heldout.calibrated_rms == pytest.approx(mp.validate(result.model, held).rms, rel=1e-9)
    assert result.heldout.nominal_rms == pytest.approx(mp.validate(paper_robot, held).rms, rel=1e-9)
    assert result.converged and result.failed_checks == () and all(c.ok for c in result.trust_checks)


def test_a_csv_path_calibrates_and_validates_as_its_array(paper_robot, sim, result, tmp_path):
    csv = mp.write_readings(tmp_path / "readings.csv", paper_robot, sim.readings)
    assert np.array_equal(mp.read_readings(csv, paper_robot), sim.readings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        again = mp.calibrate(paper_robot, csv, holdout=8)
    assert again.report == result.report
    assert mp.validate(paper_robot, csv).rms == mp.validate(paper_robot, sim.readings).rms


def test_a_bad_csv_names_its_path(paper_robot, tmp_path):
    csv = tmp_path / "bad.csv"
    csv.write_text(",".join(paper_robot.joint_names) + "\n" + ",".join(["x"] * 9) + "\n")
    with pytest.raises(MeasurementError, match=r"bad\.csv: line 2, column leg1_q1: 'x' is not a number"):
        mp.calibrate(paper_robot, csv)
    with pytest.raises(MeasurementError, match=r"bad\.csv"):
        mp.validate(paper_robot, str(csv))


def test_read_readings_refuses_planned_poses(paper_robot, tmp_path):
    csv = write_measurements(tmp_path / "plan.csv", paper_robot, paper_robot.kin.mode.home_joints[None], planned=True)
    with pytest.raises(MeasurementError, match="planned poses"):
        mp.read_readings(csv, paper_robot)


def test_simulate_writes_nothing_and_write_robot_writes_its_truth(paper_robot, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = mp.simulate(paper_robot, 3, seed=1)
    assert list(tmp_path.iterdir()) == []
    assert isinstance(s.actual, mp.Robot)
    path = mp.write_robot(s.actual, tmp_path / "truth.urdf", note=s.note)
    truth = mp.load_robot(path)
    assert truth.kin.mode.branches == paper_robot.kin.mode.branches
    assert mp.validate(truth, s.readings).rms < 1e-9          # the file is the robot that made the readings


def test_generate_takes_a_shipped_name(tmp_path):
    paths = mp.generate("paper_rrrs", tmp_path / "p")
    assert mp.load_robot(paths["urdf"]).name == "paper_rrrs"
    with pytest.raises(mp.UserError, match="paper_rrs: no such file, nor a shipped example"):
        mp.generate("paper_rrs", tmp_path / "q")
