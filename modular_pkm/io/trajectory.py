"""Timed poses for a controller: a ROS 2 ``FollowJointTrajectory`` goal as YAML, and a CSV.

The YAML is the goal of ``control_msgs/action/FollowJointTrajectory`` (its ``trajectory`` is a
``trajectory_msgs/JointTrajectory``): the active joints' names, and per pose two points with
zero velocities, one when the robot arrives and one when it leaves (it holds still between),
``time_from_start`` as ``{sec, nanosec}``. It is what ``ros2 action send_goal
/joint_trajectory_controller/follow_joint_trajectory control_msgs/action/FollowJointTrajectory
"$(cat tour.yaml)"`` takes. The CSV has one row per pose: its row in the planned-poses CSV
(``pose``, from 1), ``arrive_s``, ``leave_s`` and the active joints (rad, m).
"""
from __future__ import annotations

import csv
import io
import math
from typing import Sequence

import numpy as np
import numpy.typing as npt
import yaml


def _duration(t: float) -> dict[str, int]:
    """``{sec, nanosec}`` of ``t`` s (builtin_interfaces/Duration).

    >>> _duration(3.25)
    {'sec': 3, 'nanosec': 250000000}
    """
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory_yaml(names: Sequence[str], positions: npt.ArrayLike, arrive: npt.ArrayLike,
                          leave: npt.ArrayLike, comment: str = "") -> str:
    """The FollowJointTrajectory goal (module docstring) for poses ``positions`` (n, A) of the
    active joints ``names``, reached at ``arrive`` (n,) s and left at ``leave`` (n,) s.

    >>> text = joint_trajectory_yaml(["q1"], [[0.5]], [1.0], [3.0])
    >>> goal = yaml.safe_load(text)["trajectory"]
    >>> goal["joint_names"], [p["time_from_start"]["sec"] for p in goal["points"]], goal["points"][0]["positions"]
    (['q1'], [1, 3], [0.5])
    """
    P = np.atleast_2d(np.asarray(positions, dtype=float))
    points = []
    for row, a, b in zip(P, np.asarray(arrive, dtype=float), np.asarray(leave, dtype=float)):
        q = [float(v) + 0.0 for v in row]
        for t in ((a,) if b <= a else (a, b)):      # own lists: no YAML anchors and aliases
            points.append({"positions": list(q), "velocities": [0.0] * len(q), "time_from_start": _duration(float(t))})
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    body: str = yaml.safe_dump({"trajectory": {"joint_names": [str(n) for n in names], "points": points}},
                          default_flow_style=None, sort_keys=False, width=1000)
    return head + body


def tour_csv(names: Sequence[str], poses: Sequence[int], positions: npt.ArrayLike, arrive: npt.ArrayLike,
             leave: npt.ArrayLike) -> str:
    """The CSV of the module docstring (full precision).

    >>> print(tour_csv(["q1"], [2], [[0.5]], [1.0], [3.0]), end="")
    pose,arrive_s,leave_s,q1
    2,1.0,3.0,0.5
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["pose", "arrive_s", "leave_s", *names])
    times = zip(np.asarray(arrive, dtype=float).tolist(), np.asarray(leave, dtype=float).tolist())
    for k, row, (a, b) in zip(poses, np.atleast_2d(np.asarray(positions, dtype=float)), times):
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"pose {k}: times must be finite")
        w.writerow([int(k), repr(float(a)), repr(float(b)), *(repr(float(v) + 0.0) for v in row)])
    return buf.getvalue()
