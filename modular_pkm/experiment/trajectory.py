"""Driving the robot through planned poses: the visiting order, the timing, the checked paths,
and a simulated recording of the run.

A controller moves the active joints from pose to pose along straight joint-space lines; the
passive joints follow (the forward displacement). :func:`plan_tour` orders the poses for short
travel -- the cost of a move is its time, ``max_j |dq_j|`` over the active joints at a common
speed limit -- by nearest neighbour from home, improved by 2-opt (reversing a stretch of the
tour while that shortens it), and checks every move: at :data:`PATH_STEPS` points along the
straight active-joint line the forward displacement must converge on the working mode's branch,
away from singularities, with every passive joint within its limits (the active joints are
within theirs along the line because both ends are: the limits are a box). A move that fails is
forbidden and the order searched again.

Each move follows the cubic ``s(tau) = 3 tau^2 - 2 tau^3`` from rest to rest (what a
JointTrajectory controller interpolates between points with zero velocities), so every joint
stays on the straight line and peaks at 1.5 times its mean speed; a move of ``max |dq|`` takes
``T = max(1.5 max |dq| / v, MIN_MOVE_S)``. The robot then dwells at the pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics import forward_displacement_batch
from modular_pkm.model.kinematic_model import ModelLike, as_model
from modular_pkm.support.arrays import FloatArray, IntArray
from modular_pkm.support.errors import UserError

#: Points checked along each move (besides its ends).
PATH_STEPS = 12
#: The shortest move (s), however small the joints' travel.
MIN_MOVE_S = 0.5
#: Defaults: dwell at each pose (s) and the active joints' speed limit (rad/s, m/s).
DWELL_S = 2.0
MAX_JOINT_SPEED = 0.2
#: Reorderings tried after a move fails its check, before giving up.
MAX_REPAIRS = 20


@dataclass(frozen=True)
class Tour:
    """The planned poses in visiting order. ``order`` (n,) indexes the planned poses; ``joints``
    (n+1, N) are home then the poses in that order; ``arrive`` / ``leave`` (n+1,) s the times the
    robot reaches and leaves each (home: 0, 0); ``active_names`` the joints a controller drives."""

    order: IntArray
    joints: FloatArray
    arrive: FloatArray
    leave: FloatArray
    active_mask: npt.NDArray[np.bool_]
    active_names: tuple[str, ...]
    checked_points: int

    @property
    def duration(self) -> float:
        """The whole run (s), from home to leaving the last pose."""
        return float(self.leave[-1])

    @property
    def travel(self) -> float:
        """:func:`travel` of the tour (rad): what the order minimised."""
        return travel(self.joints[:, self.active_mask])


def travel(active: npt.ArrayLike) -> float:
    """Sum over the moves between consecutive rows of ``active`` (n, A) of ``max_j |dq_j|``.

    >>> travel([[0.0, 0.0], [0.3, -0.1], [0.3, 0.4]])
    0.8
    """
    A = np.asarray(active, dtype=float)
    return float(np.abs(np.diff(A, axis=0)).max(axis=1).sum()) if len(A) > 1 else 0.0


def move_time(a: npt.ArrayLike, b: npt.ArrayLike, max_speed: float = MAX_JOINT_SPEED) -> float:
    """Seconds for the cubic rest-to-rest move from active joints a to b (module docstring).

    >>> move_time([0.0, 0.0], [0.3, -0.1], 0.2), move_time([0.0], [0.01], 0.2)
    (2.25, 0.5)
    """
    return max(1.5 * float(np.max(np.abs(np.subtract(b, a)))) / max_speed, MIN_MOVE_S)


def _path_cost(D: FloatArray, path: list[int]) -> float:
    return float(sum(D[path[k], path[k + 1]] for k in range(len(path) - 1)))


def visiting_order(D: npt.ArrayLike) -> list[int]:
    """An open path from node 0 through every node of the cost matrix D (n+1, n+1): nearest
    neighbour, then 2-opt moves while one shortens it. Returns the nodes after 0.

    Points on a line, shuffled, come back in order:

    >>> x = np.array([0.0, 3.0, 1.0, 4.0, 2.0])
    >>> visiting_order(np.abs(x[:, None] - x[None, :]))
    [2, 4, 1, 3]
    """
    D = np.asarray(D, dtype=float)
    n = D.shape[0]
    path, free = [0], set(range(1, n))
    while free:
        last = path[-1]
        nxt = min(free, key=lambda j: (D[last, j], j))
        path.append(nxt)
        free.remove(nxt)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                # reverse path[i..j]: edges (i-1, i) and (j, j+1) become (i-1, j) and (i, j+1)
                before = D[path[i - 1], path[i]] + (D[path[j], path[j + 1]] if j + 1 < n else 0.0)
                after = D[path[i - 1], path[j]] + (D[path[i], path[j + 1]] if j + 1 < n else 0.0)
                if after < before - 1e-12:
                    path[i:j + 1] = path[i:j + 1][::-1]
                    improved = True
    return path[1:]


def check_moves(robot: ModelLike, joints: npt.ArrayLike, steps: int = PATH_STEPS) -> npt.NDArray[np.bool_]:
    """Whether each move between consecutive rows of ``joints`` (n+1, N) passes (n,): at ``steps``
    points along the straight active-joint line, the forward displacement (started from the
    straight line between the two poses' full joints) converges within limits and away from
    singularities (:func:`~modular_pkm.kinematics.forward_displacement_batch`'s ``ok``).

    A move from home to home + 10 mrad passes:

    >>> home = paper_robot.kin.mode.home_joints
    >>> check_moves(paper_robot, np.stack([home, home + 0.01])).tolist()
    [True]
    """
    model = as_model(robot)
    Q = np.asarray(joints, dtype=float)
    s = np.linspace(0.0, 1.0, steps + 2)[1:-1]
    a, b = Q[:-1, None, :], Q[1:, None, :]
    line = (a + s[None, :, None] * (b - a)).reshape(-1, Q.shape[1])
    _, _, ok = forward_displacement_batch(model, line[:, model.active_mask], line)
    passed = np.all(np.asarray(ok, dtype=bool).reshape(len(Q) - 1, steps), axis=1)
    return np.asarray(passed, dtype=bool)


def plan_tour(robot: ModelLike, joints: npt.ArrayLike, *, dwell: float = DWELL_S,
              max_speed: float = MAX_JOINT_SPEED, steps: int = PATH_STEPS) -> Tour:
    """The poses ``joints`` (n, N) in a short visiting order from the working mode's home, each
    move checked (:func:`check_moves`) and timed (:func:`move_time`), ``dwell`` s at each pose.

    UserError when no order found passes the checks (naming a move that fails).

    >>> home = paper_robot.kin.mode.home_joints
    >>> tour = plan_tour(paper_robot, np.stack([home + 0.02, home + 0.01]))
    >>> tour.order.tolist(), tour.arrive.round(3).tolist()      # nearer pose first; 0.5 s moves
    ([1, 0], [0.0, 0.5, 3.0])
    """
    model = as_model(robot)
    P = np.asarray(joints, dtype=float)
    act = np.asarray(model.active_mask, dtype=bool)
    Q = np.vstack([model.mode.home_joints[None], P])
    A = Q[:, act]
    D = np.abs(A[:, None, :] - A[None, :, :]).max(axis=2)
    forbidden: list[tuple[int, int]] = []
    for _ in range(MAX_REPAIRS + 1):
        path = [0] + visiting_order(D)
        ok = check_moves(model, Q[path], steps)
        if ok.all():
            break
        for k in np.flatnonzero(~ok).tolist():
            i, j = path[k], path[k + 1]
            forbidden.append((i, j))
            D[i, j] = D[j, i] = np.inf if len(forbidden) > MAX_REPAIRS else D[i, j] + 1e3
    else:
        i, j = forbidden[-1]
        what = "home" if i == 0 else f"planned pose {i}"
        raise UserError(f"no visiting order found whose straight moves all stay within the joint limits: "
                        f"the move from {what} to planned pose {j} fails (the robot would leave its limits or "
                        "pass a singularity); plan fewer or closer poses")
    arrive, leave = [0.0], [0.0]
    for k in range(1, len(path)):
        arrive.append(leave[-1] + move_time(A[path[k - 1]], A[path[k]], max_speed))
        leave.append(arrive[-1] + dwell)
    names = tuple(n for n, a in zip(model.joint_names, act) if a)
    return Tour(order=np.array(path[1:], dtype=np.intp) - 1, joints=Q[path], arrive=np.array(arrive),
                leave=np.array(leave), active_mask=act, active_names=names, checked_points=steps * (len(path) - 1))


def simulated_recording(tour: Tour, readings: npt.ArrayLike, *, rate: float = 100.0, noise: float = 0.0,
                        seed: int = 0, t0: float = 0.0, lead: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """(times (k,), positions (k, N)): a joint-state stream at ``rate`` Hz of the robot driven
    through ``tour``, dwelling at each pose with the joints ``readings`` (n, N, in the planned
    poses' order, e.g. :func:`~modular_pkm.experiment.simulation.simulate_at` of the actual robot),
    plus Gaussian encoder noise ``noise`` on every sample. Between dwells every joint follows the
    cubic rest-to-rest move (passive joints too: an approximation of the forward displacement,
    enough for what the moves are used for, which is being left out). Starts at ``t0`` s at home
    (``tour.joints[0]``), where it stands ``lead`` s before the tour starts (the recording started
    before the goal was sent).

    >>> home = paper_robot.kin.mode.home_joints
    >>> tour = plan_tour(paper_robot, np.stack([home + 0.01]), dwell=1.0)
    >>> t, X = simulated_recording(tour, np.stack([home + 0.01]), rate=10.0)
    >>> t.size, bool(np.allclose(X[-1], home + 0.01))
    (16, True)
    """
    R = np.asarray(readings, dtype=float)
    stops = np.vstack([tour.joints[:1], R[tour.order]])
    t = np.arange(-lead, tour.duration + 0.5 / rate, 1.0 / rate)      # t < 0: still at home
    X = np.empty((t.size, stops.shape[1]))
    k = np.searchsorted(tour.leave, t, side="right")        # t in [leave[k-1], leave[k])
    k = np.clip(k, 1, len(stops) - 1)
    moving = t < tour.arrive[k]
    tau = np.clip((t - tour.leave[k - 1]) / (tour.arrive[k] - tour.leave[k - 1]), 0.0, 1.0)
    s = np.where(moving, 3 * tau ** 2 - 2 * tau ** 3, 1.0)
    X[:] = stops[k - 1] + s[:, None] * (stops[k] - stops[k - 1])
    if noise > 0:
        X += np.random.default_rng(seed).normal(0.0, noise, X.shape)
    return t + lead + t0, X
