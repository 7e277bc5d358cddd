"""Readings from lab recordings: ROS bags of JointState (ROS 2 sqlite3 and MCAP, ROS 1) written with
rosbags from a simulated run through planned poses, imported by `modular-pkm readings`, calibrated.

The run: 50 poses planned for the paper robot, the actual robot's joints there (simulate_at, the
paper's Table I errors), visited in the tour's order at 100 Hz with 1e-4 rad encoder noise on every
sample, 2 s dwells and cubic moves between them (experiment.trajectory)."""
import json

import numpy as np
import pytest
from conftest import cli_run, one_error_line

from modular_pkm.calibration.corrections import correction_values
from modular_pkm.calibration.planning import plan_poses
from modular_pkm.experiment.simulation import simulate_at
from modular_pkm.experiment.trajectory import plan_tour, simulated_recording
from modular_pkm.experiment.validation import validate
from modular_pkm.io.measurements import read_measurements, read_scatter, write_measurements
from modular_pkm.io.rosbag import write_joint_states
from modular_pkm.kinematics import load_robot, sample_poses

NOISE = 1e-4
T0 = 1.7e9       # a wall-clock stamp, as a real recording has


@pytest.fixture(scope="module")
def lab(paper_robot, tmp_path_factory):
    """The simulated lab run: plan, actual readings, tour, recording, and the simulated CSV."""
    d = tmp_path_factory.mktemp("lab")
    plan = plan_poses(paper_robot, n=50, candidates=400)
    readings, ok = simulate_at(paper_robot, plan.joints)
    assert ok.all()
    tour = plan_tour(paper_robot, plan.joints)
    t, X = simulated_recording(tour, readings, noise=NOISE, seed=3, t0=T0)
    write_measurements(d / "sim.csv", paper_robot, readings)
    return dict(dir=d, plan=plan, readings=readings, tour=tour, t=t, X=X)


def _bag(lab, storage, paper_robot):
    path = lab["dir"] / (f"run-{storage}" + (".bag" if storage == "ros1" else ""))
    if not path.exists():
        write_joint_states(path, lab["t"], paper_robot.joint_names, lab["X"], storage=storage)
    return path


@pytest.mark.parametrize("storage", ["sqlite3", "mcap", "ros1"])
def test_a_bag_imports_to_the_simulated_readings_within_the_averaged_noise(lab, storage, paper_robot, paper_urdf):
    bag = _bag(lab, storage, paper_robot)
    out = lab["dir"] / f"meas-{storage}.csv"
    res = cli_run("readings", bag, "--robot", paper_urdf, "-o", out)
    assert res.exit_code == 0, res.output
    A = read_measurements(out, paper_robot)          # the robot line (fingerprint) and limits checked
    n, std = read_scatter(out, paper_robot)
    want = lab["readings"][lab["tour"].order]       # the poses in the order they were visited
    assert A.shape == want.shape == (50, 9)
    # 2 s dwells at 100 Hz, less the 0.1 s speed window and the 0.1 s trim at each end: ~170 samples each
    assert 150 <= n.min() <= n.max() <= 201
    assert np.allclose(std, NOISE, rtol=0.25)
    z = (A - want) / (std / np.sqrt(n[:, None]))     # each mean's error in its own standard errors
    assert np.abs(z).max() < 5.0
    assert 0.8 < np.mean(z ** 2) < 1.2              # 450 values: chi-square / 450 within +-0.2 at ~5 sigma
    assert "50 poses x 9 joints" in res.output


