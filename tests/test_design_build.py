"""A robot built in memory (design.build) is the robot `generate` writes: the same URDF bytes,
the same sidecar, the same legs; and building it writes no file."""
import random
import tempfile

import numpy as np
import pytest

from modular_pkm import design as D
from modular_pkm.description.assembly import assembly_from_dict, load_config
from modular_pkm.description.modules import configs_dir, library_dir, library_with_catalogue
from modular_pkm.design.generate import generate
from modular_pkm.io.sidecar import read_sidecar
from modular_pkm.model.robot import read_tree
from modular_pkm.support.errors import ConfigError

SHIPPED_CONFIGS = sorted(configs_dir().glob("*.yaml"))
#: A sample of designs drawn once with a fixed seed from the 216 leg types x axes, plus sizes
#: a spec can ask for (other links, stroke, radii, rotary cubes): each makes another URDF.
SAMPLE = random.Random(19).sample(D.all_designs(), 5) + [
    D.LegDesign("PPP", "xzy", platform_radius=0.1),
    D.LegDesign("RRP", "xzz", link1=0.25, link3=0.3, stroke=0.2),
    D.LegDesign("RRR", "xzy", mount_radius=0.55, rotary_models=("PR90", "PR70")),
]


def _same_legs(a, b):
    """The two LegSets name the same joints and have the same chains, limits and anchors."""
    assert a.joint_names == b.joint_names and a.active_names == b.active_names
    for la, lb in zip(a.legs, b.legs):
        assert np.array_equal(la.lower, lb.lower) and np.array_equal(la.upper, lb.upper)
        assert np.array_equal(la.anchor_point, lb.anchor_point)
        assert la.chain.joint_types == lb.chain.joint_types
        for key in ("frames", "twists", "tip"):
            assert np.array_equal(getattr(la.chain, key), getattr(lb.chain, key)), key


def _file_route(config_path, out, library=None):
    """URDF bytes, sidecar and (tree, legs) the way `generate` then `read_tree` give them."""
    paths = generate(config_path, out, find_home=False, library=library)
    tree, legs, _ = read_tree(paths["urdf"])
    return paths["urdf"].read_bytes(), read_sidecar(paths["urdf"]), tree, legs


@pytest.mark.parametrize("config", SHIPPED_CONFIGS, ids=lambda p: p.stem)
def test_shipped_config_in_memory_is_the_generated_robot(config, tmp_path):
    urdf, side, tree, legs = _file_route(config, tmp_path / "out")
    assembly = load_config(config)
    text, side_mem = D.robot_description(assembly)
    assert text.encode("utf-8") == urdf
    assert side_mem == side
    tree_mem, legs_mem = D.build_tree(assembly)
    assert tree_mem.urdf_bytes == urdf and tree_mem.model.nq == tree.model.nq
    assert [f.name for f in tree_mem.model.frames] == [f.name for f in tree.model.frames]
    _same_legs(legs_mem, legs)


@pytest.mark.slow
@pytest.mark.parametrize("design", SAMPLE, ids=lambda d: d.slug)
def test_design_in_memory_is_the_generated_robot(design, tmp_path):
    """The URDF of a design's configuration dict equals the one `generate` makes from the
    commented YAML file `new` writes for it (config_text: another route to the same numbers)."""
    cfg = tmp_path / f"{design.slug}.yaml"
    cfg.write_text(D.config_text(D.design_config(design), design))
    urdf, side, _, legs = _file_route(cfg, tmp_path / "out")
    text, side_mem = D.robot_description(D.design_assembly(design))
    assert text.encode("utf-8") == urdf and side_mem == side
    _same_legs(D.build_tree(D.design_assembly(design))[1], legs)


def test_another_library_is_used_in_memory_too(tmp_path):
    """A library folder made from another catalogue (enumerate --catalogue): its numbers reach the
    URDF built in memory as they reach the generated one."""
    import yaml

    cat = yaml.safe_load((library_dir() / "catalogue.yaml").read_text())
    cat["connectors"]["tube"]["outer_diameter"] = round(cat["connectors"]["tube"]["outer_diameter"] * 1.5, 6)
    (tmp_path / "cat.yaml").write_text(yaml.safe_dump(cat))
    lib = library_with_catalogue(tmp_path / "cat.yaml", tmp_path / "lib")
    design = D.LegDesign("PRR", "zxz")
    cfg = tmp_path / f"{design.slug}.yaml"
    cfg.write_text(D.config_text(D.design_config(design, catalogue=D.library_catalogue(lib)), design))
    urdf, _, _, _ = _file_route(cfg, tmp_path / "out", library=lib)
    assert D.expand_xacro(D.design_assembly(design, lib), lib).encode("utf-8") == urdf
    assert D.robot_description(D.design_assembly(design, lib), lib)[0].encode("utf-8") == urdf
    assert D.expand_xacro(D.design_assembly(design)).encode("utf-8") != urdf   # the catalogue did change it


def test_a_library_path_xacro_would_glob_is_one_line(tmp_path):
    lib = library_with_catalogue(library_dir() / "catalogue.yaml", tmp_path / "lib[1]")
    assembly = D.design_assembly(D.LegDesign("RRR", "xzy"), lib)
    with pytest.raises(ConfigError, match=r"lib\[1\]: a module library path with") as err:
        D.expand_xacro(assembly, lib)
    assert "\n" not in str(err.value)
    # the design loop runs no xacro: such a folder is no problem there
    assert D.build_tree(assembly, lib)[1].joint_names


def test_evaluate_writes_no_file(tmp_path, monkeypatch):
    """evaluate builds the robot in memory: nothing in the working folder, nothing in the temp folder."""
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    row = D.evaluate(D.LegDesign("RRR", "yyy"))        # degenerate: built, then refused quickly
    assert row["reason"] and not row["assembles"]
    row = D.evaluate(configs_dir() / "prrs.yaml")
    assert D.works(row), row["reason"]
    assert list(cwd.iterdir()) == [] and list(tmp.iterdir()) == []


def test_every_module_type_without_xacro_is_what_xacro_makes(tmp_path):
    """The macros in Python (description.urdf_text) against xacro's expansion of the same
    document, for a leg with every module type, defaults and overrides (limits, pivot offset,
    flange clock, another rotary model)."""
    from test_config_safety import EVERY_MODULE

    cfg = dict(EVERY_MODULE)
    cfg["leg_template"] = [dict(m) for m in EVERY_MODULE["leg_template"]]
    cfg["leg_template"][0].update(lower=-1.5, upper=2.0)
    cfg["leg_template"][-2].update(offset=0.03, lower=-0.5)
    cfg["leg_template"].insert(1, {"module": "rotary_actuator", "model": "PR70"})
    cfg["leg_template"].insert(2, {"module": "flange"})
    assembly = assembly_from_dict(cfg, tmp_path / "every.yaml")
    assert D.robot_description(assembly)[0] == D.expand_xacro(assembly)
    assert D.robot_description(assembly, stem="other")[0] == D.expand_xacro(assembly, stem="other")
