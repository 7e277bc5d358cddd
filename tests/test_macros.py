"""The xacro module macros in ROS form (pkm_X: an <origin> block and a name prefix) next to the
attribute form `generate` writes (X: xyz/rpy)."""
import shutil
import subprocess

import pytest
from lxml import etree

from conftest import SHIPPED_CONFIGS
from modular_pkm.description.modules import MACRO_FILES, MODULE_TYPES, expand_xacro_file, library_dir

XACRO_NS = "http://www.ros.org/wiki/xacro"
PLACED = set(MODULE_TYPES) | {"leg_mount", "platform_anchor", "platform", "port"}


def c14n(urdf_text: str) -> bytes:
    return etree.tostring(etree.fromstring(urdf_text.encode()), method="c14n", with_comments=False)


def to_block_form(xacro_text: str) -> str:
    """Every attribute-form module call <xacro:X xyz= rpy=> rewritten as the ROS-form
    <xacro:pkm_X><origin xyz= rpy=/></xacro:pkm_X> (platform: the identity origin)."""
    root = etree.fromstring(xacro_text.encode())
    for el in list(root.iter(f"{{{XACRO_NS}}}*")):
        name = etree.QName(el).localname
        if name not in PLACED:
            continue
        el.tag = f"{{{XACRO_NS}}}pkm_{name}"
        xyz, rpy = el.attrib.pop("xyz", "0 0 0"), el.attrib.pop("rpy", "0 0 0")
        etree.SubElement(el, "origin", xyz=xyz, rpy=rpy)
    return etree.tostring(root, encoding="unicode")


@pytest.mark.parametrize("name", SHIPPED_CONFIGS)
def test_block_form_macros_build_the_generated_urdf(generated, tmp_path, name):
    """Each shipped robot written with the pkm_X macros and <origin> blocks expands to exactly
    the robot.urdf `generate` makes with the attribute form."""
    urdf = generated(name)
    folder = shutil.copytree(urdf.parent, tmp_path / "robot")    # the xacro's includes resolve as in OUT
    doc = to_block_form((folder / "robot.urdf.xacro").read_text())
    assert "xacro:pkm_rotary_actuator" in doc or "xacro:pkm_linear_actuator" in doc
    path = folder / "block_form.urdf.xacro"
    path.write_text(doc)
    assert c14n(expand_xacro_file(path)) == c14n(urdf.read_text())


USER_XACRO = """<?xml version="1.0"?>
<robot name="two_arms" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="{lib}/common.xacro"/>
  <xacro:include filename="{lib}/actuators.xacro"/>
  <xacro:include filename="{lib}/passive_joints.xacro"/>
  <xacro:include filename="{lib}/connectors.xacro"/>
  <xacro:include filename="{lib}/base_platform.xacro"/>
  <xacro:base_plate name="base" radius="0.4"/>
  <xacro:macro name="arm" params="prefix *origin">
    <xacro:pkm_rotary_actuator prefix="${{prefix}}" name="q1" parent="base" model="PR110">
      <xacro:insert_block name="origin"/>
    </xacro:pkm_rotary_actuator>
    <xacro:pkm_tube prefix="${{prefix}}" name="tube" parent="${{prefix}}q1_link" length="0.3">
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
    </xacro:pkm_tube>
    <xacro:pkm_pivot_joint prefix="${{prefix}}" name="q2" parent="${{prefix}}tube_end">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    </xacro:pkm_pivot_joint>
    <xacro:pkm_spherical_joint prefix="${{prefix}}" name="end" parent="${{prefix}}q2_link">
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
    </xacro:pkm_spherical_joint>
  </xacro:macro>
  <xacro:arm prefix="x_"><origin xyz="0.2 0 0.05" rpy="0 0 0"/></xacro:arm>
  <xacro:arm prefix="y_"><origin xyz="-0.2 0 0.05" rpy="0 0 3.141592653589793"/></xacro:arm>
</robot>
"""


def test_user_xacro_with_prefix_and_origin_blocks(tmp_path):
    """A user's own xacro places the same modules twice under two prefixes: it expands, passes
    check_urdf, every created name carries its prefix, and the <origin> blocks are the placements."""
    path = tmp_path / "two_arms.urdf.xacro"
    path.write_text(USER_XACRO.format(lib=library_dir()))
    urdf = expand_xacro_file(path)
    out = tmp_path / "two_arms.urdf"
    out.write_text(urdf)
    exe = shutil.which("check_urdf")
    assert exe, "check_urdf not found: install Debian package liburdfdom-tools"
    res = subprocess.run([exe, str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    root = etree.fromstring(urdf.encode())
    links = [e.get("name") for e in root.findall("link")]
    joints = {e.get("name"): e for e in root.findall("joint")}
    assert links[0] == "base" and all(n.startswith(("x_", "y_")) for n in links[1:])
    assert all(n.startswith(("x_", "y_")) for n in joints)
    x = sorted(n[2:] for n in links if n.startswith("x_"))
    assert x == sorted(n[2:] for n in links if n.startswith("y_")) and len(x) == 7
    assert joints["x_q1_mount"].find("origin").get("xyz") == "0.2 0 0.05"
    assert joints["y_q1_mount"].find("origin").get("rpy") == "0 0 3.141592653589793"
    assert joints["x_tube_mount"].find("parent").get("link") == "x_q1_link"
    assert joints["y_end_mount"].find("origin").get("xyz") == "0.1 0 0"
    assert joints["x_q2"].get("type") == "revolute" and joints["x_q1"].find("limit") is not None


def test_every_module_macro_has_a_block_form():
    """Each attribute-form macro X in the library has its pkm_X (so users can always use blocks)."""
    names = set()
    for f in MACRO_FILES:
        root = etree.parse(str(library_dir() / f)).getroot()
        names |= {m.get("name") for m in root.iter(f"{{{XACRO_NS}}}macro")}
    for name in PLACED | {"base_plate"}:
        assert name in names and f"pkm_{name}" in names, name
