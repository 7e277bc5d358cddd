"""Shared fixtures: robots generated once per test session from the shipped configurations."""
from pathlib import Path

import pytest

from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.kinematics import load_robot

SHIPPED_CONFIGS = sorted(p.stem for p in configs_dir().glob("*.yaml"))


def cli_run(*args):
    """``modular-pkm ARGS`` in-process (click's runner); arguments made strings."""
    from click.testing import CliRunner

    from modular_pkm.cli.app import main
    return CliRunner().invoke(main, [str(a) for a in args])


def one_error_line(result, *words) -> str:
    """The result is exit 2 with exactly one ``modular-pkm: error:`` line, no traceback,
    holding every one of ``words``; returns that line."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    errors = [ln for ln in result.output.splitlines() if ln.startswith("modular-pkm: error: ")]
    assert len(errors) == 1, result.output
    for w in words:
        assert w in errors[0], errors[0]
    return errors[0]


@pytest.fixture(scope="session")
def generated(tmp_path_factory):
    """Function name -> path of robot.urdf generated from a shipped config (cached per session)."""
    cache: dict[str, Path] = {}

    def make(name: str) -> Path:
        if name not in cache:
            out = tmp_path_factory.mktemp(name)
            cache[name] = generate(configs_dir() / f"{name}.yaml", out)["urdf"]
        return cache[name]

    return make


@pytest.fixture(scope="session")
def paper_urdf(generated) -> Path:
    return generated("paper_rrrs")


@pytest.fixture(scope="session")
def paper_robot(paper_urdf):
    return load_robot(paper_urdf)


@pytest.fixture
def design_robot(tmp_path):
    """Function LegDesign -> its Robot: the design's config (``design.config_text``) written
    into the test's ``tmp_path`` and generated there (one folder per design slug)."""
    from modular_pkm import design as D

    def make(design):
        cfg = tmp_path / f"{design.slug}.yaml"
        cfg.write_text(D.config_text(D.design_config(design), design))
        # no home search in generate (seconds for some designs): a test that needs the mode finds it
        return load_robot(generate(cfg, tmp_path / design.slug, find_home=False)["urdf"])

    return make
