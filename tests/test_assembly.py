"""Module library + configuration -> URDF: the generated robots against the paper and real tools."""
import math
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from lxml import etree

from conftest import SHIPPED_CONFIGS, cli_run, one_error_line
from modular_pkm.description.assembly import load_config, to_xacro
from modular_pkm.description.modules import configs_dir, expand_xacro_file, load_catalogue
from modular_pkm.kinematics import load_robot
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances
from modular_pkm.model.pinocchio_legs import pinocchio_leg_end, pinocchio_leg_end_jacobian_wrt_joints

S3 = math.sqrt(3.0)

# ---- the seed paper's section 5 nominal model, in its own units (mm) -----------------
T_B0 = [np.array([[0.5, -S3 / 2, 0, -250], [S3 / 2, 0.5, 0, -250 * S3], [0, 0, 1, 90], [0, 0, 0, 1]]),
        np.array([[-1, 0, 0, 500], [0, -1, 0, 0], [0, 0, 1, 90], [0, 0, 0, 1.0]]),
        np.array([[0.5, S3 / 2, 0, -250], [-S3 / 2, 0.5, 0, 250 * S3], [0, 0, 1, 90], [0, 0, 0, 1]])]
T_01 = np.array([[0, 0, 1, 90], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
T_12 = np.array([[0, 0, -1, -330], [0, -1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
T_23 = np.array([[0, 1, 0, 0], [0, 0, -1, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
P_END = np.array([0, -330, 0, 1.0])
P_ANCHOR = np.array([[-205, -205 * S3, 0], [410, 0, 0], [-205, 205 * S3, 0]])


def exp_z(q):
    """e^{s q} for s = (0, 0, 0, 0, 0, 1): eq. (5)-(6) written out."""
    c, s = math.cos(q), math.sin(q)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def paper_leg_end_m(leg, q):
    """Eq. (8) with the paper's matrices, converted to metres."""
    p = T_B0[leg] @ T_01 @ exp_z(q[0]) @ T_12 @ exp_z(q[1]) @ T_23 @ exp_z(q[2]) @ P_END
    return p[:3] / 1000.0


def test_paper_robot_is_eq8(paper_robot):
    rng = np.random.default_rng(1)
    for leg in range(3):
        for _ in range(25):
            q = rng.uniform(-math.pi, math.pi, 3)
            expected = paper_leg_end_m(leg, q)
            assert np.abs(pinocchio_leg_end(paper_robot, leg, q) - expected).max() < 1e-9
            assert np.abs(poe.chain_fk(paper_robot.legs[leg].chain, q)[:3, 3] - expected).max() < 1e-9


def in_mm(T):
    T = np.array(T, dtype=float)
    T[:3, 3] *= 1000.0
    return T


def test_paper_robot_dyads_are_the_papers(paper_robot):
    """The POE view of each leg has the paper's T_B,i1 = T_B,i0 T_i0,i1, T_i1,i2, T_i2,i3, s and p'."""
    for leg, L in enumerate(paper_robot.legs):
        c = L.chain
        assert np.abs(in_mm(c.frames[0]) - T_B0[leg] @ T_01).max() < 1e-9
        assert np.abs(in_mm(c.frames[1]) - T_12).max() < 1e-9
        assert np.abs(in_mm(c.frames[2]) - T_23).max() < 1e-9
        assert np.allclose(c.twists, [[0, 0, 0, 0, 0, 1]] * 3, atol=1e-15)
        assert np.abs(c.end_point * 1000 - P_END[:3]).max() < 1e-9 * 1000


def test_paper_anchor_distances(paper_robot):
    assert np.abs(anchor_distances(paper_robot) - 0.410 * S3).max() < 1e-12
    assert np.abs(paper_robot.anchor_points * 1000 - P_ANCHOR).max() < 1e-9


def test_leg_end_jacobian_matches_finite_differences(generated):
    rng = np.random.default_rng(2)
    for name in SHIPPED_CONFIGS:
        robot = load_robot(generated(name))
        for leg in range(len(robot.legs)):
            q = rng.uniform(0.05, 0.3, robot.legs[leg].n)
            J = pinocchio_leg_end_jacobian_wrt_joints(robot, leg, q)
            h = 1e-6
            Jfd = np.array([(pinocchio_leg_end(robot, leg, q + h * e) - pinocchio_leg_end(robot, leg, q - h * e)) / (2 * h)
                            for e in np.eye(len(q))]).T
            assert np.abs(J - Jfd).max() <= 1e-6 * max(1.0, np.abs(J).max())


@pytest.mark.parametrize("name", SHIPPED_CONFIGS)
def test_check_urdf_accepts_generated(generated, name):
    exe = shutil.which("check_urdf")
    assert exe, "check_urdf not found: install Debian package liburdfdom-tools (.ci/run does)"
    out = subprocess.run([exe, str(generated(name))], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Successfully Parsed XML" in out.stdout
    assert "root Link: base" in out.stdout


@pytest.mark.parametrize("name", SHIPPED_CONFIGS)
def test_second_reader_agrees_with_pinocchio(generated, name):
    """yourdfpy reads the same tree and computes the same leg ends as Pinocchio."""
    path = generated(name)
    robot = load_robot(path)
    ydf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    assert set(ydf.link_map) == {f.name for f in robot.model.frames if f.type == pin.FrameType.BODY}
    rng = np.random.default_rng(3)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for _ in range(5):
        joints = {}
        for leg_i, leg in enumerate(robot.legs):
            q = rng.uniform(lo[leg.idx_q], hi[leg.idx_q])
            joints.update(dict(zip(leg.joint_names, q)))
            ydf.update_cfg({**{j: 0.0 for j in ydf.actuated_joint_names if j not in joints}, **joints})
            T = ydf.get_transform(leg.end_link, "base")
            assert np.abs(T[:3, 3] - pinocchio_leg_end(robot, leg_i, q)).max() < 1e-9


@pytest.mark.parametrize("name", SHIPPED_CONFIGS)
def test_links_have_consistent_mass_and_inertia(generated, name):
    tree = etree.parse(str(generated(name)))
    n_massive = 0
    for link in tree.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue  # port frames carry no mass
        n_massive += 1
        m = float(inertial.find("mass").get("value"))
        a = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        I = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]])
        ev = np.linalg.eigvalsh(I)
        assert m > 0 and ev.min() > 0, link.get("name")
        # principal moments of a real body obey the triangle inequality
        assert ev[0] + ev[1] >= ev[2] * (1 - 1e-12), link.get("name")
        # and a body of this mass must be at least this big: I = m r^2 with r below 1 m here
        assert ev.max() < m * 1.0, link.get("name")
    assert n_massive > 20


def test_module_masses_and_limits_come_from_the_catalogue(paper_urdf, generated):
    cat = load_catalogue()
    tree = etree.parse(str(paper_urdf))
    mass = {ln.get("name"): float(ln.find("inertial/mass").get("value"))
            for ln in tree.iter("link") if ln.find("inertial") is not None}
    pr110 = cat["rotary_actuators"]["PR110"]
    assert mass["leg1_q1_housing"] + mass["leg1_q1_link"] == pytest.approx(pr110["mass"], rel=1e-12)
    j = next(j for j in tree.iter("joint") if j.get("name") == "leg2_q2")
    assert float(j.find("limit").get("effort")) == cat["rotary_actuators"]["PR90"]["effort"]
    tube = cat["connectors"]["tube"]
    ro, ri = tube["outer_diameter"] / 2, tube["outer_diameter"] / 2 - tube["wall"]
    assert mass["leg3_tube1"] == pytest.approx(tube["density"] * math.pi * (ro ** 2 - ri ** 2) * 0.33, rel=1e-12)
    # the linear actuator's joint range is [0, stroke]
    prrs = etree.parse(str(generated("prrs")))
    lin = next(j for j in prrs.iter("joint") if j.get("name") == "leg1_q1")
    assert lin.get("type") == "prismatic"
    assert (float(lin.find("limit").get("lower")), float(lin.find("limit").get("upper"))) == (0.0, 0.4)


def test_sidecar_structure(paper_urdf, paper_robot):
    side = yaml.safe_load(paper_urdf.with_suffix(".yaml").read_text())
    assert side["closed_loop"] == [["leg1_end", "anchor1"], ["leg2_end", "anchor2"], ["leg3_end", "anchor3"]]
    assert side["type"] == ["3D"] * 3
    assert side["name_mot"] == [f"leg{i}_q{j}" for i in (1, 2, 3) for j in (1, 2)]
    assert side["legs"][0] == {"name": "leg1", "joints": ["leg1_q1", "leg1_q2", "leg1_q3"],
                               "active": ["leg1_q1", "leg1_q2"], "end": "leg1_end"}
    assert side["platform"] == {"link": "platform", "anchors": ["anchor1", "anchor2", "anchor3"]}
    model = paper_robot.model
    assert model.joints[paper_robot.platform_joint_id].shortname() == "JointModelFreeFlyer"
    assert model.frames[1].name == "base"  # the URDF root is the paper's base frame B
    assert len(paper_robot.constraint_models) == 3


def test_point_closures_vanish_on_a_closed_pose(paper_robot):
    """Close the loops by an independent route (scipy on eq. 8) and check Pinocchio's constraints are zero."""
    from scipy.optimize import fsolve

    from modular_pkm.model.robot import configuration

    r = paper_robot
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(0.02, -0.03, 0.05)
    T[:3, 3] = [0.01, -0.02, 0.4]
    joints = []
    for leg in range(3):
        target = T[:3, :3] @ P_ANCHOR[leg] / 1000 + T[:3, 3]
        joints.extend(fsolve(lambda q: paper_leg_end_m(leg, q) - target, [1.0, 1.5, 0.6], xtol=1e-12))
    q = configuration(r, joints, T)
    pin.forwardKinematics(r.model, r.data, q)
    pin.updateFramePlacements(r.model, r.data)
    for cm in r.constraint_models:
        cd = cm.createData()
        cm.calc(r.model, r.data, cd)
        assert np.linalg.norm(cd.constraint_position_error) < 1e-10
    # and an open pose is not closed
    q2 = configuration(r, np.array(joints) + 0.01, T)
    pin.forwardKinematics(r.model, r.data, q2)
    cd = r.constraint_models[0].createData()
    r.constraint_models[0].calc(r.model, r.data, cd)
    assert np.linalg.norm(cd.constraint_position_error) > 1e-4


def test_assembled_xacro_reproduces_the_urdf(paper_urdf):
    """robot.urdf.xacro is written too, and xacro turns it into the same robot.urdf."""
    xacro_path = paper_urdf.parent / "robot.urdf.xacro"
    again = expand_xacro_file(xacro_path)
    strip = lambda t: etree.tostring(etree.fromstring(t.encode()), method="c14n", with_comments=False)
    assert strip(again) == strip(paper_urdf.read_text())


def test_template_and_explicit_legs_agree(tmp_path):
    cfg = yaml.safe_load((configs_dir() / "paper_rrrs.yaml").read_text())
    a = load_config(configs_dir() / "paper_rrrs.yaml")
    explicit = dict(cfg)
    mounts = a.legs
    explicit.pop("leg_template")
    explicit.pop("mounts")
    explicit["legs"] = [{"name": leg.name, "mount": {"xyz": list(leg.mount.xyz), "rpy": list(leg.mount.rpy)},
                         "modules": cfg["leg_template"]} for leg in mounts]
    p = tmp_path / "explicit.yaml"
    p.write_text(yaml.safe_dump(explicit))
    b = load_config(p)
    assert to_xacro(a).splitlines()[2:] == to_xacro(b).splitlines()[2:]


def test_wheel_ships_the_module_library(tmp_path):
    """A built wheel carries the macros, the catalogue and the example configs inside the package."""
    from pathlib import Path

    import modular_pkm

    src = Path(modular_pkm.__file__).resolve().parents[1]
    if not (src / "pyproject.toml").exists():
        pytest.skip("not a source checkout")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(src)],
                   check=True, capture_output=True)
    names = zipfile.ZipFile(next(tmp_path.glob("*.whl"))).namelist()
    for f in ["actuators.xacro", "passive_joints.xacro", "connectors.xacro", "base_platform.xacro",
              "common.xacro", "catalogue.yaml", "configs/paper_rrrs.yaml", "configs/prrs.yaml"]:
        assert f"modular_pkm/urdf_modules/{f}" in names


# ---- bad input: one line, exit status 2, nothing written ---------------------------------

BAD = {
    "unknown_module": ("leg_template[0] -> module: warp_drive", "unknown module 'warp_drive'"),
    "missing_param": ("tube without length", "missing parameter 'length'"),
    "non_numeric": ("tube length 'long'", "length: expected a number, got 'long'"),
    "no_sphere": ("leg without spherical joint", "must end in exactly one spherical_joint"),
    "unknown_model": ("PR999", "unknown rotary_actuator model 'PR999'"),
}


def _bad_config(kind):
    cfg = yaml.safe_load((configs_dir() / "paper_rrrs.yaml").read_text())
    t = cfg["leg_template"]
    if kind == "unknown_module":
        t[0]["module"] = "warp_drive"
    elif kind == "missing_param":
        del t[1]["length"]
    elif kind == "non_numeric":
        t[1]["length"] = "long"
    elif kind == "no_sphere":
        t.pop()
    elif kind == "unknown_model":
        t[0]["model"] = "PR999"
    return yaml.safe_dump(cfg)


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_config_fails_cleanly(tmp_path, kind):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(_bad_config(kind))
    out = tmp_path / "out"
    one_error_line(cli_run("generate", cfg, "-o", out), str(cfg), BAD[kind][1], alone_on="output")
    assert not out.exists() or not any(out.iterdir())


def test_not_yaml_and_missing_file(tmp_path):
    cfg = tmp_path / "broken.yaml"
    cfg.write_text("legs: [unclosed\n  - {")
    one_error_line(cli_run("generate", cfg, "-o", tmp_path / "o"), "broken.yaml: not valid YAML")
    one_error_line(cli_run("generate", tmp_path / "nope.yaml", "-o", tmp_path / "o"), "nope.yaml: file not found")


def test_urdf_without_sidecar(tmp_path, paper_urdf):
    lone = tmp_path / "lone.urdf"
    lone.write_text(paper_urdf.read_text())
    one_error_line(cli_run("info", lone), "no sidecar lone.yaml", alone_on="output")


def test_sidecar_naming_a_missing_link(tmp_path, paper_urdf):
    (tmp_path / "r.urdf").write_text(paper_urdf.read_text())
    side = paper_urdf.with_suffix(".yaml").read_text().replace("anchor2", "anchor9")
    (tmp_path / "r.yaml").write_text(side)
    one_error_line(cli_run("info", tmp_path / "r.urdf"), "anchor9")


def test_generate_never_overwrites_foreign_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    mine = out / "robot.urdf"
    mine.write_text("<robot name='hand-made'/>")
    one_error_line(cli_run("generate", "paper_rrrs", "-o", out), "was not written by modular-pkm")
    assert mine.read_text() == "<robot name='hand-made'/>"
    assert not (out / "robot.yaml").exists()
    assert cli_run("generate", "paper_rrrs", "-o", out, "--force").exit_code == 0
    # a second run over its own output is fine without --force
    assert cli_run("generate", "paper_rrrs", "-o", out).exit_code == 0
    # the configuration itself is never overwritten, even with --force
    cfg = out / "robot.yaml"
    cfg.write_text((configs_dir() / "paper_rrrs.yaml").read_text())
    before = cfg.read_text()
    one_error_line(cli_run("generate", cfg, "-o", out, "--force"))
    assert cfg.read_text() == before
