"""Reading URDF files, and splicing new joint origins into their bytes without disturbing them.

Reading goes through lxml (:func:`parse_urdf`, :func:`read_urdf_text`).
New joint origins (a calibrated robot's, written by
:func:`modular_pkm.model.robot.write_robot`) are *not* written by re-serialising the
document: :func:`splice_origins` finds the byte spans of the ``xyz``/``rpy``
attribute values of the ``<origin>`` directly inside each named ``<joint>`` (with
:mod:`xml.parsers.expat`, which reports the byte offset of every start tag) and
splices new values into the raw bytes, so comments, whitespace, attribute order
and quoting, CDATA, ``<gazebo>``/``<transmission>`` blocks and unknown tags stay
exactly as they were.

Every function raises :class:`modular_pkm.support.errors.UserError` with a one-line
``FILE: problem`` message for bad input.
"""

from __future__ import annotations

import os
import re
import xml.parsers.expat
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Union

import numpy as np
import numpy.typing as npt
from lxml import etree

from modular_pkm.io.inputs import read_bytes
from modular_pkm.support.errors import URDFError, one_line
from modular_pkm.support.paths import StrPath

#: The label used in error messages for a URDF given as an XML string.
STRING_LABEL = "<urdf string>"


# ---------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------


def urdf_file(urdf: Any, what: str = "a robot") -> StrPath:
    """``urdf`` if it can be the path of a URDF file (str or os.PathLike), else a URDFError that
    says what was given without echoing it: URDF text (a robot is a URDF *and* its sidecar, so
    it is read from files), a string that cannot be a file name (a newline, or longer than
    4096 characters), or another object.

    >>> urdf_file('<robot name="r"/>')
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: a robot: given URDF text (17 characters), expected the path of a .urdf file ...
    >>> urdf_file(3)
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: a robot: expected the path of a .urdf file, got int
    """
    if isinstance(urdf, bytes):
        urdf = urdf.decode("utf-8", errors="replace")
    if isinstance(urdf, str):
        if urdf.lstrip().startswith("<"):
            raise URDFError.at(what, f"given URDF text ({len(urdf)} characters), expected the path of a .urdf "
                               "file (with its sidecar .yaml beside it); write the text to a file first")
        if "\n" in urdf or len(urdf) > 4096:
            raise URDFError.at(what, f"given {len(urdf)} characters of text, expected the path of a .urdf file")
        return urdf
    if isinstance(urdf, os.PathLike):
        return urdf
    raise URDFError.at(what, f"expected the path of a .urdf file, got {type(urdf).__name__}")


def read_urdf_bytes(path: StrPath) -> bytes:
    """The raw bytes of the file ``path``; URDFError if it is not a readable regular file,
    or is named ``.yaml``/``.yml`` (a configuration or a sidecar given where the URDF goes).

    >>> read_urdf_bytes(paper_robot.urdf_path) == paper_robot.urdf_bytes
    True
    >>> read_urdf_bytes("robot.yaml")
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: robot.yaml: is YAML, not a URDF (...)
    """
    if os.path.splitext(os.fspath(path))[1].lower() in (".yaml", ".yml"):
        raise URDFError.at(path, "is YAML, not a URDF (a configuration becomes a URDF with "
                         "`modular-pkm generate CONFIG -o DIR`; then give DIR/robot.urdf)")
    return read_bytes(path, URDFError)


