"""The ``loads`` command: can the robot hold and move a payload? Efforts, capacity, speed."""
from __future__ import annotations

import math
from pathlib import Path

import click

from modular_pkm.cli.conventions import command_files, force_option, require_suffix, user_errors
from modular_pkm.support.errors import UserError

#: The sampled workspace when no --poses: the design evaluation's box around home.
DEFAULT_CANDIDATES = 200


def parse_com(text: str) -> tuple[float, float, float]:
    """'X,Y,Z' (m) -> a finite 3-tuple, else a UserError naming --com."""
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"--com {text}: give the centre of mass as X,Y,Z in metres (platform frame), "
                        "e.g. 0,0,0.05") from None
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise UserError(f"--com {text}: the centre of mass must be finite")
    return x, y, z


@click.command("loads", short_help="Efforts, payload capacity and speed over the workspace.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("--payload", "mass", default=0.0, show_default=True, type=float,
              help="Payload mass on the platform (kg).")
@click.option("--com", default="0,0,0", show_default=True,
              help="The payload's centre of mass X,Y,Z in the platform frame (m); the capacity is for a "
                   "payload there.")
@click.option("--poses", "poses_csv", type=click.Path(path_type=Path), default=None,
              help="Joint readings (measurement CSV) of the poses to check; default: of "
                   f"{DEFAULT_CANDIDATES} poses uniform in the design evaluation's workspace box around home "
                   "(as `enumerate`), those every leg reaches away from singularities (actuation "
                   "condition within 3 x home's).")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the sampled poses.")
@click.option("--plot", "plot_path", type=click.Path(path_type=Path), default=None,
              help="PNG figure: each pose's largest effort / limit (top and side views) and platform speed.")
@force_option
@user_errors
def loads_cmd(urdf: Path, mass: float, com: str, poses_csv, seed: int, plot_path, force: bool):
    """Can the robot of URDF (+ sidecar) hold and move a payload of --payload kg at --com?

    At each pose it prints the efforts that hold the robot and the payload under
    gravity (every body's URDF inertial, the loop closures through Pinocchio) as a
    fraction of each active joint's effort limit (the URDF <limit effort>), the
    platform speed reachable in every direction within the joints' speed limits
    (<limit velocity>), and over all poses the payload capacity at --com (the
    largest mass every pose holds within every limit) and the slowest speed.
    """
    from modular_pkm.cli.summaries import loads_summary, loads_table
    from modular_pkm.kinematics import load_robot
    from modular_pkm.kinematics.statics import Payload, loads

    centre = parse_com(com)
    if not (math.isfinite(mass) and mass >= 0):
        raise UserError(f"--payload {mass:g}: the payload is a mass of 0 kg or more")
    require_suffix(plot_path, "--plot", (".png",))
    with command_files(robots_in=[urdf], inputs=[poses_csv], outputs=[plot_path], force=force) as out:
        robot = load_robot(urdf)
        if poses_csv is not None:
            from modular_pkm.io.measurements import read_readings
            from modular_pkm.kinematics import sensor_forward_displacement_batch

            joints = read_readings(poses_csv, robot)
            poses = sensor_forward_displacement_batch(robot, joints)[0]
            where = f"{len(joints)} poses of {poses_csv}"
        else:
            from modular_pkm.design.evaluation import WORKSPACE_BOX
            from modular_pkm.kinematics.workspace import CONDITION_FACTOR, well_conditioned_box_poses

            poses, joints = well_conditioned_box_poses(robot, DEFAULT_CANDIDATES, WORKSPACE_BOX, seed=seed)
            if not len(poses):
                raise UserError(f"{urdf}: no pose of the workspace box around home is reachable and well-conditioned")
            where = (f"{len(poses)} of {DEFAULT_CANDIDATES} poses in the box +-{WORKSPACE_BOX[0]:g} m, "
                     f"+-{WORKSPACE_BOX[1]:g} deg around home (seed {seed}) that every leg reaches with an "
                     f"actuation condition within {CONDITION_FACTOR:g} x home's")
        result = loads(robot, joints, poses, Payload(mass, centre))
        click.echo(f"robot '{robot.name}': {where}")
        click.echo(loads_table(robot, result))
        click.echo(loads_summary(robot, result))
        if plot_path is not None:
            from modular_pkm.viz.loads import save_loads_plot  # matplotlib: only for --plot

            save_loads_plot(result, plot_path, out=out, title=f"{robot.name}: {where}")
    if plot_path is not None:
        click.echo(f"wrote {plot_path}")
