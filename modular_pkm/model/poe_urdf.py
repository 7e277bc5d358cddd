"""Local POE chains from URDF, and back to URDF joint origins.

:func:`chain_from_urdf` reads the :class:`~modular_pkm.model.poe.Chain` from a
root link down to a tip link (frame ``j`` = the URDF joint frame, fixed joints
folded in, eq. 12); :func:`chain_joint_origins` maps a (calibrated) chain back to
the URDF joint ``<origin>`` transforms that realise it (what
:func:`modular_pkm.model.robot.with_kinematics` sets in memory and
:func:`modular_pkm.model.robot.write_robot` writes). The math of the chains is in
:mod:`.poe`.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from lxml import etree

from modular_pkm.io.urdf import parse_urdf, xyz_rpy_to_origin
from modular_pkm.model.poe import Chain, inv_se3
from modular_pkm.support.errors import URDFError, UserError
from modular_pkm.support.paths import StrPath

__all__ = ["chain_from_urdf", "chain_joint_origins"]

_EYE4 = np.eye(4)


def _floats(label: object, joint: str, el: etree._Element, attr: str, default: tuple[float, ...]) -> np.ndarray:
    text = el.get(attr)
    if text is None:
        return np.array(default, dtype=float)
    try:
        vals = [float(t) for t in text.split()]
    except ValueError:
        raise URDFError.at(label, f"joint {joint!r}: <{el.tag} {attr}={text!r}> is not numbers") from None
    if len(vals) != 3 or not np.all(np.isfinite(vals)):
        raise URDFError.at(label, f"joint {joint!r}: <{el.tag} {attr}={text!r}> needs 3 finite numbers")
    return np.array(vals)


def _joint_origin(label: object, name: str, joint_el: etree._Element) -> np.ndarray:
    origin = joint_el.find("origin")
    if origin is None:
        return np.eye(4)
    return xyz_rpy_to_origin(
        _floats(label, name, origin, "xyz", (0.0, 0.0, 0.0)),
        _floats(label, name, origin, "rpy", (0.0, 0.0, 0.0)),
    )


def _joint_twist(label: object, name: str, jtype: str, joint_el: etree._Element) -> np.ndarray:
    axis_el = joint_el.find("axis")
    axis = np.array([1.0, 0.0, 0.0]) if axis_el is None else _floats(label, name, axis_el, "xyz", (1.0, 0.0, 0.0))
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        raise URDFError.at(label, f"joint {name!r} has a zero <axis>")
    axis = axis / norm
    return np.concatenate([np.zeros(3), axis]) if jtype == "revolute" else np.concatenate([axis, np.zeros(3)])


def chain_from_urdf(urdf: Any, tip: str, root: Optional[str] = None, *, source: Optional[StrPath] = None) -> Chain:
    """The local POE :class:`Chain` from ``root`` down to the link ``tip``.

    ``urdf`` is a path or XML text.  ``root`` defaults to the top of the tree
    above ``tip`` (the URDF root link).  Fixed joints are folded into the
    next moving joint's frame (eq. 12) or into the tip; frame ``j`` is the
    URDF joint frame, so ``frames[j]`` is (fixed joints) @ ``<origin>`` and the
    twist is ``(0, axis)`` (revolute, continuous) or ``(axis, 0)``
    (prismatic), with the axis normalised.  Missing ``<origin>``/``xyz``/
    ``rpy`` are zero; a missing ``<axis>`` is (1, 0, 0).

    ``source`` names XML text in error messages (e.g. the path it was read
    from); by default it is ``<urdf string>``.

    UserError (``FILE: problem``) for malformed XML, an unknown link, a tip not
    below ``root``, a floating/planar/unknown joint or a mimic joint in the
    chain, a zero axis, or a chain without moving joints.

    One revolute joint 0.1 m above the base (a fixed mount folded into its frame), its axis
    normalised, the tool 1 m along the link:

    >>> urdf = ('<robot name="arm"><link name="base"/><link name="mount"/><link name="l1"/><link name="tool"/>'
    ...         '<joint name="m" type="fixed"><parent link="base"/><child link="mount"/><origin xyz="0 0 0.1"/></joint>'
    ...         '<joint name="q1" type="revolute"><parent link="mount"/><child link="l1"/><axis xyz="0 0 2"/>'
    ...         '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
    ...         '<joint name="t" type="fixed"><parent link="l1"/><child link="tool"/><origin xyz="1 0 0"/></joint>'
    ...         '</robot>')
    >>> arm = chain_from_urdf(urdf, "tool")
    >>> arm.joint_names, arm.frames[0][:3, 3], arm.twists[0], arm.end_point, arm.tip_joint
    (('q1',), array([0. , 0. , 0.1]), array([0., 0., 0., 0., 0., 1.]), array([1., 0., 0.]), 't')
    """
    label, robot = parse_urdf(urdf, source)
    links = {el.get("name") for el in robot if el.tag == "link"}
    by_child: dict[str, etree._Element] = {}
    for el in robot:
        if el.tag != "joint":
            continue
        name = el.get("name")
        parent, child = el.find("parent"), el.find("child")
        if name is None or parent is None or child is None or parent.get("link") is None or child.get("link") is None:
            raise URDFError.at(label, f"joint {name!r} lacks a name, <parent link> or <child link>")
        c = child.get("link")
        if c in by_child:
            raise URDFError.at(label, f"link {c!r} is the child of two joints ({by_child[c].get('name')!r}, {name!r})")
        by_child[c] = el
        links.add(parent.get("link"))
        links.add(c)
    for what, link in (("tip", tip), ("root", root)):
        if link is not None and link not in links:
            raise URDFError.at(label, f"unknown {what} link {link!r}")

    path = []  # joints from tip up to root
    link, seen = tip, {tip}
    while link != root:
        el = by_child.get(link)
        if el is None:
            if root is not None:
                raise URDFError.at(label, f"tip link {tip!r} is not below root link {root!r}")
            root = link
            break
        path.append(el)
        link = el.find("parent").get("link")
        if link in seen:
            raise URDFError.at(label, f"the joints above link {tip!r} form a cycle")
        seen.add(link)
    path.reverse()

    names, types, frames, twists, fixed_before = [], [], [], [], []
    acc = np.eye(4)  # fixed joints since the last moving joint's child link
    tip_joint, tip_fixed_before = None, np.eye(4)
    for el in path:
        name, jtype = el.get("name"), el.get("type")
        origin = _joint_origin(label, name, el)
        if jtype == "fixed":
            tip_joint, tip_fixed_before = name, acc
            acc = acc @ origin
            continue
        if jtype not in ("revolute", "continuous", "prismatic"):
            raise URDFError.at(
                label, f"joint {name!r} of type {jtype!r} in the chain {root!r}->{tip!r} "
                "(only revolute, continuous, prismatic, fixed)"
            )
        if el.find("mimic") is not None:
            raise URDFError.at(label, f"joint {name!r} in the chain {root!r}->{tip!r} is a mimic joint")
        kind = "prismatic" if jtype == "prismatic" else "revolute"
        names.append(name)
        types.append(kind)
        fixed_before.append(acc)
        frames.append(acc @ origin)
        twists.append(_joint_twist(label, name, kind, el))
        acc = np.eye(4)
        tip_joint, tip_fixed_before = None, np.eye(4)
    if not names:
        raise URDFError.at(label, f"no moving joint between root {root!r} and tip {tip!r}")
    return Chain(
        root=str(root),
        tip_link=tip,
        joint_names=tuple(names),
        joint_types=tuple(types),
        frames=np.array(frames),
        twists=np.array(twists),
        tip=acc,
        fixed_before=np.array(fixed_before),
        tip_joint=tip_joint,
        tip_fixed_before=tip_fixed_before,
    )


def chain_joint_origins(chain: Chain, atol: float = 1e-12) -> dict[str, np.ndarray]:
    """URDF joint origins ``{joint name: 4x4}`` that realise ``chain.frames``
    and ``chain.tip``:

        origin_j   = fixed_before[j]^-1 frames[j]      (moving joint j)
        origin_tip = tip_fixed_before^-1 tip           (chain.tip_joint)

    so a correction lands in the moving joint's own ``<origin>`` and the fixed
    joints folded into it keep theirs.  UserError if ``tip`` differs from the
    identity (by more than ``atol``) but ``tip_joint`` is None (the tip link is
    a moving joint's child: no fixed joint can carry the tip pose).

    A calibrated frame lands in the joint's own origin; the mount keeps its 0.1 m:

    >>> urdf = ('<robot name="arm"><link name="base"/><link name="mount"/><link name="l1"/><link name="tool"/>'
    ...         '<joint name="m" type="fixed"><parent link="base"/><child link="mount"/><origin xyz="0 0 0.1"/></joint>'
    ...         '<joint name="q1" type="revolute"><parent link="mount"/><child link="l1"/><axis xyz="0 0 2"/>'
    ...         '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
    ...         '<joint name="t" type="fixed"><parent link="l1"/><child link="tool"/><origin xyz="1 0 0"/></joint>'
    ...         '</robot>')
    >>> arm = chain_from_urdf(urdf, "tool")
    >>> moved = arm.frames.copy(); moved[0, 0, 3] = 0.002                       # 2 mm along x
    >>> from modular_pkm.model.poe import replace_chain
    >>> origins = chain_joint_origins(replace_chain(arm, frames=moved))
    >>> sorted(origins), origins["q1"][:3, 3], origins["t"][:3, 3]
    (['q1', 't'], array([0.002, 0.   , 0.   ]), array([1., 0., 0.]))
    """
    fixed_before = chain.fixed_before if chain.fixed_before is not None else np.broadcast_to(_EYE4, (chain.n, 4, 4))
    out = {name: inv_se3(fixed_before[j]) @ chain.frames[j] for j, name in enumerate(chain.joint_names)}
    if chain.tip_joint is not None:
        tip_fixed_before = _EYE4 if chain.tip_fixed_before is None else chain.tip_fixed_before
        out[chain.tip_joint] = inv_se3(tip_fixed_before) @ chain.tip
    elif not np.allclose(chain.tip, np.eye(4), rtol=0.0, atol=atol):
        raise UserError(
            f"chain {chain.root}->{chain.tip_link}: tip pose changed but link {chain.tip_link!r} is the child of "
            f"moving joint {chain.joint_names[-1]!r}; add a fixed joint to a tool link to carry it"
        )
    return out
