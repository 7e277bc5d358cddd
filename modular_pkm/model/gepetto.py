"""Gepetto example-parallel-robots compatibility: a ``robot.yaml`` without ``legs``.

Gepetto's sidecar names only the loops (``closed_loop``: pairs of frames that
must coincide, ``type``) and the motors (``name_mot``). Ours adds ``legs`` and
``platform``; :func:`infer_legs` derives them from the Pinocchio tree:

* the platform is the body common to every loop: the one joint that carries a
  frame of *every* closed_loop pair (in each pair that frame is the anchor,
  the other the leg end);
* a leg is the path of joints from the root to its end frame (the chain
  ``model.parents`` walks back), root first; its active joints are those in
  ``name_mot``;
* legs are named ``leg1``, ``leg2``, ... in closed_loop order.

Written robots (a calibration's ``C.urdf`` + ``C.yaml``) also name their files
with Gepetto's ``name_urdf``/``name_yaml`` (the arguments of its
``completeRobotLoader(path, name_urdf, name_yaml)``), see :func:`with_file_names`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import pinocchio as pin

from modular_pkm.io.sidecar import sidecar_path
from modular_pkm.support.errors import UserError
from modular_pkm.support.paths import StrPath


def infer_legs(pin_model: pin.Model, sidecar: dict[str, Any], where: object) -> dict[str, Any]:
    """``sidecar`` completed with ``legs`` and ``platform`` inferred from ``pin_model``.

    ``where`` (the sidecar's path) names the file in errors. The input dict is
    not changed; the returned one keeps every key it had.

    The paper robot's loops and motors alone, as Gepetto's robot.yaml gives them:

    >>> side = {"closed_loop": paper_robot.sidecar["closed_loop"], "name_mot": paper_robot.sidecar["name_mot"]}
    >>> out = infer_legs(paper_robot.model, side, "robot.yaml")
    >>> out["legs"][0]
    {'name': 'leg1', 'joints': ['leg1_q1', 'leg1_q2', 'leg1_q3'], 'active': ['leg1_q1', 'leg1_q2'], 'end': 'leg1_end'}
    >>> out["platform"]
    {'link': 'platform', 'anchors': ['anchor1', 'anchor2', 'anchor3']}
    """
    pairs = [[_frame(pin_model, name, where) for name in pair] for pair in sidecar["closed_loop"]]
    platform_joint = _common_joint(pin_model, pairs, where)
    legs, anchors = [], []
    for k, (f1, f2) in enumerate(pairs):
        end, anchor = (f2, f1) if pin_model.frames[f1].parentJoint == platform_joint else (f1, f2)
        joints = joints_from_root(pin_model, pin_model.frames[end].parentJoint)
        mot = set(sidecar.get("name_mot", []))
        legs.append({"name": f"leg{k + 1}", "joints": joints, "active": [j for j in joints if j in mot],
                     "end": pin_model.frames[end].name})
        anchors.append(pin_model.frames[anchor].name)
    unknown = set(sidecar.get("name_mot", [])) - {j for leg in legs for j in leg["joints"]}
    if unknown:
        raise UserError.at(where, f"name_mot names {sorted(unknown)}, which are in no leg")
    out = dict(sidecar)
    out["closed_loop"] = [[leg["end"], a] for leg, a in zip(legs, anchors)]
    out["legs"] = legs
    out["platform"] = {"link": body_of_joint(pin_model, platform_joint), "anchors": anchors}
    return out


def with_file_names(sidecar: dict[str, Any], urdf_path: StrPath) -> dict[str, Any]:
    """``sidecar`` plus ``name_urdf``/``name_yaml``: the file names of ``urdf_path`` and its sidecar,
    so ``completeRobotLoader(folder, side['name_urdf'], side['name_yaml'])`` finds them.

    >>> with_file_names({"name_mot": []}, "out/C.urdf")
    {'name_mot': [], 'name_urdf': 'C.urdf', 'name_yaml': 'C.yaml'}
    """
    return {**sidecar, "name_urdf": Path(urdf_path).name, "name_yaml": sidecar_path(urdf_path).name}


def joints_from_root(pin_model: pin.Model, joint_id: int) -> list[str]:
    """Names of the joints from the root down to ``joint_id`` (root first, universe left out).

    >>> joints_from_root(paper_robot.model, paper_robot.legs[0].joint_ids[-1])
    ['leg1_q1', 'leg1_q2', 'leg1_q3']
    """
    chain: list[str] = []
    while joint_id > 0:
        chain.append(str(pin_model.names[joint_id]))
        joint_id = int(pin_model.parents[joint_id])
    return chain[::-1]


def body_of_joint(pin_model: pin.Model, joint_id: int) -> str:
    """The URDF link a joint moves: the BODY frame right after the joint's own frame.

    >>> body_of_joint(paper_robot.model, paper_robot.platform_joint_id)
    'platform'
    """
    for f in pin_model.frames:
        if (f.type == pin.FrameType.BODY and f.parentJoint == joint_id
                and pin_model.frames[f.parentFrame].type == pin.FrameType.JOINT):
            return str(f.name)
    return str(pin_model.names[joint_id])


def _frame(pin_model: pin.Model, name: str, where: object) -> int:
    if not pin_model.existFrame(name):
        raise UserError.at(where, f"closed_loop names frame '{name}' that the URDF does not have")
    return int(pin_model.getFrameId(name))


def _common_joint(pin_model: pin.Model, pairs: list[list[int]], where: object) -> int:
    """The one joint carrying a frame of every pair (the platform's)."""
    sets = [{pin_model.frames[f].parentJoint for f in pair} for pair in pairs]
    common = set.intersection(*sets)
    if len(pairs) < 2 or len(common) != 1:
        raise UserError.at(where, "cannot tell the platform: no single body carries one frame of "
                         "every closed_loop pair (give 'legs' and 'platform')")
    return int(common.pop())
