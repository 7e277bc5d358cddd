"""The static robot picture (modular_pkm.viz.sketch): points checked against Pinocchio's forward
kinematics (an independent route from the local POE), the drawing against the points."""
from __future__ import annotations

import io

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from modular_pkm.kinematics import home_pose, sample_poses
from modular_pkm.model.robot import configuration
from modular_pkm.viz.sketch import leg_points, platform_points, robot_figure


@pytest.mark.parametrize("name", ["paper_rrrs", "prrs"])
def test_points_are_pinocchios_joint_origins_and_anchors(name, generated):
    from modular_pkm.kinematics import load_robot

    robot = load_robot(generated(name))
    T, J = home_pose(robot)
    J = J + 0.05                                  # off home, so a wrong joint order would show
    q = configuration(robot, J, T)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    for leg, P in zip(robot.legs, leg_points(robot, J)):
        joints = [robot.data.oMi[i].translation for i in leg.joint_ids]
        np.testing.assert_allclose(P[:-1], joints, atol=1e-12)
        np.testing.assert_allclose(P[-1], robot.data.oMf[leg.end_frame_id].translation, atol=1e-12)
    anchors = [robot.data.oMf[leg.anchor_frame_id].translation for leg in robot.legs]
    np.testing.assert_allclose(platform_points(robot, T), anchors, atol=1e-12)


def test_figure_draws_the_legs_closed_at_home_and_the_workspace(paper_robot):
    from IPython.core.interactiveshell import InteractiveShell

    W, _ = sample_poses(paper_robot, 30, seed=3)
    fig = robot_figure(paper_robot, workspace=W)
    ax3, side, top = fig.axes[:3]
    assert [ax3.get_title(), side.get_title(), top.get_title()] == [
        "3-D view (base frame B)", "side view: base plane z = 0", "top view, 30 sampled platform positions"]
    T, J = home_pose(paper_robot)
    legs = leg_points(paper_robot, J)
    # the top view's first line is leg 1, base to leg end, in x-y
    line = next(ln for ln in top.get_lines() if ln.get_label() == "leg 1")
    np.testing.assert_allclose(np.c_[line.get_xdata(), line.get_ydata()], legs[0][:, :2])
    # at home every leg end is on its anchor (the loops closed)
    np.testing.assert_allclose([P[-1] for P in legs], platform_points(paper_robot, T), atol=1e-9)
    np.testing.assert_allclose(top.collections[0].get_offsets(), W[:, :2, 3])
    data, _ = InteractiveShell.instance().display_formatter.format(fig)
    w, h = Image.open(io.BytesIO(data["image/png"])).size
    assert w > 1000 and h > 400
