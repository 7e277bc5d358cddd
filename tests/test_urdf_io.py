"""Tests of modular_pkm.io.urdf: byte-preserving splicing of new joint origins (what the robot
writer, modular_pkm.model.robot.write_robot, writes for a calibrated robot).

The byte-preservation check does not use the module's own span finder: the
fixture is a template whose placeholders mark the only places that may
change; the output must fullmatch a regex made of the escaped template text
with capture groups at the placeholders, so every other byte is compared
literally.  Round trips are re-read both with chain_from_urdf and with
Pinocchio's URDF parser.
"""

from __future__ import annotations

import hashlib
import os
import re
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from modular_pkm.io.urdf import read_urdf_bytes, read_urdf_text, root_link, splice_origins, xyz_rpy_to_origin
from modular_pkm.kinematics import load_robot
from modular_pkm.model.poe import chain_fk, replace_chain
from modular_pkm.model.poe_urdf import chain_from_urdf, chain_joint_origins
from modular_pkm.support.errors import OutputError, UserError

ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def splice_file(src, dst, origins):
    """``dst`` = the bytes of ``src`` with the joint ``origins`` spliced in: the splice that
    write_robot applies to a robot's URDF, here on URDFs that are not robots (no sidecar)."""
    Path(dst).write_bytes(splice_origins(read_urdf_bytes(src), origins, label=src))


def perturb(T, rng, scale=1e-3):
    """T exp(xi), xi a small random twist (pin.exp6)."""
    return T @ pin.exp6(pin.Motion(rng.normal(size=6) * scale)).homogeneous


# ---------------------------------------------------------------------------
# byte preservation
# ---------------------------------------------------------------------------

# @@NAME@@ marks a place that splice_origins may change:
#   *_XYZ / *_RPY : an attribute value that is replaced,
#   *_ADD_RPY     : ` rpy="..."` added to an origin that lacks it,
#   *_ADD_BOTH    : ` xyz="..." rpy="..."` added to an origin without attributes,
#   *_ORIGIN      : `<ws><origin xyz=".." rpy=".."/>` inserted after a start tag.
TEMPLATE = """<?xml version='1.0' encoding='UTF-8'?>
<!-- Fixture for splice_origins. Non-ASCII bytes shift offsets: µm, ü, ∆.
     A naive regex would find this joint:
     <joint name="j1" type="revolute"><origin xyz="9 9 9" rpy="9 9 9"/></joint>
     and this one: <joint name='j2'> <origin xyz='8 8 8'/> </joint> -->
<?some-processing instruction?>
<robot name="fixture"   xmlns:xacro="http://www.ros.org/wiki/xacro" >
\t<link name="base">
    <inertial><origin xyz="0 0 0.5" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="0.1 0.2 0.3" rpy="0 0 0" />
      <geometry><mesh filename="package://fixture/meshes/base.dae" scale="0.001 0.001 0.001"/></geometry>
    </visual>
  </link>
  <link name='l1'/>
  <link name="l2"><collision><origin xyz='1 2 3'/><geometry><box size="1 1 1"/></geometry></collision></link>
  <link name="l3"/>   <link name="l4"/>
  <link name="tool"/>

  <joint name="j1" type="revolute" note="a>b &amp; c">
    <!-- <origin xyz="7 7 7"/> : a commented-out origin before the real one -->
    <parent link="base"/>
    <child link="l1"/>
    <extension_tag><origin xyz="2 2 2" rpy="2 2 2"/></extension_tag>
    <origin note='x>y'   xyz = '@@J1_XYZ@@'
       rpy="@@J1_RPY@@" />
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="10" velocity="1"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name='j2' type='revolute'>@@J2_ORIGIN@@
    <parent link='l1'/><child link='l2'/>
    <axis xyz='0 1 0'/>
    <limit lower='-1' upper='1' effort='1' velocity='1'/>
  </joint>
  <joint name="f1" type="fixed"><parent link="l2"/><child link="l3"/><origin xyz="0 0 0.05" rpy="0 0 0"/></joint>
  <joint name="j3" type="prismatic">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="@@J3_XYZ@@"@@J3_ADD_RPY@@/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.1" effort="1" velocity="1"/>
  </joint>
  <joint name="tip_joint" type="fixed"><parent link="l4"/><child link="tool"/><origin@@TIP_ADD_BOTH@@ /></joint>
  <gazebo reference="j1">
    <![CDATA[ <joint name="j1"><origin xyz="6 6 6" rpy="6 6 6"/></joint> ]]>
    <joint name="j1"><origin xyz="5 5 5"/></joint>
    <provideFeedback>true</provideFeedback>
  </gazebo>
  <transmission name="t1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><origin xyz="4 4 4"/><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <unknown_tag attr="x"><joint name="j2"><origin xyz="3 3 3"/></joint></unknown_tag>
</robot>
<!-- trailing comment -->
"""

