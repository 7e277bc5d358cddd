"""The working mode: which assembly of the closed loops the machine is in.

A parallel robot reaches the same platform pose in several assembly modes; the
joint readings of a real machine belong to one. The mode is a home pose T_B,A,
the joints there and each leg's branch sign. Every :class:`~modular_pkm.model.kinematic_model.KinematicModel`
carries one, fixed when the model is made: from the sidecar's ``working_mode``
entry, from the readings' branches, or from the documented search
(:func:`modular_pkm.kinematics.search_home`); ``origin`` says which.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Optional, Sequence

import numpy as np

from modular_pkm.io.sidecar import sidecar_path
from modular_pkm.io.urdf import origin_to_xyz_rpy, xyz_rpy_to_origin
from modular_pkm.support.errors import URDFError

#: Where a mode came from: the sidecar (the machine's, written by ``generate`` or a writer),
#: the branches of joint readings, or the deterministic search alone (a guess).
ModeOrigin = Literal["sidecar", "readings", "search"]


def frozen_array(a: Any, dtype: Any = float) -> np.ndarray:
    """A read-only copy of ``a`` (the fields of the frozen model classes).

    >>> frozen_array([1, 2]).flags.writeable
    False
    """
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class WorkingMode:
    """The assembly the machine is in: its home pose and each leg's IK branch.

    ``home_T_BA`` (4,4) the platform pose at home, ``home_joints`` (N,) all
    joints there (``joint_names`` order), ``branches`` one sign per leg: the
    sign of the determinant of the leg's joint Jacobian dp_i/dq_i at home (the
    elbow side of an RRR leg; 0 for a leg whose Jacobian is not square).
    ``origin``: see :data:`ModeOrigin`.

    >>> T = np.eye(4); T[2, 3] = 0.39
    >>> WorkingMode(home_T_BA=T, home_joints=[0.5, -0.5], branches=(1, -1))
    WorkingMode(home z=0.3900 m, branches=(1, -1), origin='sidecar')
    """

    home_T_BA: np.ndarray
    home_joints: np.ndarray
    branches: tuple[int, ...]
    origin: ModeOrigin = "sidecar"

    def __post_init__(self) -> None:
        object.__setattr__(self, "home_T_BA", frozen_array(self.home_T_BA))
        object.__setattr__(self, "home_joints", frozen_array(self.home_joints))
        object.__setattr__(self, "branches", tuple(int(b) for b in self.branches))
        if self.home_T_BA.shape != (4, 4):
            raise ValueError(f"home_T_BA must be 4x4, got {self.home_T_BA.shape}")

    def __repr__(self) -> str:
        z = self.home_T_BA[2, 3]
        return f"WorkingMode(home z={z:.4f} m, branches={self.branches}, origin={self.origin!r})"


def working_mode_to_yaml(mode: WorkingMode, joint_names: Sequence[str], leg_names: Sequence[str]) -> dict[str, Any]:
    """The sidecar's ``working_mode`` entry of a :class:`WorkingMode`.

    A home a quarter turn in yaw, 0.39 m up:

    >>> T = np.array([[0.0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0.39], [0, 0, 0, 1]])
    >>> entry = working_mode_to_yaml(WorkingMode(T, [0.5, -0.5], (1, -1)), ["q1", "q2"], ["leg1", "leg2"])
    >>> entry["home"]["xyz"], round(entry["home"]["rpy"][2], 12), entry["home"]["joints"], entry["branches"]
    ([0.0, 0.0, 0.39], 1.570796326795, {'q1': 0.5, 'q2': -0.5}, {'leg1': 1, 'leg2': -1})
    """
    xyz, rpy = origin_to_xyz_rpy(mode.home_T_BA)
    return {"home": {"xyz": [float(v) for v in xyz], "rpy": [float(v) for v in rpy],
                     "joints": {str(j): float(q) for j, q in zip(joint_names, mode.home_joints)}},
            "branches": {str(n): int(b) for n, b in zip(leg_names, mode.branches)}}


def sidecar_with_mode(side: dict[str, Any], mode: WorkingMode, joint_names: Sequence[str],
                      leg_names: Sequence[str]) -> dict[str, Any]:
    """A copy of the sidecar dict ``side`` with ``mode`` as its ``working_mode`` entry
    (:func:`working_mode_to_yaml`): what ``generate`` and the robot writer write.

    >>> side = sidecar_with_mode({"name_mot": ["q1"]}, WorkingMode(np.eye(4), [0.5], (1,)), ["q1"], ["leg1"])
    >>> sorted(side), side["working_mode"]["branches"]
    (['name_mot', 'working_mode'], {'leg1': 1})
    """
    return {**side, "working_mode": working_mode_to_yaml(mode, joint_names, leg_names)}


def working_mode_from_yaml(data: dict[str, Any], urdf_path: Any, joint_names: Sequence[str],
                           leg_names: Sequence[str]) -> Optional[WorkingMode]:
    """The :class:`WorkingMode` of a sidecar, or None if it has none.

    UserError (naming the sidecar) for a malformed entry: missing keys, unknown or
    missing joint / leg names, non-finite numbers, branch signs other than -1, 0, 1.

    >>> entry = {"home": {"xyz": [0, 0, 0.39], "rpy": [0, 0, 0], "joints": {"q1": 0.5}}, "branches": {"leg1": 1}}
    >>> working_mode_from_yaml({"working_mode": entry}, "out/robot.urdf", ["q1"], ["leg1"])
    WorkingMode(home z=0.3900 m, branches=(1,), origin='sidecar')
    >>> working_mode_from_yaml({}, "out/robot.urdf", ["q1"], ["leg1"]) is None
    True
    >>> entry["branches"] = {"leg1": 2}
    >>> working_mode_from_yaml({"working_mode": entry}, "out/robot.urdf", ["q1"], ["leg1"])
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: out/robot.yaml: working_mode branches must give each leg (leg1) -1, 0 or 1
    """
    entry = data.get("working_mode")
    if entry is None:
        return None
    path = sidecar_path(urdf_path)
    home = entry.get("home") if isinstance(entry, dict) else None
    if not isinstance(home, dict) or not isinstance(home.get("joints"), dict) or "branches" not in entry:
        raise URDFError.at(path, "working_mode needs 'home' {xyz, rpy, joints} and 'branches'")

    def numbers(value: Any, n: Optional[int], what: str) -> np.ndarray:
        try:
            arr = np.array(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise URDFError.at(path, f"working_mode {what} must be numbers") from None
        if (n is not None and arr.shape != (n,)) or not np.all(np.isfinite(arr)):
            raise URDFError.at(path, f"working_mode {what} must be {n} finite numbers")
        return arr

    joints = home["joints"]
    if set(map(str, joints)) != set(joint_names):
        raise URDFError.at(path, f"working_mode home joints must name exactly the legs' joints ({', '.join(joint_names)})")
    q = numbers([joints[j] for j in joint_names], len(joint_names), "home joints")
    T = xyz_rpy_to_origin(numbers(home.get("xyz"), 3, "home xyz"), numbers(home.get("rpy"), 3, "home rpy"))
    branches = entry["branches"]
    if not isinstance(branches, dict) or set(map(str, branches)) != set(leg_names) \
            or any(b not in (-1, 0, 1) for b in branches.values()):
        raise URDFError.at(path, f"working_mode branches must give each leg ({', '.join(leg_names)}) -1, 0 or 1")
    return WorkingMode(home_T_BA=T, home_joints=q, branches=tuple(int(branches[n]) for n in leg_names))
