"""The frames around a robot's kinematics in its URDF: the ``world`` link above the base and the
``tool`` link on the platform (ROS names), as the end-effector calibration identifies them.

The kinematics stay in the base frame B (the URDF's base link): :func:`split_world` takes a
``world`` root off before the tree is read, and returns T_world,base; :func:`add_fixed_link`
adds a frame to a URDF's bytes without touching the rest of them.
"""
from __future__ import annotations

import copy
from typing import Optional
from xml.sax.saxutils import quoteattr

import numpy as np
import numpy.typing as npt
from lxml import etree

from modular_pkm.io.urdf import STRING_LABEL, origin_attr_values, xyz_rpy_to_origin
from modular_pkm.support.errors import URDFError

#: The ROS names of the frame a robot stands in and of the frame on its end effector.
WORLD_LINK = "world"
TOOL_LINK = "tool"


def world_joint(robot: etree._Element, label: object = STRING_LABEL) -> Optional[etree._Element]:
    """The fixed ``<joint>`` that hangs the robot's base on a root link named ``world`` (the ROS
    convention: ``world`` -> base), or None when the root link is not ``world``.

    URDFError for a ``world`` root whose joint is not one fixed joint (a floating or moving
    world would make the base frame move).

    >>> from modular_pkm.io.urdf import parse_xml_bytes
    >>> world_joint(parse_xml_bytes(b'<robot name="r"><link name="world"/><link name="base"/><joint name="w" '
    ...             b'type="fixed"><parent link="world"/><child link="base"/></joint></robot>', "r")).get("name")
    'w'
    """
    links = [el.get("name") for el in robot if el.tag == "link"]
    if WORLD_LINK not in links:
        return None
    joints = [el for el in robot if el.tag == "joint"]
    if any(el.find("child") is not None and el.find("child").get("link") == WORLD_LINK for el in joints):
        return None                             # a link named world below the root: not the ROS world
    below = [el for el in joints if el.find("parent") is not None and el.find("parent").get("link") == WORLD_LINK]
    if len(below) != 1 or below[0].get("type") != "fixed":
        raise URDFError.at(label, f"the root link '{WORLD_LINK}' must hang the robot's base on one fixed joint "
                                  f"(it has {len(below)} joint(s): "
                                  f"{', '.join(repr(el.get('type')) for el in below) or 'none'})")
    return below[0]


def split_world(robot: etree._Element, label: object = STRING_LABEL) -> tuple[etree._Element, Optional[np.ndarray]]:
    """``(robot without its world, T_world,base)`` when the root link is ``world`` above the base
    on a fixed joint (:func:`world_joint`), else ``(robot, None)``: the robot's kinematics stay
    in its base frame B, and the world -> base transform is one more datum.

    >>> urdf = (b'<robot name="r"><link name="world"/><link name="base"/><joint name="w" type="fixed">'
    ...         b'<parent link="world"/><child link="base"/><origin xyz="1 2 3"/></joint></robot>')
    >>> from modular_pkm.io.urdf import parse_xml_bytes
    >>> tree, T = split_world(parse_xml_bytes(urdf, "r"))
    >>> [el.get("name") for el in tree], T[:3, 3]
    (['base'], array([1., 2., 3.]))
    """
    joint = world_joint(robot, label)
    if joint is None:
        return robot, None
    T = _origin_of(joint, label)
    out = copy.deepcopy(robot)
    for el in list(out):
        if (el.tag == "link" and el.get("name") == WORLD_LINK) or (el.tag == "joint"
                                                                    and el.get("name") == joint.get("name")):
            out.remove(el)
    return out, T


def _origin_of(joint: etree._Element, label: object) -> np.ndarray:
    """The 4x4 of a joint's ``<origin>`` (identity without one)."""
    origin = joint.find("origin")
    values = []
    for attr in ("xyz", "rpy"):
        text = "0 0 0" if origin is None else origin.get(attr, "0 0 0")
        try:
            v = [float(t) for t in text.split()]
        except ValueError:
            v = []
        if len(v) != 3 or not np.all(np.isfinite(v)):
            raise URDFError.at(label, f"joint {joint.get('name')!r}: <origin {attr}={text!r}> needs 3 finite numbers")
        values.append(v)
    return xyz_rpy_to_origin(*values)


def add_fixed_link(data: bytes, link: str, joint: str, parent: str, child: str, T: npt.ArrayLike,
                   label: object = STRING_LABEL) -> bytes:
    """URDF bytes ``data`` with a new ``<link name=link/>`` and the fixed ``<joint name=joint>``
    from ``parent`` to ``child`` (one of them ``link``) at origin ``T`` (4x4), inserted before
    ``</robot>``; every other byte kept. Names are XML-escaped.

    >>> add_fixed_link(b'<robot name="r">\\n  <link name="b"/>\\n</robot>\\n', "tool", "tool_joint", "b", "tool",
    ...                np.eye(4)).decode().splitlines()[3]
    '  <joint name="tool_joint" type="fixed">'
    """
    end = data.rfind(b"</robot>")
    if end < 0:
        raise URDFError.at(label, "no </robot> end tag to add the link before")
    xyz, rpy = origin_attr_values(T)
    q = quoteattr
    text = (f"  <link name={q(link)}/>\n  <joint name={q(joint)} type=\"fixed\">\n"
            f"    <parent link={q(parent)}/>\n    <child link={q(child)}/>\n"
            f"    <origin xyz=\"{xyz}\" rpy=\"{rpy}\"/>\n  </joint>\n")
    return data[:end] + text.encode("utf-8") + data[end:]