ORIGINAL = {"J1_XYZ": "0  0 0.1", "J1_RPY": "0 0 0.25", "J3_XYZ": "0.2 0 0"}

_Q = r"""(?P<{g}q>['"])"""
_VAL = r"""(?P<{g}>[^'"<>]*)"""
_ATTR = r"\s+{a}=" + _Q + _VAL + r"(?P={g}q)"


def _placeholder_regex(name: str) -> str:
    g = name.lower()
    if name.endswith("_ORIGIN"):
        return r"\s*<origin" + _ATTR.format(a="xyz", g=g + "_xyz") + _ATTR.format(a="rpy", g=g + "_rpy") + r"\s*/>"
    if name.endswith("_ADD_RPY"):
        return _ATTR.format(a="rpy", g=g + "_rpy")
    if name.endswith("_ADD_BOTH"):
        return _ATTR.format(a="xyz", g=g + "_xyz") + _ATTR.format(a="rpy", g=g + "_rpy")
    return _VAL.format(g=g)


def template_input() -> str:
    return re.sub(r"@@(\w+)@@", lambda m: ORIGINAL.get(m.group(1), ""), TEMPLATE)


def template_regex() -> re.Pattern:
    parts = re.split(r"@@(\w+)@@", TEMPLATE)
    out = []
    for k, part in enumerate(parts):
        out.append(re.escape(part) if k % 2 == 0 else _placeholder_regex(part))
    return re.compile("".join(out), re.S)


def floats(text):
    return np.array([float(t) for t in text.split()])


NEW = {
    "j1": xyz_rpy_to_origin([0.001, -0.002, 0.1003], [0.01, -0.02, 0.25 + 1e-3]),
    "j2": xyz_rpy_to_origin([1 / 3, 2 / 7, -1e-17], [np.pi / 7, -0.3, 2.9]),
    "j3": xyz_rpy_to_origin([0.2, 1e-5, -3e-5], [0.0, 0.0, 1e-4]),
    "tip_joint": xyz_rpy_to_origin([0.0, 0.0, 0.123456789012345678], [0.1, 0.2, 0.3]),
}


@pytest.fixture
def fixture_urdf(tmp_path):
    path = tmp_path / "fixture.urdf"
    path.write_bytes(template_input().encode("utf-8"))
    return path


def test_template_fixture_is_valid_urdf(fixture_urdf):
    chain = chain_from_urdf(fixture_urdf, "tool")
    assert chain.joint_names == ("j1", "j2", "j3")
    np.testing.assert_allclose(chain.frames[0], xyz_rpy_to_origin([0, 0, 0.1], [0, 0, 0.25]), atol=1e-15)


def test_template_regex_is_strict(fixture_urdf, tmp_path):
    """Negative controls: the checker must notice a change anywhere outside
    the placeholders (so a passing byte-preservation test means something)."""
    dst = tmp_path / "out.urdf"
    splice_file(fixture_urdf, dst, NEW)
    out = dst.read_text(encoding="utf-8")
    rx = template_regex()
    assert rx.fullmatch(out)
    mutations = [
        ('<joint name="j1" type="revolute"><origin xyz="9 9 9"', '<joint name="j1" type="revolute"><origin xyz="1 9 9"'),
        ("<link name='l1'/>", '<link name="l1"/>'),
        ("\t<link name=\"base\">", "  <link name=\"base\">"),
        ('<origin xyz="6 6 6"', '<origin xyz="0 6 6"'),
        ('<origin xyz="4 4 4"/>', '<origin xyz="4 4 4" rpy="0 0 0"/>'),
        ("<origin xyz='1 2 3'/>", "<origin xyz='1 2 3.0'/>"),
        ('<origin xyz="0 0 0.05" rpy="0 0 0"/>', '<origin xyz="0 0 0.05" rpy="0.0 0 0"/>'),
        ("<origin note='x>y'   xyz", "<origin note='x>y' xyz"),
        ("<!-- trailing comment -->\n", "<!-- trailing comment -->"),
        ("µm", "um"),
    ]
    for old, new in mutations:
        assert out.count(old) == 1, old
        assert rx.fullmatch(out.replace(old, new)) is None, (old, new)
    # the unchanged input does not match either (insertions are required)
    assert rx.fullmatch(template_input()) is None
    # (not fed to Pinocchio: its urdfdom/tinyxml2 parser rejects the <?pi?> line)


