"""The command that turns a lab recording into joint readings: readings (ROS bags of JointState)."""
from __future__ import annotations

import math
from pathlib import Path

import click

from modular_pkm.cli.conventions import command_files, force_option, user_errors
from modular_pkm.io.recording import MAX_SPEED, MIN_STILL_S
from modular_pkm.support.errors import UserError


def parse_map(text) -> dict[str, str]:
    """``--map "a=leg1_q1,b=leg1_q2"`` -> ``{'a': 'leg1_q1', 'b': 'leg1_q2'}`` (recorded -> robot).

    >>> parse_map("j1=leg1_q1, j2=leg1_q2")
    {'j1': 'leg1_q1', 'j2': 'leg1_q2'}
    """
    out: dict[str, str] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        old, sep, new = (s.strip() for s in item.partition("="))
        if not sep or not old or not new:
            raise UserError(f"--map {item.strip()!r}: expected RECORDED=ROBOT (e.g. joint_1=leg1_q1), comma-separated")
        if old in out:
            raise UserError(f"--map: {old} renamed twice")
        out[old] = new
    return out


@click.command("readings", short_help="Joint readings from a ROS bag of /joint_states.")
@click.argument("bag", type=click.Path(path_type=Path))
@click.option("--robot", "urdf", required=True, type=click.Path(path_type=Path),
              help="The robot's URDF (+ sidecar): its joints, limits and fingerprint.")
@click.option("-o", "--out", "out_csv", required=True, type=click.Path(path_type=Path),
              help="Measurement CSV to write: one averaged pose per row, with its sample count and scatter.")
@click.option("--topic", default="/joint_states", show_default=True, help="The sensor_msgs/JointState topic.")
@click.option("--min-still", default=MIN_STILL_S, show_default=True, type=float, metavar="S",
              help="Dwell time: a pose is a stretch of at least S seconds with every joint still.")
@click.option("--max-speed", default=MAX_SPEED, show_default=True, type=float, metavar="RAD_S",
              help="A joint is still while its speed (over 0.2 s) is below this (rad/s; m/s for prismatic joints).")
@click.option("--map", "mapping", default=None, metavar="RECORDED=ROBOT,...",
              help="Rename recorded joints to the robot's (e.g. joint_1=leg1_q1,joint_2=leg1_q2).")
@force_option
@user_errors
def readings(bag: Path, urdf: Path, out_csv: Path, topic: str, min_still: float, max_speed: float, mapping,
             force: bool):
    """Average the still stretches of a recording into joint readings for calibrate.

    BAG is a ROS 2 bag (its folder, sqlite3 or MCAP) or a ROS 1 .bag file with the robot's
    sensor_msgs/JointState messages, recorded while it was driven through the planned poses
    (`plan-poses --trajectory`) and held still at each. Every stretch of at least --min-still
    seconds in which every joint moves slower than --max-speed becomes one pose: the mean of
    its samples, written with how many there were and their standard deviation per joint
    (`calibrate --noise from-readings` uses them). Positions are rad (m), as ROS publishes them;
    they are checked against the robot's limits like any CSV.
    """
    import warnings

    from modular_pkm.calibration.noise import median
    from modular_pkm.io.measurements import check_limits, write_measurements
    from modular_pkm.io.recording import pooled_noise, poses_from_joint_states
    from modular_pkm.io.rosbag import read_joint_states
    from modular_pkm.kinematics import load_robot
    from modular_pkm.model.readings import CalibrationWarning, check_measurements

    if not (min_still > 0 and math.isfinite(min_still)):
        raise UserError(f"--min-still {min_still}: must be a positive number of seconds")
    if not (max_speed > 0 and math.isfinite(max_speed)):
        raise UserError(f"--max-speed {max_speed}: must be a positive speed in rad/s")
    names_map = parse_map(mapping)
    with command_files(robots_in=[urdf], inputs=[bag] if bag.is_file() else [], outputs=[out_csv],
                       force=force) as out:
        robot = load_robot(urdf)
        states = read_joint_states(bag, topic)
        avg = poses_from_joint_states(states, robot.joint_names, robot.kin.revolute_mask, names_map,
                                      max_speed=max_speed, min_still=min_still)
        check_limits(states.source, robot, avg.mean)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            check_measurements(robot, avg.mean, states.source)
        samples = avg.samples.min(axis=1)
        write_measurements(out_csv, robot, avg.mean, out=out, scatter=(samples, avg.std))
    for w in caught:
        click.echo(f"modular-pkm: warning: {w.message}", err=True)
    k = len(avg.mean)
    click.echo(f"wrote {out_csv}: {k} poses x {avg.mean.shape[1]} joints, averaged from the still stretches of "
               f"{states.times.size} messages of {topic} ({states.times[-1] - states.times[0]:.1f} s)")
    click.echo(f"samples per pose {int(samples.min())}-{int(samples.max())}; scatter per joint (std) median "
               f"{median(avg.std):.3g}, max {float(avg.std.max()):.3g}; "
               f"noise of the averaged readings {pooled_noise(samples[:, None], avg.std):.3g} "
               "(calibrate --noise from-readings)")
