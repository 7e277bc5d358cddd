"""``modular-pkm``: the command line. It parses arguments, calls the API and prints; no math here.

This module is the click group ``main`` (the ``modular-pkm`` script, ``python -m
modular_pkm.cli``) and its one-line usage errors; the commands live one group of
them per module and are registered on ``main`` below. What every command shares
(one-line errors, declared files) is in :mod:`modular_pkm.cli.conventions`, the
printed summaries in :mod:`modular_pkm.cli.summaries`. A command module imports
a heavy library (pinocchio, matplotlib, ...) only inside the command that needs it,
so ``--help`` stays fast.
"""
from __future__ import annotations

import click

from modular_pkm.cli import (
    calibration_commands,
    demo,
    design_commands,
    loads_command,
    recording_commands,
    robot_commands,
    view_command,
)
from modular_pkm.cli.conventions import clean_up_on_sigterm
from modular_pkm.support.errors import one_line


class OneLineUsageError(click.ClickException):
    """A click usage error (bad option value, missing argument) shown as our one line."""

    exit_code = 2

    def show(self, file=None) -> None:
        click.echo(f"modular-pkm: error: {self.message}", err=True)


class OneLineGroup(click.Group):
    """click.Group whose usage errors are one line (not click's three) with exit status 2."""

    @staticmethod
    def _one_line(exc: click.UsageError) -> OneLineUsageError:
        path = exc.ctx.command_path if exc.ctx is not None else "modular-pkm"
        return OneLineUsageError(f"{one_line(exc.format_message())} (see `{path} --help`)")

    def make_context(self, *args, **kwargs):
        try:
            return super().make_context(*args, **kwargs)
        except click.exceptions.NoArgsIsHelpError:
            raise
        except click.UsageError as exc:
            raise self._one_line(exc) from None

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.exceptions.NoArgsIsHelpError:
            raise
        except click.UsageError as exc:
            raise self._one_line(exc) from None


@click.group(cls=OneLineGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="modular-pkm")
def main():
    """Modular reconfigurable three-legged parallel robots.

    Build a robot from modules (generate), move it (simulate), calibrate it from
    joint readings (calibrate, validate), look at it (view). Units are SI (m, rad).
    """
    clean_up_on_sigterm()


#: Every command, by the module it lives in (``--help`` lists them by name).
COMMANDS = (
    robot_commands.generate, robot_commands.configs, robot_commands.info, robot_commands.export,
    robot_commands.new_config, loads_command.loads_cmd,
    calibration_commands.simulate, calibration_commands.calibrate, calibration_commands.validate,
    calibration_commands.plan_poses, calibration_commands.check_calibration, recording_commands.readings,
    view_command.view, design_commands.enumerate_cmd, demo.demo,
)
for _command in COMMANDS:
    main.add_command(_command)
del _command


if __name__ == "__main__":  # pragma: no cover
    main()
