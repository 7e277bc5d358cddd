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


def test_labels_in_micrometres_and_titles_with_the_files(simulated, paper_robot, paper_urdf):
    fig = F.calibration_figure(simulated["report"], robot=paper_robot, readings=simulated["M"],
                               measurements="/some/folder/meas.csv")
    words = texts(fig)
    assert any("\u00b5m" in t for t in words)
    assert not any(" um" in t or "(um" in t or "(mm)" in t.replace("(mm or mrad)", "") for t in words
                   if "translation" not in t)
    title = fig.get_suptitle().replace("\n", " ")
    assert f"{paper_urdf.parent.name}/{paper_urdf.name}" in title and "folder/meas.csv" in title


def test_pose_errors_are_markers_with_a_named_round_off_floor():
    """Markers (a marker's height is the value, not an axis floor's choice); values below 1 pm on the
    named round-off line; stems only up to 60 poses."""
    rng = np.random.default_rng(0)
    for n in (60, 400):
        before, after = 1e-3 * rng.random(n) + 1e-4, 1e-6 * rng.random(n) + 1e-7
        after[::7] = 3e-17                                   # round-off
        fig = F.PngFigure()
        ax = F.plot_pose_errors(fig.subplots(), before, after)
        lines = {ln.get_label(): ln for ln in ax.lines}
        assert not ax.patches                                 # no bars
        np.testing.assert_allclose(lines["nominal"].get_ydata(), before * 1e6)
        np.testing.assert_allclose(lines["calibrated"].get_ydata(), np.maximum(after, F.ROUND_OFF_M) * 1e6)
        floor = lines["round-off floor (1 pm)"].get_ydata()[0]
        assert floor == pytest.approx(F.ROUND_OFF_M * 1e6) and ax.get_ylim()[0] < floor
        assert len(ax.collections) == (1 if n <= F.BARS_UP_TO else 0)      # the stems


@pytest.fixture(scope="module")
def outlier_run(paper_robot):
    """50 noisy poses with +0.02 rad planted on one joint of poses 6, 18 and 34 (the issue's case)."""
    sim = simulate(paper_robot, 50, seed=0, noise=1e-4)
    M = sim.readings.copy()
    M[[5, 17, 33], paper_robot.joint_names.index("leg1_q2")] += 0.02
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(paper_robot, M)
    return {"M": M, "result": result, "report": result.report}


def test_flagged_poses_are_marked_with_band_and_threshold(outlier_run):
    rep = outlier_run["report"]
    assert rep["outliers"]["flagged_poses"] == [6, 18, 34]
    fig = F.PngFigure()
    ax = F.plot_pose_errors(fig.subplots(), rep["pose_rms_before_m"], rep["pose_rms_after_m"], rep)
    flagged = [ln for ln in ax.lines if ln.get_label().startswith("flagged")]
    assert len(flagged) == 1 and list(flagged[0].get_xdata()) == [6, 18, 34]
    ring, plain = flagged[0], next(ln for ln in ax.lines if ln.get_label() == "calibrated")
    assert ring.get_markersize() > plain.get_markersize() and ring.get_markeredgecolor() != plain.get_color()
    labels = [t.get_text() for t in ax.texts]
    assert [t.split(":")[0] for t in labels] == ["6", "18", "34"] and all("\u03c3" in t for t in labels)
    # the threshold step is above every unflagged pose's calibrated error and below every flagged one
    thr = next(ln for ln in ax.lines if ln.get_label().startswith("flagging threshold"))
    steps = dict(zip(thr.get_xdata(), thr.get_ydata()))
    after = np.asarray(rep["pose_rms_after_m"]) * 1e6
    for pose in range(1, len(after) + 1):
        assert (after[pose - 1] > steps[pose]) == (pose in (6, 18, 34))
    # the band: each pose's 1-sigma level, E t^2 = 3 for three distance errors of pure noise
    one, _ = F.noise_levels(rep)
    t = np.asarray(rep["outliers"]["residual_sigmas"])
    np.testing.assert_allclose(one, np.asarray(rep["pose_rms_after_m"]) * np.sqrt(3) / t)
    assert 0.3 < np.median(t[t < 4]) / np.sqrt(3) < 1.5       # the good poses sit about one sigma up


