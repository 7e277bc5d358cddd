"""Leg designs: templates for any R/P leg, `new`, and the enumeration table.

The table's tests check what a row promises (a working design has a 6-DOF platform at a
home that closes its loops, a finite condition, a reachable workspace; a failing one says
why), on the shipped table and on rows computed afresh, not the shipped figures themselves.
"""
import csv
import json
import math
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest
import yaml

from conftest import cli_run, one_error_line
from modular_pkm import design as D
from modular_pkm.description.modules import configs_dir, library_dir
from modular_pkm.design import enumeration
from modular_pkm.design.generate import generate
from modular_pkm.kinematics import forward_displacement, load_robot, platform_ik, search_home
from modular_pkm.model import poe
from modular_pkm.model.pinocchio_legs import pinocchio_leg_end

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


@pytest.mark.slow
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


def test_paper_robot_identifiability_equals_the_calibration(paper_robot):
    """The table's rank for the paper robot is the rank calibration reports at its final model."""
    from modular_pkm.calibration import calibrate
    from modular_pkm.experiment.simulation import simulate

    row = D.evaluate(configs_dir() / "paper_rrrs.yaml")
    assert row["assembles"] and row["mobility"] == 6
    assert (row["rank"], row["n_parameters"], row["scale_observable"]) == (41, 66, False)
    M = simulate(paper_robot, 50, seed=3, errors="table1").readings
    report = calibrate(paper_robot, M).report
    assert report["rank"] == row["rank"] and report["n_parameters"] == row["n_parameters"]


def test_degenerate_designs_are_marked_with_a_reason():
    row = D.evaluate(D.LegDesign("RRR", "yyy"))
    assert not row["assembles"] and "moves in only 2 dimension" in row["reason"]
    row = D.evaluate(D.LegDesign("RRR", "zzz"))
    assert not D.works(row) and row["reason"]
    assert not D.works(ROWS["RRR/yyy"]) and "dimension" in ROWS["RRR/yyy"]["reason"]


RANGES = ("dx_m", "dy_m", "dz_m", "rx_deg", "ry_deg", "rz_deg")


def _check_row(row):
    """What a table row promises. A design that fails names its reason (one line) and, if it
    does not assemble, has no home. One that works (D.works) has a home pose that is a rigid
    transform with 9 leg joints, a 6-DOF platform there (closure rank = the 9 leg joints, as
    nv = 9 + 6), an actuation condition in [1, inf), a reachable fraction of the box in (0, 1],
    walked ranges around home that contain home, and an identification rank within its size."""
    name = row["design"]
    if not D.works(row):
        assert row["reason"] and "\n" not in row["reason"], name
        if not row["assembles"]:
            assert "home_T_BA" not in row and "mobility" not in row, name
        return
    assert row["assembles"] and row["reason"] == "", name
    T, J = np.array(row["home_T_BA"]), np.array(row["home_joints"])
    assert J.shape == (9,) and np.allclose(T[3], [0, 0, 0, 1]), name
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9) and np.linalg.det(T[:3, :3]) > 0, name
    assert row["mobility"] == 6 and row["closure_rank"] == J.size, name
    assert 1.0 <= row["actuation_condition"] < math.inf, name
    assert 0.0 < row["reachable_fraction"] <= 1.0 and 0.0 <= row["collision_free_fraction"] <= 1.0, name
    for key in RANGES:
        lo, hi = row[key]
        assert lo <= 0.0 <= hi, (name, key)
    assert 0 < row["rank"] <= row["n_parameters"] and row["condition_number"] >= 1.0, name


def test_shipped_table_covers_the_design_space_and_keeps_its_promises():
    """One row per design of all_designs(), in the table's order (working designs first, best
    score first: what enumerate -o writes); every row as _check_row says."""
    names = [r["design"] for r in SHIPPED["rows"]]
    assert sorted(names) == sorted(d.name for d in D.all_designs()) and len(set(names)) == len(names)
    assert names == [r["design"] for r in D.sorted_rows(SHIPPED["rows"])]
    for r in SHIPPED["rows"]:
        _check_row(r)


@pytest.mark.parametrize("name", ["RRR/xzy", pytest.param("PRR/xzy", marks=pytest.mark.slow)])
def test_rows_are_reproducible_and_keep_their_promises(name):
    """A row computed twice is the same row (seeded sampling, no state left between builds),
    keeps the promises of _check_row, and gives the shipped table's verdict. PRR/xzy has a
    home but no room around it: a failure after the home search."""
    design = D.LegDesign(*name.split("/"))
    first, again = (enumeration._plain(D.evaluate(design)) for _ in range(2))
    assert first == again
    _check_row(first)
    assert D.works(first) == D.works(ROWS[name])
    assert first["assembles"] and (D.works(first) or first["reason"].startswith("simulate's pose sampling fails"))


