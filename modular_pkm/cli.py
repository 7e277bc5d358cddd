"""``modular-pkm``: the command line. It parses arguments, calls the API and prints; no math here.

Every user mistake (missing file, bad YAML/URDF/CSV, unknown name, unreachable
pose) is a :class:`~modular_pkm.errors.UserError`: one line on stderr, exit 2.
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

import click
import numpy as np

from .errors import UserError


def user_errors(fn):
    """Turn UserError into 'modular-pkm: error: ...' and exit status 2 (no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except UserError as exc:
            click.echo(f"modular-pkm: error: {exc}", err=True)
            sys.exit(2)

    return wrapper


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="modular-pkm")
def main():
    """Modular reconfigurable three-legged parallel robots.

    Build a robot from modules (generate), move it (simulate), calibrate it from
    joint readings (calibrate, validate), look at it (view). Units are SI (m, rad).
    """


@main.command()
@click.argument("config", type=click.Path(path_type=Path))
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(path_type=Path),
              help="Output folder for robot.urdf, robot.yaml (sidecar) and robot.urdf.xacro.")
@click.option("--force", is_flag=True, help="Overwrite files in OUT that modular-pkm did not write.")
@user_errors
def generate(config: Path, out_dir: Path, force: bool):
    """Turn a module CONFIG (YAML) into OUT/robot.urdf plus its sidecar OUT/robot.yaml.

    CONFIG may also be the name of a shipped example (paper_rrrs, ...); see
    `modular-pkm configs`.
    """
    from .assembly import generate as _generate
    from .robot import load_robot

    config = resolve_config(config)
    paths = _generate(config, out_dir, force=force)
    robot = load_robot(paths["urdf"])
    click.echo(f"wrote {paths['urdf']}, {paths['sidecar']} and {paths['xacro']}")
    click.echo(robot_summary(robot))


@main.command()
def configs():
    """List the example configurations shipped with the package."""
    from .modules import configs_dir

    for p in sorted(configs_dir().glob("*.yaml")):
        first = next((ln[2:].strip() for ln in p.read_text().splitlines() if ln.startswith("# ")), "")
        click.echo(f"{p.stem:20s} {first}")


@main.command()
@click.argument("urdf", type=click.Path(path_type=Path))
@user_errors
def info(urdf: Path):
    """Load URDF + its sidecar (robot.yaml beside it) and print the legs, joints and loops."""
    from .robot import load_robot

    click.echo(robot_summary(load_robot(urdf)))


def resolve_config(config: Path) -> Path:
    """A path as given, or the shipped example of that name."""
    from .modules import configs_dir

    if config.exists() or config.suffix:
        return config
    shipped = configs_dir() / f"{config}.yaml"
    return shipped if shipped.exists() else config


def robot_summary(robot) -> str:
    """A few lines on a loaded robot: legs, joints, loops, anchor distances."""
    from .robot import anchor_distances

    lines = [f"robot '{robot.name}': {len(robot.legs)} legs, {robot.model.nq} Pinocchio q entries, "
             f"{len(robot.constraint_models)} point closures"]
    for leg in robot.legs:
        kinds = "".join("P" if t == "prismatic" else "R" for t in leg.chain.joint_types) + "S"
        joints = ", ".join(f"{j}{'*' if a else ''}" for j, a in zip(leg.joint_names, leg.active))
        lines.append(f"  {leg.name} ({kinds}): {joints}  end {leg.end_link} <-> {leg.anchor_link}")
    d = anchor_distances(robot)
    lines.append("  anchor distances: " + ", ".join(f"{x:.6f} m" for x in d) + "   (* = active)")
    return "\n".join(lines)


@main.command()
@click.option("-o", "--out", "out_dir", default="modular-pkm-demo", show_default=True,
              type=click.Path(path_type=Path), help="Folder for the demo's files.")
@user_errors
def demo(out_dir: Path):
    """Generate the seed paper's RRRS robot and print a summary."""
    from .assembly import generate as _generate
    from .modules import configs_dir
    from .robot import load_robot

    paths = _generate(configs_dir() / "paper_rrrs.yaml", out_dir, force=False)
    robot = load_robot(paths["urdf"])
    click.echo(f"[1] generated {paths['urdf']} (+ {paths['sidecar'].name})")
    click.echo(robot_summary(robot))
    # --- demo steps added by later features go below this line ---


if __name__ == "__main__":  # pragma: no cover
    main()
