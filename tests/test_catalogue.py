"""The module catalogue: every number sourced, checked on load, figures reaching the URDF."""
import copy

import pytest
import yaml
from lxml import etree

from conftest import cli_run, one_error_line
from modular_pkm import design as D
from modular_pkm.description.catalogue_schema import SOURCE_KINDS, check_catalogue
from modular_pkm.description.modules import library_dir, load_catalogue
from modular_pkm.design.generate import generate
from modular_pkm.support.errors import UserError

RAW = yaml.safe_load((library_dir() / "catalogue.yaml").read_text())


def _entries(cat):
    for section, value in cat.items():
        if "source" in value:
            yield section, value
        else:
            for model, entry in value.items():
                yield f"{section}.{model}", entry


def test_every_shipped_number_has_a_source():
    check_catalogue(RAW, "catalogue.yaml")
    n = 0
    for name, entry in _entries(RAW):
        for key, value in entry.items():
            if key == "source":
                continue
            text = entry["source"][key]
            assert text.startswith(SOURCE_KINDS + ("unknown:",)), (name, key)
            assert len(text.split(":", 1)[1].strip()) > 3, (name, key)   # with its reason
            n += 1
    assert n > 80


def test_rotary_figures_are_the_public_schunk_ones():
    rot = load_catalogue()["rotary_actuators"]
    assert [rot[m]["effort"] for m in ("PR110", "PR90", "PR70")] == [370.0, 176.0, 41.6]
    assert {rot[m]["velocity"] for m in rot} == {2.0}
    assert all(rot[m]["hardware_upper"] == pytest.approx(6.2831853) for m in rot)
    assert all(2.3 <= rot[m]["mass"] <= 6.0 for m in rot)
    assert all(rot[m]["source"]["effort"].startswith("description file:") for m in rot)


@pytest.mark.parametrize("change, message", [
    (lambda c: c["rotary_actuators"]["PR90"]["source"].pop("effort"), "rotary_actuators.PR90.effort: no source"),
    (lambda c: c["rotary_actuators"]["PR90"]["source"].update(effort="guess"), "must start with one of"),
    (lambda c: c["rotary_actuators"]["PR90"].update(mass=-1.0), "rotary_actuators.PR90.mass: must be positive"),
    (lambda c: c["rotary_actuators"]["PR90"].update(effort="strong"), "expected a finite number"),
    (lambda c: c["rotary_actuators"]["PR90"].update(lower=4.0), "lower 4.0 must be below upper"),
    (lambda c: c["passive_joints"]["pivot"].pop("fork_width"), "passive_joints.pivot: missing 'fork_width'"),
    (lambda c: c["rotary_actuators"]["PR90"].update(gear_ratio=None) or
     c["rotary_actuators"]["PR90"]["source"].update(gear_ratio="estimated: x"), "null needs a source 'unknown:"),
    (lambda c: c.update(motors={}), "unknown section 'motors'"),
])
def test_bad_catalogue_is_one_clear_line(tmp_path, change, message):
    cat = copy.deepcopy(RAW)
    change(cat)
    with pytest.raises(UserError, match=message.replace("(", r"\(")):
        check_catalogue(cat, "cat.yaml")
    p = tmp_path / "cat.yaml"
    p.write_text(yaml.safe_dump(cat))
    one_error_line(cli_run("enumerate", "--catalogue", p, "--joints", "R", "--cache", tmp_path), str(p),
                   message.split(":")[-1].strip()[:12], alone_on="output")


def test_drive_figures_end_up_in_the_urdf(paper_urdf):
    cat = load_catalogue()
    joints = {j.get("name"): j for j in etree.parse(str(paper_urdf)).iter("joint")}
    q1, q2 = joints["leg1_q1"], joints["leg1_q2"]
    assert float(q1.find("limit").get("effort")) == cat["rotary_actuators"]["PR110"]["effort"]
    assert float(q1.find("dynamics").get("damping")) == cat["rotary_actuators"]["PR110"]["damping"]
    assert float(q2.find("dynamics").get("damping")) == cat["rotary_actuators"]["PR90"]["damping"]


def test_passive_prismatic_is_a_back_drivable_guide(tmp_path):
    """A design's passive P joint is the unpowered linear guide (no effort, guide friction), not the
    ball-screw actuator."""
    design = D.LegDesign("PRP", "zyy")
    cfg = tmp_path / "prp.yaml"
    cfg.write_text(D.config_text(D.design_config(design), design))
    assert "module: linear_guide" in cfg.read_text()
    urdf = generate(cfg, tmp_path / "out")["urdf"]
    j = {j.get("name"): j for j in etree.parse(str(urdf)).iter("joint")}["leg1_q3"]
    guide = load_catalogue()["passive_joints"]["linear_guide"]
    assert j.get("type") == "prismatic" and float(j.find("limit").get("effort")) == 0.0
    assert float(j.find("dynamics").get("friction")) == guide["friction"]
    side = yaml.safe_load(urdf.with_suffix(".yaml").read_text())
    assert "leg1_q3" not in side["legs"][0]["active"]
