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
exponentials and recomputes only the passive ones (:class:`HeldChain`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modular_pkm.kinematics.legs import leg_end_jacobian_wrt_joints
from modular_pkm.kinematics.vec3 import cross, dot, matvec, rotate_about
from modular_pkm.model import poe


def joint_axes(chain: poe.Chain, frames) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every joint's axis in the base frame from ``frames`` = chain_frames_batch(chain, Q):
    directions d (m,n,3) (R_j w_j revolute, R_j v_j prismatic), points o (m,n,3) on them
    (R_j (w_j x v_j) + t_j: the axis point nearest frame j's origin), and revolute (n,)."""
    tw = chain.twists
    revolute = chain.revolute
    dirs = np.where(revolute[:, None], tw[:, 3:], tw[:, :3])
    on_axis = np.cross(tw[:, 3:], tw[:, :3])
    d = np.stack([matvec(frames[j + 1, :, :3, :3], dirs[j]) for j in range(chain.n)], axis=1)
    o = np.stack([matvec(frames[j + 1, :, :3, :3], on_axis[j]) + frames[j + 1, :, :3, 3]
                  for j in range(chain.n)], axis=1)
    return d, o, revolute


@dataclass
class HeldLeg:
    """A leg with one passive joint ``j``, its active joints held (batched over m poses).

    ``c``, ``a``, ``b`` (m,3) as in the module docstring (``b`` None: prismatic);
    ``d``, ``o`` (m,n,3) every joint's axis at q_j = 0, for the whole leg Jacobian."""

    c: np.ndarray
    a: np.ndarray
    b: np.ndarray | None
    j: int
    d: np.ndarray | None
    o: np.ndarray | None
    revolute: np.ndarray

    def take(self, rows) -> "HeldLeg":
        """The same legs for a subset of the poses (index or boolean mask), for :meth:`end`
        only: the axes stay behind (the Newton loop drops converged rows every step and
        needs only c, a, b; the whole-leg :meth:`jacobian` is asked of the full batch)."""
        return HeldLeg(self.c[rows], self.a[rows], None if self.b is None else self.b[rows],
                       self.j, None, None, self.revolute)

    def end(self, q):
        """Leg ends (m,3) and dp/dq (m,3,1) at the passive values q (m,1)."""
        q = q[:, 0]
        if self.b is None:
            return self.c + self.a * q[:, None], self.a[:, :, None]
        cq, sq = np.cos(q)[:, None], np.sin(q)[:, None]
        return self.c + self.a * cq + self.b * sq, (self.b * cq - self.a * sq)[:, :, None]

    def jacobian(self, q):
        """Leg ends (m,3) and the whole leg Jacobian dp/dq (m,3,n) at the passive values q (m,1).

        Column i is d_i x (p - o_i) (revolute) or d_i (prismatic); the axes of the joints
        after j are carried along by j's motion (turned about, or shifted along, axis j)."""
        p, _ = self.end(q)
        d, o, j = self.d, self.o, self.j
        if j + 1 < d.shape[1]:
            d, o = d.copy(), o.copy()
            if self.b is None:
                o[:, j + 1:] += (self.a * q)[:, None, :]
            else:
                w, r, th = d[:, j, None, :], o[:, j, None, :], q
                d[:, j + 1:] = rotate_about(w, 0.0, th, d[:, j + 1:])
                o[:, j + 1:] = rotate_about(w, r, th, o[:, j + 1:])
        J = np.where(self.revolute[None, :, None], cross(d, p[:, None, :] - o), d)
        return p, np.swapaxes(J, 1, 2)


@dataclass
class HeldChain:
    """Any other leg with its active joints held: their exponentials ``E`` (n,m,4,4) are
    kept, the passive joints' (indices ``pas``) recomputed at each call."""

    chain: poe.Chain
    pas: np.ndarray
    Q: np.ndarray
    E: np.ndarray

    def take(self, rows) -> "HeldChain":
        return HeldChain(self.chain, self.pas, self.Q[rows], self.E[:, rows])

    def jacobian(self, q):
        """Leg ends (m,3) and the whole leg Jacobian (m,3,n) at the passive values q (m,k)."""
        Q, E = self.Q.copy(), self.E.copy()
        Q[:, self.pas] = q
        for k, j in enumerate(self.pas):
            E[j] = poe.twist_exp_batch(self.chain.twists[j], q[:, k])
        return leg_end_jacobian_wrt_joints(self.chain, Q, E)

    def end(self, q):
        """Leg ends (m,3) and dp/dq_passive (m,3,k)."""
        p, J = self.jacobian(q)
        return p, J[:, :, self.pas]


def hold_actives(chain: poe.Chain, passive, Q):
    """The leg ``chain`` with the joints not in ``passive`` (leg joint indices) held at the
    readings Q (m,n) (its passive columns are ignored): a :class:`HeldLeg` when there is
    one passive joint, else a :class:`HeldChain`."""
    passive = np.asarray(passive, dtype=int)
    Q = np.array(Q, dtype=float)
    if passive.size != 1:
        return HeldChain(chain, passive, Q, poe.chain_joint_exps(chain, Q))
    j = int(passive[0])
    Q[:, j] = 0.0
    F = poe.chain_frames_batch(chain, Q)                  # (n+1,m,4,4) with q_j = 0
    d, o, revolute = joint_axes(chain, F)
    p0 = matvec(F[-1, :, :3, :3], chain.tip[:3, 3]) + F[-1, :, :3, 3]
    if not revolute[j]:
        return HeldLeg(p0, d[:, j], None, j, d, o, revolute)
    w, r = d[:, j], o[:, j]
    u = p0 - r
    along = dot(u, w)[:, None] * w
    return HeldLeg(r + along, u - along, cross(w, u), j, d, o, revolute)
