"""The Python API as a user calls it (issue 22 item 6): paths and arrays alike, and the same
one-line UserErrors as the command line, never a traceback from deep inside."""
import numpy as np
import pytest

import modular_pkm as mp
from conftest import cli_run, one_error_line
from modular_pkm.calibration.planning import plan_poses
from modular_pkm.support.errors import MeasurementError, URDFError, UserError


@pytest.fixture(scope="module")
def readings_csv(paper_urdf, tmp_path_factory):
    csv = tmp_path_factory.mktemp("api") / "m.csv"
    assert cli_run("simulate", paper_urdf, "--poses", 20, "-o", csv).exit_code == 0
    return csv


def test_load_robot_of_urdf_text_does_not_echo_it(paper_urdf):
    text = paper_urdf.read_text()
    for given in (text, text.encode()):
        with pytest.raises(URDFError) as err:
            mp.load_robot(given)
        assert len(str(err.value)) < 200 and "<robot" not in str(err.value)
        assert f"given URDF text ({len(text)} characters), expected the path of a .urdf file" in str(err.value)
    with pytest.raises(URDFError, match="expected the path of a .urdf file, got int"):
        mp.load_robot(3)


def test_a_robot_may_be_given_as_its_path(paper_urdf, paper_robot, readings_csv):
    """calibrate, validate, simulate and plan_poses take the URDF path as the CLI does: the same
    numbers as with the loaded robot."""
    by_path = mp.calibrate(str(paper_urdf), readings_csv, max_iter=3)
    loaded = mp.calibrate(paper_robot, readings_csv, max_iter=3)
    assert by_path.rms == loaded.rms and by_path.iterations == loaded.iterations
    assert mp.validate(paper_urdf, readings_csv).rms == mp.validate(paper_robot, readings_csv).rms
    assert np.array_equal(mp.simulate(paper_urdf, 3, seed=1).readings, mp.simulate(paper_robot, 3, seed=1).readings)
    assert np.array_equal(plan_poses(paper_urdf, 14, 30).joints, plan_poses(paper_robot, 14, 30).joints)
    with pytest.raises(URDFError, match="given URDF text"):
        mp.calibrate(paper_urdf.read_text(), readings_csv)


def test_readings_as_a_path_or_an_array(paper_robot, readings_csv):
    from modular_pkm.io.measurements import read_readings

    array = read_readings(readings_csv, paper_robot)
    assert mp.calibrate(paper_robot, str(readings_csv), max_iter=2).rms == mp.calibrate(paper_robot, array,
                                                                                         max_iter=2).rms
    with pytest.raises(MeasurementError, match="no readings"):
        mp.calibrate(paper_robot, np.zeros((0, 9)))
    with pytest.raises(MeasurementError, match="no readings"):
        mp.validate(paper_robot, np.zeros((0, 9)))


@pytest.mark.parametrize("max_iter", [0, -1, 2.5, True])
def test_max_iter_refused_as_the_cli_does(paper_robot, paper_urdf, readings_csv, max_iter):
    with pytest.raises(UserError) as err:
        mp.calibrate(paper_robot, readings_csv, max_iter=max_iter)
    assert str(err.value).startswith("--max-iter: must be at least 1, got ")
    if max_iter == 0:
        line = one_error_line(cli_run("calibrate", paper_urdf, readings_csv, "-o", readings_csv.parent / "C.urdf",
                                      "--report", readings_csv.parent / "r.json", "--max-iter", 0))
        assert line == f"modular-pkm: error: {err.value}"
        assert not (readings_csv.parent / "C.urdf").exists()
