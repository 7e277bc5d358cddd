"""``modular-pkm``: the command line. It parses arguments, calls the API and prints; no math here.

Every user mistake (missing file, bad YAML/URDF/CSV, unknown name, unreachable
pose, a bad option) is one line on stderr, ``modular-pkm: error: <file or
option>: <problem>``, and exit status 2. Every command names its inputs and
outputs up front with :func:`command_files` (an
:class:`~modular_pkm.io.outputs.OutputSet`), so no output can be an input and a
command writes all of its outputs or none.
"""
from __future__ import annotations

import functools
import math
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import click

from modular_pkm.support.errors import OutputError, UserError, one_line

if TYPE_CHECKING:
    from modular_pkm.model.robot import Robot


def user_errors(fn):
    """Turn UserError into 'modular-pkm: error: ...' and exit status 2 (no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.showwarning = functools.partial(_warning_line, warnings.showwarning)
                return fn(*args, **kwargs)
        except UserError as exc:
            click.echo(f"modular-pkm: error: {one_line(exc)}", err=True)
            sys.exit(2)
        except OSError as exc:
            # a file the system refused (disk full, read-only, ...) that no check caught: the
            # user's environment, not a bug, so one line too; without a file name it is a bug
            if exc.filename is None:
                raise
            click.echo(f"modular-pkm: error: {exc.filename}: {one_line(exc.strerror or exc)}", err=True)
            sys.exit(2)

    return wrapper


def _warning_line(show, message, category, filename, lineno, file=None, line=None):
    """A UserWarning (doubtful input, e.g. a CSV's old robot line) as one line
    ``modular-pkm: warning: ...``; any other warning as ``show`` (Python's) shows it."""
    if issubclass(category, UserWarning):
        click.echo(f"modular-pkm: warning: {one_line(message)}", err=True)
    else:
        show(message, category, filename, lineno, file, line)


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


def command_files(inputs=(), outputs=(), robots_in=(), robots_out=(), make_folders: bool = False,
                  force: bool = False):
    """Check a command's files before any work; the :class:`OutputSet` to write its outputs into.

    ``inputs``: files it reads (each must be a readable regular file);
    ``robots_in`` / ``robots_out``: URDFs read / written together with their sidecar;
    ``outputs``: files it writes. ``None`` entries are skipped. An existing output (or
    one written into the set later) is replaced only if modular-pkm wrote it, unless
    ``force`` (:func:`~modular_pkm.io.outputs.written_by_modular_pkm`). Use as
    ``with command_files(...) as out: ... out.write_text(path, text)``.
    """
    from modular_pkm.io.inputs import check_input, same_file
    from modular_pkm.io.outputs import OutputSet
    from modular_pkm.io.sidecar import sidecar_path

    ins = [p for p in inputs if p is not None]
    for p in ins:
        check_input(p)
    for p in robots_in:
        if p is not None:
            ins += [check_input(p), check_input(sidecar_path(p), missing_ok=True)]
    robots_out = [p for p in robots_out if p is not None]
    for r in robots_out:
        if sidecar_path(r) == Path(r):     # NAME.yaml's sidecar would be NAME.yaml itself
            raise OutputError(f"{r}: a URDF cannot be named {Path(r).suffix} (its sidecar "
                              f"{sidecar_path(r).name} goes beside it); give a name ending in .urdf")
    for p in outputs:
        for r in robots_out:
            if p is not None and same_file(p, sidecar_path(r)):
                raise OutputError(f"{p}: is the sidecar of the output {r} (written beside it); "
                                "give each output its own path")
    outs = [q for p in robots_out for q in (p, sidecar_path(p))] + list(outputs)
    out = OutputSet(inputs=ins, only_ours=not force)
    out.declare(*outs, make_folders=make_folders, distinct=True)
    return out


#: ``--force`` of the commands that write files (generate and demo say it of their folder).
force_option = click.option("--force", is_flag=True,
                            help="Replace output files that exist and were not written by modular-pkm.")


def require_suffix(path, option: str, suffixes: tuple[str, ...]) -> None:
    """OutputError unless ``path`` (None: skipped) ends in one of ``suffixes``: the file's name
    must say what it holds (--plot a.pdf got PNG bytes, --html-report a.png an HTML page)."""
    if path is not None and Path(path).suffix.lower() not in suffixes:
        raise OutputError(f"{path}: {option} writes {suffixes[0][1:].upper()}; "
                          f"give a name ending in {' or '.join(suffixes)}")


@click.group(cls=OneLineGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="modular-pkm")
def main():
    """Modular reconfigurable three-legged parallel robots.

    Build a robot from modules (generate), move it (simulate), calibrate it from
    joint readings (calibrate, validate), look at it (view). Units are SI (m, rad).
    """


@main.command(short_help="Turn a module CONFIG (YAML) into URDF + sidecar.")
@click.argument("config", type=click.Path(path_type=Path))
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(path_type=Path),
              help="Output folder: robot.urdf, robot.yaml (sidecar), robot.urdf.xacro and the macros it "
                   "uses (urdf_modules/), a self-contained description.")
@click.option("--ros-package", "ros_package", default=None, metavar="NAME",
              help="Make OUT a ROS 2 description package NAME instead (package.xml, urdf/, config/; "
                   "the xacro includes $(find NAME)/urdf/modules/...).")
@click.option("--force", is_flag=True, help="Overwrite files in OUT that modular-pkm did not write.")
@user_errors
def generate(config: Path, out_dir: Path, ros_package, force: bool):
    """Turn a module CONFIG (YAML) into OUT/robot.urdf plus its sidecar OUT/robot.yaml
    (legs, loops and the robot's working mode: its home pose, searched once here).

    CONFIG may also be the name of a shipped example (paper_rrrs, ...); see
    `modular-pkm configs`. OUT also gets robot.urdf.xacro with copies of the
    macros it uses, so `xacro robot.urdf.xacro` there (or in a copy of OUT)
    gives robot.urdf again; `xacro robot.urdf.xacro calibration:=C.calibration.yaml`
    gives the robot calibrated by `modular-pkm calibrate ... -o C.urdf`.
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


@main.command()
def configs():
    """List the example configurations shipped with the package."""
    from modular_pkm.description.modules import configs_dir
    from modular_pkm.io.safe_yaml import load_yaml_file

    for p in sorted(configs_dir().glob("*.yaml")):   # its one-line description (a comment line may stop mid-sentence)
        cfg = load_yaml_file(p)
        about = cfg.get("description") if isinstance(cfg, dict) else None
        first = next((ln[2:].strip() for ln in p.read_text().splitlines() if ln.startswith("# ")), "")
        click.echo(f"{p.stem:20s} {about or first}")


@main.command(short_help="Print a robot's legs, joints, loops and collisions.")
@click.argument("urdf", type=click.Path(path_type=Path))
@user_errors
def info(urdf: Path):
    """Load URDF + its sidecar (robot.yaml beside it) and print the legs, joints and loops,
    and the pairs of bodies that collide at the home pose."""
    from modular_pkm.kinematics import load_robot

    command_files(robots_in=[urdf])
    robot = load_robot(urdf)
    click.echo(robot_summary(robot))
    if robot.sidecar.get("working_mode") is not None:     # a found one would be a guess, not the machine's
        click.echo(home_summary(robot.kin.mode))
    click.echo(collision_summary(robot, every=True))


@main.command(short_help="Write URDF in another simulator's format (MJCF).")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("--mjcf", "mjcf_path", type=click.Path(path_type=Path),
              help="MuJoCo MJCF to write: the tree, one ball-joint `connect` per loop, position "
                   "actuators on the active joints, a keyframe 'home'.")
@click.option("--kp", default=None, type=float,
              help="Position-actuator stiffness, N m/rad or N/m (default 20000).")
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
    """A path as given, or the shipped example of that name."""
    from modular_pkm.description.modules import configs_dir

    if config.exists() or config.suffix:
        return config
    shipped = configs_dir() / f"{config}.yaml"
    if not shipped.exists():    # a typo of a shipped name would only say "file not found"
        names = ", ".join(sorted(p.stem for p in configs_dir().glob("*.yaml")))
        raise UserError(f"{config}: no such file, nor a shipped example ({names}; see `modular-pkm configs`)")
    return shipped


def robot_summary(robot: Robot) -> str:
    """A few lines on a loaded robot: legs, joints, loops, anchor distances."""
    from modular_pkm.model.kinematic_model import anchor_distances

    lines = [f"robot '{robot.name}': {len(robot.legs)} legs, {robot.model.nq} Pinocchio q entries, "
             f"{len(robot.constraint_models)} point closures"]
    for leg in robot.legs:
        kinds = "".join("P" if t == "prismatic" else "R" for t in leg.chain.joint_types) + "S"
        joints = ", ".join(f"{j}{'*' if a else ''}" for j, a in zip(leg.joint_names, leg.active))
        lines.append(f"  {leg.name} ({kinds}): {joints}  end {leg.end_link} <-> {leg.anchor_link}")
    d = anchor_distances(robot)
    lines.append("  anchor distances: " + ", ".join(f"{x:.6f} m" for x in d) + "   (* = active)")
    return "\n".join(lines)


def home_summary(mode) -> str:
    """One line on a working mode's home pose: platform position (mm) and yaw (deg)."""
    from modular_pkm.io.urdf import origin_to_xyz_rpy

    xyz, rpy = origin_to_xyz_rpy(mode.home_T_BA)
    return (f"  home (sidecar working_mode): platform at x {xyz[0] * 1e3:.1f}, y {xyz[1] * 1e3:.1f}, "
            f"z {xyz[2] * 1e3:.1f} mm, yaw {math.degrees(rpy[2]):.2f} deg; branches "
            + " ".join(f"{b:+d}" for b in mode.branches))


def collision_summary(robot, every: bool = False) -> str:
    """One line (or one per pair with ``every``) on self-collisions at the home pose."""
    from modular_pkm.model.collisions import collision_model, home_collisions

    try:
        hits = home_collisions(robot)
    except UserError as exc:
        return f"  collisions: not checked ({str(exc).split(': ', 1)[-1]})"
    n = collision_model(robot).n_pairs
    if not hits:
        return f"  collisions at home: none ({n} pairs of bodies checked)"
    head = f"  collisions at home: {len(hits)} of {n} checked pairs overlap"
    if every:
        return "\n".join([head + ":"] + [f"    {a} / {b}: {-d * 1000:.1f} mm deep" for a, b, d in hits])
    from modular_pkm.model.collisions import format_pairs

    return f"{head}: {format_pairs(hits, limit=4)} (`modular-pkm info` lists all)"


#: The files `demo` writes in its folder besides what `generate` writes there.
DEMO_FILES = ("actual.urdf", "actual.yaml", "measurements.csv", "calibration.json", "calibration.png",
              "calibrated.urdf", "calibrated.yaml")


@main.command(short_help="Run the seed paper's section 5 end to end.")
@click.option("-o", "--out", "out_dir", default="modular-pkm-demo", show_default=True,
              type=click.Path(path_type=Path), help="Folder for the demo's files.")
@click.option("--force", is_flag=True, help="Overwrite files in OUT that modular-pkm did not write.")
@user_errors
def demo(out_dir: Path, force: bool):
    """The seed paper's section 5 end to end: generate, simulate, calibrate, validate.

    Generates the RRRS robot, simulates 60 poses of it with the Table I errors,
    calibrates on 50 and predicts the passive joints of the other 10. As
    `generate`, it never overwrites a file in OUT that it did not write (unless
    --force); all of its files are written at the end, or none.
    """
    import tempfile

    from modular_pkm.description.modules import configs_dir
    from modular_pkm.design.generate import generate as _generate
    from modular_pkm.io.inputs import read_bytes
    from modular_pkm.kinematics import load_robot

    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"{out_dir}: is not a folder")
    with tempfile.TemporaryDirectory(prefix="modular-pkm-demo-") as tmp:
        # generate in private first: the robot's files join the demo's other outputs in one set
        paths = _generate(configs_dir() / "paper_rrrs.yaml", Path(tmp))
        generated = {p.relative_to(tmp): read_bytes(p) for p in sorted(Path(tmp).rglob("*")) if p.is_file()}
        targets: dict[Path, bytes | None] = {out_dir / rel: data for rel, data in generated.items()}
        for name in DEMO_FILES:
            targets.setdefault(out_dir / name, None)
        with command_files(outputs=list(targets), make_folders=True, force=force) as out:
            for p, data in targets.items():
                if data is not None:
                    out.write_bytes(p, data)
            robot = load_robot(paths["urdf"])
            click.echo(f"[1] generated {out_dir / paths['urdf'].name} (+ {paths['sidecar'].name})")
            click.echo(robot_summary(robot))
            # --- demo steps added by later features go below this line ---
            readings, info, result = _demo_calibration(robot, out_dir, out)
    if not result.converged:       # as calibrate: the report is written, no calibrated URDF, exit 1
        click.echo("calibration did not converge; no calibrated URDF written", err=True)
        sys.exit(1)
    _demo_validation(robot, readings[50:], info["actual"], result.model)


