"""Commands that make or read a robot's description: generate, configs, info, export, new."""
from __future__ import annotations

import os
from pathlib import Path

import click

from modular_pkm.cli.conventions import command_files, force_option, user_errors
from modular_pkm.cli.summaries import collision_summary, home_loads_summary, home_summary, robot_summary
from modular_pkm.support.errors import UserError


@click.command(short_help="Turn a module CONFIG (YAML) into URDF + sidecar.")
@click.argument("config", type=click.Path(path_type=Path))
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(path_type=Path),
              help="Output folder: robot.urdf, robot.yaml (sidecar), robot.urdf.xacro and the macros it "
                   "uses (urdf_modules/), a self-contained description.")
@click.option("--ros-package", "ros_package", default=None, metavar="NAME",
              help="Make OUT a ROS 2 description package NAME instead (package.xml, urdf/; "
                   "the xacro includes $(find NAME)/urdf/modules/...).")
@click.option("--force", is_flag=True, help="Overwrite files in OUT that modular-pkm did not write.")
@user_errors
def generate(config: Path, out_dir: Path, ros_package, force: bool):
    """Turn a module CONFIG (YAML) into OUT/robot.urdf plus its sidecar OUT/robot.yaml
    (legs, loops and the robot's working mode: its home pose, searched once here).

    CONFIG may also be the name of a shipped example (paper_rrrs, ...); see
    `modular-pkm configs`. OUT also gets robot.urdf.xacro with copies of the
    macros it uses, so `xacro robot.urdf.xacro` there (or in a copy of OUT)
    gives robot.urdf again; `xacro robot.urdf.xacro "$(modular-pkm check-calibration
    C.calibration.yaml --xacro-arg)"` gives the robot calibrated by
    `modular-pkm calibrate ... -o C.urdf` (xacro is given numbers, never the file).
    """
    from modular_pkm.design.generate import generate as _generate
    from modular_pkm.kinematics import load_robot

    config = resolve_config(config)
    command_files(inputs=[config])
    paths = _generate(config, out_dir, force=force, ros_package=ros_package)
    robot = load_robot(paths["urdf"])
    click.echo(f"wrote {paths['urdf']}, {paths['sidecar']}, {paths['xacro']} and {paths['macros']}/"
               + (f" (ROS 2 package {ros_package}: {paths['package']})" if ros_package else ""))
    click.echo(robot_summary(robot))
    click.echo(collision_summary(robot))


@click.command(short_help="List the shipped example configurations.")
def configs():
    """List the example configurations shipped with the package."""
    from modular_pkm.description.modules import configs_dir
    from modular_pkm.io.safe_yaml import load_yaml_file

    for p in sorted(configs_dir().glob("*.yaml")):   # its one-line description (a comment line may stop mid-sentence)
        cfg = load_yaml_file(p)
        about = cfg.get("description") if isinstance(cfg, dict) else None
        first = next((ln[2:].strip() for ln in p.read_text().splitlines() if ln.startswith("# ")), "")
        click.echo(f"{p.stem:20s} {about or first}")


@click.command(short_help="Print a robot's legs, joints, loops and collisions.")
@click.argument("urdf", type=click.Path(path_type=Path))
@user_errors
def info(urdf: Path):
    """Load URDF + its sidecar (robot.yaml beside it) and print the legs, joints and loops, at
    the home pose the efforts its own weight needs, its payload capacity at the platform
    origin and the platform speed (see `modular-pkm loads` for the workspace), and the pairs
    of bodies that collide at home."""
    from modular_pkm.kinematics import load_robot

    command_files(robots_in=[urdf])
    robot = load_robot(urdf)
    click.echo(robot_summary(robot))
    if robot.sidecar.get("working_mode") is not None:     # a found one would be a guess, not the machine's
        click.echo(home_summary(robot.kin.mode))
    click.echo(home_loads_summary(robot))
    click.echo(collision_summary(robot, every=True))


@click.command(short_help="Write URDF in another simulator's format (MJCF).")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("--mjcf", "mjcf_path", type=click.Path(path_type=Path),
              help="MuJoCo MJCF to write: the tree, one ball-joint `connect` per loop, position "
                   "actuators on the active joints, a keyframe 'home'.")
@click.option("--kp", default=None, type=float,
              help="One position-actuator stiffness for every actuator, N m/rad or N/m (default: "
                   "each from its joint's effort limit, the full effort at 1 mrad or 0.1 mm).")
