"""`modular-pkm loads` and the loads lines of `info`: what they print is what the API computes,
the figure is a PNG, and bad options are one line with nothing written."""
import re

import numpy as np
import pytest

from conftest import cli_run, one_error_line
from modular_pkm.design.evaluation import WORKSPACE_BOX
from modular_pkm.io.measurements import write_readings
from modular_pkm.kinematics import load_robot, sample_poses, sensor_forward_displacement_batch
from modular_pkm.kinematics.statics import Payload, loads, payload_capacity, platform_speed
from modular_pkm.kinematics.workspace import well_conditioned_box_poses


@pytest.mark.parametrize("name", ["paper_rrrs", "prrs", "rrrs_roll"])
def test_loads_reports_capacity_and_speed_with_a_figure(generated, tmp_path, name):
    urdf = generated(name)
    fig = tmp_path / "loads.png"
    res = cli_run("loads", urdf, "--payload", 5, "--com", "0,0,0.05", "--plot", fig)
    assert res.exit_code == 0, res.output
    robot = load_robot(urdf)
    T, J = well_conditioned_box_poses(robot, 200, WORKSPACE_BOX, seed=0)
    cap = payload_capacity(robot, J, T, (0, 0, 0.05))
    speed = platform_speed(robot, J, T)
    printed = float(re.search(r"payload capacity: ([0-9.e+]+) kg", res.output).group(1))
    assert printed == pytest.approx(cap.mass, rel=1e-3) and cap.mass > 5
    v = float(re.search(r"platform speed: ([0-9.e+-]+) m/s", res.output).group(1))
    assert v == pytest.approx(np.nanmin(speed.linear), rel=1e-3)
    rows = [ln for ln in res.output.splitlines() if re.match(r"\s+\d+\s+-?\d", ln)]
    assert len(rows) == len(T)                                     # one line per pose
    assert "payload is held at every pose" in res.output
    data = fig.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000


def test_loads_of_recorded_poses_and_an_overload(paper_urdf, paper_robot, tmp_path):
    """--poses: the CSV's poses, one line each; a payload past the capacity is NOT held and the
    lines say OVER where it is not."""
    _, joints = sample_poses(paper_robot, 4, seed=5, collisions=False)
    csv = write_readings(tmp_path / "poses.csv", paper_robot, joints)
    res = cli_run("loads", paper_urdf, "--poses", csv, "--payload", 2000)
    assert res.exit_code == 0, res.output
    assert "4 poses of" in res.output and "NOT held" in res.output
    assert res.output.count("OVER") == 4
    poses = sensor_forward_displacement_batch(paper_robot, joints)[0]
    assert loads(paper_robot, joints, poses, Payload(2000.0)).fractions.max(axis=1).min() > 1


def test_info_prints_home_capacity_and_speed(paper_urdf, paper_robot):
    res = cli_run("info", paper_urdf)
    assert res.exit_code == 0, res.output
    mode = paper_robot.kin.mode
    cap = payload_capacity(paper_robot, mode.home_joints, mode.home_T_BA)
    assert f"payload capacity at home: {cap.mass:.4g} kg" in res.output
    s = platform_speed(paper_robot, mode.home_joints, mode.home_T_BA)
    assert f"platform speed at home: {s.linear[0]:.4g} m/s" in res.output


@pytest.mark.parametrize("args, words", [
    (["--com", "0,0"], ["--com 0,0", "X,Y,Z"]),
    (["--com", "0,nan,0"], ["--com", "finite"]),
    (["--payload", "-1"], ["--payload -1"]),
    (["--plot", "fig.pdf"], ["fig.pdf", "PNG"]),
])
def test_loads_refuses_bad_options_in_one_line(paper_urdf, tmp_path, args, words):
    args = [str(tmp_path / a) if a.endswith(".pdf") else a for a in args]
    one_error_line(cli_run("loads", paper_urdf, *args), *words)
    assert list(tmp_path.iterdir()) == []
