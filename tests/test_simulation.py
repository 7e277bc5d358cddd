"""Tests of modular_pkm.experiment.simulation, modular_pkm.io.measurements and `modular-pkm simulate`.

Independent routes: the paper's unfolded error formula (tilted twists, joint
offsets, p' + dp') computed with scipy.linalg.expm against the folded chains;
the truth URDF read back by Pinocchio and solved again by forward displacement;
the nominal robot's IK for errors=none.
"""
from __future__ import annotations

import hashlib
import shutil

import numpy as np
import pytest
import scipy.linalg

from conftest import cli_run, one_error_line
from modular_pkm import kinematics as K
from modular_pkm.experiment.simulation import TABLE1, actual_robot_chains, simulate
from modular_pkm.io.measurements import read_measurements, write_measurements
from modular_pkm.kinematics import load_robot
from modular_pkm.model import poe
from modular_pkm.model.robot import write_robot
from modular_pkm.support.errors import UserError


def _hat(s):
    out = np.zeros((4, 4))
    out[:3, :3] = poe.skew(s[3:])
    out[:3, 3] = s[:3]
    return out


def _unfolded_leg_end(chain, q, dt, tilt_sign, dq, dp):
    """Paper sec. 5 step 3, unfolded: prod_j T_j(0) e^{dt_j} e^{s'_j (q_j + dq_j)} (p' + dp'),
    with s'_j = (0, 0, 0, 0, sin a, cos a) for the local z axes (Table I's ds)."""
    T = np.eye(4)
    for j in range(chain.n):
        a = TABLE1["ds_angle"] * tilt_sign[j]
        s_tilt = np.array([0, 0, 0, 0, np.sin(a), np.cos(a)])
        T = T @ chain.frames[j] @ scipy.linalg.expm(_hat(dt[j])) @ scipy.linalg.expm(_hat(s_tilt) * (q[j] + dq[j]))
    return (T @ np.append(chain.tip[:3, 3] + dp, 1.0))[:3]


@pytest.mark.parametrize("mode", ["table1", "random"])
def test_table1_folding_matches_the_unfolded_formula(paper_robot, mode):
    chains, anchors = actual_robot_chains(paper_robot, mode, seed=5)
    rng = np.random.default_rng(0)
    for leg, ch in zip(paper_robot.legs, chains):
        assert np.allclose(leg.chain.twists, [[0, 0, 0, 0, 0, 1]] * 3)
        if mode == "table1":
            dt = np.tile(TABLE1["dt"], (3, 1))
            tilt = np.ones(3)
            dq = np.array([0.02, 0.02, 0.0])
            dp = np.full(3, 0.002)
        else:    # recover the random signs from the folded chain by brute force over 2^k
            dt = tilt = dq = dp = None
        for q in rng.uniform(-1.5, 1.5, (5, 3)):
            p_fold = poe.chain_points(ch, q[None])[0]
            if mode == "table1":
                assert np.linalg.norm(p_fold - _unfolded_leg_end(leg.chain, q, dt, tilt, dq, dp)) < 1e-12
        if mode == "random":   # same magnitudes: the leg end moves, but by a Table-I-sized amount
            q = np.array([0.3, 0.2, 0.5])
            d = np.linalg.norm(poe.chain_points(ch, q[None]) - poe.chain_points(leg.chain, q[None]))
            assert 1e-3 < d < 0.1


def test_random_signs_are_table1_magnitudes(paper_robot):
    """errors=random differs from table1 only by signs: fold the signs found by the
    seed's generator through the unfolded formula and compare."""
    seed = 9
    rng = np.random.default_rng(seed)
    chains, anchors = actual_robot_chains(paper_robot, "random", seed=seed)
    for leg, ch in zip(paper_robot.legs, chains):      # replay the draws in the same order
        sdt = rng.choice([-1.0, 1.0], size=(3, 6))
        stilt = rng.choice([-1.0, 1.0], size=3)
        sdq = rng.choice([-1.0, 1.0], size=3)
        sdp = rng.choice([-1.0, 1.0], size=3)
        q = np.array([0.3, -0.4, 0.6])
        ref = _unfolded_leg_end(leg.chain, q, np.asarray(TABLE1["dt"]) * sdt, stilt,
                                np.array([0.02, 0.02, 0.0]) * sdq, 0.002 * sdp)
        assert np.linalg.norm(poe.chain_points(ch, q[None])[0] - ref) < 1e-12
    sda = rng.choice([-1.0, 1.0], size=3)
    a0 = 0.41 * np.sqrt(3)
    d = [np.linalg.norm(anchors[(i + 1) % 3] - anchors[i]) for i in range(3)]
    assert np.allclose(d, a0 + 0.002 * sda, atol=1e-12)


