"""The kinematic model of a closed-loop robot: plain numbers, no Pinocchio, no files.

A :class:`KinematicModel` is what the kinematics, the calibration, the
simulation and the validation compute with:

* each leg as a local-POE chain (:class:`~modular_pkm.poe.Chain`, seed paper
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
writers (:func:`modular_pkm.robot.write_robot`) are the only code that turns it
back into files.
"""
from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Any, Optional, Protocol, Sequence, Union

import numpy as np

from . import poe

__all__ = ["KinematicLeg", "KinematicModel", "WorkingMode", "ModelLike", "as_model",
           "anchor_pairs", "anchor_pair_names", "anchor_distances"]


def _frozen(a, dtype=float) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


def anchor_pairs(k: int) -> list[tuple[int, int]]:
    """Leg index pairs whose leg-end distances close the loops.

    Consecutive legs first, (1,2), (2,3), ..., (k,1) -- the paper's a_12, a_23,
    a_31 for three legs (eq. 20) -- then, beyond three legs, every other pair,
    so the distances make the anchors a rigid body for any number of legs.
    """
    if k < 2:
        return []
    if k == 2:
        return [(0, 1)]
    ring = [(i, (i + 1) % k) for i in range(k)]
    seen = {frozenset(p) for p in ring}
    return ring + [p for p in itertools.combinations(range(k), 2) if frozenset(p) not in seen]


def anchor_pair_names(k: int) -> list[str]:
    """``['a12', 'a23', 'a31']`` for three legs: one name per :func:`anchor_pairs` pair."""
    return [f"a{i + 1}{j + 1}" for i, j in anchor_pairs(k)]


@dataclass(frozen=True, eq=False)
class WorkingMode:
    """The assembly the machine is in: its home pose and each leg's IK branch.

    ``home_T_BA`` (4,4) the platform pose at home, ``home_joints`` (N,) all
    joints there (``joint_names`` order), ``branches`` one sign per leg: the
    sign of the determinant of the leg's joint Jacobian dp_i/dq_i at home (the
    elbow side of an RRR leg; 0 for a leg whose Jacobian is not square).
    """

    home_T_BA: np.ndarray
    home_joints: np.ndarray
    branches: tuple[int, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "home_T_BA", _frozen(self.home_T_BA))
        object.__setattr__(self, "home_joints", _frozen(self.home_joints))
        object.__setattr__(self, "branches", tuple(int(b) for b in self.branches))
        if self.home_T_BA.shape != (4, 4):
            raise ValueError(f"home_T_BA must be 4x4, got {self.home_T_BA.shape}")


