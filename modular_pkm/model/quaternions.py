"""Rotation matrices as unit quaternions, many at once (Pinocchio's ``SE3ToXYZQUAT`` converts one)."""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: (component, the other two, the symmetric sums R_ab + R_ba giving them) for x, y, z the largest:
#: ``sym`` columns are (R_01 + R_10, R_02 + R_20, R_12 + R_21)
_LARGEST = ((0, (1, 2), (0, 1)), (1, (0, 2), (0, 2)), (2, (0, 1), (1, 2)))


def rotation_quaternions(R: npt.ArrayLike) -> np.ndarray:
    """Unit quaternions (m, 4) as (x, y, z, w), w >= 0, of rotation matrices R (m, 3, 3), from the
    largest of ``4 w^2 = 1 + tr R`` and ``4 x^2 = 1 + 2 R_00 - tr R`` (y, z alike) (Shepperd's
    method: no cancellation), the others from ``4 w x = R_21 - R_12``, ``4 x y = R_01 + R_10``, ...

    A quarter turn about z is ``(0, 0, sin 45 deg, cos 45 deg)``; a half turn about x ``(1, 0, 0, 0)``:

    >>> import pinocchio as pin
    >>> np.round(rotation_quaternions([pin.utils.rotate("z", np.pi / 2), pin.utils.rotate("x", np.pi)]), 6).tolist()
    [[0.0, 0.0, 0.707107, 0.707107], [1.0, 0.0, 0.0, 0.0]]
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    d = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    tr = d.sum(axis=1)
    big = np.column_stack([2 * d - tr[:, None], tr]) + 1.0          # 4x^2, 4y^2, 4z^2, 4w^2
    k = np.argmax(big, axis=1)
    s = 2.0 * np.sqrt(big[np.arange(len(R)), k])                     # 4 |largest component|
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)   # 4 w (x, y, z)
    sym = np.stack([R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]], axis=1)
    q = np.empty((len(R), 4))
    for c, others, sums in _LARGEST:
        rows = k == c
        q[rows, c] = s[rows] / 4
        for o, col in zip(others, sums):
            q[rows, o] = sym[rows, col] / s[rows]
        q[rows, 3] = skew[rows, c] / s[rows]
    rows = k == 3
    q[rows, 3] = s[rows] / 4
    q[rows, :3] = skew[rows] / s[rows, None]
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0)
    return q