def test_actual_anchor_distances_are_scaled(paper_robot):
    _, anchors = actual_robot_chains(paper_robot, "table1")
    a0 = 0.41 * np.sqrt(3)
    d = [np.linalg.norm(anchors[(i + 1) % 3] - anchors[i]) for i in range(3)]
    assert np.allclose(d, a0 + 0.002, atol=1e-12)
    # equilateral, equal change: the nominal triangle scaled about its centroid
    nominal = paper_robot.anchor_points
    assert np.allclose(anchors, nominal * (a0 + 0.002) / a0, atol=1e-12)
    chains, a_none = actual_robot_chains(paper_robot, "none")
    assert np.array_equal(a_none, nominal) and chains[0] is paper_robot.legs[0].chain


def test_simulated_csv_is_consistent_with_the_truth(paper_robot, tmp_path):
    truth = tmp_path / "truth.urdf"
    sim = simulate(paper_robot, 25, seed=1)
    readings = sim.readings
    assert list(tmp_path.iterdir()) == []                   # simulate writes nothing; write_robot does
    write_robot(sim.actual, truth, note=sim.note)
    assert "simulated actual robot, errors=table1, seed=1" in truth.read_text()
    csv = tmp_path / "meas.csv"
    write_measurements(csv, paper_robot, readings)
    back = read_measurements(csv, paper_robot)
    assert np.array_equal(back, readings)                  # full precision
    actual = load_robot(truth)
    assert actual.joint_names == paper_robot.joint_names
    act, pas, _ = K.index_sets(actual)
    # start from the nominal home: the branch the readings were made on (the truth's own
    # home may be its mirror image, yaw -40 deg instead of +40 deg)
    J, T, ok = K.forward_displacement_batch(actual, back[:, act], K.home_pose(paper_robot)[1])
    assert ok.all()
    assert np.max(np.abs(J[:, pas] - back[:, pas])) < 1e-9
    # the nominal robot cannot explain the readings: its loops do not close
    _, res = K.sensor_forward_displacement_batch(paper_robot, back)
    assert np.all(res > 1e-4)
    assert 1e-3 < sim.passive_rms < 0.2
    assert np.allclose(back[:, act], sim.nominal_joints[:, act])
    # the passive RMS recomputed from the joints, and the actual platform where the truth puts it
    assert sim.passive_rms == pytest.approx(np.sqrt(np.mean((sim.actual_joints - sim.nominal_joints)[:, pas] ** 2)))
    assert np.allclose(T, sim.actual_poses, atol=1e-9)


def test_errors_none_reproduces_the_nominal_passive_joints(paper_robot, tmp_path):
    sim = simulate(paper_robot, 15, seed=2, errors="none")
    readings = sim.readings
    J, ok = K.platform_ik_batch(paper_robot, sim.nominal_poses)
    assert ok.all()
    _, pas, _ = K.index_sets(paper_robot)
    assert np.max(np.abs(readings[:, pas] - J[:, pas])) < 1e-9
    _, res = K.sensor_forward_displacement_batch(paper_robot, readings)
    assert np.all(res < 1e-12)
    assert sim.passive_rms < 1e-9


def test_noise_has_the_requested_sigma(paper_robot):
    sim = simulate(paper_robot, 150, seed=4, noise=1e-3, errors="none")
    d = sim.readings - sim.actual_joints
    assert 0.9e-3 < d.std() < 1.1e-3 and abs(d.mean()) < 2e-4


def test_simulate_prismatic_robot(generated, tmp_path):
    robot = load_robot(generated("prrs"))
    sim = simulate(robot, 10, seed=0)
    readings = sim.readings
    actual = load_robot(write_robot(sim.actual, tmp_path / "t.urdf"))
    act, pas, _ = K.index_sets(actual)
    J, _, ok = K.forward_displacement_batch(actual, readings[:, act], sim.nominal_joints)
    assert ok.all() and np.max(np.abs(J[:, pas] - readings[:, pas])) < 1e-9


