"""Validation: how well a robot predicts measured passive joints from the active ones.

Each pose's passive joints follow from its active joints through the numerical
forward displacement (:func:`modular_pkm.kinematics.forward_displacement_batch`)
and are compared with the readings. Every pose is predicted on its own from
the robot's working mode: a continuation from the home joints to the pose's
active joints, so the answer for a pose never depends on the other poses in
the file, and stays in the machine's assembly mode.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from modular_pkm.io.measurements import read_readings
from modular_pkm.model.kinematic_model import ModelLike, as_model
from modular_pkm.model.readings import check_measurements
from modular_pkm.support.arrays import BoolArray, FloatArray
from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.errors import UserError

#: A leg is three 1-DOF joints and a spherical joint (6 DOF), so the platform keeps its 6 DOF
#: and only 6 or more active joints fix it (the forward displacement's premise).
PLATFORM_DOF = 6
SUBSTEP = 0.05          # rad (or m): largest active-joint change per forward-displacement sub-step
MAX_SUBSTEPS = 40
#: two-sided 95 % normal quantile: an interval's half-width in standard deviations
Z95 = 1.959963984540054
#: poses per block of the prediction: bounds the forward displacement's temporaries (~2.6 kB a pose,
#: ~21 MB a block); smaller blocks cost time (2,048: 20 % slower on 8,000 poses, per-call overheads)
POSE_BLOCK = 8192


@dataclass(frozen=True, eq=False, repr=False)
class Validation:
    """How well a robot predicted the passive joints of some readings (:func:`validate`).

    ``rms``: RMS over the solved poses' passive joints of predicted minus read, in
    ``unit`` (rad; m when every passive joint is prismatic), NaN when no pose was
    solved; ``rms_by_type``: the same per kind of joint ({'rad': ..., 'm': ...});
    ``failed``: poses whose forward displacement failed (no prediction); ``ok`` (n,):
    which poses were solved; ``errors`` (n, passive joints): predicted minus read
    (a failed pose's row is what its last sub-step reached); ``n_poses``; ``robot``:
    the name of the robot that predicted. With intervals (:meth:`with_intervals`, e.g.
    from :meth:`~modular_pkm.calibration.result.CalibrationResult.validate`): ``std``
    (n, passive joints), each error's predicted standard deviation, and ``within``, whether
    a solved pose's error is inside its 95 % interval (``|error| <= 1.96 std``).

    ``rms`` is the RMS of ``errors`` over the solved poses:

    >>> v = mp.validate(paper_robot, mp.simulate(paper_robot, 4, seed=3).readings)
    >>> bool(np.isclose(v.rms, np.sqrt(np.mean(v.errors[v.ok] ** 2)))), v.errors.shape, v.ok.tolist()
    (True, (4, 3), [True, True, True, True])
    """

    rms: float
    rms_by_type: Mapping[str, float]
    unit: str
    failed: int
    ok: BoolArray
    errors: FloatArray
    n_poses: int
    robot: str = ""
    std: Optional[FloatArray] = None
    within: Optional[BoolArray] = None

    def with_intervals(self, std: FloatArray) -> "Validation":
        """This validation with each error's predicted std (n, passive joints) and ``within``.

        >>> v = mp.validate(paper_robot, mp.simulate(paper_robot, 2, seed=3).readings)
        >>> w = v.with_intervals(np.full(v.errors.shape, 1.0))          # 1 rad: every error is inside
        >>> bool(w.within.all()), w.coverage
        (True, 1.0)
        """
        std = np.asarray(std, dtype=float)
        within = (np.abs(self.errors) <= Z95 * std) & self.ok[:, None]
        return dataclasses.replace(self, std=std, within=within)

    @property
    def coverage(self) -> float:
        """Fraction of the solved poses' passive errors inside their 95 % intervals (NaN without intervals)."""
        if self.within is None or not self.ok.any():
            return float("nan")
        return float(np.mean(self.within[self.ok]))

    def __repr__(self) -> str:
        by = ", ".join(f"{v:.3g} {u}" for u, v in self.rms_by_type.items()) or f"nan {self.unit}"
        inside = "" if self.within is None else f", {100 * self.coverage:.0f} % within the 95 % intervals"
        return (f"Validation({self.n_poses} poses, robot {self.robot!r}: passive-joint RMS {by}, "
                f"{self.failed} failed{inside})")


def predict_passive(robot: ModelLike, M: FloatArray, guesses: Optional[FloatArray] = None) -> Validation:
    """Predict each pose's passive joints from its active joints and compare with the readings.

    Continuation: the active joints walk from the guess (default: the working
    mode's home joints) to each target in steps of at most :data:`SUBSTEP`, each
    forward displacement started from the last (a sweep), so the solution stays
    on the guess's branch instead of jumping to another assembly. Each pose takes
    as many steps as its own walk needs, and memory is linear in the poses.
    No checks of the readings (:func:`validate` makes them).

    The nominal robot predicts its own home exactly:

    >>> v = predict_passive(paper_robot, paper_robot.kin.mode.home_joints[None])
    >>> v.failed, bool(v.rms < 1e-12), v.errors.shape
    (0, True, (1, 3))
    """
    from modular_pkm.kinematics import forward_displacement_batch, home_pose

    model = as_model(robot)
    M = np.asarray(M, dtype=float)
    active = model.active_mask
    start_joints = home_pose(model)[1] if guesses is None else guesses
    X = np.array(np.broadcast_to(start_joints, M.shape), dtype=float)
    ok = np.ones(M.shape[0], dtype=bool)
    # poses are independent: in blocks, the forward displacement's temporaries (~2.6 kB a pose)
    # stay a few MB however many poses there are
    for b in range(0, M.shape[0], POSE_BLOCK):
        Xb, okb = X[b:b + POSE_BLOCK], ok[b:b + POSE_BLOCK]          # views: filled in place
        start, goal = Xb[:, active].copy(), M[b:b + POSE_BLOCK, active]
        # each pose takes its own number of sub-steps (its largest active change / SUBSTEP),
        # so one far pose does not make every pose walk in 40 steps; a pose that fails stops
        n_sub = np.clip(np.ceil(np.max(np.abs(goal - start), axis=1, initial=0.0) / SUBSTEP), 1, MAX_SUBSTEPS)
        for k in range(1, int(n_sub.max(initial=1)) + 1):
            rows = np.flatnonzero(okb & (n_sub >= k))
            t = (k / n_sub[rows])[:, None]
            Xb[rows], _poses, okb[rows] = forward_displacement_batch(model, (1 - t) * start[rows] + t * goal[rows],
                                                                     Xb[rows])
    err = X[:, ~active] - M[:, ~active]
    revolute = model.revolute_mask[~active]
    by_type = {}
    for cols, unit in ((revolute, "rad"), (~revolute, "m")):
        if cols.any():
            e = err[ok][:, cols]
            by_type[unit] = float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")
    unit = "rad" if "rad" in by_type else "m"
    return Validation(rms=by_type.get(unit, float("nan")), rms_by_type=by_type, unit=unit,
                      failed=int(np.sum(~ok)), ok=ok, errors=err, n_poses=int(M.shape[0]), robot=model.name)


@single_threaded_blas()
def validate(robot: ModelLike, readings: Any, *, label: Optional[str] = None) -> Validation:
    """How well ``robot`` predicts measured passive joints from the active ones (gauge-free).

    ``readings``: joint readings (m, N) in ``robot.joint_names`` order, or the path of a
    measurement CSV (read with the robot's checks, :func:`~modular_pkm.io.measurements.read_readings`).
    Each pose is predicted from the working mode (:func:`predict_passive`), never
    from its own reading or another pose's: a one-pose file validates as it does
    inside a larger one. ``label`` names the readings in messages (default: the CSV's path).
    UserError when the robot cannot predict passive joints (fewer than six active
    joints, or no passive ones) or the readings are not its table.

    Readings of the Table I robot: the nominal robot misses them by the errors'
    effect, the actual robot predicts them to round-off.

    >>> sim = mp.simulate(paper_robot, 3, seed=2)
    >>> mp.validate(paper_robot, sim.readings)
    Validation(3 poses, robot 'paper_rrrs': passive-joint RMS 0.0... rad, 0 failed)
    >>> bool(mp.validate(sim.actual, sim.readings).rms < 1e-9)
    True
    """
    from modular_pkm.kinematics import as_robot, with_readings_mode

    robot = as_robot(robot)              # a Robot, a model, or a URDF path
    if isinstance(readings, (str, os.PathLike)):
        label = str(readings) if label is None else label
        readings = read_readings(readings, robot)
    label = "measurements" if label is None else label
    M = check_measurements(robot, readings, label)
    model = as_model(robot)
    n_active = int(np.sum(model.active_mask))
    if n_active < PLATFORM_DOF:   # e.g. two legs of two actuators: any passive joints fit, none are predicted
        raise UserError(f"{model.source}: its {n_active} active joints cannot fix the platform's "
                        f"{PLATFORM_DOF} degrees of freedom, so its passive joints cannot be predicted")
    if n_active == model.active_mask.size:
        raise UserError(f"{model.source}: every joint is active: there are no passive joints to predict")
    robot = with_readings_mode(robot, M)      # a mode only guessed by the search yields to the readings'
    return predict_passive(robot, M)
