"""The design space: sizes in a spec, homes off the level, and `new`'s check agreeing with simulate."""
import numpy as np
import pytest

from conftest import cli_run, one_error_line
from modular_pkm import design as D
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate
from modular_pkm.kinematics import leg_limits, load_robot, platform_ik
from modular_pkm.kinematics.modes import general_home_pose
from modular_pkm.model import collisions as C


def test_spec_ranges_give_every_combination(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("joints: [RRR, PPP]\naxes: [xzy]\nlink1: {min: 0.2, max: 0.3, n: 3}\n"
                    "platform_radius: [0.1, 0.41]\nrotary_models: [[PR110, PR90], [PR90, PR70]]\n")
    designs = D.design_space(D.load_spec(spec))
    assert len(designs) == 2 * 1 * 3 * 2 * 2
    assert len({d.name for d in designs}) == len({d.slug for d in designs}) == len(designs)
    assert {d.link1 for d in designs} == {0.2, 0.25, 0.3}
    d = next(d for d in designs if d.joints == "RRR" and d.rotary_models == ("PR90", "PR70"))
    cfg = D.design_config(d)
    assert [m.get("model") for m in cfg["leg_template"][:3:2]] == ["PR90", "PR70"]
    assert cfg["platform"]["anchors"]["radius"] == d.platform_radius
    assert D.design_space(D.load_spec(spec), "R") == [d for d in designs if d.joints == "RRR"]


@pytest.mark.parametrize("text, message", [
    ("link1: {min: 0.3, max: 0.2, n: 3}\n", "need min <= max"),
    ("link1: -0.1\n", "expected lengths in metres above 0"),
    ("lenght: 0.1\n", "unknown key 'lenght'"),
    ("rotary_models: PR90\n", "rotary_models: a list of"),
    ("link1: {min: 0.1, max: 0.2, n: 1000}\nlink2: {min: 0.1, max: 0.2, n: 1000}\n", "narrow the ranges"),
    ("joints: [RRQ]\n", "give three joints, each R or P"),
])
def test_bad_spec_is_one_line(tmp_path, text, message):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    one_error_line(cli_run("enumerate", "--spec", spec, "--cache", tmp_path / "c"), message, alone_on="output")


def test_enumerate_spec_table_names_the_sizes(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("joints: [PPP]\naxes: [xzy]\nplatform_radius: [0.1, 0.41]\n")
    out = tmp_path / "t.json"
    res = cli_run("enumerate", "--spec", spec, "--cache", tmp_path / "c", "-o", out, "--no-progress")
    assert res.exit_code == 0, res.output
    import json

    rows = {r["design"]: r for r in json.loads(out.read_text())["rows"]}
    assert set(rows) == {"PPP/xzy platform_radius=0.1", "PPP/xzy"}
    # a Cartesian 3-PPPS robot works once its anchors sit where its legs reach
    assert D.works(rows["PPP/xzy platform_radius=0.1"]) and not D.works(rows["PPP/xzy"])
    assert rows["PPP/xzy platform_radius=0.1"]["sizes"] == {"platform_radius": 0.1}


def test_general_home_is_reachable_within_limits_and_free(design_robot):
    robot = design_robot(D.LegDesign("PPP", "xzy", platform_radius=0.1))
    T, J = general_home_pose(robot, collision_free=C.collision_checker(robot))
    ik = platform_ik(robot, T, J)
    assert ik.ok and np.abs(ik.joints - J).max() < 1e-9
    lo = np.concatenate([leg_limits(robot, i)[0] for i in range(3)])
    hi = np.concatenate([leg_limits(robot, i)[1] for i in range(3)])
    assert ((J > lo) & (J < hi)).all()
    assert C.collision_free(robot, J[None], T[None])[0]


@pytest.mark.slow
def test_new_refuses_what_simulate_cannot_sample(design_robot, tmp_path):
    """PRR/xzy has a level home but no room around it: `new` says so instead of writing a robot
    `simulate` then rejects; a design `new` accepts simulates."""
    one_error_line(cli_run("new", tmp_path / "a.yaml", "--legs", "PRR", "--axes", "xzy"), "simulate's pose sampling fails")
    robot = design_robot(D.LegDesign("PRR", "xzy"))
    with pytest.raises(Exception, match="found only"):
        simulate(robot, 50, seed=0)
    res = cli_run("new", tmp_path / "b.yaml", "--legs", "PPP", "--axes", "xzy", "--platform-radius", "0.1")
    assert res.exit_code == 0, res.output
    robot = load_robot(generate(tmp_path / "b.yaml", tmp_path / "b")["urdf"])
    readings = simulate(robot, 50, seed=0).readings
    assert readings.shape == (50, 9)


def test_new_ppp_without_axes_says_what_to_do(tmp_path):
    res = cli_run("new", tmp_path / "a.yaml", "--legs", "PPP")
    one_error_line(res, "no PPP design works with the default sizes")
    assert "give three joints" not in res.output and not (tmp_path / "a.yaml").exists()
