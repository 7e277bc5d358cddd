"""Leg designs: templates for any R/P leg, `new`, and the enumeration table."""
import json
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from conftest import cli_run, one_error_line

from modular_pkm.description.modules import configs_dir, library_dir
from modular_pkm.design import space as D
from modular_pkm.design.generate import generate
from modular_pkm.kinematics import forward_displacement, load_robot, platform_ik, search_home
from modular_pkm.model import poe

SHIPPED = json.loads((library_dir() / "designs.json").read_text())
ROWS = {r["design"]: r for r in SHIPPED["rows"]}


def _check_urdf(path):
    out = subprocess.run([shutil.which("check_urdf"), str(path)], capture_output=True, text=True)
    assert out.returncode == 0 and "Successfully Parsed XML" in out.stdout, out.stdout + out.stderr


def _round_trip(robot, T, joints):
    """IK at T, then forward displacement from its active joints: the same pose back."""
    ik = platform_ik(robot, T, joints)
    assert ik.ok, ik.reason
    fd = forward_displacement(robot, ik.joints[robot.active_mask], guess=ik.joints)
    assert fd.ok, fd.reason
    assert np.abs(fd.T_BA[:3, 3] - T[:3, 3]).max() < 1e-10
    assert np.abs(fd.T_BA[:3, :3] - T[:3, :3]).max() < 1e-10


@pytest.mark.parametrize("joints,axes", [("RRR", "xzy"), ("PRR", "zyz"), ("RPR", "yxz")])
def test_template_puts_the_axes_where_the_design_says(design_robot, joints, axes):
    design = D.LegDesign(joints, axes)
    robot = design_robot(design)
    for leg in robot.legs:
        chain = leg.chain
        mount = robot.model.frames[robot.model.getFrameId(f"{leg.name}_mount")].placement.homogeneous
        F = poe.chain_frames(chain, np.zeros(chain.n))
        for k, letter in enumerate(axes):
            s = chain.twists[k]
            w = s[:3] if chain.joint_types[k] == "prismatic" else s[3:]
            axis_in_mount = (np.linalg.inv(mount) @ F[k])[:3, :3] @ w
            assert np.abs(axis_in_mount - D.axis_vector(letter)).max() < 1e-12
            assert chain.joint_types[k] == ("prismatic" if joints[k] == "P" else "revolute")
        # the skeleton: link1 up, link2 and link3 radial, at q = 0
        pos = [(np.linalg.inv(mount) @ T)[:3, 3] for T in F]
        assert np.allclose(pos[1] - pos[0], [0, 0, design.link1], atol=1e-12)
        assert np.allclose(pos[2] - pos[1], [design.link2, 0, 0], atol=1e-12)
        assert np.allclose(pos[3] - pos[2], [design.link3, 0, 0], atol=1e-12)
        assert [a for a in leg.active] == [True, True, False]


def test_config_text_is_the_config_with_comments():
    design = D.LegDesign("PRR", "zyz")
    cfg = D.design_config(design, 0.55, 0.3, name="x")
    text = D.config_text(cfg, design)
    assert yaml.safe_load(text) == cfg
    assert text.count("#") >= 8 and "joint 3 (passive" in text


@pytest.mark.parametrize("leg_type", sorted(D.DEFAULT_AXES))
def test_new_gives_a_working_robot_for_every_leg_type(tmp_path, leg_type):
    cfg = tmp_path / f"my_{leg_type.lower()}.yaml"
    res = cli_run("new", cfg, "--legs", leg_type.lower(), "--no-check")
    assert res.exit_code == 0, res.output
    assert cfg.read_text().startswith("# three-legged")
    urdf = generate(cfg, tmp_path / "robot")["urdf"]
    _check_urdf(urdf)
    robot = load_robot(urdf)
    kinds = ["".join("P" if t == "prismatic" else "R" for t in leg.chain.joint_types) for leg in robot.legs]
    assert kinds == [leg_type] * 3
    mode = search_home(robot, **D.HOME_SEARCH)
    _round_trip(robot, mode.home_T_BA, mode.home_joints)


def test_new_checks_and_refuses_bad_input(tmp_path):
    cfg = tmp_path / "a.yaml"
    res = cli_run("new", cfg, "--legs", "RRR")
    assert res.exit_code == 0 and "home pose found" in res.output
    before = cfg.read_text()
    one_error_line(cli_run("new", cfg, "--legs", "PRR"), "exists")
    assert cfg.read_text() == before
    one_error_line(cli_run("new", tmp_path / "b.yaml", "--legs", "RXR"), alone_on="output")
    assert not (tmp_path / "b.yaml").exists()
    # a design that cannot assemble is refused by the check, nothing written
    one_error_line(cli_run("new", tmp_path / "c.yaml", "--legs", "RRR", "--axes", "yyy"))
    assert not (tmp_path / "c.yaml").exists()


