"""The rows of eq. (27) at a model, block by block of poses: what each iteration of a fit
solves (:mod:`.fit`) and what the uncertainty is computed from (:mod:`.uncertainty`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from modular_pkm.calibration import batch
from modular_pkm.calibration.error_model import stacked_rows
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances  # noqa: F401  (the examples use it)
from modular_pkm.support.arrays import FloatArray


def linearise(arrays: batch.LegArrays, motion: batch.JointMotion, joints: bool = False) -> tuple[FloatArray, ...]:
    """The rows of eq. (27) at a model: ``y = a - d`` (m, k), ``A = [J  -I]`` (m, k, n), the
    distances d (m, k) and, with ``joints``, their Jacobian in the readings (m, k, N); block by
    block of poses (:data:`.batch.POSE_BLOCK`).

    At the nominal model and its home joints the loops close: ``y = 0``.

    >>> chains, home = paper_robot.kin.chains, paper_robot.kin.mode.home_joints
    >>> arrays = batch.leg_arrays(chains, anchor_distances(paper_robot))
    >>> y, A, d = linearise(arrays, batch.joint_motion(chains, [home[None, sl] for sl in paper_robot.joint_slices]))
    >>> A.shape, bool(np.abs(y).max() < 1e-9), A[0, :, 63:].tolist()
    ((1, 3, 66), True, [[-1.0, -0.0, -0.0], [-0.0, -1.0, -0.0], [-0.0, -0.0, -1.0]])
    """
    def block(motion: batch.JointMotion) -> tuple[FloatArray, ...]:
        d, Jd, *Jq = batch.distance_rows(batch.leg_frames(arrays, motion), arrays, motion, joints)
        return (*stacked_rows(d, Jd, arrays.a), d, *Jq)

    return by_pose_blocks(block, motion)


@dataclass(frozen=True)
class Linearisation:
    """The readings' joint motion and :func:`linearise` (with the joints) at a model:
    ``y`` (m, k), ``A`` (m, k, n), ``d`` (m, k), ``Jq`` (m, k, N)."""

    arrays: batch.LegArrays
    motion: batch.JointMotion
    y: FloatArray
    A: FloatArray
    d: FloatArray
    Jq: FloatArray

    @property
    def distance_rows(self) -> tuple[FloatArray, FloatArray]:
        """``(d, J)``: the distances and their Jacobian (m, k, n_frame) in the leg parameters."""
        return self.d, self.A[..., :self.A.shape[2] - self.d.shape[1]]


def nominal_linearisation(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray]) -> Linearisation:
    """The :class:`Linearisation` of readings ``Qs`` at chains and anchor distances ``a``: the
    MAP fit's first (``fit_map(start=...)``), and the gauge's scale visibility rows.

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> lin = nominal_linearisation(paper_robot.kin.chains, anchor_distances(paper_robot), Qs)
    >>> lin.A.shape, lin.Jq.shape, [r.shape for r in lin.distance_rows]
    ((5, 3, 66), (5, 3, 9), [(5, 3), (5, 3, 63)])
    """
    arrays, motion = batch.leg_arrays(chains, a), batch.joint_motion(chains, Qs)
    y, A, d, Jq = linearise(arrays, motion, joints=True)
    return Linearisation(arrays, motion, y, A, d, Jq)


def per_leg_jacobians_wrt_parameters(arrays: batch.LegArrays, motion: batch.JointMotion) -> list[FloatArray]:
    """The legs' J (eq. 19) at a model, one (m, 3, 6n_i+3) array per leg.

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> arrays, motion = batch.leg_arrays(chains, anchor_distances(paper_robot)), batch.joint_motion(chains, Qs)
    >>> Js = per_leg_jacobians_wrt_parameters(arrays, motion)
    >>> from modular_pkm.calibration.error_model import leg_end_jacobian_wrt_parameters
    >>> [J.shape for J in Js], bool(np.allclose(Js[1], leg_end_jacobian_wrt_parameters(chains[1], Qs[1])[1]))
    ([(5, 3, 21), (5, 3, 21), (5, 3, 21)], True)
    """
    def block(motion: batch.JointMotion) -> tuple[FloatArray, ...]:
        return (np.moveaxis(batch.leg_end_jacobians_wrt_parameters(batch.leg_frames(arrays, motion), arrays)[1], 0, 1),)

    return batch.per_leg(np.moveaxis(by_pose_blocks(block, motion)[0], 1, 0), motion.joints)


def by_pose_blocks(fn: Callable[[batch.JointMotion], tuple[FloatArray, ...]],
                   motion: batch.JointMotion) -> tuple[FloatArray, ...]:
    """``fn(motion)`` (a tuple of arrays with the poses first) over blocks of
    :data:`.batch.POSE_BLOCK` poses, joined: the per-pose temporaries stay a few MB.

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (1100, 3)) for i in range(3)]    # two blocks
    >>> motion = batch.joint_motion(chains, Qs)
    >>> (n,) = by_pose_blocks(lambda part: (np.full(part.n_poses, part.n_poses),), motion)
    >>> n.shape, sorted(set(n.tolist()))
    ((1100,), [76, 1024])
    """
    if motion.n_poses <= batch.POSE_BLOCK:
        return fn(motion)
    parts = [fn(motion.poses(sl)) for sl in batch.pose_blocks(motion.n_poses)]
    return tuple(np.concatenate(p, axis=0) for p in zip(*parts))


def trial_distances(arrays: batch.LegArrays, motion: batch.JointMotion) -> FloatArray:
    """Leg-end distances (m, k) of a trial model: leg ends only, no Jacobians (a damped step
    tries several models per iteration), block by block of poses.

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> arrays, motion = batch.leg_arrays(chains, anchor_distances(paper_robot)), batch.joint_motion(chains, Qs)
    >>> bool(np.allclose(trial_distances(arrays, motion), linearise(arrays, motion)[2]))
    True
    """
    def block(motion: batch.JointMotion) -> tuple[FloatArray, ...]:
        return (batch.pair_distances(batch.leg_ends_by_leg(arrays, motion)),)

    return by_pose_blocks(block, motion)[0]
