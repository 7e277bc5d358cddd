"""From a fit back to a robot: the calibrated anchors, and the total correction of each frame."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.kinematics import anchors_with_distances
from modular_pkm.model import poe
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.errors import UserError


def place_anchors(nominal_anchors: npt.ArrayLike, a: npt.ArrayLike) -> FloatArray:
    """Anchors p''_i (3, 3) whose pairwise distances are ``a`` (a_12, a_23, a_31), placed as
    close as possible to the nominal anchors: a rigid (Kabsch/Procrustes, no scaling)
    least-squares fit of the triangle with those sides onto the nominal one
    (:func:`modular_pkm.kinematics.anchors_with_distances`).

    The paper robot's equilateral anchors, each side 2 mm longer: the same triangle, scaled
    about its centroid (the origin).

    >>> P0 = paper_robot.anchor_points
    >>> a0 = 0.41 * np.sqrt(3)
    >>> bool(np.allclose(place_anchors(P0, [a0 + 0.002] * 3), P0 * (a0 + 0.002) / a0))
    True
    >>> place_anchors(P0, [0.1, 0.1, 1.0])
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: anchor distances 0.100000, 0.100000, 1.000000 m do not form a triangle
    """
    P0 = np.asarray(nominal_anchors, dtype=float)
    if P0.shape != (3, 3):
        raise UserError("calibration needs exactly three legs (three anchors)")
    placed: FloatArray = anchors_with_distances(P0, a)
    return placed


def frame_corrections(nominal: Sequence[poe.Chain], calibrated: Sequence[poe.Chain]) -> list[dict[str, Any]]:
    """The total correction of each frame, extracted by comparing calibrated with nominal
    frames (section 4.4): ``dt = log(T^c T^-1)`` (so ``T^c = exp(dt^) T``, frame j-1)
    and ``dp' = p'^c - p'``.

    A leg whose first frame moved 1 mm along x and whose leg end moved 2 mm along z:

    >>> leg = paper_robot.kin.chains[0]
    >>> F = np.array(leg.frames); F[0, 0, 3] += 1e-3
    >>> tip = np.array(leg.tip); tip[2, 3] += 2e-3
    >>> entries = frame_corrections([leg], [poe.replace_chain(leg, frames=F, tip=tip)])
    >>> [e["dyad"] for e in entries], np.round(entries[0]["dv_m"], 9).tolist(), np.round(entries[3]["dp_m"], 9).tolist()
    (['0-1', '1-2', '2-3', 'end'], [0.001, 0.0, 0.0], [0.0, 0.0, 0.002])
    """
    out: list[dict[str, Any]] = []
    for cn, cc in zip(nominal, calibrated):
        for j in range(cn.n):
            v = pin.log6(pin.SE3(cc.frames[j]) * pin.SE3(cn.frames[j]).inverse()).vector
            out.append({"dyad": f"{j}-{j + 1}", "joint": cn.joint_names[j],
                        "dv_m": v[:3].tolist(), "dw_rad": v[3:].tolist()})
        out.append({"dyad": "end", "joint": None, "dp_m": (cc.tip[:3, 3] - cn.tip[:3, 3]).tolist()})
    return out


def correction_values(corrections: Sequence[dict[str, Any]]) -> dict[str, float]:
    """The report's ``corrections`` entries as one value per parameter, named as the
    uncertainty's ``parameter_names`` (the eq. 27 layout): ``leg1/0-1/dv_x`` ... ``dw_z`` per
    frame, ``leg1/end/dp_x`` ... per leg end, ``a12`` ... per anchor distance. What two
    calibrations of one robot are compared by, parameter by parameter, in their std.

    >>> entries = [{"leg": "leg1", "dyad": "end", "dp_m": [0.0, 1e-3, 0.0]}, {"distance": "a12", "da_m": 2e-4}]
    >>> correction_values(entries)
    {'leg1/end/dp_x': 0.0, 'leg1/end/dp_y': 0.001, 'leg1/end/dp_z': 0.0, 'a12': 0.0002}
    """
    out: dict[str, float] = {}
    for c in corrections:
        if c.get("distance"):
            out[c["distance"]] = float(c["da_m"])
        elif c.get("dyad") == "end":
            out.update({f"{c['leg']}/end/dp_{a}": float(v) for a, v in zip("xyz", c["dp_m"])})
        else:
            names = [f"{c['leg']}/{c['dyad']}/d{k}_{a}" for k in "vw" for a in "xyz"]
            out.update(zip(names, map(float, [*c["dv_m"], *c["dw_rad"]])))
    return out
