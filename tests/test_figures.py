"""Calibration figures: inline PNGs for notebooks, µm labels, full file names, the FIGAROH-style
panels (histogram beyond 60 poses, singular values with the cut-off, error map, identified vs true)."""
from __future__ import annotations

import io
import warnings

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from modular_pkm.calibration import calibrate
from modular_pkm.experiment.simulation import simulate
from modular_pkm.kinematics import leg_ends, load_robot
from modular_pkm.model.robot import write_robot
from modular_pkm.viz import figures as F


@pytest.fixture(scope="module")
def simulated(paper_robot, tmp_path_factory):
    """40 poses of the Table I robot, its truth, and a calibration of them."""
    truth_path = tmp_path_factory.mktemp("truth") / "actual.urdf"
    sim = simulate(paper_robot, 40, seed=2, errors="table1")
    write_robot(sim.actual, truth_path, note=sim.note)
    M = sim.readings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(paper_robot, M)
    return {"M": M, "truth": load_robot(truth_path), "result": result, "report": result.report}


def texts(fig) -> list[str]:
    out = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    return [t for t in out if t]


def decode(png: bytes) -> Image.Image:
    im = Image.open(io.BytesIO(png))
    im.load()
    return im


def test_figure_shows_inline_in_jupyter_as_png(simulated, paper_robot):
    from IPython.core.interactiveshell import InteractiveShell

    fig = F.calibration_figure(simulated["report"], robot=paper_robot, readings=simulated["M"])
    data, _ = InteractiveShell.instance().display_formatter.format(fig)
    assert "image/png" in data
    im = decode(data["image/png"])
    assert im.size[0] > 500 and im.size[1] > 300


def test_labels_in_micrometres_and_titles_with_full_names(simulated, paper_robot, paper_urdf):
    fig = F.calibration_figure(simulated["report"], robot=paper_robot, readings=simulated["M"],
                               measurements="/some/folder/meas.csv")
    words = texts(fig)
    assert any("\u00b5m" in t for t in words)
    assert not any(" um" in t or "(um" in t for t in words)
    title = fig.get_suptitle().replace("\n", "")
    assert str(paper_urdf) in title and "/some/folder/meas.csv" in title


def test_bars_up_to_60_poses_then_a_histogram():
    rng = np.random.default_rng(0)
    for n, kind in ((60, "bars"), (61, "hist"), (400, "hist")):
        before, after = 1e-3 * rng.random(n) + 1e-4, 1e-6 * rng.random(n) + 1e-7
        fig = F.PngFigure()
        ax = F.plot_pose_errors(fig.subplots(), before, after)
        heights = sorted(p.get_height() for p in ax.patches)
        if kind == "bars":
            assert len(ax.patches) == 2 * n and ax.get_xlabel() == "pose"
            np.testing.assert_allclose(heights, np.sort(np.r_[before, after]) * 1e6)
        else:
            assert ax.get_xscale() == "log" and "per pose" in ax.get_xlabel()
            assert sum(heights) == pytest.approx(2 * n)     # every pose counted once per model


def test_singular_values_split_at_the_rank_cut_off(simulated):
    rep = simulated["report"]
    fig = F.PngFigure()
    ax = F.plot_singular_values(fig.subplots(), rep)
    kept, dropped = ax.lines[0].get_ydata(), ax.lines[1].get_ydata()
    tol = rep["rank_tolerance"]["absolute_final"]
    assert len(kept) == rep["rank"] and len(kept) + len(dropped) == rep["n_parameters"]
    assert min(kept) > tol > max(dropped)
    assert ax.lines[2].get_ydata()[0] == pytest.approx(tol)          # the cut-off line


def test_error_map_places_leg_ends_by_the_robot(simulated, paper_robot):
    """The map's points are the leg ends of Pinocchio's kinematics at the readings (a second route)."""
    M = simulated["M"]
    P = leg_ends(paper_robot, M)
    model, data = paper_robot.model, paper_robot.data
    for k in (0, 17):
        q = pin.neutral(model)
        for leg, sl in zip(paper_robot.legs, paper_robot.joint_slices):
            q[leg.idx_q] = M[k, sl]
        pin.framesForwardKinematics(model, data, q)
        for i, leg in enumerate(paper_robot.legs):
            np.testing.assert_allclose(P[k, i], data.oMf[leg.end_frame_id].translation, atol=1e-9)
    # per leg end: the mean square over the legs is the pose's mean square over the pairs (eq. 31's terms),
    # which the calibration reported by its own route
    rep = simulated["report"]
    before = F.leg_end_errors(P, rep["nominal_leg_end_distances_m"])
    np.testing.assert_allclose(np.sqrt(np.mean(before ** 2, axis=1)), rep["pose_rms_before_m"], rtol=1e-9)
    calibrated = simulated["result"].robot
    P1 = leg_ends(calibrated, M)
    after = F.leg_end_errors(P1, rep["leg_end_distances_m"])
    np.testing.assert_allclose(np.sqrt(np.mean(after ** 2, axis=1)), rep["pose_rms_after_m"], atol=1e-10)
    figs = F.calibration_figures(rep, robot=paper_robot, readings=M, calibrated=calibrated)
    left, right = figs["error_map"].axes[:2]
    np.testing.assert_allclose(left.collections[1].get_offsets(), P[:, 1, :2])
    np.testing.assert_allclose(left.collections[1].get_array(), before[:, 1] * 1e6)
    np.testing.assert_allclose(right.collections[2].get_offsets(), P1[:, 2, :2])
    np.testing.assert_allclose(right.collections[2].get_array(), np.maximum(after[:, 2] * 1e6, 1e-16))


def test_identified_against_true_parameter_errors(simulated, paper_robot):
    truth = simulated["truth"]
    corr = F.true_corrections(paper_robot, truth)
    # the convention: exp(dt) T_nominal = T_true for every frame
    for leg, leg_t, c in zip(paper_robot.legs, truth.legs, [corr[i * 4:(i + 1) * 4] for i in range(3)]):
        for j in range(leg.chain.n):
            dt = pin.Motion(np.r_[c[j]["dv_m"], c[j]["dw_rad"]])
            np.testing.assert_allclose((pin.exp6(dt).homogeneous @ leg.chain.frames[j]), leg_t.chain.frames[j],
                                       atol=1e-9)
    assert all(np.allclose(c.get("dv_m", c.get("dp_m")), 0) for c in F.true_corrections(paper_robot, paper_robot))
    rep = simulated["report"]
    fig = F.calibration_figures(rep, robot=paper_robot, readings=simulated["M"], truth=truth)["parameters"]
    ax = fig.axes[0]
    trans = ax.collections[0]
    ident, rot, res = F._correction_vector(rep["corrections"])
    true, _, _ = F._correction_vector(corr)
    np.testing.assert_allclose(trans.get_offsets(), np.c_[true[~rot], ident[~rot]] * 1e3)
    np.testing.assert_allclose(trans.get_array(), res[~rot])
    assert ident.size == sum(6 * leg.chain.n + 3 for leg in paper_robot.legs)


def test_save_writes_a_png(simulated, tmp_path, paper_robot):
    path = F.save_calibration_plot(simulated["report"], tmp_path / "cal.png", robot=paper_robot,
                                   readings=simulated["M"], truth=simulated["truth"])
    im = decode(path.read_bytes())
    assert im.format == "PNG" and im.size[0] > 1000
