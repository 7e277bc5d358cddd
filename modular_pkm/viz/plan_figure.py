"""The figure of a pose plan (``modular-pkm plan-poses --plot``): the planned poses beside the
candidates they were chosen from.

Each candidate is a platform pose ``T_BA`` (:func:`~modular_pkm.kinematics.sample_poses`);
the panels show where the platform's origin is (top view x-y, and x-z), and how it is
turned (tilt from the base's z axis against the turn about it), the candidates as grey
dots, the planned poses numbered in the order of the CSV's rows. A planned set spread to the
edges of the candidate region, and over its turns, is what makes the parameters identifiable.
"""
from __future__ import annotations

import math

import numpy as np

from modular_pkm.viz.figures import PngFigure

__all__ = ["plan_figure", "tilt_and_turn"]


def tilt_and_turn(T) -> np.ndarray:
    """(m, 2) degrees: the platform z axis' tilt from the base's z axis, and the turn about z
    (atan2 of the rotated x axis' y and x components) of platform poses ``T`` (m, 4, 4).

    >>> import numpy as np
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> T = np.eye(4); T[:2, :2] = [[c, -s], [s, c]]
    >>> np.round(tilt_and_turn(T[None]), 3).tolist()
    [[0.0, 17.189]]
    """
    R = np.asarray(T, dtype=float)[:, :3, :3]
    tilt = np.degrees(np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0)))
    turn = np.degrees(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    return np.c_[tilt, turn]


def plan_figure(plan, title: str = "") -> PngFigure:
    """The candidates (grey) and the planned poses (numbered, in CSV row order) of ``plan``
    (:class:`~modular_pkm.calibration.planning.PosePlan` with its ``candidate_platforms``):
    top view and side view of the platform origin (mm), tilt against turn (deg)."""
    if plan.candidate_platforms is None:
        raise ValueError("plan_figure: the plan has no candidate poses")
    T = np.asarray(plan.candidate_platforms, dtype=float)
    chosen = np.asarray(plan.chosen, dtype=int)
    p = T[:, :3, 3] * 1e3
    rot = tilt_and_turn(T)
    fig = PngFigure(figsize=(14.0, 4.9), layout="constrained")
    axes = fig.subplots(1, 3)
    panels = ((p[:, 0], p[:, 1], "x (mm)", "y (mm)", "top view: platform origin"),
              (p[:, 0], p[:, 2], "x (mm)", "z (mm)", "side view: platform origin"),
              (rot[:, 1], rot[:, 0], "turn about z (deg)", "tilt of the platform (deg)", "platform orientation"))
    number = len(chosen) <= 60
    for ax, (x, y, xl, yl, head) in zip(axes, panels):
        ax.scatter(x, y, s=5, color="0.72", edgecolors="none", label=f"{len(T)} candidates")
        ax.scatter(x[chosen], y[chosen], s=26, color="tab:red", edgecolors="white", linewidths=0.5, zorder=3,
                   label=f"{len(chosen)} planned (criterion {plan.criterion})")
        if number:
            for k, i in enumerate(chosen, start=1):
                ax.annotate(str(k), (x[i], y[i]), xytext=(3, 3), textcoords="offset points", fontsize=6,
                            color="tab:red", zorder=4)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(head, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=7, frameon=False)
    for ax in axes[:2]:
        ax.set_aspect("equal", adjustable="datalim")
    sub = (f"rank {plan.rank}; predicted passive-joint RMS over the region {plan.predicted_passive_rms:.3g} rad"
           + (f" ({len(chosen)} random poses of it: {plan.random_passive_rms:.3g} rad)"
              if math.isfinite(plan.random_passive_rms) else ""))
    fig.suptitle((title + "\n" if title else "") + sub, fontsize=9)
    return fig
