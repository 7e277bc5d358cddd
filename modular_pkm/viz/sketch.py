"""A static picture of a robot: each leg as a stick figure of its joint frames, the platform
triangle of its anchors, and the sampled workspace, in a 3-D view and two plan views.

The meshcat views (:mod:`modular_pkm.viz.viewer`) are the real look; this is the picture that
goes where a page cannot: a notebook saved as PNG, a report, a printout. It uses the
kinematic model only (local POE, eq. 7-8), no geometry: a point per moving joint frame
``T_{B,j}(q)`` and the leg end ``p``; the anchors ``p''`` placed by ``T_{B,A}`` (eq. 11).
A :class:`~modular_pkm.viz.figures.PngFigure`, so it shows inline in Jupyter.
"""
from __future__ import annotations

import numpy as np
from matplotlib import patheffects

from modular_pkm.model.poe import chain_frames
from modular_pkm.viz.figures import PngFigure
from modular_pkm.viz.model_nodes import leg_rgb

__all__ = ["leg_points", "platform_points", "robot_figure"]

#: a dark outline under each leg's stroke: the meshcat view's yellow and lime stay visible on white paper
_OUTLINE = [patheffects.Stroke(linewidth=4.0, foreground="0.15"), patheffects.Normal()]


def leg_points(robot, joints) -> list[np.ndarray]:
    """Per leg, the points (n+1, 3) in the base frame at ``joints`` (``robot.joint_names``
    order): the origin of each moving joint's frame ``T_{B,j}(q)`` (eq. 7), then the leg end
    ``p`` (eq. 8).  Example: the paper robot's leg 1 starts at its mount, 0.09 m above the base."""
    q = np.asarray(joints, dtype=float)
    return [chain_frames(leg.chain, q[sl])[:, :3, 3] for leg, sl in zip(robot.legs, robot.joint_slices)]


def platform_points(robot, T_BA) -> np.ndarray:
    """The anchors ``p''_i`` (k, 3) in the base frame for the platform pose ``T_{B,A}`` (eq. 11)."""
    T = np.asarray(T_BA, dtype=float)
    return np.asarray(robot.anchor_points) @ T[:3, :3].T + T[:3, 3]


def _draw(ax, legs, anchors, dims) -> None:
    """Sticks, leg ends and the platform triangle on ``ax``, in the coordinates ``dims``."""
    for i, P in enumerate(legs):
        c = leg_rgb(i)                                      # the meshcat view's leg colours
        ax.plot(*(P[:, d] for d in dims), "-", color=c, lw=2.2, label=f"leg {i + 1}", path_effects=_OUTLINE)
        ax.plot(*(P[:-1, d] for d in dims), "o", color=c, ms=4.5, mfc="white", mec="0.15")   # joints
        ax.plot(*(P[-1:, d] for d in dims), "o", color=c, ms=7, mec="0.15")                  # leg end
    tri = np.vstack([anchors, anchors[:1]])
    ax.plot(*(tri[:, d] for d in dims), "-", color="0.35", lw=1.2, label="platform (anchors)")
    ax.plot(*(anchors[:, d] for d in dims), "x", color="0.1", ms=7)


def robot_figure(robot, joints=None, T_BA=None, workspace=None, title=None) -> PngFigure:
    """The robot at ``joints`` with its platform at ``T_BA`` (both default to the working
    mode's home pose): a 3-D view, a side view (x-z) and a top view (x-y). Joint frames are
    open circles, leg ends filled, anchors crosses; the leg end i meets anchor i when the loops
    are closed; the legs have the meshcat view's colours and the legend sits below the views.
    ``workspace`` (m, 4, 4) platform poses (e.g. from
    :func:`~modular_pkm.kinematics.sample_poses`) are drawn in the top view, coloured by
    height. All axes in m, equal scales."""
    if joints is None or T_BA is None:
        from modular_pkm.kinematics import home_pose

        T0, J0 = home_pose(robot)
        joints = J0 if joints is None else joints
        T_BA = T0 if T_BA is None else T_BA
    legs = leg_points(robot, joints)
    anchors = platform_points(robot, T_BA)
    pts = np.vstack(legs + [anchors, np.zeros((1, 3))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = 0.55 * float((hi - lo).max())
    mid = 0.5 * (lo + hi)

    fig = PngFigure(figsize=(14.5, 4.8))         # fixed margins: constrained layout mis-sizes 3-D axes
    grid = fig.add_gridspec(1, 3, left=0.02, right=0.95, bottom=0.16, top=0.86, wspace=0.32,
                            width_ratios=(1.1, 1.0, 1.0))
    ax3 = fig.add_subplot(grid[0], projection="3d")
    _draw(ax3, legs, anchors, (0, 1, 2))
    ax3.plot([0], [0], [0], "s", color="0.2", ms=5)
    for set_lim, m in zip((ax3.set_xlim, ax3.set_ylim, ax3.set_zlim), mid):
        set_lim(m - half, m + half)
    ax3.set_box_aspect((1, 1, 1))
    ax3.view_init(elev=22, azim=-55)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_title("3-D view (base frame B)")

    side = fig.add_subplot(grid[1])
    _draw(side, legs, anchors, (0, 2))
    side.axhline(0.0, color="0.5", lw=0.8)
    side.set_title("side view: base plane z = 0")
    side.set_xlabel("x (m)")
    side.set_ylabel("z (m)")

    top = fig.add_subplot(grid[2])
    if workspace is not None and len(workspace):
        W = np.asarray(workspace, dtype=float)[:, :3, 3]
        sc = top.scatter(W[:, 0], W[:, 1], c=W[:, 2], s=8, cmap="viridis", alpha=0.8, zorder=0)
        fig.colorbar(sc, ax=top, shrink=0.85, pad=0.02, label="platform height z (m)")
        top.set_title(f"top view, {len(W)} sampled platform positions")
    else:
        top.set_title("top view")
    _draw(top, legs, anchors, (0, 1))
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    for ax, (a, b) in ((side, (0, 2)), (top, (0, 1))):
        ax.set_xlim(mid[a] - half, mid[a] + half)
        ax.set_ylim(mid[b] - half, mid[b] + half)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
    fig.legend(*top.get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title if title is not None else f"{robot.name}: legs at the given joints, platform anchors",
                 fontsize=9)
    return fig
