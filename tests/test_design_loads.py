"""The loads in a design's row: a design whose own weight needs more than an effort limit at
home does not work, and the table lists the payload capacity and platform speed columns."""
import math

import numpy as np
import pytest
import yaml

from modular_pkm import design as D
from modular_pkm.description.modules import library_dir, library_with_catalogue
from modular_pkm.design.build import build_tree, design_assembly
from modular_pkm.kinematics.statics import effort_fractions, holding_efforts


@pytest.fixture(scope="module")
def weak_library(tmp_path_factory):
    """The module library with rotary actuators of 0.5 N m: too weak for any leg's weight."""
    cat = yaml.safe_load((library_dir() / "catalogue.yaml").read_text())
    for entry in cat["rotary_actuators"].values():
        entry["effort"] = 0.5
    tmp = tmp_path_factory.mktemp("weak")
    (tmp / "catalogue.yaml").write_text(yaml.safe_dump(cat))
    return library_with_catalogue(tmp / "catalogue.yaml", tmp / "library")


@pytest.fixture(scope="module")
def row():
    """The evaluation row of RRR/xzy (a working design) with the shipped catalogue."""
    return D.evaluate(D.LegDesign("RRR", "xzy"))


def test_a_design_too_weak_for_its_own_weight_does_not_work(weak_library, row):
    design = D.LegDesign("RRR", "xzy")
    assert D.works(row) and row["home_effort_fraction"] < 1 and row["home_speed_m_s"] > 0
    weak, weak_robot = D.assess(*build_tree(design_assembly(design, weak_library), weak_library))
    assert weak["assembles"] and weak["mobility"] == 6 and math.isfinite(weak["actuation_condition"])
    assert not D.works(weak) and "cannot hold its own weight at home" in weak["reason"]
    # the fraction in the row is the statics' at the row's home, and it is over 1
    T, J = np.array(weak["home_T_BA"]), np.array(weak["home_joints"])
    f = effort_fractions(weak_robot, holding_efforts(weak_robot, J, T))
    assert f.max() == pytest.approx(weak["home_effort_fraction"]) and f.max() > 1
    # works() reads the columns too: a row that says it holds but has no speed does not work
    assert not D.works({**row, "home_speed_m_s": 0.0})


def test_the_table_lists_capacity_and_speed(row):
    assert D.works(row) and row["payload_kg"] > 0 and row["speed_m_s"] > 0 and row["load_poses"] > 10
    md = D.format_table([row], "md").splitlines()
    heads = [c.strip() for c in md[0].strip("|").split("|")]
    cells = [c.strip() for c in md[2].strip("|").split("|")]
    assert float(cells[heads.index("payload kg")]) == pytest.approx(row["payload_kg"], rel=1e-2)
    assert float(cells[heads.index("speed m/s")]) == pytest.approx(row["speed_m_s"], rel=1e-2)
    csv_rows = D.format_table([row], "csv").splitlines()
    csv_cells = dict(zip(csv_rows[0].split(","), csv_rows[1].split(",")))
    assert float(csv_cells["payload_kg"]) == pytest.approx(row["payload_kg"], rel=1e-2)
