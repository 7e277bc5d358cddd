"""The kinematic model of a closed-loop robot: plain numbers, no Pinocchio, no files.

A :class:`KinematicModel` is what the kinematics, the calibration, the
simulation and the validation compute with:

* each leg as a local-POE chain (:class:`~modular_pkm.model.poe.Chain`, seed paper
  eq. 7-8) from the base B to its leg end, which joints are active, the joint
  limits and the anchor p''_i in the platform frame A (eq. 11);
* the **working mode**: the home pose T_B,A, the home joints and the branch
  sign of every leg (which of the inverse-kinematics solutions the machine is
  assembled in). A parallel robot reaches the same pose in several modes; the
  joint readings of a real machine belong to one. Seeding IK, forward
  displacement, sampling and validation from the working mode keeps them in
  the machine's mode.

The model is frozen; :meth:`KinematicModel.replace` gives a corrected copy
(calibrated frames, perturbed "actual" robot) that keeps the working mode.
``load_robot`` builds it beside the Pinocchio model (``robot.kin``); the
writers (:func:`modular_pkm.model.robot.write_robot`) are the only code that turns it
back into files.
"""
from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Any, Optional, Protocol, Sequence, Union

import numpy as np

from modular_pkm.model import poe
from modular_pkm.model.working_mode import WorkingMode, frozen_array

__all__ = ["KinematicLeg", "LegSet", "KinematicModel", "WorkingMode", "ModelLike", "LegsLike", "as_model", "as_legs",
           "working_mode", "home_pose",
           "anchor_pairs", "anchor_pair_names", "anchor_distances"]


def anchor_pairs(k: int) -> list[tuple[int, int]]:
    """Leg index pairs whose leg-end distances close the loops.

    Consecutive legs first, (1,2), (2,3), ..., (k,1) -- the paper's a_12, a_23,
    a_31 for three legs (eq. 20) -- then, beyond three legs, every other pair,
    so the distances make the anchors a rigid body for any number of legs.

    >>> anchor_pairs(3), anchor_pairs(4)
    ([(0, 1), (1, 2), (2, 0)], [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)])
    """
    if k < 2:
        return []
    if k == 2:
        return [(0, 1)]
    ring = [(i, (i + 1) % k) for i in range(k)]
    seen = {frozenset(p) for p in ring}
    return ring + [p for p in itertools.combinations(range(k), 2) if frozenset(p) not in seen]


def anchor_pair_names(k: int) -> list[str]:
    """``['a12', 'a23', 'a31']`` for three legs: one name per :func:`anchor_pairs` pair.

    >>> anchor_pair_names(4)
    ['a12', 'a23', 'a34', 'a41', 'a13', 'a24']
    """
    return [f"a{i + 1}{j + 1}" for i, j in anchor_pairs(k)]


