"""docs/how-to/lab-loop.md runs as written: every ``$ `` line of its console blocks, in order, in a
fresh folder. The two ROS lines (record, send the goal) are the one step a test cannot run: there
the robot is simulated -- the actual robot (the paper's Table I errors) driven through the goal in
tour.yaml from 3 s at home, joint states at 100 Hz with 1e-4 rad encoder noise, written as the bag `ros2 bag record
-o run1` would have written."""
import re
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import cli_run
from lxml import etree

from modular_pkm.experiment.simulation import simulate_at
from modular_pkm.experiment.trajectory import Tour, simulated_recording
from modular_pkm.io.measurements import read_measurements
from modular_pkm.io.rosbag import write_joint_states
from modular_pkm.kinematics import load_robot

PAGE = Path(__file__).resolve().parents[1] / "docs" / "how-to" / "lab-loop.md"


def page_commands(text: str) -> list[str]:
    """The ``$ `` lines of the page's console blocks, in order."""
    blocks = re.findall(r"```console\n(.*?)```", text, flags=re.S)
    return [line[2:].strip() for block in blocks for line in block.splitlines() if line.startswith("$ ")]


def drive_and_record(bag: Path) -> None:
    """The simulated lab: the goal in tour.yaml (active joints, times) on the actual robot."""
    robot = load_robot("robot/robot.urdf")
    goal = yaml.safe_load(Path("tour.yaml").read_text())["trajectory"]
    assert goal["joint_names"] == list(np.array(robot.joint_names)[robot.active_mask])
    points = goal["points"]
    times = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points])
    active = np.array([p["positions"] for p in points])[0::2]
    planned = read_measurements("poses.csv", robot)
    # the planned pose each goal point holds (its passive joints start the forward displacement)
    which = [int(np.argmin(np.abs(planned[:, robot.active_mask] - a).max(axis=1))) for a in active]
    assert sorted(which) == list(range(len(planned)))
    actual, ok = simulate_at(robot, np.vstack([robot.kin.mode.home_joints, planned[which]]))
    assert ok.all()
    tour = Tour(order=np.arange(len(which)), joints=actual,
                arrive=np.r_[0.0, times[0::2]], leave=np.r_[0.0, times[1::2]], active_mask=robot.active_mask,
                active_names=tuple(goal["joint_names"]), checked_points=0)
    # 3 s at home before the goal is sent: that still stretch becomes a pose too
    t, X = simulated_recording(tour, actual[1:], noise=1e-4, seed=7, t0=1.7e9, lead=3.0)
    write_joint_states(bag, t, robot.joint_names, X, storage="sqlite3")


def _origins(path: str) -> dict:
    root = etree.parse(path).getroot()
    out = {}
    for j in root.iter("joint"):
        o = j.find("origin")
        vals = [] if o is None else [float(v) for k in ("xyz", "rpy") for v in o.get(k, "0 0 0").split()]
        out[j.get("name")] = np.array(vals)
    return out


@pytest.mark.slow
def test_the_lab_loop_page_runs_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    commands = page_commands(PAGE.read_text())
    assert [c.split()[0] for c in commands] == ["modular-pkm"] * 2 + ["ros2"] * 2 + ["modular-pkm"] * 5 + \
        ["xacro", "check_urdf"]
    printed = []
    for command in commands:
        args = shlex.split(command)
        if args[:3] == ["ros2", "bag", "record"]:
            drive_and_record(Path(args[args.index("-o") + 1]))
        elif args[:2] == ["ros2", "action"]:
            assert args[-1] == "$(cat tour.yaml)"        # the goal the simulated run followed
        elif args[0] == "modular-pkm":
            res = cli_run(*args[1:])
            assert res.exit_code == 0, (command, res.output)
            printed.append(res.output)
        else:       # "$(modular-pkm ...)" as the shell substitutes it: the command's stdout
            for i, a in enumerate(args):
                if a.startswith("$(modular-pkm ") and a.endswith(")"):
                    res = cli_run(*shlex.split(a[2:-1])[1:])
                    assert res.exit_code == 0, (a, res.output)
                    args[i] = res.stdout.strip()
            proc = subprocess.run(args, capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, (command, proc.stderr)
    # readings: home + 50 poses; calibrate: converged with the noise from the readings; validate: the
    # calibrated model predicts the readings' passive joints about 1000 times better than nominal
    assert "51 poses x 9 joints" in printed[2]
    assert "given (--noise)" in printed[3]
    nominal, calibrated = (float(re.search(r"passive-joint RMS ([0-9.e+-]+) rad", p)[1]) for p in printed[4:6])
    assert nominal > 1e-2 and calibrated < 2e-5
    # write-back: the xacro with the calibration file gives the calibrated URDF's joint origins
    a, b = _origins("robot/calibrated.urdf"), _origins("robot/calibrated-xacro.urdf")
    assert a.keys() == b.keys()
    assert all(np.allclose(a[k], b[k], atol=1e-12) for k in a)
    assert any(not np.allclose(a[k], c) for k, c in _origins("robot/robot.urdf").items())