def test_splice_changes_only_origin_values(fixture_urdf, tmp_path):
    before = fixture_urdf.read_bytes()
    dst = tmp_path / "out" / "calibrated.urdf"
    dst.parent.mkdir()
    splice_file(fixture_urdf, dst, NEW)
    assert fixture_urdf.read_bytes() == before  # input untouched
    out = dst.read_bytes().decode("utf-8")
    m = template_regex().fullmatch(out)
    assert m is not None, "bytes outside the changed <origin> values differ"
    got = {
        "j1": (m["j1_xyz"], m["j1_rpy"]),
        "j2": (m["j2_origin_xyz"], m["j2_origin_rpy"]),
        "j3": (m["j3_xyz"], m["j3_add_rpy_rpy"]),
        "tip_joint": (m["tip_add_both_xyz"], m["tip_add_both_rpy"]),
    }
    for name, (xyz, rpy) in got.items():
        T = xyz_rpy_to_origin(floats(xyz), floats(rpy))
        np.testing.assert_allclose(T, NEW[name], rtol=0, atol=1e-15)
        # xyz written with shortest round-trip repr: exact
        np.testing.assert_array_equal(floats(xyz), NEW[name][:3, 3])
        for tok in (xyz + " " + rpy).split():
            assert tok == repr(float(tok))
    # inserted text follows the quoting of the surrounding tag
    assert m["j2_origin_xyzq"] == "'" and m["j3_add_rpy_rpyq"] == '"' and m["tip_add_both_xyzq"] == '"'
    # an inserted <origin> gets its own line, indented like the next element
    assert re.search(r"<joint name='j2' type='revolute'>\n    <origin xyz='0\.333", out)
    # and a URDF parser sees the new origins
    chain = chain_from_urdf(dst, "tool")
    for j, name in enumerate(chain.joint_names):
        np.testing.assert_allclose(chain.frames[j], NEW[name] if name != "j3" else xyz_rpy_to_origin([0, 0, 0.05], [0, 0, 0]) @ NEW["j3"], atol=1e-15)
    np.testing.assert_allclose(chain.tip, NEW["tip_joint"], atol=1e-15)


def test_splice_is_idempotent_in_layout(fixture_urdf, tmp_path):
    """A second splice on the output only changes values, never layout."""
    d1, d2 = tmp_path / "a.urdf", tmp_path / "b.urdf"
    splice_file(fixture_urdf, d1, NEW)
    splice_file(d1, d2, NEW)
    assert d1.read_bytes() == d2.read_bytes()


def test_splice_latin1_file_keeps_bytes(tmp_path):
    src = tmp_path / "latin.urdf"
    text = (
        '<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- caf\xe9 \xb5m -->\n<robot name="r\xe9">'
        '<link name="a"/><link name="b"/>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1 2 3"/></joint></robot>\n'
    )
    data = text.encode("latin-1")
    src.write_bytes(data)
    dst = tmp_path / "out.urdf"
    splice_file(src, dst, {"j": xyz_rpy_to_origin([0.5, 0, 0], [0, 0, 0])})
    out = dst.read_bytes()
    assert out == data.replace(b'xyz="1 2 3"', b'xyz="0.5 0.0 0.0" rpy="0.0 0.0 0.0"')
    assert "caf\xe9" in read_urdf_text(dst)


# ---------------------------------------------------------------------------
# round trips: chain -> perturb -> origins -> splice -> chain
# ---------------------------------------------------------------------------

ROUND_TRIP = [
    ("ur5", ERD / "ur_description/urdf/ur5_robot.urdf", None, "tool0"),
    ("panda-tcp", ERD / "panda_description/urdf/panda.urdf", None, "panda_hand_tcp"),
    ("z1", ERD / "z1_description/urdf/z1.urdf", None, "gripperStator"),
    ("kinova", ERD / "kinova_description/robots/kinova.urdf", None, "j2s6s200_end_effector"),
]

