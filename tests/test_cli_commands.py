"""The command line is one click group made of several modules: every command defined in
``modular_pkm.cli`` is registered on it, every ``--help`` works, and the script of pyproject.toml
and ``python -m modular_pkm.cli`` are that group."""
import importlib
import pkgutil
from pathlib import Path

import click
import pytest

import modular_pkm.cli
from conftest import cli_process, cli_run
from modular_pkm.cli.app import main

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"


def defined_commands() -> dict:
    """Name -> command, for every click command in a module of modular_pkm.cli (the group aside)."""
    found = {}
    for info in pkgutil.iter_modules(modular_pkm.cli.__path__):
        if info.name == "__main__":                  # importing it runs the command line
            continue
        module = importlib.import_module(f"modular_pkm.cli.{info.name}")
        for value in vars(module).values():
            if isinstance(value, click.Command) and value is not main:
                found[value.name] = value
    return found


def test_every_command_defined_is_registered():
    assert main.commands == defined_commands()


@pytest.mark.parametrize("name", sorted(main.commands))
def test_every_commands_help_works(name):
    r = cli_run(name, "--help", prog_name="modular-pkm")
    assert r.exit_code == 0, r.output
    assert r.output.startswith(f"Usage: modular-pkm {name} "), r.output
    assert "\nOptions:\n" in r.output and "-h, --help" in r.output


def test_the_script_and_python_m_are_this_group():
    tomllib = pytest.importorskip("tomllib")
    target = tomllib.loads(PYPROJECT.read_text())["project"]["scripts"]["modular-pkm"]
    module, _, attr = target.partition(":")
    assert getattr(importlib.import_module(module), attr) is main
    r = cli_process("--help")
    assert r.exit_code == 0, r.output
    listed = r.stdout.split("Commands:", 1)[1].strip().splitlines()
    assert [ln.split()[0] for ln in listed] == sorted(main.commands)