@dataclass(frozen=True, eq=False)
class KinematicLeg:
    """One leg: its local-POE chain (base B -> leg end), active joints, limits and anchor.

    ``active`` one flag per joint; ``lower``/``upper`` (n,) joint limits (rad or m,
    +-inf when unlimited); ``anchor_point`` p''_i (3,) in the platform frame;
    ``end_link``/``anchor_link`` the URDF links of the loop closure.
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
        set_(self, "lower", _frozen(self.lower))
        set_(self, "upper", _frozen(self.upper))
        set_(self, "anchor_point", _frozen(self.anchor_point))
        set_(self, "active_mask", _frozen(self.active, dtype=bool))

    @property
    def n(self) -> int:
        return self.chain.n

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.chain.joint_names

    @property
    def active_names(self) -> list[str]:
        return [j for j, a in zip(self.joint_names, self.active) if a]

    @property
    def passive_names(self) -> list[str]:
        return [j for j, a in zip(self.joint_names, self.active) if not a]


@dataclass(frozen=True, eq=False)
class KinematicModel:
    """A closed-loop robot as numbers: legs, anchors, limits and the working mode.

    ``source`` names where the model came from (a URDF path, or what it was
    derived from) for messages. ``mode`` is the working mode, or None when the
    sidecar had none: then :func:`modular_pkm.kinematics.working_mode` takes the
    mode of the model it ``inherits`` from, or finds one (deterministically) on
    first use. Joint vectors of all legs are in
    ``joint_names`` order (leg by leg, root to end: the measurement CSV columns).
    The per-joint masks and limits below are precomputed once.
    """

    name: str
    source: str
    legs: tuple[KinematicLeg, ...]
    mode: Optional[WorkingMode] = None
    #: the model this one was derived from while its working mode was still unknown:
    #: the mode is then that model's, found when first needed (no search on the copy)
    inherits: Optional[KinematicModel] = field(default=None, repr=False)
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
        set_(self, "active_mask", _frozen(np.concatenate([leg.active_mask for leg in legs]), dtype=bool))
        set_(self, "revolute_mask", _frozen(np.concatenate([leg.chain.revolute for leg in legs]), dtype=bool))
        set_(self, "prismatic_mask", _frozen(~self.revolute_mask, dtype=bool))
        set_(self, "lower", _frozen(np.concatenate([leg.lower for leg in legs])))
        set_(self, "upper", _frozen(np.concatenate([leg.upper for leg in legs])))
        set_(self, "anchor_points", _frozen(np.array([leg.anchor_point for leg in legs]).reshape(-1, 3)))
        if self.mode is not None and self.mode.home_joints.shape != (k,):
            raise ValueError(f"{self.source}: the working mode has {self.mode.home_joints.size} home joints, "
                             f"the legs {k}")

    @property
    def kin(self) -> KinematicModel:
        """The model itself, so code that takes a model also takes a Robot (``robot.kin``)."""
        return self

    @property
    def active_names(self) -> list[str]:
        return [j for leg in self.legs for j in leg.active_names]

    @property
    def passive_names(self) -> list[str]:
        return [j for leg in self.legs for j in leg.passive_names]

    @property
    def anchor_pairs(self) -> list[tuple[int, int]]:
        """See :func:`anchor_pairs`."""
        return anchor_pairs(len(self.legs))

    @property
    def chains(self) -> list[poe.Chain]:
        return [leg.chain for leg in self.legs]

    def replace(self, chains: Optional[Sequence[poe.Chain]] = None, anchor_points=None,
                mode: Optional[WorkingMode] = None, source: Optional[str] = None) -> KinematicModel:
        """A corrected copy: new leg ``chains`` (same joints) and/or ``anchor_points`` (k,3).

        The copy keeps the working mode: ``mode`` if given, else this model's (when
        this model has none yet, the copy inherits it: it is found on this model
        when first needed, so a derived robot cannot land in another mode).
        """
        legs = list(self.legs)
        changes: list[dict] = [{} for _ in legs]        # one replace per leg (each validates its arrays)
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
        mode = self.mode if mode is None else mode
        inherits = None if mode is not None else (self.inherits or self)
        return KinematicModel(name=self.name, source=self.source if source is None else source, legs=tuple(legs),
                              mode=mode, inherits=inherits)


def _replace_leg(leg: KinematicLeg, **changes: Any) -> KinematicLeg:
    return dataclasses.replace(leg, **changes)


class HasModel(Protocol):
    """Anything that carries a kinematic model (a :class:`~modular_pkm.robot.Robot`)."""

    @property
    def kin(self) -> KinematicModel: ...


#: What the kinematics, calibration, simulation and validation accept: a model or a Robot.
ModelLike = Union[KinematicModel, HasModel]


def as_model(robot: ModelLike) -> KinematicModel:
    """The :class:`KinematicModel` of ``robot`` (a Robot's ``kin``, or the model itself)."""
    return robot.kin


def anchor_distances(robot: ModelLike) -> np.ndarray:
    """Distances between the anchors of each :func:`anchor_pairs` pair (a_12, a_23, a_31 for three legs)."""
    P = as_model(robot).anchor_points
    pairs = anchor_pairs(len(P))
    return np.array([np.linalg.norm(P[j] - P[i]) for i, j in pairs])
