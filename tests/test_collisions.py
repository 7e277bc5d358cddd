"""Self-collision: pairs checked, distances against hand calculations, samplers, shipped configs."""
import math

import numpy as np
import pytest
import yaml

from conftest import cli_run
from modular_pkm.description.modules import configs_dir, load_catalogue
from modular_pkm.design import evaluate
from modular_pkm.design.generate import generate
from modular_pkm.kinematics import home_pose, load_robot, sample_poses
from modular_pkm.model import collisions as C

SHIPPED = sorted(p.stem for p in configs_dir().glob("*.yaml"))


def _paper_variant(tmp_path, offset=None, base_radius=None):
    """The paper robot's config with the pivot clevis ``offset`` and base plate radius changed."""
    cfg = yaml.safe_load((configs_dir() / "paper_rrrs.yaml").read_text())
    if offset is not None:
        cfg["leg_template"][3]["offset"] = offset
        cfg["leg_template"][4] = {"module": "tube", "length": math.hypot(0.33, offset), "xyz": [0, 0, offset],
                                  "rpy_deg": [math.degrees(math.atan2(0.33, -offset)), 0, 0]}
    if base_radius is not None:
        cfg["base"]["radius"] = base_radius
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return load_robot(generate(path, tmp_path / "out")["urdf"])


def _pair(robot, a, b):
    return C.collision_model(robot).pairs.index((a, b))


def _far_platform():
    T = np.eye(4)
    T[2, 3] = 3.0     # out of every leg's way: only the legs' own bodies can meet
    return T


def _tongue_and_cube():
    """Half-sizes from the catalogue: the PR90 cube, the pivot tongue along the pin (z)."""
    cat = load_catalogue()
    piv = cat["passive_joints"]["pivot"]
    cube_half = 0.5 * cat["rotary_actuators"]["PR90"]["cube"]
    tongue_half_xy = 0.5 * 0.8 * piv["fork_depth"]
    tongue_half_z = 0.5 * (piv["fork_width"] - 2.2 * 0.15 * piv["fork_width"])
    return cube_half, tongue_half_xy, tongue_half_z


@pytest.mark.parametrize("q3", [0.0, 0.7])
def test_pivot_beside_the_cube_is_at_the_hand_computed_distance(tmp_path, q3):
    """Two boxes with parallel faces: at q2 = 0 the tongue (centre `offset` along the pin axis,
    which is a cube axis) faces the PR90 cube across offset - cube/2 - tongue/2, whatever q3
    (the tongue's square section turns about the pin)."""
    robot = _paper_variant(tmp_path, offset=0.12)
    cube_half, _, tongue_half_z = _tongue_and_cube()
    joints = np.zeros(9)
    joints[2] = q3
    d = C.pair_distances(robot, joints[None], _far_platform()[None])[0]
    expected = 0.12 - cube_half - tongue_half_z
    assert d[_pair(robot, "leg1_q2_housing", "leg1_q3_link")] == pytest.approx(expected, abs=1e-6)
    assert expected > 0.04


def test_pivot_inside_the_cube_overlaps_by_the_hand_computed_depth(tmp_path):
    """With no clevis offset the tongue sits at the cube's centre: the least translation that
    separates them is along a cube axis where the tongue is thinnest, cube/2 + tongue/2."""
    robot = _paper_variant(tmp_path / "a", offset=0.0)
    cube_half, tongue_half_xy, _ = _tongue_and_cube()
    d = C.pair_distances(robot, np.zeros((1, 9)), _far_platform()[None])[0]
    assert d[_pair(robot, "leg1_q2_housing", "leg1_q3_link")] == pytest.approx(-(cube_half + tongue_half_xy), abs=1e-6)
    assert not C.collision_free(robot, np.zeros((1, 9)), _far_platform()[None])[0]
    hits = C.colliding_pairs(robot, np.zeros(9), _far_platform())
    assert ("leg1_q2_housing", "leg1_q3_link") in [(a, b) for a, b, _ in hits]