def _closure_rank_by_differences(robot, T, J, h=1e-6):
    """Rank of d(loop gaps)/d(leg joints, platform twist) at (T, J) by central differences of
    the legs' forward kinematics: another route than the constraint models evaluate uses."""
    n = J.size

    def gaps(x):
        Jx, Tx = J + x[:n], T @ pin.exp6(x[n:]).homogeneous
        anchors = robot.anchor_points @ Tx[:3, :3].T + Tx[:3, 3]     # eq. (11), written out
        return np.concatenate([pinocchio_leg_end(robot, i, Jx[sl]) - anchors[i]
                               for i, sl in enumerate(robot.joint_slices)])

    assert np.abs(gaps(np.zeros(n + 6))).max() < 1e-9          # the home closes every loop
    E = np.eye(n + 6) * h
    G = np.column_stack([(gaps(e) - gaps(-e)) / (2 * h) for e in E])
    return int(np.linalg.matrix_rank(G, tol=1e-7))


@pytest.mark.slow
def test_every_working_design_generates_and_round_trips(design_robot):
    """Each design the table marks as working, generated from its configuration file, passes
    check_urdf, loads, has the row's mobility by finite differences of its loops at the row's
    home, and IK -> forward displacement returns that home."""
    working = [r for r in SHIPPED["rows"] if D.works(r)]
    assert working
    for r in working:
        robot = design_robot(D.LegDesign(*r["design"].split("/")))
        _check_urdf(robot.urdf_path)
        T, J = np.array(r["home_T_BA"]), np.array(r["home_joints"])
        assert (J >= robot.kin.lower - 1e-12).all() and (J <= robot.kin.upper + 1e-12).all(), r["design"]
        assert robot.model.nv - _closure_rank_by_differences(robot, T, J) == r["mobility"], r["design"]
        _round_trip(robot, T, J)


def test_default_designs_are_the_best_working_ones():
    """Each leg type with a working design in the shipped table has a default, and it is the
    working design of that type with the best design_score; a type with none (PPP at these
    sizes) has no default."""
    types_that_work = {r["design"].split("/")[0] for r in SHIPPED["rows"] if D.works(r)}
    assert set(D.DEFAULT_AXES) == types_that_work
    for leg_type, axes in D.DEFAULT_AXES.items():
        row = ROWS[f"{leg_type}/{axes}"]
        assert D.works(row)
        same = [r for r in SHIPPED["rows"] if r["design"].startswith(leg_type + "/") and D.works(r)]
        # the best, or tied with it to rounding (PRR/zxz and PRR/zxy score the same up to 3e-17)
        assert D.design_score(row) >= max(D.design_score(r) for r in same) * (1 - 1e-12)


def test_enumerate_cli_uses_the_cache(tmp_path):
    """With every row already cached, `enumerate` writes the whole table without recomputing."""
    cache = tmp_path / "cache"
    cache.mkdir()
    for r in SHIPPED["rows"]:
        joints, axes = r["design"].split("/")
        d = D.LegDesign(joints, axes)
        (cache / f"{d.slug}-0-{enumeration._cache_key(d)}.json").write_text(json.dumps(r))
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
    cells = next(csv.reader([D.format_table([row], "csv").splitlines()[1]]))
    assert "-0" not in cells and "[0, 1]" in cells
    assert cells[D.TABLE_COLUMNS.index("dz_m")] == "-0.0123"           # real negatives keep their sign
    assert cells[D.TABLE_COLUMNS.index("dx_m")] == "-1e-05"            # small but not zero at 3 digits
    md = D.format_table([dict(row, assembles=True, reason="", actuation_condition=2.0, reachable_fraction=0.0,
                              collision_free_fraction=-0.0, dx_m=[-0.0, 0.1],
                              dy_m=[-0.1, 0.1], dz_m=[-0.1, 0.1], rx_deg=[-0.0, 1.0], ry_deg=[-1.0, 1.0],
                              rz_deg=[-1.0, 1.0])], "md").splitlines()[2]
    assert "-0" not in [c.strip() for c in md.strip("|").split("|")]


def test_shipped_markdown_table_is_the_json_table_without_minus_zero():
    rows = json.loads((library_dir() / "designs.json").read_text())["rows"]
    md = (library_dir() / "designs.md").read_text()
    assert md == D.format_table(rows, "md")
    cells = [c.strip() for line in md.splitlines()[2:] for c in line.split("|")]
    assert not [c for c in cells if c == "-0" or c.startswith("[-0,") or c.endswith(", -0]")]


def test_home_search_gives_way_to_a_yaw_whose_home_does_not_collide():
    """RRP/xyz: the level home of best condition sinks the legs into the base; with the robot's
    collision test the search takes the next yaw's, whose robot is clear, at a worse condition.
    Both answers are checked with coal's pair distances (a second route to the collision test)."""
    from modular_pkm.design.evaluation import HOME_SEARCH
    from modular_pkm.kinematics import actuation_condition
    from modular_pkm.model.collisions import collision_checker, pair_distances

    tree, legs = D.build_tree(D.design_assembly(D.LegDesign("RRP", "xyz")))
    blind = search_home(legs, **HOME_SEARCH)
    seeing = search_home(legs, **HOME_SEARCH, collision_free=collision_checker(tree))

    def closest(mode):
        return float(pair_distances(tree, mode.home_joints[None], mode.home_T_BA[None]).min())

    assert closest(blind) < 0 < closest(seeing)
    assert actuation_condition(legs, blind.home_joints) < actuation_condition(legs, seeing.home_joints)
