"""Tests of modular_pkm.calibration: the seed paper's section 4 (eq. 12-31) and section 5.

Independent routes: every Jacobian against central finite differences of the
full nonlinear model (exp(dt) applied to the frames, leg ends recomputed with
poe.chain_points, distances recomputed); the constrained truncated-SVD step
against a KKT solve; the scale null direction against an exact nonlinear
scaling; the data are closed loops of a perturbed robot solved with
scipy.optimize here, and the calibrated robot is judged by the forward
displacement of kinematics (a different solver) on held-out poses.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from conftest import cli_run, one_error_line
from modular_pkm import calibration as cal
from modular_pkm.kinematics import load_robot
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances, anchor_pairs
from modular_pkm.support.errors import UserError

# the PRRS robot (vertical linear axes): kinematics.home_pose's joints, rounded
PRRS_HOME = np.array([0.2, -0.825468, 0.444027])


# ---------------------------------------------------------------- helpers

def perturbed(chains, rng, dv=0.002, dw=0.02, dp=0.002):
    """An 'actual' robot: every frame T <- T exp(dt) (as the paper's section 5, step 3)
    with |dt| components up to Table I's sizes, and p' <- p' + dp'."""
    out = []
    for c in chains:
        frames = np.array([c.frames[j] @ poe.twist_exp(np.concatenate([rng.uniform(-dv, dv, 3),
                                                                        rng.uniform(-dw, dw, 3)]), 1.0)
                           for j in range(c.n)])
        tip = c.tip.copy()
        tip[:3, 3] += rng.uniform(-dp, dp, 3)
        out.append(poe.replace_chain(c, frames=frames, tip=tip))
    return out


def solve_passive(chains, a, active, guess, iters=40):
    """Passive joints (the last of each leg) that close the three loops, for many poses:
    Newton on the leg-end distances = a, with a central-difference Jacobian (vectorised
    over poses; independent of kinematics.forward_displacement).  active (m,3,2), guess (m,3)."""
    def dist(q3):
        q3 = np.atleast_2d(q3)
        return cal.leg_end_distances(chains, [np.column_stack([active[:, i], q3[:, i]]) for i in range(3)])
    q3, h = np.array(guess, dtype=float), 1e-7
    for _ in range(iters):
        e = dist(q3) - a
        J = np.empty((q3.shape[0], 3, 3))
        for c in range(3):
            dq = np.zeros_like(q3)
            dq[:, c] = h
            J[:, :, c] = (dist(q3 + dq) - dist(q3 - dq)) / (2 * h)
        step = -np.linalg.solve(J, e[..., None])[..., 0]
        q3 += step / np.maximum(np.max(np.abs(step), axis=1) / 0.2, 1.0)[:, None]
    return q3, np.max(np.abs(dist(q3) - a), axis=1), np.sign(np.linalg.det(J))


def readings(chains, a, home, m, seed, spread=0.3, noise=0.0):
    """m joint-reading rows (robot.joint_names order) of the robot (chains, a) near home:
    random active joints, the passive ones solved (poses that do not close are dropped)."""
    rng = np.random.default_rng(seed)
    act = home[:2] + rng.uniform(-spread, spread, (8 * m, 3, 2))
    q3, res, branch = solve_passive(chains, a, act, np.full((8 * m, 3), home[2]))
    home_branch = solve_passive(chains, a, np.broadcast_to(home[:2], (1, 3, 2)), [[home[2]] * 3])[2]
    # one assembly branch: that of home (sign of det d(distances)/d(passive joints))
    good = (res < 1e-13) & np.all(np.abs(q3 - home[2]) < 0.8, axis=1) & (branch == home_branch)
    M = np.concatenate([act, q3[..., None]], axis=2).reshape(8 * m, 9)[good][:m]
    assert M.shape[0] == m, "too few closed poses"
    return M + rng.normal(0.0, noise, M.shape) if noise else M


def full_residual(chains, a, Qs, x, layout):
    """y(x) = a(x) - d(x) of the full nonlinear model after the update of eq. (30),
    with the leg ends from poe.chain_points (not the Jacobian's code)."""
    new, na = cal.apply_correction(chains, a, x, layout)
    P = [poe.chain_points(c, Q) for c, Q in zip(new, Qs)]
    d = np.stack([np.linalg.norm(P[k] - P[i], axis=1) for i, k in anchor_pairs(3)], axis=1)
    return (na[None, :] - d).ravel()


def closed_readings(robot, chains, a, n, seed):
    """The paper's section-5 procedure: n poses of the nominal robot (kinematics.sample_poses,
    away from singularities), their active joints kept, the passive joints of the robot
    (chains, a) solved from the nominal ones."""
    from modular_pkm.kinematics import sample_poses
    _, J = sample_poses(robot, n, seed=seed, translation=0.05, rotation_deg=10.0)
    J = J.reshape(n, 3, 3)
    q3, res, _ = solve_passive(chains, a, J[:, :, :2], J[:, :, 2])
    assert np.max(res) < 1e-13 and np.max(np.abs(q3 - J[:, :, 2])) < 0.3
    return np.concatenate([J[:, :, :2], q3[..., None]], axis=2).reshape(n, 9)


@pytest.fixture(scope="module")
def paper(paper_robot):
    """The paper robot, an actual robot with Table-I-sized frame errors and +2 mm
    distances, and 60 closed-loop poses of it (50 to fit, 10 to hold out)."""
    chains = [leg.chain for leg in paper_robot.legs]
    a0 = anchor_distances(paper_robot)
    actual = perturbed(chains, np.random.default_rng(7))
    a_act = a0 + 0.002
    M = closed_readings(paper_robot, actual, a_act, 60, seed=3)
    return {"robot": paper_robot, "chains": chains, "a0": a0, "actual": actual, "a_act": a_act, "M": M}


@pytest.fixture(scope="module")
def paper_result(paper):
    return cal.calibrate(paper["robot"], paper["M"], holdout=10)


# ---------------------------------------------------------------- eq. (16)-(19)

def test_position_transition_is_the_twist_acting_on_a_point():
    rng = np.random.default_rng(0)
    p, dt = rng.normal(size=3), rng.normal(size=6)
    direct = (poe.twist_hat(dt) @ np.append(p, 1.0))[:3]     # dt^ [p; 1] (eq. 16, left side)
    assert np.allclose(cal.position_transition(p) @ dt, direct, atol=1e-15)
    # the worked example of the docstring
    assert np.allclose(cal.position_transition([1.0, 0, 0]) @ [0, 0, 0, 0, 0, 1.0], [0, 1, 0])


def _random_chain(rng, types):
    n = len(types)
    frames = np.array([poe.twist_exp(rng.normal(size=6), 1.0) for _ in range(n)])
    twists = []
    for t in types:
        w = rng.normal(size=3)
        w /= np.linalg.norm(w)
        twists.append(np.r_[np.zeros(3), w] if t == "revolute" else np.r_[w, np.zeros(3)])
    tip = poe.twist_exp(rng.normal(size=6), 1.0)
    return poe.Chain(root="b", tip_link="e", joint_names=tuple(f"j{i}" for i in range(n)),
                     joint_types=tuple(types), frames=frames, twists=np.array(twists), tip=tip)


@pytest.mark.parametrize("types", [("revolute",) * 3, ("prismatic", "revolute", "revolute", "prismatic")])
def test_leg_end_jacobian_matches_central_differences(types):
    """J_i of eq. (19) against central differences of T <- exp(h e_k) T (eq. 30),
    leg ends recomputed by poe.chain_points."""
    rng = np.random.default_rng(len(types))
    chain = _random_chain(rng, types)
    Q = rng.uniform(-1.5, 1.5, (5, chain.n))
    p, J = cal.leg_end_jacobian_wrt_parameters(chain, Q)
    assert np.allclose(p, poe.chain_points(chain, Q), atol=1e-14)
    lay = cal.ParameterLayout((chain.n,))
    h = 1e-6
    fd = np.empty_like(J)
    for k in range(6 * chain.n + 3):
        x = np.zeros(lay.n)
        x[k] = h
        pp = poe.chain_points(cal.apply_correction([chain], [1.0], x, lay)[0][0], Q)
        pm = poe.chain_points(cal.apply_correction([chain], [1.0], -x, lay)[0][0], Q)
        fd[:, :, k] = (pp - pm) / (2 * h)
    assert np.max(np.abs(J - fd)) < 1e-8


@pytest.mark.parametrize("robot_name", ["paper_rrrs", "prrs"])
def test_identification_matrix_matches_central_differences(generated, robot_name):
    """A = [J -I] of eq. (27): y(x) = y(0) - A x to first order, every column."""
    robot = load_robot(generated(robot_name))
    chains = [leg.chain for leg in robot.legs]
    a = anchor_distances(robot)
    rng = np.random.default_rng(1)
    Q = rng.uniform(-1.0, 1.0, (4, 9))
    Qs = [Q[:, sl] for sl in robot.joint_slices]
    y, A, _ = cal.identification_matrix(chains, Qs, a)
    lay = cal.ParameterLayout((3, 3, 3))
    assert A.shape == (12, 66) and lay.n == 66 and lay.n_frame == 63
    assert np.allclose(y, full_residual(chains, a, Qs, np.zeros(66), lay), atol=1e-14)
    h = 1e-6
    fd = np.empty_like(A)
    for k in range(66):
        x = np.zeros(66)
        x[k] = h
        fd[:, k] = -(full_residual(chains, a, Qs, x, lay) - full_residual(chains, a, Qs, -x, lay)) / (2 * h)
    assert np.max(np.abs(A - fd)) < 1e-8


# ---------------------------------------------------------------- scale and gauge

def test_scale_direction_is_an_exact_symmetry_of_the_revolute_model(paper):
    """Scaling every translation and distance by (1+eps) scales y exactly, so A s = -y
    (null at a fitted model) and scale_visibility is round-off; a linear axis breaks it."""
    chains, a0 = paper["chains"], paper["a0"]
    Qs = [paper["M"][:, sl] for sl in paper["robot"].joint_slices]
    lay = cal.ParameterLayout((3, 3, 3))
    y, A, _ = cal.identification_matrix(chains, Qs, a0)
    s = cal.scale_direction(chains, a0)
    assert np.allclose(A @ s, -y, atol=1e-14)
    eps = 1e-3   # nonlinear: frames' translations scaled, not exp(eps s) applied
    scaled = []
    for c in chains:
        fr = c.frames.copy()
        fr[:, :3, 3] *= 1 + eps
        tip = c.tip.copy()
        tip[:3, 3] *= 1 + eps
        scaled.append(poe.replace_chain(c, frames=fr, tip=tip))
    y2 = full_residual(scaled, a0 * (1 + eps), Qs, np.zeros(lay.n), lay)
    assert np.allclose(y2, (1 + eps) * y, atol=1e-14)
    assert cal.scale_visibility(chains, Qs) < 1e-12


def test_prismatic_robot_observes_scale(generated):
    robot = load_robot(generated("prrs"))
    chains = [leg.chain for leg in robot.legs]
    rng = np.random.default_rng(2)
    # the three legs' linear axes at different heights (equal heights translate all leg ends alike)
    M = np.tile(PRRS_HOME, 3)[None, :] + rng.uniform(-0.1, 0.1, (30, 9))
    Qs = [M[:, sl] for sl in robot.joint_slices]
    assert cal.scale_visibility(chains, Qs) > 1e-3
    g = cal.choose_gauge(chains, Qs, anchor_distances(robot), {})
    assert g.kind == "none" and g.scale_observable


def test_constrained_tsvd_is_the_minimum_norm_constrained_least_squares():
    """Against the KKT system solved by lstsq plus a projection off the common null space."""
    rng = np.random.default_rng(5)
    A = rng.normal(size=(40, 12)) @ np.diag([1, 1, 1, 1, 1, 1, 1, 1, 1, 1e-3, 0, 0])   # rank 10
    y = rng.normal(size=40)
    C = np.zeros((1, 12))
    C[0, 9:] = 1.0
    r = np.array([0.3])
    step = cal.constrained_tsvd(A, y, C, r)
    assert np.allclose(C @ step.x, r, atol=1e-14)
    # KKT: [A^T A  C^T; C 0] [x; l] = [A^T y; r]; its min-norm solution then projected onto
    # the orthogonal complement of null(A) & null(C) gives the unique min-norm answer.
    K = np.block([[A.T @ A, C.T], [C, np.zeros((1, 1))]])
    sol = np.linalg.lstsq(K, np.r_[A.T @ y, r], rcond=None)[0][:12]
    Z = scipy.linalg.null_space(np.vstack([A, C]))
    sol -= Z @ (Z.T @ sol)
    assert np.allclose(step.x, sol, atol=1e-9)
    assert step.rank == 10   # one of the 11 (A restricted to C's null space) is 0


# ---------------------------------------------------------------- the paper's section 5

def test_paper_rank_is_42_at_nominal_and_41_calibrated(paper_result):
    rep = paper_result.report
    assert rep["n_parameters"] == 66
    assert rep["rank_initial"] == 42      # the 42nd: the scale, seen through the residual
    assert rep["rank"] == 41
    assert rep["rank_gauged"] == 41 and rep["rank_generic_poses"] == 41
    sv = np.array(rep["singular_values"])
    assert sv[40] / sv[0] > 1e-4 and sv[41] / sv[0] < 1e-12   # a clear gap at the tolerance
    assert rep["condition_number_ungauged"] == pytest.approx(sv[0] / sv[40])
    sg = np.array(rep["singular_values_gauged"])
    assert rep["condition_number"] == pytest.approx(sg[0] / sg[40]) and sg[41] / sg[0] < 1e-12
    assert rep["observability_index"] > 0


def test_paper_rms_falls_below_a_micrometre_in_four_iterations(paper_result, paper):
    h = paper_result.report["rms_history_m"]
    assert paper_result.converged
    assert 1e-3 < h[0] < 0.05                     # mm scale at the nominal model
    assert min(h[:5]) < 1e-6                      # below 1 um within 3-4 iterations
    assert h[-1] < 1e-9
    assert all(b <= a * (1 + 1e-9) + 1e-15 for a, b in zip(h, h[1:]))


def test_perimeter_gauge_keeps_size_and_gets_the_shape(paper_result, paper):
    """Default gauge: the perimeter stays nominal, so the calibrated robot is the actual one
    scaled by P0/P_actual; the distances' ratios are the actual ones."""
    a_c, a_act, a0 = paper_result.distances, paper["a_act"], paper["a0"]
    assert a_c.sum() == pytest.approx(a0.sum(), abs=1e-12)
    scale = a0.sum() / a_act.sum()
    assert np.allclose(a_c, scale * a_act, rtol=1e-8)
    assert np.all(np.abs(a_c / a_act - 1) < 0.01)            # the 1 % check (0.28 % here)
    assert paper_result.report["gauge"]["kind"] == "perimeter"


def test_known_distance_gauge_recovers_the_actual_distances(paper):
    res = cal.calibrate(paper["robot"], paper["M"][:50], known_distances={"a12": paper["a_act"][0]})
    assert res.report["gauge"]["kind"] == "known_distances"
    assert np.allclose(res.distances, paper["a_act"], rtol=1e-9)


def test_calibrated_robot_predicts_heldout_passive_joints(paper_result):
    h = paper_result.report["heldout_passive_rms_rad"]
    assert h["failed_after"] == 0 and h["n_poses"] == 10
    assert h["after"] < 1e-8
    assert h["before"] > 1e-3


def test_noise_calibrated_predicts_heldout_far_better(paper):
    """1e-4 rad encoder noise: the fit stops at the noise, and the held-out passive joints
    are predicted an order of magnitude better than by the nominal model."""
    rng = np.random.default_rng(11)
    M = paper["M"] + rng.normal(0.0, 1e-4, paper["M"].shape)
    res = cal.calibrate(paper["robot"], M, holdout=10)
    rep = res.report
    assert rep["converged"]
    assert 1e-6 < rep["rms_history_m"][-1] < 1e-4
    h = rep["heldout_passive_rms_rad"]
    assert h["after"] < 5e-4 and h["before"] > 10 * h["after"]
    assert res.distances.sum() == pytest.approx(paper["a0"].sum(), abs=1e-12)   # never shrinks


def test_prismatic_robot_calibrates_scale_from_the_data(generated):
    """PRRS: the linear axes measure length, scale is left free and the actual distances
    come out without any known distance."""
    robot = load_robot(generated("prrs"))
    chains = [leg.chain for leg in robot.legs]
    a0 = anchor_distances(robot)
    actual = perturbed(chains, np.random.default_rng(8), dv=0.001, dw=0.01, dp=0.001)
    a_act = a0 + np.array([0.001, -0.0005, 0.0015])
    M = readings(actual, a_act, PRRS_HOME, 50, seed=4, spread=0.12)
    res = cal.calibrate(robot, M)
    assert res.report["gauge"]["kind"] == "none" and res.report["gauge"]["scale_observable"]
    assert res.report["rms_history_m"][-1] < 1e-10
    assert np.allclose(res.distances, a_act, rtol=1e-7)


# ---------------------------------------------------------------- back to a robot

def test_place_anchors_has_the_sides_and_stays_nominal(paper_robot):
    P0 = paper_robot.anchor_points
    a0 = anchor_distances(paper_robot)
    assert np.allclose(cal.place_anchors(P0, a0), P0, atol=1e-12)
    a = a0 + np.array([0.003, -0.001, 0.002])
    P = cal.place_anchors(P0, a)
    assert np.allclose(np.linalg.norm(np.roll(P, -1, 0) - P, axis=1), a, atol=1e-12)
    assert np.allclose(P.mean(0), P0.mean(0), atol=1e-12)
    assert np.max(np.abs(P - P0)) < 0.003


def test_corrections_rebuild_the_calibrated_frames(paper_result, paper):
    rep = paper_result.report
    frames = [c for c in rep["corrections"] if c.get("dyad") not in (None, "end")]
    assert len(frames) == 9
    for entry in frames:
        leg = int(entry["leg"][-1]) - 1
        j = int(entry["dyad"][0])
        T = poe.twist_exp(np.r_[entry["dv_m"], entry["dw_rad"]], 1.0) @ paper["chains"][leg].frames[j]
        assert np.allclose(T, paper_result.chains[leg].frames[j], atol=1e-12)


def test_the_written_robot_reproduces_the_calibrated_model(paper_result, paper, tmp_path):
    src_bytes = paper["robot"].urdf_path.read_bytes()
    out = paper_result.write(tmp_path / "cal.urdf")
    assert (tmp_path / "cal.yaml").exists()
    assert paper["robot"].urdf_path.read_bytes() == src_bytes
    back = load_robot(out)
    assert back.joint_names == paper["robot"].joint_names
    for leg, c in zip(back.legs, paper_result.chains):
        assert np.allclose(leg.chain.frames, c.frames, atol=1e-12)
        assert np.allclose(leg.chain.tip[:3, 3], c.tip[:3, 3], atol=1e-12)
    assert np.allclose(anchor_distances(back), paper_result.distances, atol=1e-12)
    Qs = [paper["M"][:50, sl] for sl in back.joint_slices]
    d = cal.leg_end_distances([leg.chain for leg in back.legs], Qs)
    assert cal.rms_distance_error(d, anchor_distances(back)) < 1e-9
    json.dumps(paper_result.report)      # the report is plain JSON


# ---------------------------------------------------------------- bad input

def test_bad_measurements(paper):
    robot, M = paper["robot"], paper["M"][:50]
    with pytest.raises(UserError, match="9 columns"):
        cal.calibrate(robot, M[:, :8])
    bad = M.copy()
    bad[3, 2] = np.nan
    with pytest.raises(UserError, match="pose 4, joint leg1_q3"):
        cal.calibrate(robot, bad)
    with pytest.raises(UserError, match="distinct poses"), pytest.warns(cal.CalibrationWarning, match="repeat"):
        cal.calibrate(robot, np.repeat(M[:1], 50, axis=0))
    with pytest.raises(UserError, match="at least 14"):
        cal.calibrate(robot, M[:12])
    with pytest.warns(cal.CalibrationWarning) as caught:
        res = cal.calibrate(robot, np.degrees(M))
    assert "look like degrees" in " ".join(str(w.message) for w in caught)
    # degrees fit no robot: the default (MAP) fit stays near the nominal with an absurd noise level
    assert not res.converged and "noise" in res.report["failed_checks"]
    with pytest.warns(cal.CalibrationWarning) as caught:
        res = cal.calibrate(robot, np.degrees(M), prior="none")
    assert "more than assembly errors" in " ".join(str(w.message) for w in caught)
    assert not res.converged
    with pytest.warns(cal.CalibrationWarning, match="repeat"):
        cal.calibrate(robot, np.vstack([M, M[:5]]), max_iter=2)


def test_not_converged_refuses_to_write(paper, tmp_path):
    res = cal.calibrate(paper["robot"], paper["M"][:50], max_iter=1)
    assert not res.converged and res.report["iterations"] == 1
    with pytest.raises(UserError, match="did not converge"):
        res.write(tmp_path / "x.urdf")
    assert not (tmp_path / "x.urdf").exists()


# ---------------------------------------------------------------- command line

def test_cli_calibrate_and_validate(paper, tmp_path):
    from lxml import etree

    from modular_pkm.io.measurements import write_measurements
    robot = paper["robot"]
    csv = write_measurements(tmp_path / "m.csv", robot, paper["M"])
    csv_bytes = csv.read_bytes()
    out, rep, png = tmp_path / "cal.urdf", tmp_path / "cal.json", tmp_path / "cal.png"
    r = cli_run("calibrate", robot.urdf_path, csv, "-o", out, "--report", rep, "--plot", png,
                "--holdout", 10, "--known-distance", f"a23={float(paper['a_act'][1])!r}")
    assert r.exit_code == 0, r.output
    assert out.exists() and (tmp_path / "cal.yaml").exists() and png.stat().st_size > 10000
    assert csv.read_bytes() == csv_bytes
    report = json.loads(rep.read_text())
    for key in ("iterations", "converged", "rms_history_m", "rank", "rank_initial", "n_parameters",
                "rank_tolerance", "singular_values", "condition_number", "observability_index", "gauge",
                "leg_end_distances_m", "corrections", "heldout_passive_rms_rad"):
        assert key in report
    assert report["gauge"]["kind"] == "known_distances"
    assert report["leg_end_distances_m"]["a23"] == pytest.approx(paper["a_act"][1], abs=1e-12)

    def names(path):
        root = etree.parse(str(path)).getroot()
        return [(el.tag, el.get("name")) for el in root.iter("link", "joint")]
    assert names(out) == names(robot.urdf_path)

    v_nom = cli_run("validate", robot.urdf_path, csv)
    v_cal = cli_run("validate", out, csv)
    assert v_nom.exit_code == 0 and v_cal.exit_code == 0
    rms = [float(t.output.split("passive-joint RMS ")[1].split()[0]) for t in (v_nom, v_cal)]
    assert rms[1] < 1e-8 < 1e-3 < rms[0]


def test_cli_bad_input_writes_nothing(paper, tmp_path):
    from modular_pkm.io.measurements import write_measurements
    robot = paper["robot"]
    bad = tmp_path / "bad.csv"
    bad.write_text(",".join(robot.joint_names[:-1]) + "\n" + ",".join(["0.1"] * 8) + "\n")
    outs = [tmp_path / "o.urdf", tmp_path / "o.json"]
    one_error_line(cli_run("calibrate", robot.urdf_path, bad, "-o", outs[0], "--report", outs[1]), "missing columns")
    few = write_measurements(tmp_path / "few.csv", robot, paper["M"][:10])
    one_error_line(cli_run("calibrate", robot.urdf_path, few, "-o", outs[0], "--report", outs[1]), "distinct poses")
    one_error_line(cli_run("calibrate", robot.urdf_path, few, "-o", few, "--report", outs[1]), "overwrite an input")
    assert not any(p.exists() for p in outs)
    # not converged: exit 1, the report but no URDF
    good = write_measurements(tmp_path / "good.csv", robot, paper["M"][:50])
    r = cli_run("calibrate", robot.urdf_path, good, "-o", outs[0], "--report", outs[1], "--max-iter", 1)
    assert r.exit_code == 1 and "not converged" in r.output
    assert outs[1].exists() and not outs[0].exists()


# ---------------------------------------------------------------- section 5 through modular_pkm.experiment.simulation

def test_paper_section5_with_table1_errors(paper_robot):
    """simulation.simulate's Table I actual robot (dt, axis tilts, joint offsets, dp', da),
    50 poses to fit + 10 held out, noise-free, then 1e-4 rad encoder noise."""
    from modular_pkm.experiment.simulation import actual_robot_chains, simulate
    M = simulate(paper_robot, 60, seed=0, errors="table1").readings
    _, anchors = actual_robot_chains(paper_robot, "table1")
    a_act = np.linalg.norm(np.roll(anchors, -1, 0) - anchors, axis=1)
    rep = cal.calibrate(paper_robot, M, holdout=10).report
    h = rep["rms_history_m"]
    assert rep["converged"] and h[0] > 1e-3 and min(h[:5]) < 1e-6 and h[-1] < 1e-9
    assert (rep["rank_initial"], rep["rank"], rep["n_parameters"]) == (42, 41, 66)
    assert rep["heldout_passive_rms_rad"]["after"] < 1e-8
    a_c = np.array(list(rep["leg_end_distances_m"].values()))
    # Table I's da is the same on all sides: pure scale, which the perimeter gauge removes
    assert np.all(np.abs(a_c / a_act - 1) < 0.01)
    assert np.allclose(a_c, a_act * a_c.sum() / a_act.sum(), rtol=1e-9)

    Mn = simulate(paper_robot, 60, seed=0, errors="table1", noise=1e-4).readings
    rep = cal.calibrate(paper_robot, Mn, holdout=10).report
    h = rep["heldout_passive_rms_rad"]
    assert rep["converged"] and rep["rms_history_m"][-1] < 1e-4
    assert h["failed_after"] == 0 and h["before"] > 20 * h["after"]


def test_demo_runs_generate_simulate_calibrate_validate(tmp_path, monkeypatch):
    from PIL import Image

    from modular_pkm.viz import figures

    drawn, real = [], figures.calibration_figure         # the figure the demo saves, kept to look at
    monkeypatch.setattr(figures, "calibration_figure", lambda *a, **k: drawn.append(real(*a, **k)) or drawn[-1])
    r = cli_run("demo", "-o", tmp_path / "demo")
    assert r.exit_code == 0, r.output
    # calibration.png has the FIGAROH-style panels of `calibrate --plot`, identified vs true too
    (fig,) = drawn
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible() and ax.get_title()]
    assert titles[:2] == ["calibration progress (Fig. 9)", "leg-end distance errors, 50 poses, before and after"]
    assert any(t.startswith("identification matrix: rank 41 of") for t in titles)
    assert "after calibration: per leg end, RMS of its two distance errors" in titles
    assert "identified vs true parameter errors" in titles
    assert any(t.startswith("held-out poses (10)") for t in titles)         # the sixth panel is not empty
    assert all(ax.get_visible() for ax in fig.axes if ax.get_title())
    title = " ".join(fig.get_suptitle().split())            # wrapped at blanks
    assert "demo/robot.urdf from demo/measurements.csv" in title
    with Image.open(tmp_path / "demo" / "calibration.png") as im:
        assert im.size == tuple(round(v * 110) for v in fig.get_size_inches())
    assert "rank 41 of 66" in r.output and "calibrated" in r.output
    assert (tmp_path / "demo" / "calibrated.urdf").exists() and (tmp_path / "demo" / "calibration.png").exists()
    rows = {ln.split()[0]: float(ln.split()[1]) for ln in r.output.splitlines()
            if ln.strip().split(" ")[0] in ("nominal", "calibrated", "actual")}
    assert rows["calibrated"] < 1e-8 < 1e-3 < rows["nominal"]
