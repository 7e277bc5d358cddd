"""Shared fixtures: robots generated once per test session from the shipped configurations; the one
way the tests run the command line (:func:`cli_run`, :func:`cli_process`) and check a refusal
(:func:`one_error_line`)."""
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.kinematics import load_robot

SHIPPED_CONFIGS = sorted(p.stem for p in configs_dir().glob("*.yaml"))


def cli_run(*args, **invoke_options):
    """``modular-pkm ARGS`` in-process (click's runner, the group ``python -m modular_pkm.cli`` runs):
    arguments may be Paths or numbers (each made a string); click's Result: ``exit_code``,
    ``output`` (stdout and stderr as printed), ``stdout``, ``stderr``. A crash raises in the test
    with its traceback (``catch_exceptions=False``); other options go to ``CliRunner.invoke``."""
    from click.testing import CliRunner

    from modular_pkm.cli.app import main
    invoke_options.setdefault("catch_exceptions", False)
    return CliRunner().invoke(main, [str(a) for a in args], **invoke_options)


@dataclass
class ProcessResult:
    """What :func:`cli_process` saw, under the names of click's Result."""

    exit_code: int
    stdout: str
    stderr: str

    @property
    def output(self) -> str:
        return self.stdout + self.stderr


def cli_process(*args, timeout: float = 120) -> ProcessResult:
    """``python -m modular_pkm.cli ARGS`` as a real process (for what a runner in this process
    cannot show: C++ libraries writing to the real stderr, FIFOs that would block); arguments as
    :func:`cli_run`'s. It inherits PYTHONPATH, so it runs the code under test."""
    proc = subprocess.run([sys.executable, "-m", "modular_pkm.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)
    return ProcessResult(proc.returncode, proc.stdout, proc.stderr)


def one_error_line(result, *words, alone_on: str | None = None) -> str:
    """The result (:func:`cli_run` or :func:`cli_process`) is exit 2 with exactly one
    ``modular-pkm: error:`` line, on stderr, no traceback, holding every one of ``words``;
    ``alone_on="stderr"``: no other line on stderr (no warning); ``alone_on="output"``: nothing
    else printed at all. Returns that line."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    errors = [ln for ln in result.output.splitlines() if ln.startswith("modular-pkm: error: ")]
    assert len(errors) == 1, result.output
    assert errors[0] in result.stderr.splitlines(), result.stderr
    for w in words:
        assert w in errors[0], errors[0]
    if alone_on is not None:
        printed = {"stderr": result.stderr, "output": result.output}[alone_on]
        assert printed.splitlines() == errors, printed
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
    from modular_pkm.design import space as D

    def make(design):
        cfg = tmp_path / f"{design.slug}.yaml"
        cfg.write_text(D.config_text(D.design_config(design), design))
        # no home search in generate (seconds for some designs): a test that needs the mode finds it
        return load_robot(generate(cfg, tmp_path / design.slug, find_home=False)["urdf"])

    return make