@dataclass(frozen=True, eq=False)
class KinematicLeg:
    """One leg: its local-POE chain (base B -> leg end), active joints, limits and anchor.

    ``active`` one flag per joint; ``lower``/``upper`` (n,) joint limits (rad or m,
    +-inf when unlimited); ``anchor_point`` p''_i (3,) in the platform frame;
    ``end_link``/``anchor_link`` the URDF links of the loop closure.

    The paper robot's first leg: two actuated joints and a passive elbow (+-2.6 rad):

    >>> leg = paper_robot.kin.legs[0]
    >>> leg.n, leg.active_names, leg.passive_names, float(leg.upper[2])
    (3, ['leg1_q1', 'leg1_q2'], ['leg1_q3'], 2.6)
    """

    name: str
    chain: poe.Chain
    active: tuple[bool, ...]
    lower: np.ndarray
    upper: np.ndarray
    anchor_point: np.ndarray
    end_link: str = ""
    anchor_link: str = ""
    active_mask: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "active", tuple(bool(a) for a in self.active))
        if len(self.active) != self.chain.n:
            raise ValueError(f"leg {self.name}: {len(self.active)} active flags for {self.chain.n} joints")
        set_(self, "lower", frozen_array(self.lower))
        set_(self, "upper", frozen_array(self.upper))
        set_(self, "anchor_point", frozen_array(self.anchor_point))
        set_(self, "active_mask", frozen_array(self.active, dtype=bool))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.chain.n

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, root to end."""
        return self.chain.joint_names

    @property
    def active_names(self) -> list[str]:
        """The active joints, root to end."""
        return [j for j, a in zip(self.joint_names, self.active) if a]

    @property
    def passive_names(self) -> list[str]:
        """The passive joints, root to end."""
        return [j for j, a in zip(self.joint_names, self.active) if not a]


@dataclass(frozen=True, eq=False)
class LegSet:
    """The legs of a closed-loop robot as numbers: chains, anchors and limits, no working mode yet.

    What :func:`modular_pkm.kinematics.search_home` searches a working mode on; a
    :class:`KinematicModel` is a leg set with its mode. ``source`` names where the
    legs came from (a URDF path, or what they were derived from) for messages. Joint
    vectors of all legs are in ``joint_names`` order (leg by leg, root to end: the
    measurement CSV columns). The per-joint masks and limits below are precomputed once.

    >>> legs = LegSet("paper", "robot.urdf", paper_robot.kin.legs)
    >>> legs, legs.joint_slices[2], legs.active_mask[:3]
    (LegSet('paper', 3 legs, 9 joints), slice(6, 9, None), array([ True,  True, False]))
    """

    name: str
    source: str
    legs: tuple[KinematicLeg, ...]
    joint_names: tuple[str, ...] = field(init=False, repr=False)
    joint_slices: tuple[slice, ...] = field(init=False, repr=False)
    active_mask: np.ndarray = field(init=False, repr=False)
    revolute_mask: np.ndarray = field(init=False, repr=False)
    prismatic_mask: np.ndarray = field(init=False, repr=False)
    lower: np.ndarray = field(init=False, repr=False)
    upper: np.ndarray = field(init=False, repr=False)
    anchor_points: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        legs = tuple(self.legs)
        set_(self, "legs", legs)
        slices, k = [], 0
        for leg in legs:
            slices.append(slice(k, k + leg.n))
            k += leg.n
        set_(self, "joint_slices", tuple(slices))
        set_(self, "joint_names", tuple(j for leg in legs for j in leg.joint_names))
        set_(self, "active_mask", frozen_array(np.concatenate([leg.active_mask for leg in legs]), dtype=bool))
        set_(self, "revolute_mask", frozen_array(np.concatenate([leg.chain.revolute for leg in legs]), dtype=bool))
        set_(self, "prismatic_mask", frozen_array(~self.revolute_mask, dtype=bool))
        set_(self, "lower", frozen_array(np.concatenate([leg.lower for leg in legs])))
        set_(self, "upper", frozen_array(np.concatenate([leg.upper for leg in legs])))
        set_(self, "anchor_points", frozen_array(np.array([leg.anchor_point for leg in legs]).reshape(-1, 3)))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {len(self.legs)} legs, {len(self.joint_names)} joints)"

    @property
    def active_names(self) -> list[str]:
        """The active joints, leg by leg."""
        return [j for leg in self.legs for j in leg.active_names]

    @property
    def passive_names(self) -> list[str]:
        """The passive joints, leg by leg."""
        return [j for leg in self.legs for j in leg.passive_names]

    @property
    def anchor_pairs(self) -> list[tuple[int, int]]:
        """See :func:`anchor_pairs`."""
        return anchor_pairs(len(self.legs))

    @property
    def chains(self) -> list[poe.Chain]:
        """Each leg's local-POE chain."""
        return [leg.chain for leg in self.legs]

    def with_mode(self, mode: WorkingMode) -> KinematicModel:
        """The :class:`KinematicModel` of these legs in working mode ``mode``.

        >>> LegSet("paper", "robot.urdf", paper_robot.kin.legs).with_mode(paper_robot.kin.mode)
        KinematicModel('paper', 3 legs, 9 joints, mode from sidecar)
        """
        return KinematicModel(name=self.name, source=self.source, legs=self.legs, mode=mode)


@dataclass(frozen=True, eq=False)
class KinematicModel(LegSet):
    """A closed-loop robot as numbers: legs, anchors, limits and the working mode.

    The working mode ``mode`` is required and fixed: it is resolved once, where the
    model is made (:func:`modular_pkm.kinematics.load_robot`: from the sidecar, from
    the readings, or by the documented search), and IK, forward displacement,
    sampling and validation start from it.

    >>> paper_robot.kin
    KinematicModel('paper_rrrs', 3 legs, 9 joints, mode from sidecar)
    >>> paper_robot.kin.replace(mode=paper_robot.kin.mode.__class__(np.eye(4), np.zeros(8), (1, 1, 1)))
    Traceback (most recent call last):
    ValueError: ...: the working mode has 8 home joints, the legs 9
    """

    mode: WorkingMode

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.mode.home_joints.shape != (len(self.joint_names),):
            raise ValueError(f"{self.source}: the working mode has {self.mode.home_joints.size} home joints, "
                             f"the legs {len(self.joint_names)}")

    def __repr__(self) -> str:
        return (f"KinematicModel({self.name!r}, {len(self.legs)} legs, {len(self.joint_names)} joints, "
                f"mode from {self.mode.origin})")

    def replace(self, chains: Optional[Sequence[poe.Chain]] = None, anchor_points: Any = None,
                mode: Optional[WorkingMode] = None, source: Optional[str] = None) -> KinematicModel:
        """A copy with new leg ``chains`` (same joints) and/or ``anchor_points`` (k,3) and/or ``mode``.

        The copy keeps this model's working mode unless ``mode`` is given: the same
        assembly, whose home joints are then those of this model; a derived model
        whose loops must close exactly at home takes
        :func:`modular_pkm.kinematics.with_geometry` instead (it settles the mode).

        The anchors twice as far out, in the same (now inexact) mode:

        >>> wide = paper_robot.kin.replace(anchor_points=paper_robot.anchor_points * 2)
        >>> wide.anchor_points[0].round(4), wide.mode is paper_robot.kin.mode
        (array([-0.41  , -0.7101,  0.    ]), True)
        """
        legs = list(self.legs)
        changes: list[dict[str, Any]] = [{} for _ in legs]        # one replace per leg (each validates its arrays)
        if chains is not None:
            chains = list(chains)
            if len(chains) != len(legs):
                raise ValueError(f"{len(chains)} chains for {len(legs)} legs")
            for leg, c, ch in zip(legs, chains, changes):
                if tuple(c.joint_names) != leg.joint_names or tuple(c.joint_types) != leg.chain.joint_types:
                    raise ValueError(f"chain joints {c.joint_names} do not match leg {leg.name}")
                ch["chain"] = c
        if anchor_points is not None:
            P = np.asarray(anchor_points, dtype=float).reshape(len(legs), 3)
            for p, ch in zip(P, changes):
                ch["anchor_point"] = p
        legs = [_replace_leg(leg, **ch) if ch else leg for leg, ch in zip(legs, changes)]
        return KinematicModel(name=self.name, source=self.source if source is None else source, legs=tuple(legs),
                              mode=self.mode if mode is None else mode)