@main.command(short_help="Show URDF in meshcat (served, or as a page).")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("--poses", type=click.Path(path_type=Path),
              help="Measurement CSV (header: joint names): animate the forward displacement of its poses.")
@click.option("--compare", type=click.Path(path_type=Path),
              help="A second URDF of the same robot (e.g. calibrated), overlaid as a translucent ghost.")
@click.option("--html", type=click.Path(path_type=Path),
              help="Write a self-contained page (opens offline) instead of serving.")
@click.option("--open", "open_browser", is_flag=True, help="Open the page or the served URL in a browser.")
@click.option("--wait/--no-wait", default=None,
              help="Serve until Ctrl-C (default: when run from a terminal; otherwise write a page and exit).")
@click.option("--magnify", type=click.FloatRange(min=0, min_open=True), default=None, metavar="K",
              help="Draw the leg-end discrepancy segments K times their length (default: a 1-2-5 factor "
                   "that makes the largest about 15 % of the robot's size).")
@click.option("--speed", type=click.FloatRange(min=0, min_open=True), default=2.0, show_default=True,
              help="Playback speed of --poses in poses per second (the page has a speed control too).")
@click.option("--frames", is_flag=True, help="Show the legs' local POE joint frames (a toggle in the page).")
@force_option
@user_errors
def view(urdf: Path, poses, compare, html, open_browser: bool, wait, magnify, speed, frames, force: bool):
    """Show URDF (+ sidecar) in meshcat: modules, platform, spherical joints, loops.

    Without --html it serves meshcat on localhost, prints the URL and keeps
    serving until Ctrl-C. Run without a terminal (a script, CI) it writes the
    page to a temp file instead and says where, rather than block.
    """
    from modular_pkm.viz.scene import default_html_path, show

    if wait is None:
        wait = sys.stdin.isatty() and sys.stdout.isatty()
    serve = html is None and wait
    # the page is view's only output: checked here, written atomically by show()
    command_files(inputs=[poses], robots_in=[urdf, compare], outputs=[html], force=force)
    require_suffix(html, "--html", (".html", ".htm"))
    shown = show(urdf, poses=poses, compare=compare, html=html, open_browser=open_browser,
                 serve=serve, echo=click.echo, magnify=magnify, speed=speed, frames=frames)
    if not serve and html is None and shown.html_path is None:
        # a fresh private folder, never a path built from names in the robot's files
        path = shown.write_html(default_html_path())
        click.echo(f"not serving (no terminal; --wait to serve): wrote {path}")
    if serve:
        click.echo(f"meshcat: {shown.url}  (Ctrl-C to stop)")
        try:
            shown.wait()
        finally:
            shown.close()
        click.echo("stopped")