@force_option
@user_errors
def export(urdf: Path, mjcf_path, kp, force: bool):
    """Write URDF (+ sidecar) in another simulator's format (so far: --mjcf for MuJoCo).

    A plain URDF import into MuJoCo loses the loop closures; this keeps them.
    Load it with `mujoco.MjModel.from_xml_path(OUT)`; `mj_resetDataKeyframe(m, d, 0)`
    puts the robot at home.
    """
    from modular_pkm.export.mjcf import export_mjcf

    if mjcf_path is None:
        raise UserError("export: give an output format, e.g. --mjcf OUT.xml")
    with command_files(robots_in=[urdf], outputs=[mjcf_path], force=force) as out:
        path, notes = export_mjcf(urdf, mjcf_path, out=out, **({} if kp is None else {"kp": kp}))
    for note in notes:
        click.echo(f"modular-pkm: note: {note}", err=True)
    click.echo(f"wrote {path} (MJCF: connect equalities for the loops, keyframe 'home')")


def resolve_config(config: Path) -> Path:
    """A path as given, or the shipped example of that name (as ``modular_pkm.generate`` takes it)."""
    from modular_pkm.description.modules import resolve_config as resolved

    return resolved(config)


@click.command("new", short_help="Write a configuration for a three-legged robot.")
@click.argument("config", type=click.Path(path_type=Path))
@click.option("--legs", "leg_type", required=True, help="The three 1-DOF joints before the spherical joint, "
              "each R or P (e.g. RRR, PRR); the first two are active, the third passive.")
@click.option("--axes", default=None, help="Joint axis directions at q = 0 in the mount frame, one letter "
              "each: x radial (inwards), y tangential, z vertical (default: the best-working "
              "arrangement of `modular-pkm enumerate` for that leg type).")
@click.option("--mount-radius", default=0.5, show_default=True, type=float, help="Leg mount circle radius (m).")
@click.option("--platform-radius", default=0.41, show_default=True, type=float,
              help="Platform anchor circle radius (m).")
@click.option("--check/--no-check", default=True, show_default=True,
              help="Build the robot (in memory) and look for its home pose.")
@click.option("--force", is_flag=True, help="Overwrite CONFIG if it exists.")
@user_errors
def new_config(config: Path, leg_type: str, axes, mount_radius: float, platform_radius: float,
               check: bool, force: bool):
    """Write a commented configuration CONFIG (.yaml) for a three-legged robot whose legs are
    of type --legs (e.g. PRR), checked by building it unless --no-check."""
    from modular_pkm.description.assembly import assembly_from_dict, robot_name_from_stem
    from modular_pkm.design import DEFAULT_AXES, LegDesign, config_text, design_config

    leg_type = leg_type.upper()
    if axes is None and leg_type not in DEFAULT_AXES:
        LegDesign(leg_type, "xyz")   # a bad leg type says so
        raise UserError(f"--legs {leg_type}: no {leg_type} design works with the default sizes; give --axes "
                        "and other radii (e.g. --axes xzy --platform-radius 0.1), see `enumerate --spec`")
    design = LegDesign(leg_type, axes or DEFAULT_AXES[leg_type])
    out = command_files(outputs=[config], force=force)
    if config.suffix.lower() not in (".yaml", ".yml"):
        raise UserError(f"{config}: a configuration is YAML; give a name ending in .yaml")
    if os.path.lexists(config) and not force:
        raise UserError(f"{config}: exists (use --force to overwrite)")
    cfg_dict = design_config(design, mount_radius, platform_radius, name=robot_name_from_stem(config.stem))
    try:        # the sizes the radii make, checked here: --no-check would check nothing
        assembly = assembly_from_dict(cfg_dict, config)
    except UserError as exc:
        raise UserError(f"--mount-radius {mount_radius:g} / --platform-radius {platform_radius:g}: {exc}") from None
    text = config_text(cfg_dict, design)
    if check:   # the robot the written CONFIG makes, built in memory; assess searches its home
        from modular_pkm.design import assess, build_tree

        verdict, _robot = assess(*build_tree(assembly), home_search={})
        if verdict["reason"]:
            raise UserError(f"{config}: design {design.name} does not work with these radii "
                            f"({verdict['reason']}); try other --axes or radii (see `modular-pkm enumerate`)")
        click.echo(f"checked: home pose found, platform at z = {verdict['home_T_BA'][2][3]:.3f} m, "
                   f"{verdict['mobility']}-DOF platform, actuation condition {verdict['actuation_condition']:.3g}")
    with out:
        out.write_text(config, text)
    click.echo(f"wrote {config} ({design.joints}S legs, axes {design.arrangement()})")
    click.echo(f"next: modular-pkm generate {config} -o DIR")