def parse_xml_bytes(data: bytes, label: object) -> etree._Element:
    """Parse URDF bytes with lxml and return the ``<robot>`` element.

    ``label`` names the source in error messages (a path or
    :data:`STRING_LABEL`).  Malformed XML or a root element other than
    ``<robot>`` raises UserError.

    >>> parse_xml_bytes(b"<robot name='r'><link name='a'/></robot>", "r.urdf").get("name")
    'r'
    >>> parse_xml_bytes(b"<sdf/>", "r.urdf")
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: r.urdf: root element is <sdf>, expected <robot>
    """
    parser = etree.XMLParser(
        remove_blank_text=False, resolve_entities=False, no_network=True, huge_tree=False
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise URDFError.at(label, f"malformed XML: {one_line(exc)}") from None
    if root is None:
        raise URDFError.at(label, "malformed XML: empty document")
    if root.tag != "robot":
        raise URDFError.at(label, f"root element is <{root.tag}>, expected <robot>")
    return root


def _is_xml_text(urdf: object) -> bool:
    if isinstance(urdf, (bytes, bytearray)):
        return True
    return isinstance(urdf, str) and urdf.lstrip().startswith("<")


def parse_urdf(urdf: Any, source: Optional[StrPath] = None) -> tuple[str, etree._Element]:
    """``(label, robot_element)`` for a URDF given as a path or as XML text.

    A ``str``/``bytes`` whose first non-blank character is ``<`` is XML text,
    labelled ``source`` (e.g. the file it was read from) or
    :data:`STRING_LABEL` in error messages; anything else is a file path
    (label = the path). An lxml ``<robot>`` element (parsed already, e.g. by
    :func:`parse_xml_bytes`) is taken as it is: one parse for many readers.

    >>> parse_urdf('<robot name="r"/>')[0], parse_urdf('<robot name="r"/>', source="r.urdf")[0]
    ('<urdf string>', 'r.urdf')
    """
    if isinstance(urdf, etree._Element):
        return (STRING_LABEL if source is None else os.fspath(source)), urdf
    if _is_xml_text(urdf):
        label = STRING_LABEL if source is None else os.fspath(source)
        data = urdf.encode("utf-8") if isinstance(urdf, str) else bytes(urdf)
        if isinstance(urdf, str):
            # An encoding declaration would contradict the str we encoded.
            data = _strip_encoding_decl(data)
        return label, parse_xml_bytes(data, label)
    label = os.fspath(urdf)
    return label, parse_xml_bytes(read_urdf_bytes(urdf), label)


def _strip_encoding_decl(data: bytes) -> bytes:
    if not data.lstrip().startswith(b"<?xml"):
        return data
    start = data.index(b"<?xml")
    end = data.find(b"?>", start)
    if end < 0:
        return data
    decl = data[start:end]
    decl = re.sub(rb"""\s+encoding\s*=\s*(['"])[^'"]*\1""", b"", decl)
    return data[:start] + decl + data[end:]


def read_urdf_text(path: StrPath) -> str:
    """The text of the URDF file ``path``, checked to be well-formed XML.

    UserError (``PATH: problem``) for a missing/unreadable file, malformed
    XML, a root element that is not ``<robot>`` or undecodable bytes.
    The text is decoded with the encoding of the XML declaration (UTF-8 by
    default).

    >>> read_urdf_text(paper_robot.urdf_path) == paper_robot.urdf_text
    True
    """
    return decode_urdf_bytes(read_urdf_bytes(path), path)


def decode_urdf_bytes(data: bytes, label: object, root: Optional[etree._Element] = None) -> str:
    """URDF bytes as text, checked to be well-formed XML with a ``<robot>`` root, decoded
    with the encoding of the XML declaration (UTF-8 by default); see :func:`read_urdf_text`.
    ``root``: the ``<robot>`` element :func:`parse_xml_bytes` made of ``data`` already.

    >>> decode_urdf_bytes('<?xml version="1.0" encoding="ISO-8859-1"?><robot name="caf\\xe9"/>'.encode("latin-1"), "r.urdf")
    '<?xml version="1.0" encoding="ISO-8859-1"?><robot name="café"/>'
    """
    if root is None:
        root = parse_xml_bytes(data, label)
    encoding = root.getroottree().docinfo.encoding or "utf-8"
    try:
        text: str = data.decode(encoding)
    except (LookupError, UnicodeDecodeError) as exc:
        raise URDFError.at(label, f"cannot decode as {encoding}: {one_line(exc)}") from None
    return text.lstrip("\ufeff")


def root_link(urdf_text: Union[str, bytes], label: object = STRING_LABEL) -> str:
    """The root link of a URDF: the one link that is no joint's child.

    ``urdf_text`` is XML text (str or bytes).  UserError if there is no link,
    no root (a cycle) or more than one root.

    >>> root_link('<robot name="r"><link name="b"/><link name="a"/>'
    ...           '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>')
    'a'
    """
    data = urdf_text.encode("utf-8") if isinstance(urdf_text, str) else urdf_text
    if isinstance(urdf_text, str):
        data = _strip_encoding_decl(data)
    robot = parse_xml_bytes(data, label)
    links = [el.get("name") for el in robot if el.tag == "link"]
    children: set[str] = set()
    for el in robot:
        if el.tag == "joint":
            child = el.find("child")
            if child is not None:
                children.add(child.get("link"))
    roots: list[str] = [name for name in links if name not in children]
    if not links:
        raise URDFError.at(label, "no <link> elements")
    if not roots:
        raise URDFError.at(label, "no root link (every link is a joint's child)")
    if len(roots) > 1:
        raise URDFError.at(label, f"several root links: {', '.join(map(repr, roots))}")
    return roots[0]


# ---------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------


@dataclass
class _StartTag:
    """Byte layout of one start tag in the raw document."""

    start: int  # offset of '<'
    end: int  # offset just past the closing '>'
    self_closing: bool
    name_end: int  # offset just past the element name
    # attribute name -> (value_start, value_end, quote byte)
    attrs: dict[str, tuple[int, int, bytes]] = field(default_factory=dict)
    last_attr_end: int = 0  # offset just past the last attribute's closing quote


_WS = b" \t\r\n"


def _scan_start_tag(data: bytes, start: int, name: str, label: object) -> _StartTag:
    """Tokenise the start tag at ``data[start]`` (which must be ``<name``)."""
    bname = name.encode("utf-8")
    if data[start : start + 1 + len(bname)] != b"<" + bname:
        raise URDFError.at(label, f"cannot locate <{name}> in the raw text (entity or encoding trick?)")
    i = start + 1 + len(bname)
    tag = _StartTag(start=start, end=-1, self_closing=False, name_end=i, last_attr_end=i)
    n = len(data)
    while i < n:
        while i < n and data[i] in _WS:
            i += 1
        if data.startswith(b"/>", i):
            tag.end, tag.self_closing = i + 2, True
            return tag
        if data.startswith(b">", i):
            tag.end = i + 1
            return tag
        j = i
        while j < n and data[j] not in _WS and data[j] not in b"=/>":
            j += 1
        attr = data[i:j].decode("utf-8", "replace")
        while j < n and data[j] in _WS:
            j += 1
        if j >= n or data[j : j + 1] != b"=":
            break
        j += 1
        while j < n and data[j] in _WS:
            j += 1
        quote = data[j : j + 1]
        if quote not in (b'"', b"'"):
            break
        close = data.find(quote, j + 1)
        if close < 0:
            break
        tag.attrs[attr] = (j + 1, close, quote)
        tag.last_attr_end = close + 1
        i = close + 1
    raise URDFError.at(label, f"cannot tokenise the <{name}> start tag at byte {start}")


@dataclass
class _JointSpans:
    tag: _StartTag
    origin: _StartTag | None = None


def _joint_spans(data: bytes, label: object) -> dict[str, _JointSpans]:
    """Start-tag layout of every ``<joint>`` that is a direct child of the
    root element, and of the first ``<origin>`` directly inside it."""
    parser = xml.parsers.expat.ParserCreate()
    stack: list[str] = []
    joints: dict[str, _JointSpans] = {}
    current: list[Optional[_JointSpans]] = [None]  # the _JointSpans of the open top-level joint

    def start(name: str, attrs: dict[str, str]) -> None:
        depth = len(stack)
        if depth == 1 and name == "joint":
            jname = attrs.get("name")
            tag = _scan_start_tag(data, parser.CurrentByteIndex, name, label)
            if jname in joints:
                raise URDFError.at(label, f"joint {jname!r} is defined twice")
            spans = _JointSpans(tag=tag)
            if jname is not None:
                joints[jname] = spans
            current[0] = spans
        elif depth == 2 and name == "origin" and stack[1] == "joint" and current[0] is not None:
            if current[0].origin is None:
                current[0].origin = _scan_start_tag(data, parser.CurrentByteIndex, name, label)
        stack.append(name)

    def end(name: str) -> None:
        stack.pop()
        if len(stack) == 1 and name == "joint":
            current[0] = None

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise URDFError.at(label, f"malformed XML: {one_line(exc)}") from None
    return joints


def format_floats(values: npt.ArrayLike) -> str:
    """Space-separated shortest round-trip ``repr`` of each float (no ``-0.0``).

    >>> format_floats([0.1, -0.0, 1 / 3])
    '0.1 0.0 0.3333333333333333'
    """
    return " ".join(repr(float(v) + 0.0) for v in np.asarray(values, dtype=float).ravel())


def origin_attr_values(T: npt.ArrayLike) -> tuple[str, str]:
    """``(xyz, rpy)`` attribute strings for the homogeneous transform ``T``
    (URDF convention R = Rz(yaw) Ry(pitch) Rx(roll), via
    ``pinocchio.rpy.matrixToRpy``), written with full precision.

    A quarter turn about z, 1 m along x:

    >>> origin_attr_values([[0, -1, 0, 1], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    ('1.0 0.0 0.0', '0.0 0.0 1.5707963267948966')
    """
    import pinocchio as pin  # only here: reading a URDF (and generate's assembly) does without it

    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError("origin must be a finite 4x4 homogeneous matrix")
    rpy = pin.rpy.matrixToRpy(np.ascontiguousarray(T[:3, :3]))
    return format_floats(T[:3, 3]), format_floats(rpy)


def splice_origins(data: bytes, joint_origins: Mapping[str, npt.ArrayLike], label: object = STRING_LABEL) -> bytes:
    """``data`` (raw URDF bytes) with the ``xyz``/``rpy`` of the origin of
    each named joint replaced; every other byte unchanged.

    A missing ``xyz``/``rpy`` attribute is added after the origin's last
    attribute; a joint without ``<origin>`` gets ``<origin xyz=".." rpy=".."/>``
    right after its start tag (preceded by the whitespace that follows the
    start tag, so the indentation of what follows is kept).

    >>> urdf = b'<robot name="r"><joint name="j" type="fixed"><origin xyz="1 2 3"/></joint></robot>'
    >>> splice_origins(urdf, {"j": np.eye(4)})
    b'<robot name="r"><joint name="j" type="fixed"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/></joint></robot>'
    """
    if data.startswith((b"\xff\xfe", b"\xfe\xff")) or data[:4] in (b"<\x00?\x00", b"\x00<\x00?"):
        raise URDFError.at(label, "UTF-16 URDF files are not supported (new joint origins are spliced into UTF-8 bytes)")
    spans = _joint_spans(data, label)
    unknown = [name for name in joint_origins if name not in spans]
    if unknown:
        raise URDFError.at(label, f"joint(s) not found: {', '.join(map(repr, unknown))}")

    edits: list[tuple[int, int, bytes]] = []  # (start, end, replacement)
    for name, T in joint_origins.items():
        try:
            xyz, rpy = origin_attr_values(T)
        except ValueError as exc:
            raise URDFError.at(label, f"joint {name!r}: {exc}") from None
        values = {"xyz": xyz.encode(), "rpy": rpy.encode()}
        js = spans[name]
        if js.origin is None:
            if js.tag.self_closing:
                raise URDFError.at(label, f"joint {name!r} is an empty element (no parent/child)")
            k = js.tag.end
            while k < len(data) and data[k] in _WS:
                k += 1
            ws = data[js.tag.end : k]
            quote = next(iter(js.tag.attrs.values()))[2] if js.tag.attrs else b'"'
            new = b"<origin xyz=" + quote + values["xyz"] + quote + b" rpy=" + quote + values["rpy"] + quote + b"/>"
            edits.append((js.tag.end, js.tag.end, ws + new))
            continue
        org = js.origin
        quote = next(iter(org.attrs.values()))[2] if org.attrs else b'"'
        added = b""
        for attr in ("xyz", "rpy"):
            if attr in org.attrs:
                vs, ve, _ = org.attrs[attr]
                edits.append((vs, ve, values[attr]))
            else:
                added += b" " + attr.encode() + b"=" + quote + values[attr] + quote
        if added:
            edits.append((org.last_attr_end, org.last_attr_end, added))

    out = []
    pos = 0
    for s, e, rep in sorted(edits, key=lambda x: (x[0], x[1])):
        out.append(data[pos:s])
        out.append(rep)
        pos = e
    out.append(data[pos:])
    return b"".join(out)


def xml_comment_text(text: str) -> str:
    """``text`` made safe as the body of an XML comment: printable ASCII only, no ``--``
    (ends a comment), no ``$``/``{`` (xacro syntax), no trailing ``-``.

    >>> xml_comment_text("a--b ${x} -")
    ' a-b __x_ '
    """
    text = re.sub(r"[^A-Za-z0-9 _.,:;=+()/\[\]@*'>-]", "_", str(text))
    text = re.sub(r"-{2,}", "-", text)
    return " " + text.rstrip("-").strip() + " "


def add_header_comment(data: bytes, text: str) -> bytes:
    """URDF bytes ``data`` with ``<!-- text -->`` (made safe for a comment) on a line of its own
    after the last comment before the root element (or after the XML declaration, or at the
    start): e.g. what a calibration changed, below the "generated by" line.

    >>> add_header_comment(b'<?xml version="1.0"?>\\n<!-- generated -->\\n<robot name="r"/>', "calibrated")
    b'<?xml version="1.0"?>\\n<!-- generated -->\\n<!-- calibrated -->\\n<robot name="r"/>'
    """
    new = b"\n<!--" + xml_comment_text(text).encode("ascii") + b"-->"
    root = data.find(b"<robot")
    end = data.rfind(b"-->", 0, root if root >= 0 else len(data))
    if end >= 0:
        k = end + 3
    elif data.lstrip().startswith(b"<?xml"):
        k = data.find(b"?>") + 2
    else:
        return new.lstrip() + b"\n" + data
    return data[:k] + new + data[k:]


# ---------------------------------------------------------------- origins

def xyz_rpy_to_origin(xyz: npt.ArrayLike, rpy: npt.ArrayLike) -> np.ndarray:
    """The 4x4 transform of a URDF ``<origin xyz rpy>``:
    ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (``pinocchio.rpy.rpyToMatrix``).

    A quarter turn in yaw takes x to y:

    >>> T = xyz_rpy_to_origin([1, 2, 3], [0, 0, np.pi / 2])
    >>> np.round(T @ [1, 0, 0, 1], 12)
    array([1., 3., 3., 1.])
    """
    import pinocchio as pin  # only here: reading a URDF's text needs no Pinocchio

    xyz = np.asarray(xyz, dtype=float).ravel()
    rpy = np.asarray(rpy, dtype=float).ravel()
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))
    T[:3, 3] = xyz
    return T


def origin_to_xyz_rpy(T: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz, rpy)`` of a homogeneous transform, inverse of
    :func:`xyz_rpy_to_origin` (``pinocchio.rpy.matrixToRpy``).

    >>> xyz, rpy = origin_to_xyz_rpy(xyz_rpy_to_origin([1, 2, 3], [0.1, -0.2, 0.3]))
    >>> xyz, np.round(rpy, 12)
    (array([1., 2., 3.]), array([ 0.1, -0.2,  0.3]))
    """
    import pinocchio as pin

    T = np.asarray(T, dtype=float)
    rpy = np.asarray(pin.rpy.matrixToRpy(np.ascontiguousarray(T[:3, :3])), dtype=float)
    return T[:3, 3].copy(), rpy