@main.command(short_help="Simulate joint readings of an actual robot.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("--poses", "n_poses", default=50, show_default=True, type=int, help="Number of poses.")
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed (poses, noise, signs).")
@click.option("--noise", default=0.0, show_default=True, type=float,
              help="Encoder noise sigma on every joint (rad, or m for prismatic joints).")
@click.option("--errors", default="table1", show_default=True,
              type=click.Choice(["table1", "random", "none"]), help="Kinematic errors of the actual robot.")
@click.option("-o", "--out", "out_csv", required=True, type=click.Path(path_type=Path),
              help="Measurement CSV to write (header = joint names).")
@click.option("--truth", "truth", default=None, type=click.Path(path_type=Path),
              help="Write the actual robot here as URDF + sidecar.")
@force_option
@user_errors
def simulate(urdf: Path, n_poses: int, seed: int, noise: float, errors: str, out_csv: Path, truth, force: bool):
    """Simulate joint readings of an "actual" URDF robot (seed paper, section 5).

    The actual robot is URDF with kinematic errors (--errors: the paper's Table I, the same
    sizes with random signs, or none). For N reachable, collision-free platform poses around home,
    the active joints come from the nominal URDF's IK and the passive ones from the actual
    robot's forward displacement, plus encoder noise: what calibrate and validate read.
    """
    from modular_pkm.experiment.simulation import simulate as _simulate
    from modular_pkm.io.measurements import write_measurements
    from modular_pkm.io.sidecar import sidecar_path
    from modular_pkm.kinematics import load_robot

    if n_poses < 1:
        raise UserError(f"--poses: must be at least 1, got {n_poses}")
    if noise < 0 or not math.isfinite(noise):
        raise UserError(f"--noise: must be a finite number >= 0, got {noise}")
    with command_files(robots_in=[urdf], outputs=[out_csv], robots_out=[truth], force=force) as out:
        robot = load_robot(urdf)
        readings, info = _simulate(robot, n_poses, seed=seed, noise=noise, errors=errors,
                                   truth_path=truth, out=out)
        write_measurements(out_csv, robot, readings, out=out)
    click.echo(f"wrote {out_csv}: {readings.shape[0]} poses x {readings.shape[1]} joints "
               f"({', '.join(robot.joint_names)})")
    click.echo(f"errors={errors}, seed={seed}, noise={noise:g}; {info['resampled']} poses resampled")
    if info["truth"] is not None:
        click.echo(f"actual robot: {info['truth']} (+ {sidecar_path(info['truth']).name})")
    click.echo(f"RMS nominal-IK vs actual passive joints: {info['passive_rms']:.6g} rad")


@main.command(short_help="Calibrate URDF from a CSV of joint readings.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.argument("measurements", type=click.Path(path_type=Path))
@click.option("-o", "--out", "out_urdf", required=True, type=click.Path(path_type=Path),
              help="Calibrated URDF to write (its sidecar goes beside it).")
@click.option("--report", "report_path", required=True, type=click.Path(path_type=Path),
              help="JSON report to write (also when the calibration does not converge).")
@click.option("--plot", "plot_path", default=None, type=click.Path(path_type=Path),
              help="PNG: RMS per iteration (the paper's Fig. 9), per-pose errors before/after, the singular "
                   "values with the rank cut-off and a leg-end error map.")
@click.option("--html-report", "html_report", default=None, type=click.Path(path_type=Path),
              help="One self-contained HTML page: summary, tables, figures, identifiability, corrections, "
                   "per-pose errors and the 3-D scene of nominal vs calibrated.")
@click.option("--known-distance", "known", multiple=True, metavar="NAME=M",
              help="A measured anchor distance in m (a12, a23 or a31; repeatable). Pins the scale; "
                   "default: the nominal perimeter a12+a23+a31.")
@click.option("--holdout", default=0, show_default=True, type=int,
              help="Leave the last K poses out of the fit and predict their passive joints.")
@click.option("--max-iter", default=30, show_default=True, type=int, help="Maximum iterations.")
@click.option("--noise", default=None, type=float, metavar="SIGMA",
              help="Joint-reading noise (std, rad; m for prismatic joints). Default: estimated from the "
                   "residual. Given, the residual is tested against it (chi-square).")
@click.option("--prior", default="catalogue", show_default=True, type=click.Choice(["catalogue", "none"]),
              help="catalogue: MAP fit with the modules' assembly tolerances (catalogue.yaml) as prior and "
                   "noise-whitened poses; none: the paper's plain least squares (section 4.4).")
@click.option("--robust", default="cauchy", show_default=True, type=click.Choice(["cauchy", "huber", "none"]),
              help="Robust loss against gross reading errors (flagged poses are named in the report).")
@force_option
@user_errors
def calibrate(urdf: Path, measurements: Path, out_urdf: Path, report_path: Path, plot_path, html_report, known,
              holdout: int, max_iter: int, noise, prior: str, robust: str, force: bool):
    """Calibrate URDF from joint readings (MEASUREMENTS: CSV, header = joint names, rad/m).

    Leg-end distance errors, seed paper section 4. Writes OUT (+ sidecar) with only
    the affected joint origins changed, OUT's .calibration.yaml (those origins, for
    `xacro robot.urdf.xacro calibration:=FILE`) and the JSON report. By default an
    errors-in-variables MAP fit (noise-whitened poses, the catalogue's assembly
    tolerances as prior, a robust loss); --prior none is the paper's plain method.
    Exit status 1 (report written, no URDF) if the iteration does not converge or the
    result fails a trust check (collapsed rank, leg ends that stop moving, a residual
    unlike the noise, corrections beyond the tolerances, mostly outliers).
    """
    import warnings

    from modular_pkm.calibration import CalibrationWarning
    from modular_pkm.calibration import calibrate as _calibrate
    from modular_pkm.io.calibration_yaml import calibration_path, calibration_yaml, changed_joint_origins
    from modular_pkm.io.measurements import read_measurements
    from modular_pkm.io.sidecar import sidecar_path
    from modular_pkm.kinematics import load_robot
    from modular_pkm.model.robot import written_urdf_bytes

    if max_iter < 1:
        raise UserError(f"--max-iter: must be at least 1, got {max_iter}")
    if holdout < 0:
        raise UserError(f"--holdout: must be 0 or more, got {holdout}")
    known_distances = _parse_known(known)
    # report, plot, HTML page and URDF + sidecar are one set: all of them are written or none
    with command_files(robots_in=[urdf], inputs=[measurements], robots_out=[out_urdf], force=force,
                       outputs=[report_path, plot_path, html_report]) as out:
        out.declare(calibration_path(out_urdf), distinct=True)      # checked now, not after the fit
        require_suffix(plot_path, "--plot", (".png",))
        require_suffix(html_report, "--html-report", (".html", ".htm"))
        robot = load_robot(urdf)
        readings = read_measurements(measurements, robot, measured=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            if holdout >= len(readings):    # (calibrate()'s own check names its parameter, not the option)
                raise UserError(f"--holdout {holdout}: leaves no pose to fit; {measurements} has {len(readings)} "
                                f"poses, hold out at most {len(readings) - 1}")
            result = _calibrate(robot, readings, known_distances=known_distances, holdout=holdout,
                                max_iter=max_iter, label=str(measurements), noise=noise, prior=prior,
                                robust=robust)
        for w in caught:
            click.echo(f"modular-pkm: warning: {w.message}", err=True)
        rep = result.report
        result.write_report(report_path, out=out)
        if plot_path:
            from modular_pkm.viz.figures import save_calibration_plot  # matplotlib: only for --plot

            save_calibration_plot(rep, plot_path, out=out, robot=robot, readings=readings,
                                  measurements=measurements, calibrated=result.robot if result.converged else None)
        if html_report:
            from modular_pkm.viz.report_html import calibration_report_html

            out.write_text(html_report, calibration_report_html(result, robot, readings, measurements=measurements,
                                                                calibrated_label=out_urdf))
        if result.converged:
            result.write(out_urdf, out=out, measurements=measurements)
            # the corrected joint origins for `xacro robot.urdf.xacro calibration:=FILE`, in the same set
            out.write_text(calibration_path(out_urdf), calibration_yaml(
                robot.name, changed_joint_origins(robot.urdf_bytes, written_urdf_bytes(result.robot)),
                {"nominal": Path(urdf).name, "calibrated": Path(out_urdf).name, "measurements": measurements,
                 "poses": rep["n_poses_fit"]}))
    click.echo(calibration_summary(rep))
    if not result.converged:
        more = ", the --max-iter limit" if rep["reason"].startswith("no convergence in") else ""
        click.echo(f"not converged ({rep['reason']}{more}): wrote {report_path} only, no URDF", err=True)
        sys.exit(1)
    click.echo(f"wrote {out_urdf} (+ {sidecar_path(out_urdf).name}, {calibration_path(out_urdf).name}), "
               f"{report_path}" + (f", {plot_path}" if plot_path else "") + (f", {html_report}" if html_report else ""))


@main.command(short_help="Compare a model's passive joints with readings.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.argument("measurements", type=click.Path(path_type=Path))
@user_errors
def validate(urdf: Path, measurements: Path):
    """Predict each pose's passive joints from its active ones (forward displacement of URDF)
    and compare with MEASUREMENTS: a gauge-free measure of how good a model is.

    Each pose is predicted on its own, from the robot's working mode (its sidecar's
    working_mode, or the one found for the model): a one-pose file works."""
    from modular_pkm.experiment.validation import validate as _validate
    from modular_pkm.io.measurements import read_measurements
    from modular_pkm.kinematics import load_robot

    command_files(robots_in=[urdf], inputs=[measurements])
    robot = load_robot(urdf)
    out = _validate(robot, read_measurements(measurements, robot, measured=True), label=str(measurements))
    if out["failed"] == out["n_poses"]:     # an unreachable pose is a user mistake (README): exit 2
        raise UserError(f"{measurements}: none of its {out['n_poses']} poses can be reached by the "
                        f"forward displacement of {urdf} (another robot's readings, or wrong units?)")
    by = ", ".join(f"{v:.3e} {u}" for u, v in out["rms_by_type"].items())
    click.echo(f"{urdf}: {out['n_poses']} poses, passive-joint RMS {by}; "
               f"{out['failed']} of {out['n_poses']} poses failed in the forward displacement")


@main.command("plan-poses", short_help="Choose N calibration poses by optimal design.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("-n", "n_poses", default=50, show_default=True, type=int, help="Number of poses to plan.")
@click.option("-o", "--out", "out_csv", required=True, type=click.Path(path_type=Path),
              help="Measurement CSV to write: active joints to command, passive joints the model expects.")
@click.option("--candidates", default=5000, show_default=True, type=int,
              help="Reachable, collision-free candidate poses to choose from (random platform poses around home).")
@click.option("--criterion", default="I", show_default=True, type=click.Choice(["I", "D", "O1", "cond"]),
              help="I: mean predicted variance of the passive joints over the candidates (what a "
                   "held-out check measures); D: log det of the information; O1: observability index "
                   "(same poses as D); cond: condition number of the identification matrix.")
@click.option("--noise", default=1e-4, show_default=True, type=float,
              help="Reading noise (rad) for the predicted parameter standard deviations.")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the candidate poses.")
@force_option
@user_errors
def plan_poses(urdf: Path, n_poses: int, out_csv: Path, candidates: int, criterion: str, noise: float, seed: int,
               force: bool):
    """Choose N calibration poses of URDF by optimal design (greedy exchange on the noise-whitened,
    gauge-fixed identification matrix). Candidates are reachable (every leg's IK within its
    limits, away from singularities) and collision-free (the robot's collision geometry)."""
    import numpy as np

    from modular_pkm.calibration.error_model import ParameterLayout
    from modular_pkm.calibration.planning import plan_poses as _plan
    from modular_pkm.io.measurements import write_measurements
    from modular_pkm.kinematics import load_robot

    if not (noise > 0):
        raise UserError(f"--noise {noise}: must be a positive reading noise in rad")
    with command_files(robots_in=[urdf], outputs=[out_csv], force=force) as out:
        robot = load_robot(urdf)
        plan = _plan(robot, n=n_poses, candidates=candidates, criterion=criterion, sigma=noise, seed=seed)
        write_measurements(out_csv, robot, plan.joints, out=out, planned=True)
    layout = ParameterLayout(tuple(leg.n for leg in robot.legs))
    rot = layout.rotation_mask()
    std = plan.predicted_std
    live = std > 0
    click.echo(f"wrote {out_csv}: {n_poses} poses chosen from {candidates} reachable, collision-free candidates "
               f"by criterion {criterion} ({plan.exchanges} exchanges, rank {plan.rank})")
    click.echo(_criterion_line(criterion, plan.value, plan.random_value, n_poses))
    click.echo(f"predicted parameter std at noise {noise:g}: translations median "
               f"{np.median(std[live & ~rot]) * 1e3:.3g} mm, max {np.max(std[live & ~rot]) * 1e3:.3g} mm; "
               f"rotations median {np.median(std[live & rot]):.3g} rad, max {np.max(std[live & rot]):.3g} rad "
               "(identifiable subspace)")
    click.echo(f"predicted passive-joint RMS error of the calibrated model over the candidate region: "
               f"{plan.predicted_passive_rms:.3g} rad = {plan.predicted_passive_rms / noise:.3g} x the noise "
               f"({n_poses} random candidates: {plan.random_passive_rms:.3g} rad)")


def _criterion_line(criterion: str, value: float, random_value: float, n: int) -> str:
    """plan-poses' criterion in words, with its figure for as many random candidates
    (calibration/planning.py: I = -tr(M^-1 Q), D = log det M, O1 = its log, cond = -log(s_1/s_r))."""
    import math

    def fig(v, f):
        return "singular" if not math.isfinite(v) else f"{f(v):.4g}"

    what = {
        "I": ("the passive joints' predicted variance (sum over the joints, mean over the candidates) "
              "in units of the reading noise's sigma^2", lambda v: -v, " sigma^2", "smaller is better"),
        "D": ("log det of the information matrix (noise-whitened, identifiable subspace)", lambda v: v, "",
              "larger is better"),
        "O1": ("observability index (s_1...s_r)^(1/r)/sqrt(m) of the noise-whitened identification matrix",
               math.exp, "", "larger is better"),
        "cond": ("condition number s_1/s_r of the noise-whitened identification matrix", lambda v: math.exp(-v),
                 "", "smaller is better"),
    }[criterion]
    text, f, unit, better = what
    return (f"criterion {criterion}: {text}: {fig(value, f)}{unit} ({n} random candidates: "
            f"{fig(random_value, f)}{unit}; {better})")


def _parse_known(items) -> dict:
    """('a12=0.710', ...) -> {'a12': 0.71}: names and ranges checked here too, so that the
    message names the option (calibrate()'s own checks name its known_distances)."""
    from modular_pkm.calibration.procedure import KNOWN_DISTANCE_RANGE_M
    from modular_pkm.model.kinematic_model import anchor_pair_names

    names, (lo, hi) = anchor_pair_names(3), KNOWN_DISTANCE_RANGE_M      # calibration needs three legs
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            v = float(value)
        except ValueError:
            v = None
        if not sep or v is None:
            raise UserError(f"--known-distance {item!r}: expected NAME=METRES, e.g. a12=0.710")
        if name.strip() in out:
            raise UserError(f"--known-distance {item!r}: {name.strip()} given twice")
        if name.strip() not in names:
            raise UserError(f"--known-distance {item!r}: unknown anchor distance {name.strip()!r}; "
                            f"use one of {', '.join(names)}")
        if not (math.isfinite(v) and lo <= v <= hi):
            raise UserError(f"--known-distance {item!r}: must be a length between {lo:g} m and {hi:g} m")
        out[name.strip()] = v
    return out


def calibration_summary(rep: dict) -> str:
    """A few lines on a calibration report: RMS per iteration, rank, gauge, distances."""
    lines = ["iteration  RMS leg-end distance error (eq. 31)"]
    lines += [f"  {k:3d}      {v:.3e} m" for k, v in enumerate(rep["rms_history_m"])]
    lines.append(f"converged: {rep['converged']} ({rep['reason']}), {rep['iterations']} iterations")
    lines.append(f"rank {rep['rank']} of {rep['n_parameters']} (nominal model: {rep['rank_initial']}; "
                 f"tolerance {rep['rank_tolerance']['relative']:g} s_max), condition number "
                 f"{rep['condition_number']:.3g}, observability O1 {rep['observability_index']:.3g}")
    lines.append(rep["gauge"]["text"])
    lines.append("leg-end distances: " + ", ".join(
        f"{k} {v:.9f} m ({v - rep['nominal_leg_end_distances_m'][k]:+.2e})"
        for k, v in rep["leg_end_distances_m"].items()))
    u = rep.get("uncertainty")
    if u:
        # the distance std, not the leg-end position std: distances fix no position (the gauge's
        # directions keep the prior's tolerance there), so the position figure reads as an error
        # the calibration does not have; it stays in the JSON report with its note
        lines.append(f"{rep['estimator']['kind']} fit; reading noise {u['sigma']:.3g} ({u['sigma_source']}); "
                     "predicted leg-end distance std " + ", ".join(
                         f"{k} {v * 1e3:.3g}" for k, v in u["distance_std_m"].items()) + " mm")
    if rep.get("outliers", {}).get("flagged_poses"):
        lines.append("suspect poses (residual beyond {:.1f} sigma): {}".format(
            rep["outliers"]["threshold_sigmas"], ", ".join(map(str, rep["outliers"]["flagged_poses"]))))
    for c in rep.get("trust_checks", []):
        if not c["ok"]:
            lines.append(f"FAILED check {c['check']}: {c['text']}")
    h = rep.get("heldout_passive_rms_rad")
    if h:
        lines.append(f"held-out {h['n_poses']} poses, passive RMS: nominal {h['before']:.3e} {h['unit']} "
                     f"({h['failed_before']} failed), calibrated {h['after']:.3e} {h['unit']} "
                     f"({h['failed_after']} failed)")
    return "\n".join(lines)


def _demo_calibration(robot: Robot, out_dir: Path, out):
    """Demo steps 2-3: the seed paper's section 5 (Table I errors, 50 poses + 10 held out),
    written into the OutputSet ``out``; ``(readings, simulation info, calibration result)``."""
    from modular_pkm.calibration import calibrate as _calibrate
    from modular_pkm.experiment.simulation import simulate as _simulate
    from modular_pkm.io.measurements import write_measurements
    from modular_pkm.viz.figures import save_calibration_plot

    readings, info = _simulate(robot, 60, seed=0, errors="table1", truth_path=out_dir / "actual.urdf", out=out)
    write_measurements(out_dir / "measurements.csv", robot, readings, out=out)
    click.echo(f"[2] simulated 60 poses of the Table I robot (50 to fit, 10 held out): "
               f"{out_dir / 'measurements.csv'}, truth {out_dir / 'actual.urdf'}")
    result = _calibrate(robot, readings, holdout=10)
    rep = result.report
    rep["robot"] = str(out_dir / robot.urdf_path.name)   # not the private folder it was generated in
    result.write_report(out_dir / "calibration.json", out=out)
    # the figures of `calibrate --plot`, and identified vs true: the demo knows the truth
    save_calibration_plot(rep, out_dir / "calibration.png", out=out, robot=robot, readings=readings,
                          truth=info["actual"], measurements=out_dir / "measurements.csv",
                          calibrated=result.robot if result.converged else None)
    click.echo(f"[3] calibrated ({out_dir / 'calibration.json'}, {out_dir / 'calibration.png'})")
    click.echo(calibration_summary(rep))
    if result.converged:
        result.write(out_dir / "calibrated.urdf", out=out)
    return readings, info, result


def _demo_validation(robot: Robot, held, actual, calibrated) -> None:
    """Demo step 4: nominal, calibrated and actual robots on the 10 held-out poses."""
    from modular_pkm.experiment.validation import validate as _validate
    from modular_pkm.model.kinematic_model import anchor_distances

    click.echo("[4] validate on the 10 held-out poses (passive joints predicted from the active ones):")
    click.echo(f"    {'model':<12s} {'passive RMS':>12s}  failed   a12 / a23 / a31 (m)")
    for name, rob in (("nominal", robot), ("calibrated", calibrated), ("actual", actual)):
        v = _validate(rob, held)
        d = " / ".join(f"{x:.6f}" for x in anchor_distances(rob))
        click.echo(f"    {name:<12s} {v['rms']:12.3e}  {v['failed']:6d}   {d}")
    click.echo("    (the perimeter gauge keeps the nominal size: the calibrated robot is the actual one "
               "scaled to the nominal perimeter)")


@main.command("new", short_help="Write a configuration for a three-legged robot.")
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
              help="Generate the robot in a temporary folder and look for its home pose.")
@click.option("--force", is_flag=True, help="Overwrite CONFIG if it exists.")
@user_errors
def new_config(config: Path, leg_type: str, axes, mount_radius: float, platform_radius: float,
               check: bool, force: bool):
    """Write a commented configuration CONFIG (.yaml) for a three-legged robot whose legs are
    of type --legs (e.g. PRR), checked by generating it unless --no-check."""
    import tempfile

    from modular_pkm.description.assembly import assembly_from_dict, robot_name_from_stem
    from modular_pkm.design.space import DEFAULT_AXES, LegDesign, config_text, design_config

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
    try:        # the sizes the radii make, checked here: --check would name its temp copy, --no-check nothing
        assembly_from_dict(cfg_dict, config)
    except UserError as exc:
        raise UserError(f"--mount-radius {mount_radius:g} / --platform-radius {platform_radius:g}: {exc}") from None
    text = config_text(cfg_dict, design)
    if check:
        from modular_pkm.design.generate import generate as _generate
        from modular_pkm.design.space import assess
        from modular_pkm.model.robot import read_tree

        with tempfile.TemporaryDirectory(prefix="modular-pkm-new-") as tmp:
            cfg = Path(tmp) / config.name
            cfg.write_text(text)
            tree, legs, _ = read_tree(_generate(cfg, Path(tmp) / "robot", find_home=False)["urdf"])  # assess searches
            verdict, _robot = assess(tree, legs, home_search={})
        if verdict["reason"]:
            raise UserError(f"{config}: design {design.name} does not work with these radii "
                            f"({verdict['reason']}); try other --axes or radii (see `modular-pkm enumerate`)")
        click.echo(f"checked: home pose found, platform at z = {verdict['home_T_BA'][2][3]:.3f} m, "
                   f"{verdict['mobility']}-DOF platform, actuation condition {verdict['actuation_condition']:.3g}")
    with out:
        out.write_text(config, text)
    click.echo(f"wrote {config} ({design.joints}S legs, axes {design.arrangement()})")
    click.echo(f"next: modular-pkm generate {config} -o DIR")


@main.command("enumerate", short_help="Tabulate which symmetric leg designs work.")
@click.option("--catalogue", type=click.Path(path_type=Path), default=None,
              help="Module catalogue to build from (default: the shipped urdf_modules/catalogue.yaml).")
@click.option("--joints", default="RP", show_default=True,
              help="Joint kinds to combine: R, P or RP (only those the catalogue has).")
@click.option("--spec", "spec_path", type=click.Path(path_type=Path), default=None,
              help="Design-space spec (YAML): leg types, axes, link lengths, stroke, mount/platform radii "
              "and rotary cube models as lists or {min, max, n} ranges; every combination is built.")
@click.option("-o", "--out", "out", type=click.Path(path_type=Path), default=None,
              help="Write the table to TABLE.md (Markdown), TABLE.csv or TABLE.json (rows with each "
              "working design's home pose); default: print it.")
@click.option("--jobs", default=1, show_default=True, type=int,
              help="Worker processes: more than 1 runs the uncached designs on a Dask LocalCluster "
              "of that many workers (needs modular-pkm[dask]).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run the uncached designs on the Dask cluster at ADDRESS (e.g. tcp://host:8786).")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress on stderr: a bar on a terminal, a log line every 10 s otherwise.")
@click.option("--cache", "cache_dir", type=click.Path(path_type=Path), default=None,
              help="Cache folder for the per-design results (default: ~/.cache/modular-pkm/enumerate).")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the sampled poses.")
@force_option
@user_errors
def enumerate_cmd(catalogue, joints: str, spec_path, out, jobs: int, scheduler, progress: bool, cache_dir,
                  seed: int, force: bool):
    """Build every symmetric leg design the catalogue allows and tabulate which work.

    For each design (three identical legs; joint types x axis arrangements) it
    reports whether it assembles (a home pose within joint limits), the platform
    mobility at home (6 expected), the actuation condition number, a workspace
    estimate and the calibration identifiability (rank of the identification
    matrix over 50 generic poses, parameters, condition number, scale observable).
    Results are cached per design; cached designs are never sent to a worker.
    """
    import tempfile

    from modular_pkm.description.modules import library_with_catalogue, load_catalogue
    from modular_pkm.design.space import (
        all_designs,
        catalogue_joint_letters,
        check_jobs,
        design_space,
        enumerate_designs,
        format_table,
        load_spec,
        table_json,
        works,
    )

    if out is not None and out.suffix not in (".md", ".csv", ".json"):
        raise UserError(f"{out}: the table must be .md, .csv or .json")
    files = command_files(inputs=[catalogue, spec_path], outputs=[out], force=force)
    if cache_dir is not None and os.path.exists(cache_dir) and not os.path.isdir(cache_dir):
        raise UserError(f"{cache_dir}: is not a folder (--cache takes the cache folder)")
    check_jobs(jobs)
    cores = os.cpu_count() or 1
    if jobs > cores and scheduler is None:     # a local cluster: more workers than cores only thrash
        click.echo(f"modular-pkm: warning: --jobs {jobs}: this machine has {cores} cores; using {cores}",
                   err=True)
        jobs = cores
    spec = load_spec(spec_path) if spec_path is not None else None
    with tempfile.TemporaryDirectory(prefix="modular-pkm-lib-") as tmp:
        library = library_with_catalogue(catalogue, Path(tmp)) if catalogue else None
        allowed = catalogue_joint_letters(load_catalogue(str(catalogue) if catalogue else None))
        letters = "".join(sorted(set(joints.upper()) & set(allowed)))
        if not letters:
            raise UserError(f"--joints {joints}: the catalogue only builds {allowed or 'no'} joints")
        if spec is None:
            designs = all_designs(letters)
            click.echo(f"{len(designs)} designs ({', '.join(sorted({d.joints for d in designs}))} x 27 axis "
                       "arrangements)", err=True)
        else:
            designs = design_space(spec, letters)
            if not designs:
                raise UserError(f"{spec_path}: no design left (joint types vs --joints {joints} and the catalogue)")
            click.echo(f"{len(designs)} designs from {spec_path}", err=True)
        rows = enumerate_designs(designs, cache_dir=cache_dir, seed=seed, jobs=jobs, scheduler=scheduler,
                                 progress=progress, library=library)
    fmt = out.suffix[1:] if out is not None else "md"
    table = table_json(rows) if fmt == "json" else format_table(rows, fmt)
    if out is None:
        click.echo(table, nl=False)
    else:
        with files:
            files.write_text(out, table)
        click.echo(f"wrote {out}")
    n_ok = sum(works(r) for r in rows)
    click.echo(f"{n_ok} of {len(rows)} designs work (assemble, 6-DOF platform, finite condition)", err=True)


if __name__ == "__main__":  # pragma: no cover
    main()