def test_checked_pairs_skip_what_touches_by_construction(paper_robot):
    """No pair on one body or across a spherical joint; across a moving joint only the pieces
    apart at q = 0; the base against the platform and against a leg's far pieces are in."""
    cm = C.collision_model(paper_robot)
    spherical = C.spherical_pairs(paper_robot)
    across = C.joint_pairs(paper_robot)
    n_across = 0
    for p in cm.geometry.collisionPairs:
        ja = cm.geometry.geometryObjects[p.first].parentJoint
        jb = cm.geometry.geometryObjects[p.second].parentJoint
        assert ja != jb and frozenset((ja, jb)) not in spherical
        n_across += frozenset((ja, jb)) in across
    assert n_across > 0
    d0 = C.pair_distances(paper_robot, pin_neutral(paper_robot))[0]
    kinds = [frozenset((cm.geometry.geometryObjects[p.first].parentJoint,
                        cm.geometry.geometryObjects[p.second].parentJoint)) in across
             for p in cm.geometry.collisionPairs]
    assert (d0[np.array(kinds)] >= 0).all()            # the kept pairs across a joint start apart
    pairs = set(cm.pairs)
    assert ("base", "leg1_q2_link") in pairs                 # base vs second actuator's flange
    assert ("base", "leg1_q2_housing") in pairs              # ... and its cube (same body as tube1)
    assert ("base", "platform") in pairs                     # the platform must keep off the base
    assert ("leg1_q2_housing", "leg1_q3_link") in pairs      # pivot vs the cube two joints up
    assert ("leg1_q1_housing", "leg1_q1_link") not in pairs  # housing and its own flange
    assert ("leg1_end", "platform") not in pairs             # ball in its socket
    assert any(a.startswith("leg1") and b.startswith("leg2") for a, b in pairs)


# ---------------------------------------------------------------- overlaps across a joint at q = 0

@pytest.mark.parametrize("kind", ["box", "cylinder", "sphere", "capsule"])
def test_line_interval_agrees_with_coal_point_tests(kind):
    """Where a line enters and leaves a primitive, against coal's signed distance of points on it
    (an independent route): inside just within the ends, outside just beyond; a miss is None and
    its closest point is outside."""
    import coal
    import pinocchio as pin

    shape = {"box": coal.Box(0.3, 0.12, 0.2), "cylinder": coal.Cylinder(0.07, 0.4),
             "sphere": coal.Sphere(0.09), "capsule": coal.Capsule(0.05, 0.3)}[kind]
    dot, req = coal.Sphere(1e-9), coal.DistanceRequest()

    def signed(M, x):
        res = coal.DistanceResult()
        return coal.distance(shape, coal.Transform3s(M.rotation, M.translation), dot,
                             coal.Transform3s(np.eye(3), np.asarray(x)), req, res)

    rng = np.random.default_rng(7)
    hits = misses = 0
    for _ in range(60):
        M = pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.05, 0.05, 3))
        p, d = M.translation + rng.uniform(-0.13, 0.13, 3), rng.normal(size=3)
        d /= np.linalg.norm(d)
        iv = C.line_interval(shape, M, p, d)
        if iv is None:
            misses += 1
            t = -(p - M.translation) @ d                     # closest approach to the centre
            assert signed(M, p + t * d) > 0
            continue
        hits += 1
        t0, t1 = iv
        for t in (t0 + 1e-5, 0.5 * (t0 + t1), t1 - 1e-5):
            assert signed(M, p + t * d) < 0
        for t in (t0 - 1e-5, t1 + 1e-5):
            assert signed(M, p + t * d) > 0
    assert hits > 10 and misses > 5