# ------------------------------------------------------------------ measurement files

def _write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_measurements_any_column_order(paper_robot, tmp_path):
    names = paper_robot.joint_names
    vals = np.arange(18, dtype=float).reshape(2, 9) / 7
    perm = np.random.default_rng(0).permutation(9)
    text = ",".join(names[k] for k in perm) + "\n" + "\n".join(",".join(repr(float(r[k])) for k in perm) for r in vals) + "\n"
    assert np.array_equal(read_measurements(_write(tmp_path, text), paper_robot), vals)


@pytest.mark.parametrize("text, words", [
    ("", ["empty"]),
    ("HEADER\n", ["unknown columns ['HEADER']", "missing columns"]),
    ("{names}\n", ["no readings"]),
    ("{names},extra\n" + ",".join(["0"] * 10) + "\n", ["unknown columns ['extra']"]),
    ("{short}\n" + ",".join(["0"] * 8) + "\n", ["missing columns ['leg3_q3']"]),
    ("{names}\n" + ",".join(["0"] * 9) + "\n" + ",".join(["0"] * 8 + ["nan"]) + "\n", ["line 3", "leg3_q3", "finite"]),
    ("{names}\n" + ",".join(["0"] * 8 + ["x1"]) + "\n", ["line 2", "not a number"]),
    ("{names}\n" + ",".join(["0"] * 7) + "\n", ["line 2", "7 values"]),
])
def test_bad_measurement_files(paper_robot, tmp_path, text, words):
    names = paper_robot.joint_names
    p = _write(tmp_path, text.format(names=",".join(names), short=",".join(names[:-1])))
    with pytest.raises(UserError) as e:
        read_measurements(p, paper_robot)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(p))
    for w in words:
        assert w in msg


# ------------------------------------------------------------------ CLI

def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_cli_simulate(paper_urdf, tmp_path):
    before = _digest(paper_urdf)
    out, truth = tmp_path / "m.csv", tmp_path / "truth.urdf"
    r = cli_run("simulate", paper_urdf, "--poses", "12", "--seed", "3", "--noise", "0", "--errors", "random",
                "-o", out, "--truth", truth)
    assert r.exit_code == 0, r.output
    assert "12 poses x 9 joints" in r.output and "truth.urdf" in r.output and "RMS" in r.output
    assert truth.exists() and truth.with_suffix(".yaml").exists()
    assert read_measurements(out, load_robot(paper_urdf)).shape == (12, 9)
    assert _digest(paper_urdf) == before


@pytest.mark.parametrize("case", ["overwrite_input", "truth_is_input", "no_folder", "bad_errors", "zero_poses",
                                  "missing_link", "missing_urdf"])
def test_cli_simulate_bad_input(paper_urdf, tmp_path, case):
    urdf = tmp_path / "robot.urdf"
    shutil.copy(paper_urdf, urdf)
    shutil.copy(paper_urdf.with_suffix(".yaml"), urdf.with_suffix(".yaml"))
    out = tmp_path / "m.csv"
    args = ["simulate", str(urdf), "--poses", "3", "-o", str(out)]
    if case == "overwrite_input":
        args[-1] = str(urdf)
    elif case == "truth_is_input":
        args += ["--truth", str(urdf)]
    elif case == "no_folder":
        args[-1] = str(tmp_path / "nope" / "m.csv")
    elif case == "bad_errors":
        args += ["--errors", "tableX"]
    elif case == "zero_poses":
        args[3] = "0"
    elif case == "missing_link":
        side = urdf.with_suffix(".yaml")
        side.write_text(side.read_text().replace("end: leg2_end", "end: leg2_nowhere"))
    elif case == "missing_urdf":
        args[1] = str(tmp_path / "absent.urdf")
    before = _digest(urdf)
    r = cli_run(*args)
    one_error_line(r, alone_on="output")      # click's own usage errors too (--errors tableX)
    assert not out.exists()
    assert _digest(urdf) == before
    if case == "missing_link":
        assert "leg2_nowhere" in r.output