def _replace_leg(leg: KinematicLeg, **changes: Any) -> KinematicLeg:
    return dataclasses.replace(leg, **changes)


class HasModel(Protocol):
    """Anything that carries a kinematic model (a :class:`~modular_pkm.model.robot.Robot`)."""

    @property
    def kin(self) -> KinematicModel: ...


#: What the kinematics, calibration, simulation and validation accept: a model or a Robot.
ModelLike = Union[KinematicModel, HasModel]
#: What the algorithms that need only the legs accept (no working mode): also a bare :class:`LegSet`.
LegsLike = Union[LegSet, HasModel]


def as_model(robot: LegsLike) -> KinematicModel:
    """The :class:`KinematicModel` of ``robot`` (a Robot's ``kin``, or the model itself).

    TypeError for a bare :class:`LegSet`: it has no working mode yet.

    >>> as_model(paper_robot) is paper_robot.kin
    True
    >>> as_model(LegSet("paper", "robot.urdf", paper_robot.kin.legs))
    Traceback (most recent call last):
    TypeError: robot.urdf: a leg set without a working mode (modular_pkm.kinematics.search_home finds one)
    """
    if isinstance(robot, KinematicModel):
        return robot
    if isinstance(robot, LegSet):
        raise TypeError(f"{robot.source}: a leg set without a working mode "
                        "(modular_pkm.kinematics.search_home finds one)")
    return robot.kin


def as_legs(robot: LegsLike) -> LegSet:
    """The legs of ``robot``: a :class:`LegSet` (or model) itself, or a Robot's ``kin``.

    >>> as_legs(paper_robot) is paper_robot.kin, as_legs(paper_robot.kin) is paper_robot.kin
    (True, True)
    """
    return robot if isinstance(robot, LegSet) else robot.kin


def working_mode(robot: LegsLike) -> WorkingMode:
    """The working mode of ``robot``'s model (always there: fixed when the model was made).

    >>> working_mode(paper_robot)
    WorkingMode(home z=0.3848 m, branches=(1, 1, 1), origin='sidecar')
    """
    return as_model(robot).mode


def home_pose(robot: LegsLike) -> tuple[np.ndarray, np.ndarray]:
    """The home pose of the working mode: (T_B,A (4,4), joints (N,)), as writable copies.

    The paper robot's home: the platform 0.3848 m up, turned 40 deg, each leg alike:

    >>> T, joints = home_pose(paper_robot)
    >>> round(float(T[2, 3]), 4), round(float(np.degrees(np.arctan2(T[1, 0], T[0, 0]))), 6), joints[:3].round(4)
    (0.3848, 40.0, array([1.6132, 1.2667, 0.2423]))
    """
    mode = as_model(robot).mode
    return np.array(mode.home_T_BA), np.array(mode.home_joints)


def anchor_distances(robot: LegsLike) -> np.ndarray:
    """Distances between the anchors of each :func:`anchor_pairs` pair (a_12, a_23, a_31 for three legs).

    The paper robot's anchors: an equilateral triangle of circumradius 0.41 m, sides 0.41 sqrt(3):

    >>> anchor_distances(paper_robot).round(6), round(0.41 * 3 ** 0.5, 6)
    (array([0.710141, 0.710141, 0.710141]), 0.710141)
    """
    P = as_legs(robot).anchor_points
    pairs = anchor_pairs(len(P))
    return np.array([np.linalg.norm(P[j] - P[i]) for i, j in pairs])