def test_paper_robot_identifiability_equals_the_calibration(tmp_path, paper_robot):
    """The table's rank for the paper robot is the rank calibration reports at its final model."""
    from modular_pkm.calibration import calibrate
    from modular_pkm.experiment.simulation import simulate

    row = D.evaluate(configs_dir() / "paper_rrrs.yaml", tmp_path)
    assert row["assembles"] and row["mobility"] == 6
    assert (row["rank"], row["n_parameters"], row["scale_observable"]) == (41, 66, False)
    M = simulate(paper_robot, 50, seed=3, errors="table1").readings
    report = calibrate(paper_robot, M).report
    assert report["rank"] == row["rank"] and report["n_parameters"] == row["n_parameters"]


def test_degenerate_designs_are_marked_with_a_reason(tmp_path):
    row = D.evaluate(D.LegDesign("RRR", "yyy"), tmp_path / "a")
    assert not row["assembles"] and "moves in only 2 dimension" in row["reason"]
    row = D.evaluate(D.LegDesign("RRR", "zzz"), tmp_path / "b")
    assert not D.works(row) and row["reason"]
    assert not D.works(ROWS["RRR/yyy"]) and "dimension" in ROWS["RRR/yyy"]["reason"]


def test_shipped_table_is_reproducible(tmp_path):
    """Rows recomputed from scratch equal the shipped table's (same seed)."""
    for name in ["RRR/xzy", "PRR/zyz"]:
        joints, axes = name.split("/")
        row = D._plain(D.evaluate(D.LegDesign(joints, axes), tmp_path / joints))
        ref = ROWS[name]
        for key in ["assembles", "mobility", "rank", "n_parameters", "scale_observable", "reachable_fraction",
                    "dx_m", "dz_m", "rz_deg"]:
            assert row[key] == ref[key], (name, key)
        assert row["actuation_condition"] == pytest.approx(ref["actuation_condition"], rel=1e-6)


def test_every_working_design_generates_and_round_trips(design_robot):
    """Each design the table marks as working passes check_urdf, loads, and IK -> forward
    displacement returns its home pose."""
    working = [r for r in SHIPPED["rows"] if D.works(r)]
    # 33 since a design must also leave simulate collision-free poses around home
    assert len(working) > 30
    assert {r["design"].split("/")[0] for r in working} >= {"RRR", "RPR", "PRR", "RRP", "PPR", "PRP", "RPP"}
    for r in working:
        joints, axes = r["design"].split("/")
        robot = design_robot(D.LegDesign(joints, axes))
        _check_urdf(robot.urdf_path)
        assert r["mobility"] == 6
        _round_trip(robot, np.array(r["home_T_BA"]), np.array(r["home_joints"]))


def test_default_designs_are_the_best_working_ones():
    for leg_type, axes in D.DEFAULT_AXES.items():
        row = ROWS[f"{leg_type}/{axes}"]
        assert D.works(row)
        same = [r for r in SHIPPED["rows"] if r["design"].startswith(leg_type + "/") and D.works(r)]
        assert D.design_score(row) == max(D.design_score(r) for r in same)


def test_enumerate_cli_uses_the_cache(tmp_path):
    """With every row already cached, `enumerate` writes the whole table without recomputing."""
    cache = tmp_path / "cache"
    cache.mkdir()
    for r in SHIPPED["rows"]:
        joints, axes = r["design"].split("/")
        d = D.LegDesign(joints, axes)
        (cache / f"{d.slug}-0-{D._cache_key(d)}.json").write_text(json.dumps(r))
    out = tmp_path / "t.csv"
    res = cli_run("enumerate", "--cache", cache, "-o", out)
    assert res.exit_code == 0, res.output
    lines = out.read_text().strip().splitlines()
    assert len(lines) == 1 + 216 and lines[0].startswith("design,axes,assembles")
    n_ok = sum(D.works(r) for r in SHIPPED["rows"])
    assert f"{n_ok} of 216 designs work" in res.output


def test_enumerate_respects_the_catalogue(tmp_path):
    cat = yaml.safe_load((library_dir() / "catalogue.yaml").read_text())
    del cat["linear_actuators"]
    p = tmp_path / "cat.yaml"
    p.write_text(yaml.safe_dump(cat))
    one_error_line(cli_run("enumerate", "--catalogue", p, "--joints", "P"), "only builds R joints")


def test_table_never_shows_minus_zero():
    """A value that rounds to zero prints as 0, not -0 (designs.md showed '-0')."""
    row = {"design": "RRR/xyz", "dx_m": -1e-5, "dy_m": -0.0, "rx_deg": -0.0004, "dz_m": -0.0123, "rank": [-0.0, 1.0]}
    md = D.format_table([row], "md").splitlines()[2]
    cells = [c.strip() for c in md.strip("|").split("|")]
    assert "-0" not in cells and "[0, 1]" in cells
    assert cells[D.TABLE_COLUMNS.index("dz_m")] == "-0.0123"           # real negatives keep their sign
    assert cells[D.TABLE_COLUMNS.index("dx_m")] == "-1e-05"            # small but not zero at 3 digits


def test_shipped_markdown_table_is_the_json_table_without_minus_zero():
    rows = json.loads((library_dir() / "designs.json").read_text())["rows"]
    md = (library_dir() / "designs.md").read_text()
    assert md == D.format_table(rows, "md")
    cells = [c.strip() for line in md.splitlines()[2:] for c in line.split("|")]
    assert not [c for c in cells if c == "-0" or c.startswith("[-0,") or c.endswith(", -0]")]
