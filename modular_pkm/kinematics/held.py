"""Legs with their active joints held: the leg end as a function of the passive joints only.

The numerical forward displacement (:mod:`.forward`) iterates on the passive
joints while the active joints stay at their readings, so everything that
depends on the active joints alone is computed once per batch, not once per
Newton step. For a leg with one passive joint j (every leg of the shipped
designs) turning j about its axis (unit direction d_j through o_j, base frame)
moves the leg end on a circle or a line, eq. (5) applied to a point:

    revolute:   p(q) = c + a cos q + b sin q,    dp/dq = b cos q - a sin q
    prismatic:  p(q) = c + a q,                  dp/dq = a

with, for the leg end p0 at q = 0 and u = p0 - o_j,
c = o_j + (u . d_j) d_j, a = u - (u . d_j) d_j, b = d_j x u (revolute) or
c = p0, a = d_j (prismatic): a Newton step costs a sine and a cosine per leg.
Any other leg (several passive joints, or none) keeps its active joints'
exponentials and recomputes only the passive ones. The whole leg Jacobian (the
branch check after the iteration) is the leg's own
(:func:`~modular_pkm.kinematics.legs.leg_end_jacobian_wrt_joints`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics.legs import leg_end_jacobian_wrt_joints, leg_ends_from_frames
from modular_pkm.kinematics.vec3 import cross, dot, matvec
from modular_pkm.model import poe

#: the circle (or line) a leg end with one passive joint moves on: c, a, b (m,3) of the
#: module docstring (b None: a prismatic joint)
Circle = tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]


@dataclass
class HeldLeg:
    """A leg with its active joints held at readings, batched over m poses: its end as a
    function of the ``passive`` joints (leg joint indices) alone.

    ``Q`` (m,n) the readings (the passive columns are set at each call). A leg with one
    passive joint has its ``circle`` (module docstring); any other keeps ``exps``
    (n,m,4,4), the held joints' exponentials.

    The paper robot's leg 1 held at its home actives: its elbow alone moves its end, on a
    circle; at the home elbow angle the end is on its anchor:

    >>> J, T = paper_robot.kin.mode.home_joints, paper_robot.kin.mode.home_T_BA
    >>> leg = hold_actives(paper_robot.kin.legs[0].chain, [2], J[None, :3])
    >>> p, dp = leg.end(J[None, 2:3])
    >>> p.round(4), dp.shape
    (array([[ 0.0712, -0.4038,  0.3848]]), (1, 3, 1))
    >>> from modular_pkm.kinematics.legs import anchors_in_base
    >>> float(np.abs(p[0] - anchors_in_base(paper_robot, T[None])[0, 0]).max()) < 1e-12
    True
    """

    chain: poe.Chain
    passive: np.ndarray
    Q: np.ndarray
    circle: Optional[Circle] = None
    exps: Optional[np.ndarray] = None

    def take(self, rows: np.ndarray) -> HeldLeg:
        """The same leg for a subset of the poses (index or boolean mask): the Newton loop
        drops the converged rows every step."""
        circle: Optional[Circle] = None
        if self.circle is not None:
            c, a, b = self.circle
            circle = (c[rows], a[rows], None if b is None else b[rows])
        return HeldLeg(self.chain, self.passive, self.Q[rows], circle,
                       None if self.exps is None else self.exps[:, rows])

    def end(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leg ends (m,3) and dp/dq_passive (m,3,k) at the passive values q (m,k)."""
        if self.circle is None:
            p, J = self.jacobian(q)
            return p, J[:, :, self.passive]
        c, a, b = self.circle
        t = q[:, 0]
        if b is None:
            return c + a * t[:, None], a[:, :, None]
        cq, sq = np.cos(t)[:, None], np.sin(t)[:, None]
        return c + a * cq + b * sq, (b * cq - a * sq)[:, :, None]

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leg ends (m,3) and the whole leg Jacobian dp/dq (m,3,n) at the passive values q (m,k)."""
        Q = self.Q.copy()
        Q[:, self.passive] = q
        exps = None
        if self.exps is not None:
            exps = self.exps.copy()
            for k, j in enumerate(self.passive):
                exps[j] = poe.twist_exp_batch(self.chain.twists[j], q[:, k])
        return leg_end_jacobian_wrt_joints(self.chain, Q, exps)


def _passive_circle(chain: poe.Chain, j: int, Q: npt.ArrayLike) -> Circle:
    """The circle (revolute) or line (prismatic) the leg end moves on as joint j turns, the
    others held at Q (m,n): axis d_j = R_j w_j (R_j v_j prismatic) through
    o_j = R_j (w_j x v_j) + t_j (the axis point nearest frame j's origin) at q_j = 0."""
    held = np.array(Q, dtype=float)
    held[:, j] = 0.0
    F = poe.chain_frames_batch(chain, held)               # (n+1,m,4,4) with q_j = 0
    v, w = chain.twists[j, :3], chain.twists[j, 3:]
    R, t = F[j + 1, :, :3, :3], F[j + 1, :, :3, 3]
    p0 = leg_ends_from_frames(F[-1], chain.tip[:3, 3])
    if not chain.revolute[j]:
        return p0, matvec(R, v), None
    d, o = matvec(R, w), matvec(R, np.cross(w, v)) + t
    u = p0 - o
    along = dot(u, d)[:, None] * d
    return o + along, u - along, cross(d, u)


def hold_actives(chain: poe.Chain, passive: npt.ArrayLike, Q: npt.ArrayLike) -> HeldLeg:
    """The leg ``chain`` with the joints not in ``passive`` (leg joint indices) held at the
    readings Q (m,n) (its passive columns are ignored).

    A leg with two passive joints keeps the held joint's exponential, not a circle:

    >>> leg = hold_actives(paper_robot.kin.legs[0].chain, [1, 2], np.zeros((1, 3)))
    >>> leg.circle is None, leg.exps.shape
    (True, (3, 1, 4, 4))
    """
    pas = np.asarray(passive, dtype=int)
    readings = np.array(Q, dtype=float)
    if pas.size == 1:
        return HeldLeg(chain, pas, readings, circle=_passive_circle(chain, int(pas[0]), readings))
    return HeldLeg(chain, pas, readings, exps=poe.chain_joint_exps(chain, readings))
