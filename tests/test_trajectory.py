"""plan-poses --trajectory: the planned poses in a short, checked visiting order, timed for a controller
(a ROS 2 FollowJointTrajectory goal as YAML, and a CSV)."""
import csv

import numpy as np
import yaml
from conftest import cli_run, one_error_line

from modular_pkm.experiment.trajectory import check_moves
from modular_pkm.io.measurements import read_measurements


def test_plan_poses_writes_a_checked_short_tour(paper_urdf, paper_robot, tmp_path):
    res = cli_run("plan-poses", paper_urdf, "-n", 20, "--candidates", 200, "-o", tmp_path / "poses.csv",
                  "--trajectory", tmp_path / "tour.yaml", "--dwell", 1.5, "--joint-speed", 0.3)
    assert res.exit_code == 0, res.output
    planned = read_measurements(tmp_path / "poses.csv", paper_robot)
    act = paper_robot.active_mask
    text = (tmp_path / "tour.yaml").read_text()
    goal = yaml.safe_load(text)["trajectory"]
    home_line = text.splitlines()[1]
    assert home_line.startswith("# home, where it starts")
    assert np.allclose(yaml.safe_load(home_line.split(": ", 1)[1]), paper_robot.kin.mode.home_joints[act], atol=1e-9)
    assert goal["joint_names"] == [n for n, a in zip(paper_robot.joint_names, act) if a]
    times = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in goal["points"]]
    P = np.array([p["positions"] for p in goal["points"]])
    assert len(P) == 40 and np.all(np.diff(times) > 0)
    assert all(p["velocities"] == [0.0] * 6 for p in goal["points"])
    assert np.array_equal(P[0::2], P[1::2]) and np.allclose(np.subtract(times[1::2], times[0::2]), 1.5)
    rows = list(csv.DictReader((tmp_path / "tour.csv").open()))
    order = [int(r["pose"]) - 1 for r in rows]
    assert sorted(order) == list(range(20))                          # every planned pose, once
    assert np.allclose(P[0::2], planned[order][:, act], atol=1e-15)
    # every move's cubic peak speed 1.5 |dq| / T within --joint-speed
    home = paper_robot.kin.mode.home_joints[act]
    starts = np.vstack([home, P[0::2][:-1]])
    T = np.array(times[0::2]) - np.r_[0.0, times[1::2][:-1]]
    assert np.all(1.5 * np.abs(P[0::2] - starts).max(axis=1) / T <= 0.3 + 1e-9)
    # shorter than the planned order, and no 2-opt reversal shortens it (checked here, not by the planner)
    A = np.vstack([home, P[0::2]])
    D = np.abs(A[:, None] - A[None]).max(axis=2)
    length = sum(D[k, k + 1] for k in range(20))
    in_order = np.vstack([home, planned[:, act]])
    assert length < sum(np.abs(in_order[k + 1] - in_order[k]).max() for k in range(20))
    for i in range(1, 20):
        for j in range(i + 1, 21):
            new = D[i - 1, j] - D[i - 1, i] + (D[i, j + 1] - D[j, j + 1] if j < 20 else 0.0)
            assert new > -1e-9
    assert "points along the straight moves checked" in res.output


def test_check_moves_refuses_a_move_the_loops_cannot_follow(paper_robot):
    """A straight move from home to active joints 0.8 rad further: along it the loops cannot
    close (the forward displacement fails), so the move is refused; a 10 mrad move passes."""
    home = paper_robot.kin.mode.home_joints
    far = home.copy()
    far[paper_robot.active_mask] += 0.8
    assert check_moves(paper_robot, np.stack([home, home + 0.01])).tolist() == [True]
    assert check_moves(paper_robot, np.stack([home, far])).tolist() == [False]


def test_trajectory_options_are_checked(paper_urdf, tmp_path):
    base = ("plan-poses", paper_urdf, "-n", 20, "--candidates", 100, "-o", tmp_path / "p.csv")
    one_error_line(cli_run(*base, "--trajectory", tmp_path / "t.json"), "--trajectory", ".yaml")
    one_error_line(cli_run(*base, "--trajectory", tmp_path / "t.yaml", "--dwell", 0), "--dwell 0")
    assert not (tmp_path / "p.csv").exists()