def _with_ball_on(tmp_path, robot, link, world_point, radius=0.005):
    """``robot``'s URDF with a collision ball of ``radius`` added to ``link``, centred at
    ``world_point`` at q = 0 (so on ``link``'s body): the robot reloaded, and the ball's index."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, pin.neutral(robot.model))
    local = data.oMf[robot.model.getFrameId(link)].actInv(np.asarray(world_point, dtype=float))
    text = robot.urdf_text
    at = text.index("</link>", text.index(f'<link name="{link}"'))
    ball = (f'<collision><origin xyz="{float(local[0])!r} {float(local[1])!r} {float(local[2])!r}"/>'
            f'<geometry><sphere radius="{radius}"/></geometry></collision>')
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "robot.urdf").write_text(text[:at] + ball + text[at:])
    (tmp_path / "robot.yaml").write_bytes(robot.urdf_path.with_suffix(".yaml").read_bytes())
    out = load_robot(tmp_path / "robot.urdf")
    objs = C.collision_model(out).geometry.geometryObjects
    return out, next(k for k, o in enumerate(objs) if o.name == f"{link}_1")


def test_an_overlap_across_a_joint_off_its_axis_is_checked(tmp_path, paper_robot):
    """A piece of the pivot's body (leg1_tube2) that overlaps the PR90's flange at q = 0 away from
    the pivot axis is not how the pivot is built: the pair is checked and collides at q = 0. The
    same ball on the pivot axis, inside the fork, is the joint's own and stays out."""
    import pinocchio as pin

    model, data = paper_robot.model, paper_robot.model.createData()
    q0 = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q0)
    pivot = model.getJointId("leg1_q3")
    o, axis = data.oMi[pivot].translation, data.oMi[pivot].rotation[:, 2]
    geom = C.collision_model(paper_robot).geometry
    gdata = pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, data, geom, gdata, q0)
    flange = gdata.oMg[geom.getGeometryId("leg1_q2_link_0")].translation    # the flange's centre
    off = flange - o - ((flange - o) @ axis) * axis
    assert np.linalg.norm(off) > C.JOINT_CLEARANCE + 0.005 + 0.02           # well off the pivot axis

    def pairs_of(robot, ball):
        g = C.collision_model(robot).geometry
        return {g.geometryObjects[p.second if p.first == ball else p.first].name
                for p in g.collisionPairs if ball in (p.first, p.second)}

    robot, ball = _with_ball_on(tmp_path / "off", paper_robot, "leg1_tube2", flange)
    assert "leg1_q2_link_0" in pairs_of(robot, ball)
    hits = C.colliding_pairs(robot, np.zeros(9), _far_platform())            # q = 0, platform away
    assert [(a, b) for a, b, _ in hits] == [("leg1_q2_link", "leg1_tube2")] and hits[0][2] < -0.004
    fork = geom.getGeometryId("leg1_q3_fork_0")
    c = gdata.oMg[fork].translation
    pin_point = o + ((c - o) @ axis) * axis                 # on the pivot axis (the pin), in the fork
    t0, t1 = C.line_interval(geom.geometryObjects[fork].geometry, gdata.oMg[fork], o, axis)
    assert t0 < (c - o) @ axis < t1
    robot, ball = _with_ball_on(tmp_path / "on", paper_robot, "leg1_tube2", pin_point)
    assert "leg1_q3_fork_0" not in pairs_of(robot, ball)
    assert C.colliding_pairs(robot, np.zeros(9), _far_platform()) == []


def test_calibrated_and_simulated_robots_keep_the_nominal_robots_pairs(paper_robot):
    """Their joint frames are moved off their pieces by the frame errors (Table I, and random
    ones): no pair the nominal robot leaves out as a joint's own comes back overlapping, so they
    are as collision-free at home as the nominal robot."""
    import warnings

    from modular_pkm.calibration import calibrate
    from modular_pkm.experiment.simulation import simulate

    nominal = set(C.collision_model(paper_robot).pairs)
    for errors, seed in (("table1", 0), ("random", 3)):
        sim = simulate(paper_robot, 40, seed=seed, errors=errors)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            calibrated = calibrate(paper_robot, sim.readings).robot
        for robot in (sim.actual, calibrated):
            cm = C.collision_model(robot)
            d0 = C.pair_distances(robot, np.zeros(9)[None], _far_platform()[None])[0]
            back = [k for k, pair in enumerate(cm.pairs) if pair not in nominal]
            assert (d0[back] >= 0).all(), [cm.pairs[k] for k in back if d0[k] < 0]
            assert C.home_collisions(robot) == []


def pin_neutral(robot):
    import pinocchio as pin

    return pin.neutral(robot.model)[None]


def test_collision_free_agrees_with_the_distances(tmp_path):
    """coal's collision test (bounding boxes, first hit) and its distances say the same, pose by pose,
    on a robot whose legs hit the base plate in part of its workspace; clearance moves the line."""
    robot = _paper_variant(tmp_path, base_radius=0.62)
    P, J = sample_poses(robot, 120, seed=2, collisions=False)
    D = C.pair_distances(robot, J, P)
    free = C.collision_free(robot, J, P)
    assert np.array_equal(free, (D >= 0).all(axis=1))
    assert 0 < free.sum() < len(free)             # some of each, or the test says nothing
    assert np.array_equal(C.collision_free(robot, J, P, clearance=0.01), (D >= 0.01).all(axis=1))
    q = np.array([C._configurations(robot, j, p)[0] for j, p in zip(J, P)])
    assert np.array_equal(C.collision_free(robot, q), free)   # Pinocchio q's work as well


