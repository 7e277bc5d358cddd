"""Where the robot will work, for the pose planner (:mod:`.planning`): a box around home or given poses.

The candidates of a box (:meth:`Region.candidates`) are half drawn uniformly over it, as
``simulate`` samples (the region's own distribution: they weigh the I criterion and give the
random baseline), and half with coordinates on its faces, edges and corners
(:func:`~modular_pkm.kinematics.sample_poses` ``boundary``): extreme poses carry the most
information about the parameters, and they are inside the box.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from modular_pkm.kinematics.workspace import SAMPLE_ROTATION_DEG, SAMPLE_TRANSLATION
from modular_pkm.model.kinematic_model import ModelLike
from modular_pkm.support.arrays import FloatArray

#: a box region's candidates: this share drawn with each coordinate on the box's bound with
#: probability :data:`BOUNDARY` (faces, edges, corners: extreme poses inform most), the rest
#: uniformly as ``simulate`` samples (those also weigh the I criterion: the poses the robot works at)
BOUNDARY_SHARE, BOUNDARY = 0.5, 0.5


@dataclass(frozen=True, eq=False)
class Region:
    """Where the robot will work: a box around home (``translation`` m per base axis,
    ``rotation_deg`` per axis of the rotation vector, as
    :func:`~modular_pkm.kinematics.sample_poses`), or the poses themselves (``joints`` (n, N),
    e.g. from a CSV). The default is the box ``simulate`` samples.

    >>> Region().describe(), Region(0.06, 10).describe()
    ('box +-30 mm, +-5 deg around home', 'box +-60 mm, +-10 deg around home')
    >>> Region(joints=np.zeros((7, 9))).describe()
    '7 given poses'
    """

    translation: float = SAMPLE_TRANSLATION          # the box simulate samples, by default
    rotation_deg: float = SAMPLE_ROTATION_DEG
    joints: Optional[FloatArray] = None

    def describe(self) -> str:
        if self.joints is not None:
            return f"{len(self.joints)} given poses"
        return f"box +-{self.translation * 1e3:.3g} mm, +-{self.rotation_deg:.3g} deg around home"

    def sample(self, robot: ModelLike, n: int, seed: int, boundary: float = 0.0) -> tuple[FloatArray, FloatArray]:
        """n poses drawn from the region (a CSV region: its poses, all of them): their platform
        frames T_BA (n, 4, 4) and joints (n, N); ``boundary``: as :func:`~modular_pkm.kinematics.sample_poses`
        (0, the default: uniform over the box, as ``simulate`` samples)."""
        from modular_pkm.kinematics import home_pose, sample_poses
        from modular_pkm.kinematics.forward import sensor_forward_displacement_batch

        if self.joints is not None:
            J = np.asarray(self.joints, dtype=float)
            return sensor_forward_displacement_batch(robot, J)[0], J
        return sample_poses(robot, n, seed=seed, home=home_pose(robot), translation=self.translation,
                            rotation_deg=self.rotation_deg, boundary=boundary)

    def candidates(self, robot: ModelLike, n: int, seed: int,
                   uniform_at_least: int = 0) -> tuple[FloatArray, FloatArray, int]:
        """The planner's n candidates (a CSV region: its poses): (T_BA (n, 4, 4), joints (n, N), u),
        the first u (at least ``uniform_at_least``, at most n) drawn uniformly over the box (the
        region's own distribution), the rest with coordinates on its bounds (:data:`BOUNDARY_SHARE`,
        :data:`BOUNDARY`).

        >>> T, J, u = Region().candidates(paper_robot, 10, seed=0)
        >>> J.shape, u
        ((10, 9), 5)
        """
        if self.joints is not None:
            T, J = self.sample(robot, n, seed)
            return T, J, len(J)
        u = min(n, max(n - int(round(BOUNDARY_SHARE * n)), uniform_at_least))
        Tu, Ju = self.sample(robot, u, seed)
        if u == n:
            return Tu, Ju, u
        Tb, Jb = self.sample(robot, n - u, seed + 104729, boundary=BOUNDARY)
        return np.concatenate([Tu, Tb]), np.concatenate([Ju, Jb]), u


def parse_region(text: Optional[str]) -> Region:
    """``--region``: 'TRANSLATION_M,ROTATION_DEG' (a box around home) or None (the default box);
    a CSV path is read by the caller (:class:`Region` with ``joints``).

    >>> parse_region("0.06,10")
    Region(translation=0.06, rotation_deg=10.0, joints=None)
    >>> parse_region("0.06")
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: --region 0.06: give TRANSLATION_M,ROTATION_DEG (e.g. 0.03,5) or a CSV of poses
    """
    from modular_pkm.support.errors import UserError

    if text is None:
        return Region()
    parts = text.split(",")
    try:
        t, r = (float(v) for v in parts) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        t, r = math.nan, math.nan
    if not (math.isfinite(t) and math.isfinite(r)):
        raise UserError(f"--region {text}: give TRANSLATION_M,ROTATION_DEG (e.g. 0.03,5) or a CSV of poses")
    if not (0 < t <= 1.0 and 0 <= r <= 90):
        raise UserError(f"--region {text}: the box needs 0 < translation <= 1 m and 0 <= rotation <= 90 deg")
    return Region(t, r)
