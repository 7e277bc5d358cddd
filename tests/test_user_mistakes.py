"""Mistakes a new user makes on the way through the README (a walk-through, 2026-12-16).

Each one used to end in a traceback, a misleading message, or a file that is not what its
name says; now each is one line ``modular-pkm: error: <file or option>: <problem>`` with
exit status 2 and nothing written.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from modular_pkm.assembly import generate
from modular_pkm.cli import main
from modular_pkm.modules import configs_dir


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line_error(result, *words) -> str:
    """The result is exit 2 with exactly one ``modular-pkm: error:`` line holding ``words``."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    errors = [ln for ln in result.output.splitlines() if ln.startswith("modular-pkm: error: ")]
    assert len(errors) == 1, result.output
    for w in words:
        assert w in errors[0], errors[0]
    return errors[0]


@pytest.fixture(scope="module")
def two_legged(tmp_path_factory) -> Path:
    """The paper robot with two mounts and two anchors: a configuration generate accepts."""
    tmp = tmp_path_factory.mktemp("two_legs")
    text = (configs_dir() / "paper_rrrs.yaml").read_text()
    assert text.count("angles_deg: [240, 0, 120]") == 2
    cfg = tmp / "two.yaml"
    cfg.write_text(text.replace("angles_deg: [240, 0, 120]", "angles_deg: [240, 0]"))
    return generate(cfg, tmp / "two")["urdf"]


def test_plan_poses_of_a_two_legged_robot(two_legged, tmp_path):
    out = tmp_path / "poses.csv"
    one_line_error(run("plan-poses", two_legged, "-n", "20", "--candidates", "100", "-o", out),
                   str(two_legged), "three legs", "has 2")
    assert not out.exists()


def test_configs_lists_each_description_whole():
    """`configs` printed each file's first comment line, which for rrrs_roll stops mid-sentence
    ('... (vertical axis, active), a'); it prints the configuration's own description."""
    from modular_pkm.safe_yaml import load_yaml_file

    result = run("configs")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    shipped = sorted(configs_dir().glob("*.yaml"))
    assert len(lines) == len(shipped)
    for line, path in zip(lines, shipped):
        name, about = line.split(None, 1)
        assert name == path.stem and about == load_yaml_file(path)["description"]