HAND_URDF = """<?xml version="1.0"?>
<robot name="hand">
  <link name="world"/><link name="base"/><link name="l1"/><link name="l1a"/><link name="l1b"/>
  <link name="l2"/><link name="l3"/><link name="l4"/><link name="tool"/>
  <joint name="w2b" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.1 0.2 -0.3"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.4"/><axis xyz="0 0 2"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="f1" type="fixed"><parent link="l1"/><child link="l1a"/>
    <origin xyz="0.05 0 0" rpy="0.3 -0.2 0.1"/></joint>
  <joint name="f2" type="fixed"><parent link="l1a"/><child link="l1b"/>
    <origin xyz="0 0.02 0"/></joint>
  <joint name="j2" type="continuous"><parent link="l1b"/><child link="l2"/>
    <origin rpy="0.5 0 -1.2"/><axis xyz="1 1 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>
    <axis xyz="0.3 -2 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="f3" type="fixed"><parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.07" rpy="0 0.3 0"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l4"/><child link="tool"/>
    <origin xyz="0.01 0.02 0.03" rpy="-0.4 1.5707963267948966 0.6"/></joint>
</robot>
"""


def _fixed_origin_attrs(path):
    from lxml import etree

    robot = etree.parse(str(path)).getroot()
    out = {}
    for j in robot.findall("joint"):
        if j.get("type") == "fixed":
            o = j.find("origin")
            out[j.get("name")] = None if o is None else dict(o.attrib)
    return out


def _round_trip(src, tip, root, dst, seed):
    chain = chain_from_urdf(src, tip, root)
    rng = np.random.default_rng(seed)
    frames = np.array([perturb(F, rng) for F in chain.frames])
    new_tip = perturb(chain.tip, rng) if chain.tip_joint is not None else chain.tip
    moved = replace_chain(chain, frames=frames, tip=new_tip)
    splice_file(src, dst, chain_joint_origins(moved))
    again = chain_from_urdf(dst, tip, root)
    np.testing.assert_allclose(again.frames, moved.frames, rtol=0, atol=1e-12)
    np.testing.assert_allclose(again.tip, moved.tip, rtol=0, atol=1e-12)
    np.testing.assert_allclose(again.twists, chain.twists, rtol=0, atol=0)
    np.testing.assert_allclose(again.fixed_before, chain.fixed_before, rtol=0, atol=1e-15)
    assert again.joint_names == chain.joint_names and again.tip_joint == chain.tip_joint
    return chain, moved


@pytest.mark.parametrize("case", ROUND_TRIP, ids=[c[0] for c in ROUND_TRIP])
def test_round_trip_example_robot_data(case, tmp_path):
    _, src, root, tip = case
    before = sha(src)
    dst = tmp_path / "calibrated.urdf"
    chain, moved = _round_trip(src, tip, root, dst, seed=11)
    assert sha(src) == before
    # fixed joints (folded into frames/tip) keep their origins except the tip joint
    fa, fb = _fixed_origin_attrs(src), _fixed_origin_attrs(dst)
    for name in fa:
        if name != chain.tip_joint:
            assert fa[name] == fb[name], name
    # Pinocchio reads the written file and agrees with the perturbed chain
    model = pin.buildModelFromUrdf(str(dst))
    data = model.createData()
    rng = np.random.default_rng(12)
    for _ in range(5):
        qc = rng.uniform(-np.pi, np.pi, chain.n)
        q = pin.neutral(model)
        for name, v in zip(chain.joint_names, qc):
            jm = model.joints[model.getJointId(name)]
            q[jm.idx_q : jm.idx_q + jm.nq] = [np.cos(v), np.sin(v)] if jm.nq == 2 else [v]
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        T = (data.oMf[model.getFrameId(chain.root, pin.BODY)].inverse() * data.oMf[model.getFrameId(tip, pin.BODY)]).homogeneous
        np.testing.assert_allclose(T, chain_fk(moved, qc), rtol=0, atol=1e-12)


def test_round_trip_hand_urdf_with_fixed_joints_between(tmp_path):
    src = tmp_path / "hand.urdf"
    src.write_text(HAND_URDF)
    dst = tmp_path / "hand_cal.urdf"
    chain, moved = _round_trip(src, "tool", None, dst, seed=13)
    assert not np.allclose(chain.fixed_before[1], np.eye(4))
    fa, fb = _fixed_origin_attrs(src), _fixed_origin_attrs(dst)
    for name in ("w2b", "f1", "f2", "f3"):
        assert fa[name] == fb[name], name
    assert fa["tool_joint"] != fb["tool_joint"]
    # the corrections went into the moving joints' own origins
    again = chain_from_urdf(dst, "tool")
    for j, name in enumerate(chain.joint_names):
        np.testing.assert_allclose(again.fixed_before[j] @ chain_joint_origins(again)[name], moved.frames[j], atol=1e-12)


