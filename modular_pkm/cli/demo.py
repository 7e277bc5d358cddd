"""The ``demo`` command: the seed paper's section 5 end to end (generate, simulate, calibrate, validate)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from modular_pkm.cli.conventions import command_files, user_errors
from modular_pkm.cli.summaries import calibration_summary, robot_summary
from modular_pkm.support.errors import UserError

if TYPE_CHECKING:
    from modular_pkm.model.robot import Robot


#: The files `demo` writes in its folder besides what `generate` writes there.
DEMO_FILES = ("actual.urdf", "actual.yaml", "measurements.csv", "calibration.json", "calibration.png",
              "calibrated.urdf", "calibrated.yaml")


@click.command(short_help="Run the seed paper's section 5 end to end.")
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
            sim, result = _demo_calibration(robot, out_dir, out)
    if not result.converged:       # as calibrate: the report is written, no calibrated URDF, exit 1
        click.echo("calibration did not converge; no calibrated URDF written", err=True)
        sys.exit(1)
    _demo_validation(robot, sim.readings[50:], sim.actual, result.model)

def _demo_calibration(robot: Robot, out_dir: Path, out):
    """Demo steps 2-3: the seed paper's section 5 (Table I errors, 50 poses + 10 held out),
    written into the OutputSet ``out``; ``(simulation, calibration result)``."""
    from modular_pkm.calibration import calibrate as _calibrate
    from modular_pkm.experiment.simulation import simulate as _simulate
    from modular_pkm.io.measurements import write_measurements
    from modular_pkm.model.robot import write_robot
    from modular_pkm.viz.figures import save_calibration_plot

    sim = _simulate(robot, 60, seed=0, errors="table1")
    readings = sim.readings
    write_robot(sim.actual, out_dir / "actual.urdf", note=sim.note, out=out)
    write_measurements(out_dir / "measurements.csv", robot, readings, out=out)
    click.echo(f"[2] simulated 60 poses of the Table I robot (50 to fit, 10 held out): "
               f"{out_dir / 'measurements.csv'}, truth {out_dir / 'actual.urdf'}")
    result = _calibrate(robot, readings, holdout=10)
    rep = result.report
    rep["robot"] = str(out_dir / robot.urdf_path.name)   # not the private folder it was generated in
    result.write_report(out_dir / "calibration.json", out=out)
    # the figures of `calibrate --plot`, and identified vs true: the demo knows the truth
    save_calibration_plot(rep, out_dir / "calibration.png", out=out, robot=robot, readings=readings,
                          truth=sim.actual, measurements=out_dir / "measurements.csv",
                          calibrated=result.robot if result.converged else None)
    click.echo(f"[3] calibrated ({out_dir / 'calibration.json'}, {out_dir / 'calibration.png'})")
    click.echo(calibration_summary(rep))
    if result.converged:
        result.write(out_dir / "calibrated.urdf", out=out)
    return sim, result


def _demo_validation(robot: Robot, held, actual, calibrated) -> None:
    """Demo step 4: nominal, calibrated and actual robots on the 10 held-out poses."""
    from modular_pkm.experiment.validation import validate as _validate
    from modular_pkm.model.kinematic_model import anchor_distances

    click.echo("[4] validate on the 10 held-out poses (passive joints predicted from the active ones):")
    click.echo(f"    {'model':<12s} {'passive RMS':>12s}  failed   a12 / a23 / a31 (m)")
    for name, rob in (("nominal", robot), ("calibrated", calibrated), ("actual", actual)):
        v = _validate(rob, held)
        d = " / ".join(f"{x:.6f}" for x in anchor_distances(rob))
        click.echo(f"    {name:<12s} {v.rms:12.3e}  {v.failed:6d}   {d}")
    click.echo("    (the perimeter gauge keeps the nominal size: the calibrated robot is the actual one "
               "scaled to the nominal perimeter)")