def test_calibrating_the_imported_csv_gives_the_simulated_csv_corrections(lab, paper_robot, paper_urdf, tmp_path):
    """The imported poses are the simulated ones plus the averaged noise (7.6e-6 rad), so their
    calibration differs from the exact one by what that noise allows: each correction within 4 of
    its reported standard deviations (the MAP posterior at the pooled noise of the averaged
    readings); gauge-free, the calibrated model predicts fresh poses' passive joints as well as
    the plan predicts for that noise (within a factor 2), while the exact calibration is exact."""
    bag = _bag(lab, "mcap", paper_robot)
    meas = tmp_path / "meas.csv"
    assert cli_run("readings", bag, "--robot", paper_urdf, "-o", meas).exit_code == 0
    reports = {}
    for name, csv, extra in (("sim", lab["dir"] / "sim.csv", []), ("meas", meas, ["--noise", "from-readings"])):
        res = cli_run("calibrate", paper_urdf, csv, "-o", tmp_path / f"{name}.urdf", "--report",
                      tmp_path / f"{name}.json", *extra)
        assert res.exit_code == 0, res.output
        reports[name] = json.loads((tmp_path / f"{name}.json").read_text())
    n, std = read_scatter(meas, paper_robot)
    sigma = float(np.sqrt(np.mean(std ** 2 / n[:, None])))
    assert reports["meas"]["uncertainty"]["sigma"] == pytest.approx(sigma, rel=1e-12)
    assert f"{sigma:.3g}" in cli_run("readings", bag, "--robot", paper_urdf, "-o", meas).output
    values = {k: correction_values(r["corrections"]) for k, r in reports.items()}
    std_of = dict(zip(reports["meas"]["uncertainty"]["parameter_names"],
                      reports["meas"]["uncertainty"]["parameter_std"]))
    assert set(values["sim"]) == set(values["meas"]) and len(values["sim"]) == 66
    z = {k: abs(values["meas"][k] - values["sim"][k]) / std_of[k] for k in values["sim"]}
    assert max(z.values()) < 4.0, sorted(z.items(), key=lambda kv: kv[1])[-3:]
    # gauge-free: passive joints of fresh poses of the actual robot, predicted by each calibrated model
    _, fresh = sample_poses(paper_robot, 30, seed=11)
    truth, ok = simulate_at(paper_robot, fresh)
    sim_rms = validate(load_robot(tmp_path / "sim.urdf"), truth[ok]).rms
    meas_rms = validate(load_robot(tmp_path / "meas.urdf"), truth[ok]).rms
    expected = lab["plan"].predicted_passive_rms / NOISE * sigma     # the plan's prediction at this noise
    assert sim_rms < 1e-10
    assert 0.3 * expected < meas_rms < 2.0 * expected, (meas_rms, expected)


# -- bad recordings: one line each -----------------------------------------------------------------

@pytest.fixture(scope="module")
def short_run(paper_robot):
    """A 3-pose run (1.5 s dwells, 100 Hz, 1e-4 rad noise): times, positions, names."""
    home = paper_robot.kin.mode.home_joints
    poses = home + np.array([[0.01], [0.02], [-0.01]]) * np.ones(9)
    tour = plan_tour(paper_robot, poses, dwell=1.5)
    t, X = simulated_recording(tour, poses, noise=NOISE, seed=1, t0=T0)
    return t, X, list(paper_robot.joint_names)


def _bad(tmp_path, paper_urdf, t, X, names, *options, storage="mcap"):
    bag = write_joint_states(tmp_path / "bad", t, names, X, storage=storage)
    out = tmp_path / "m.csv"
    res = cli_run("readings", bag, "--robot", paper_urdf, "-o", out, *options)
    assert res.exit_code == 0 or not out.exists()
    return res


def test_a_short_run_imports_its_three_poses(short_run, paper_urdf, tmp_path, paper_robot):
    t, X, names = short_run
    res = _bad(tmp_path, paper_urdf, t, X, names, storage="sqlite3")
    assert res.exit_code == 0, res.output
    assert read_measurements(tmp_path / "m.csv", paper_robot).shape == (3, 9)


def test_a_long_recording_reports_progress(short_run, paper_urdf, tmp_path, monkeypatch):
    import modular_pkm.io.rosbag as rosbag

    monkeypatch.setattr(rosbag, "PROGRESS_FROM", 100)
    res = _bad(tmp_path, paper_urdf, *short_run)
    assert res.exit_code == 0
    assert "modular-pkm: messages of /joint_states 601/601" in res.stderr


def test_no_such_topic(short_run, paper_urdf, tmp_path):
    res = _bad(tmp_path, paper_urdf, *short_run, "--topic", "/robot/joint_states")
    one_error_line(res, "no topic /robot/joint_states", "its JointState topics: /joint_states")