def test_round_trip_many_random_perturbations(tmp_path):
    """Larger perturbations, including ones that cross rpy's gimbal lock."""
    src = tmp_path / "hand.urdf"
    src.write_text(HAND_URDF)
    for seed in range(5):
        chain = chain_from_urdf(src, "tool")
        rng = np.random.default_rng(100 + seed)
        frames = np.array([perturb(F, rng, scale=0.5) for F in chain.frames])
        moved = replace_chain(chain, frames=frames, tip=perturb(chain.tip, rng, scale=1e-7))
        dst = tmp_path / f"out{seed}.urdf"
        splice_file(src, dst, chain_joint_origins(moved))
        again = chain_from_urdf(dst, "tool")
        np.testing.assert_allclose(again.frames, moved.frames, rtol=0, atol=1e-12)
        np.testing.assert_allclose(again.tip, moved.tip, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------
# errors and helpers
# ---------------------------------------------------------------------------


def test_the_robot_writer_refuses_to_overwrite_its_input(paper_robot, tmp_path):
    """The one URDF writer (write_robot) never writes over the URDF it was read from, by
    any name for it: the path, a path with ``.``/``..``, a symlink, a hard link."""
    from modular_pkm.model.robot import with_kinematics, write_robot

    src = tmp_path / "robot.urdf"
    src.write_bytes(paper_robot.urdf_bytes)
    src.with_suffix(".yaml").write_bytes(paper_robot.urdf_path.with_suffix(".yaml").read_bytes())
    robot = load_robot(src)
    derived = with_kinematics(robot, robot.kin.replace(anchor_points=robot.anchor_points * 1.001))
    before = src.read_bytes()
    (tmp_path / "sub").mkdir()
    for dst in (src, str(src), tmp_path / "." / "robot.urdf", tmp_path / "sub" / ".." / "robot.urdf"):
        with pytest.raises(OutputError, match="robot.urdf: would overwrite (an|the) input"):
            write_robot(derived, dst)
    link = tmp_path / "link.urdf"
    os.symlink(src, link)
    with pytest.raises(OutputError, match="would overwrite the input"):
        write_robot(derived, link)
    hard = tmp_path / "hard.urdf"
    os.link(src, hard)
    with pytest.raises(OutputError, match="hard.urdf: would overwrite the input"):
        write_robot(derived, hard)
    assert src.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.urdf", "link.urdf", "robot.urdf", "robot.yaml", "sub"]


def test_splice_unknown_joint(fixture_urdf):
    # 'gazebo_only' does not exist; 'j1' also appears inside <transmission>/<gazebo> but that is not a joint
    with pytest.raises(UserError, match=r"fixture.urdf: joint\(s\) not found: 'nope'") as exc:
        splice_origins(fixture_urdf.read_bytes(), {"j1": np.eye(4), "nope": np.eye(4)}, label=fixture_urdf)
    assert "\n" not in str(exc.value)


def test_splice_malformed_and_missing_source(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="x"><joint name="j"><origin xyz="1 2 3"/></robot>')
    with pytest.raises(UserError, match="broken.urdf: malformed XML") as exc:
        splice_origins(bad.read_bytes(), {"j": np.eye(4)}, label=bad)
    assert "\n" not in str(exc.value)
    with pytest.raises(UserError, match="absent.urdf: file not found"):
        read_urdf_bytes(tmp_path / "absent.urdf")


def test_splice_bad_matrix(fixture_urdf):
    with pytest.raises(UserError, match="joint 'j1'"):
        splice_origins(fixture_urdf.read_bytes(), {"j1": np.eye(3)}, label=fixture_urdf)


def test_read_urdf_text_and_root_link(tmp_path):
    ur5 = ERD / "ur_description/urdf/ur5_robot.urdf"
    text = read_urdf_text(ur5)
    assert text == ur5.read_text()
    assert root_link(text) == "world"
    assert root_link(read_urdf_text(ERD / "panda_description/urdf/panda.urdf")) == "panda_link0"
    with pytest.raises(UserError, match="nothere.urdf: file not found"):
        read_urdf_text(tmp_path / "nothere.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(UserError, match="bad.urdf: malformed XML") as exc:
        read_urdf_text(bad)
    assert "\n" not in str(exc.value)
    with pytest.raises(UserError, match="several root links"):
        root_link('<robot name="r"><link name="a"/><link name="b"/></robot>')
    with pytest.raises(UserError, match="no <link>"):
        root_link('<robot name="r"/>')