def test_legends_cover_no_data_point(outlier_run, simulated, paper_robot):
    """Every legend box of the figures (matplotlib bboxes, drawn) is clear of the plotted points."""
    for run, truth in ((outlier_run, None), (simulated, simulated["truth"])):
        figs = F.calibration_figures(run["report"], robot=paper_robot, readings=run["M"], truth=truth,
                                     calibrated=run["result"].robot)
        figs["all"] = F.calibration_figure(run["report"], robot=paper_robot, readings=run["M"], truth=truth,
                                           calibrated=run["result"].robot)
        for name, fig in figs.items():
            fig.canvas.draw()
            for ax in fig.axes:
                legend = ax.get_legend()
                if legend is None:
                    continue
                box = legend.get_window_extent()
                pts = [ln.get_transform().transform(np.c_[ln.get_xdata(), ln.get_ydata()])
                       for ln in ax.lines if ln.get_marker() not in (None, "None", "", " ")]
                pts += [c.get_offset_transform().transform(c.get_offsets()) for c in ax.collections
                        if len(c.get_offsets())]
                P = np.vstack(pts)
                inside = ((P[:, 0] > box.x0) & (P[:, 0] < box.x1) & (P[:, 1] > box.y0) & (P[:, 1] < box.y1))
                assert not inside.any(), f"{name}: the legend of '{ax.get_title()}' covers {inside.sum()} points"


def test_before_and_after_maps_share_one_colour_scale(outlier_run, simulated, paper_robot):
    for run in (outlier_run, simulated):
        rep = run["report"]
        fig = F.calibration_figures(rep, robot=paper_robot, readings=run["M"], calibrated=run["result"].robot)
        left, right = fig["error_map"].axes[:2]
        norms = {(c.norm.vmin, c.norm.vmax) for ax in (left, right) for c in ax.collections}
        assert len(norms) == 1
        (vmin, vmax), = norms
        values = np.concatenate([c.get_array() for ax in (left, right) for c in ax.collections])
        assert vmin == pytest.approx(values.min()) and vmax == pytest.approx(values.max())
        assert vmin >= F.ROUND_OFF_M * 1e6                  # one round-off value does not set the scale
        assert len(fig["error_map"].axes) == 3               # one colour bar for both maps


def test_titles_say_the_gauged_rank_and_keep_words_whole(simulated):
    rep = simulated["report"]
    title = F._title(rep, "/tmp/some/folder/meas.csv", width=60)
    assert f"rank {rep['rank']} of {rep['n_parameters']} ({rep['rank_gauged']} with the gauge pinned)" \
        in title.replace("\n", " ")
    assert "folder/meas.csv" in title and "/tmp/some" not in title
    for line in title.split("\n"):
        assert len(line.split()) > 2                          # no value orphaned on a line of its own


def test_heldout_panel(paper_robot):
    sim = simulate(paper_robot, 30, seed=4, noise=1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = calibrate(paper_robot, sim.readings, holdout=6).report
    fig = F.calibration_figure(rep)
    ax = next(a for a in fig.axes if a.get_title().startswith("held-out"))
    h = rep["heldout_passive_rms_rad"]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [h["before"], h["after"]])
    assert all(a.get_visible() for a in fig.axes)            # no empty panel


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
    np.testing.assert_allclose(right.collections[2].get_array(), np.maximum(after[:, 2], F.ROUND_OFF_M) * 1e6)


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


def test_plan_figure_shows_the_planned_poses_beside_the_candidates(paper_robot, tmp_path):
    """plan-poses --plot: the planned poses (red, numbered as the CSV's rows) are candidates, and each
    one sits where the forward displacement of its CSV row puts the platform (a second route)."""
    from conftest import cli_run
    from modular_pkm.calibration.planning import plan_poses
    from modular_pkm.io.measurements import read_measurements
    from modular_pkm.kinematics import forward_displacement_batch
    from modular_pkm.viz.plan_figure import plan_figure, tilt_and_turn

    csv, png = tmp_path / "plan.csv", tmp_path / "plan.png"
    r = cli_run("plan-poses", paper_robot.urdf_path, "-n", "16", "--candidates", "120", "-o", csv, "--plot", png)
    assert r.exit_code == 0, r.output
    assert decode(png.read_bytes()).size[0] > 1000 and str(png) in r.output
    plan = plan_poses(paper_robot, n=16, candidates=120)
    fig = plan_figure(plan)
    top, side, turn = fig.axes[:3]
    T = plan.candidate_platforms
    np.testing.assert_allclose(top.collections[0].get_offsets(), T[:, :2, 3] * 1e3)
    np.testing.assert_allclose(top.collections[1].get_offsets(), T[plan.chosen, :2, 3] * 1e3)
    np.testing.assert_allclose(side.collections[1].get_offsets(), T[plan.chosen][:, [0, 2], 3] * 1e3)
    np.testing.assert_allclose(turn.collections[1].get_offsets(), tilt_and_turn(T[plan.chosen])[:, ::-1])
    assert [t.get_text() for t in top.texts] == [str(k) for k in range(1, 17)]
    M = read_measurements(csv, paper_robot)
    cols = [paper_robot.joint_names.index(n) for n in paper_robot.active_names]
    _, T_fd, ok = forward_displacement_batch(paper_robot, M[:, cols], M)
    assert ok.all()
    shown = np.c_[top.collections[1].get_offsets(), side.collections[1].get_offsets()[:, 1]]
    np.testing.assert_allclose(T_fd[:, :3, 3] * 1e3, shown, atol=1e-6)