def test_no_still_segment(short_run, paper_urdf, tmp_path):
    t, X, names = short_run
    moving = X + 0.05 * (t - t[0])[:, None]           # a slow drift on top: never still
    one_error_line(_bad(tmp_path, paper_urdf, t, moving, names), "no still segment", "longest still stretch")


def test_a_joint_never_published(short_run, paper_urdf, tmp_path):
    t, X, names = short_run
    one_error_line(_bad(tmp_path, paper_urdf, t, X[:, :8], names[:8]), "never published: leg3_q3")


def test_renamed_joints_are_named_and_mapped(short_run, paper_urdf, tmp_path, paper_robot):
    t, X, names = short_run
    renamed = names[:-1] + ["joint_9"]
    line = one_error_line(_bad(tmp_path, paper_urdf, t, X, renamed), "never published: leg3_q3", "joint_9", "--map")
    assert "leg1_q1" not in line
    (tmp_path / "bad").rename(tmp_path / "renamed")
    res = cli_run("readings", tmp_path / "renamed", "--robot", paper_urdf, "-o", tmp_path / "m.csv",
                  "--map", "joint_9=leg3_q3")
    assert res.exit_code == 0, res.output
    one_error_line(cli_run("readings", tmp_path / "renamed", "--robot", paper_urdf, "-o", tmp_path / "n.csv",
                           "--map", "joint_8=leg3_q3"), "--map renames joint_8, not recorded")


def test_a_clock_jump(short_run, paper_urdf, tmp_path):
    t, X, names = short_run
    jumped = t + np.where(np.arange(t.size) >= 200, 5.0, 0.0)
    one_error_line(_bad(tmp_path, paper_urdf, jumped, X, names), "clock jumps forward by 5.01 s", "messages 200 and 201")


def test_messages_out_of_order(short_run, paper_urdf, tmp_path):
    t, X, names = short_run
    swapped = t.copy()
    swapped[[100, 101]] = t[[101, 100]]          # header stamps swapped, received in order
    bag = write_joint_states(tmp_path / "bad", swapped, names, X, recorded=t)
    res = cli_run("readings", bag, "--robot", paper_urdf, "-o", tmp_path / "m.csv")
    one_error_line(res, "out of order", "message 102 is stamped 0.01 s before message 101")


def test_readings_in_degrees_are_said_like_a_csvs(short_run, paper_urdf, tmp_path):
    """A driver publishing degrees (not REP 103's rad): the CSV checks' warning, as for a CSV."""
    t, X, names = short_run
    res = _bad(tmp_path, paper_urdf, t, np.degrees(X), names, "--max-speed", "1")
    assert res.exit_code == 0
    assert "they look like degrees" in res.stderr


def test_not_a_bag(paper_urdf, tmp_path):
    (tmp_path / "x.bag").write_text("hello")
    res = cli_run("readings", tmp_path / "x.bag", "--robot", paper_urdf, "-o", tmp_path / "m.csv")
    one_error_line(res, "x.bag: not a ROS 1 or ROS 2 bag")


def test_noise_from_readings_needs_the_scatter_columns(lab, paper_urdf, tmp_path):
    res = cli_run("calibrate", paper_urdf, lab["dir"] / "sim.csv", "-o", tmp_path / "c.urdf", "--report",
                  tmp_path / "c.json", "--noise", "from-readings")
    one_error_line(res, "--noise from-readings", "no scatter columns")
    assert not (tmp_path / "c.json").exists()


def test_scatter_columns_are_all_or_none(lab, paper_robot, tmp_path):
    text = (lab["dir"] / "sim.csv").read_text().splitlines()
    assert read_scatter(lab["dir"] / "sim.csv", paper_robot) is None       # files without them still read
    header = text[1] + ",samples"
    rows = [r + ",100" for r in text[2:]]
    (tmp_path / "half.csv").write_text("\n".join([text[0], header] + rows) + "\n")
    with pytest.raises(Exception, match="scatter columns .*std_leg1_q1.* missing"):
        read_measurements(tmp_path / "half.csv", paper_robot)