@pytest.mark.parametrize("name", SHIPPED)
def test_broad_phase_gives_the_per_pair_answer(generated, name):
    """The broad phase (coal's AABB tree, then only the checked pairs whose boxes meet) and coal's test
    of every checked pair in turn agree pose by pose: sampled poses, and the same poses with the leg
    joints thrown up to a radian off (most of those collide), with and without a clearance."""
    robot = load_robot(generated(name))
    P, J = sample_poses(robot, 60, seed=3, collisions=False)
    q = C._configurations(robot, J, P)
    legs = [i for leg in robot.legs for i in leg.idx_q]
    thrown = q.copy()
    thrown[:, legs] += np.random.default_rng(5).uniform(-1.0, 1.0, (len(q), len(legs)))
    Q = np.vstack([q, thrown])
    for clearance in (0.0, 0.002):         # the paper robot's closest pair at home: 5 mm
        batched, by_pairs = C.collision_free(robot, Q, clearance=clearance), C.collision_free_by_pairs(robot, Q,
                                                                                                     clearance=clearance)
        assert np.array_equal(batched, by_pairs)
        assert 0 < by_pairs.sum() < len(Q)          # free and colliding poses both, or the test says nothing


def test_batched_configurations_are_pinocchios(paper_robot):
    """The q's of many poses at once (quaternions by Shepperd's method) place every body where
    Pinocchio's own SE3ToXYZQUAT q's of the same poses do, half turns included."""
    import pinocchio as pin

    from modular_pkm.model.robot import configuration, configurations
    P, J = sample_poses(paper_robot, 40, seed=6, rotation_deg=60.0, collisions=False)
    P[0, :3, :3] = pin.utils.rotate("x", np.pi)                  # w = 0: the sign is a choice
    Q = configurations(paper_robot, J, P)
    model, data = paper_robot.model, paper_robot.model.createData()
    for q, j, p in zip(Q, J, P):
        ref = configuration(paper_robot, j, p)
        pin.forwardKinematics(model, data, q)
        got = [np.array(M.homogeneous) for M in data.oMi]
        pin.forwardKinematics(model, data, ref)
        assert all(np.allclose(g, np.array(M.homogeneous), atol=1e-14) for g, M in zip(got, data.oMi))


def test_pose_sampling_discards_colliding_poses(tmp_path):
    robot = _paper_variant(tmp_path, base_radius=0.62)
    P, J = sample_poses(robot, 60, seed=4)
    assert C.collision_free(robot, J, P).all()
    P, J = sample_poses(robot, 60, seed=4, collisions=False)
    assert not C.collision_free(robot, J, P).all()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_configs_are_collision_free_over_their_sampled_workspace(generated, name):
    """Every pose `simulate` would sample (before any collision filter) is free, with 1 mm to spare
    at home."""
    robot = load_robot(generated(name))
    T, J = home_pose(robot)
    assert C.pair_distances(robot, J[None], T[None]).min() > 0.001
    P, Q = sample_poses(robot, 200, seed=0, collisions=False)
    d = C.pair_distances(robot, Q, P)
    assert d.min() > 0, C.format_pairs(C.colliding_pairs(robot, Q[d.min(1).argmin()], P[d.min(1).argmin()]))


def test_generate_and_info_report_collisions(tmp_path):
    robot = _paper_variant(tmp_path / "a", offset=0.0)
    res = cli_run("info", robot.urdf_path)
    assert res.exit_code == 0, res.output
    assert "collisions at home: " in res.output and "leg1_q2_housing / leg1_q3_link" in res.output
    n = int(res.output.split("collisions at home: ")[1].split()[0])
    assert n == len(C.home_collisions(robot)) > 3
    res = cli_run("generate", "paper_rrrs", "-o", tmp_path / "b")
    assert res.exit_code == 0 and "collisions at home: none" in res.output


def test_evaluate_reports_collision_columns():
    row = evaluate(configs_dir() / "paper_rrrs.yaml")
    assert row["collision_free_home"] is True and row["home_collisions"] == []
    assert 0.5 < row["collision_free_fraction"] <= 1.0
