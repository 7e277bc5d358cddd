"""Commands of the calibration workflow: simulate, calibrate, validate, plan-poses."""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional

import click

from modular_pkm.cli.conventions import command_files, force_option, require_suffix, user_errors
from modular_pkm.cli.summaries import calibration_summary, interval_lines, plan_summary, tool_summary
from modular_pkm.support.errors import UserError


@click.command(short_help="Simulate joint readings of an actual robot.")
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
@click.option("--tracker", "tracker_csv", default=None, type=click.Path(path_type=Path),
              help="Also write what a tracker in its own world frame reads of a target on the actual platform "
                   "(CSV: pose,x,y,z[,rx,ry,rz]; the world -> base transform and the tool are drawn from --seed "
                   "and recorded in --truth).")
@click.option("--tracker-noise", default=0.0, show_default=True, type=float, metavar="SIGMA_M",
              help="Tracker noise sigma on each coordinate (m); a frame target's orientation gets SIGMA_M / 0.1 m rad.")
@click.option("--tracker-kind", default="point", show_default=True, type=click.Choice(["point", "pose"]),
              help="point: a reflector's position (3 values); pose: a target frame (position + rotation vector).")
@click.option("--tracker-poses", default=None, type=int, metavar="N",
              help="The tracker measures N of the poses (chosen at random); default: all.")
@force_option
@user_errors
def simulate(urdf: Path, n_poses: int, seed: int, noise: float, errors: str, out_csv: Path, truth, tracker_csv,
             tracker_noise: float, tracker_kind: str, tracker_poses, force: bool):
    """Simulate joint readings of an "actual" URDF robot (seed paper, section 5).

    The actual robot is URDF with kinematic errors (--errors: the paper's Table I, the same
    sizes with random signs, or none). For N reachable, collision-free platform poses around home,
    the active joints come from the nominal URDF's IK and the passive ones from the actual
    robot's forward displacement, plus encoder noise: what calibrate and validate read.
    With --tracker, also a tracker's readings of the platform (what `calibrate --tracker` reads).
    """
    from modular_pkm.experiment.simulation import simulate as _simulate
    from modular_pkm.io.measurements import write_measurements
    from modular_pkm.io.sidecar import sidecar_path
    from modular_pkm.kinematics import load_robot
    from modular_pkm.model.robot import write_robot

    if n_poses < 1:
        raise UserError(f"--poses: must be at least 1, got {n_poses}")
    if noise < 0 or not math.isfinite(noise):
        raise UserError(f"--noise: must be a finite number >= 0, got {noise}")
    if not (math.isfinite(tracker_noise) and tracker_noise >= 0):
        raise UserError(f"--tracker-noise: must be a finite number >= 0 m, got {tracker_noise}")
    if tracker_poses is not None and not 1 <= tracker_poses <= n_poses:
        raise UserError(f"--tracker-poses: must be between 1 and --poses ({n_poses}), got {tracker_poses}")
    with command_files(robots_in=[urdf], outputs=[out_csv, tracker_csv], robots_out=[truth], force=force) as out:
        robot = load_robot(urdf)
        sim = _simulate(robot, n_poses, seed=seed, noise=noise, errors=errors)
        write_measurements(out_csv, robot, sim.readings, out=out)
        actual, note = sim.actual, sim.note
        if tracker_csv is not None:
            from modular_pkm.experiment.tracker import simulate_tracker
            from modular_pkm.io.tracker import write_tracker

            tr = simulate_tracker(sim, kind=tracker_kind, noise=tracker_noise, poses=tracker_poses)
            write_tracker(tracker_csv, robot, tr.data, out=out)
            actual = tr.actual if tr.actual is not None else actual
            note = f"{sim.note}, in the tracker's world frame with its tool"
        if truth is not None:     # declared above, written with the CSV: both or neither
            write_robot(actual, truth, note=note, out=out)
    click.echo(f"wrote {out_csv}: {sim.n_poses} poses x {sim.readings.shape[1]} joints "
               f"({', '.join(robot.joint_names)})")
    click.echo(f"errors={errors}, seed={seed}, noise={noise:g}; {sim.resampled} poses resampled")
    if tracker_csv is not None:
        click.echo(f"wrote {tracker_csv}: {tr.data.n} {tracker_kind} readings, tracker noise {tracker_noise:g} m")
    if truth is not None:
        click.echo(f"actual robot: {truth} (+ {sidecar_path(truth).name})"
                   + (": with its world and tool frames" if tracker_csv is not None else ""))
    click.echo(f"RMS nominal-IK vs actual passive joints: {sim.passive_rms:.6g} rad")


@click.command(short_help="Calibrate URDF from a CSV of joint readings.")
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
@click.option("--truth", "truth_urdf", default=None, type=click.Path(path_type=Path),
              help="The actual robot of a simulation (simulate --truth): the figures and the HTML report "
                   "add identified vs true parameter errors.")
@click.option("--known-distance", "known", multiple=True, metavar="NAME=M",
              help="A measured anchor distance in m (a12, a23 or a31; repeatable). Pins the scale; "
                   "default: the nominal perimeter a12+a23+a31.")
@click.option("--holdout", default=0, show_default=True, type=int,
              help="Leave the last K poses out of the fit and predict their passive joints.")
@click.option("--max-iter", default=30, show_default=True, type=int, help="Maximum iterations.")
@click.option("--noise", default=None, type=str, metavar="SIGMA|NAME=SIGMA,...|from-readings",
              help="Joint-reading noise (std, rad; m for prismatic joints), for every joint or per joint or "
                   "kind: 'active=1e-5,passive=1e-4', 'leg1_q3=2e-4,1e-4' (a bare number: the other joints). "
                   "Default: estimated from the residual. Given, the residual is tested against it (chi-square). "
                   "from-readings: the noise of averaged readings, from the scatter columns `modular-pkm "
                   "readings` writes.")
@click.option("--prior", default="catalogue", show_default=True, type=click.Choice(["catalogue", "none"]),
              help="catalogue: MAP fit with the modules' assembly tolerances (catalogue.yaml) as prior and "
                   "noise-whitened poses; none: the paper's plain least squares (section 4.4).")
@click.option("--robust", default="cauchy", show_default=True, type=click.Choice(["cauchy", "huber", "none"]),
              help="Robust loss against gross reading errors (flagged poses are named in the report).")
@click.option("--tracker", "tracker_csv", default=None, type=click.Path(path_type=Path),
              help="External measurements (CSV: pose,x,y,z[,rx,ry,rz], tracker world frame): then also identify "
                   "the world -> base transform, the tool and the scale (end-effector calibration); OUT gets "
                   "'world' and 'tool' frames.")
@click.option("--tracker-holdout", default=0, show_default=True, type=int, metavar="K",
              help="Leave the last K tracker poses out of the end-effector fit and report the absolute tool error "
                   "there, before and after, with its predicted value.")
@force_option
@user_errors
def calibrate(urdf: Path, measurements: Path, out_urdf: Path, report_path: Path, plot_path, html_report, truth_urdf,
              known, holdout: int, max_iter: int, noise, prior: str, robust: str, tracker_csv, tracker_holdout: int,
              force: bool):
    """Calibrate URDF from joint readings (MEASUREMENTS: CSV, header = joint names, rad/m).

    Leg-end distance errors, seed paper section 4. Writes OUT (+ sidecar) with only
    the affected joint origins changed, OUT's .calibration.yaml (those origins, for
    `modular-pkm check-calibration FILE --xacro-arg` gives them to xacro) and the JSON report. By default an
    errors-in-variables MAP fit (noise-whitened poses, the catalogue's assembly
    tolerances as prior, a robust loss); --prior none is the paper's plain method.
    Exit status 1 (report written, no URDF) if the iteration does not converge or the
    result fails a trust check (collapsed rank, leg ends that stop moving, a residual
    unlike the noise, corrections beyond the tolerances, mostly outliers).

    With --tracker (the paper's second step): the world -> base transform, the
    platform -> tool transform and, when the joints cannot see it, the scale are
    identified from the tracker's readings on top of the self-calibrated mechanism;
    OUT then has a `world` link above the base and a `tool` link on the platform.
    """
    import warnings

    from modular_pkm.calibration import CalibrationWarning
    from modular_pkm.calibration import calibrate as _calibrate
    from modular_pkm.io.calibration_yaml import calibration_path, calibration_yaml, changed_joint_origins
    from modular_pkm.io.measurements import read_measurements
    from modular_pkm.io.sidecar import sidecar_path
    from modular_pkm.kinematics import load_robot
    from modular_pkm.model.robot import written_urdf_bytes

    from modular_pkm.calibration.procedure import check_max_iter
    check_max_iter(max_iter)
    if holdout < 0:
        raise UserError(f"--holdout: must be 0 or more, got {holdout}")
    known_distances = _parse_known(known)
    if tracker_holdout < 0 or (tracker_holdout and tracker_csv is None):
        raise UserError(f"--tracker-holdout {tracker_holdout}: must be 0 or more, and needs --tracker")
    # report, plot, HTML page and URDF + sidecar are one set: all of them are written or none
    with command_files(robots_in=[urdf, truth_urdf], inputs=[measurements, tracker_csv],
                       robots_out=[out_urdf], force=force, outputs=[report_path, plot_path, html_report]) as out:
        out.declare(calibration_path(out_urdf), distinct=True)      # checked now, not after the fit
        require_suffix(plot_path, "--plot", (".png",))
        require_suffix(html_report, "--html-report", (".html", ".htm"))
        robot = load_robot(urdf)
        truth = None
        if truth_urdf is not None:
            from modular_pkm.viz.configurations import check_same_joints

            truth = load_robot(truth_urdf)
            check_same_joints(robot, truth)
        readings = read_measurements(measurements, robot, measured=True)
        noise = _noise_value(noise, measurements, robot)
        tracker = None if tracker_csv is None else _read_tracker(tracker_csv, robot, len(readings), tracker_holdout)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            if holdout >= len(readings):    # (calibrate()'s own check names its parameter, not the option)
                raise UserError(f"--holdout {holdout}: leaves no pose to fit; {measurements} has {len(readings)} "
                                f"poses, hold out at most {len(readings) - 1}")
            result = _calibrate(robot, readings, known_distances=known_distances, holdout=holdout,
                                max_iter=max_iter, label=str(measurements), noise=noise, prior=prior,
                                robust=robust)
            tool = None
            if tracker is not None and result.converged:
                from modular_pkm.calibration.tool import calibrate_tool

                tool = calibrate_tool(result, readings, tracker, holdout=tracker_holdout, label=str(tracker_csv))
        for w in caught:
            click.echo(f"modular-pkm: warning: {w.message}", err=True)
        rep = result.report
        if tracker is not None:
            from modular_pkm.calibration.result import report_json

            rep = {**rep, "end_effector": tool.report if tool is not None else
                   {"text": "not identified: the self-calibration did not converge"}}
            out.write_text(report_path, report_json(rep))
        else:
            result.write_report(report_path, out=out)
        if plot_path:
            from modular_pkm.viz.figures import save_calibration_plot  # matplotlib: only for --plot

            save_calibration_plot(rep, plot_path, out=out, robot=robot, readings=readings, truth=truth,
                                  measurements=measurements, calibrated=result.robot if result.converged else None)
        if html_report:
            from modular_pkm.viz.report_html import calibration_report_html

            out.write_text(html_report, calibration_report_html(result, robot, readings, measurements=measurements,
                                                                truth=truth, calibrated_label=out_urdf,
                                                                end_effector=rep.get("end_effector")))
        if result.converged:
            calibrated = result.robot
            if tool is None:
                result.write(out_urdf, out=out, measurements=measurements)
            else:
                from modular_pkm.model.robot import write_robot

                calibrated = tool.placed(robot)
                write_robot(calibrated, out_urdf, out=out, note=f"calibrated from {result.n_poses} poses of "
                            f"{Path(measurements).name} and {tool.n_fit} of {Path(tracker_csv).name}")
            # the corrected joint origins (data for `check-calibration --xacro-arg`), in the same set (the
            # xacro's joints: the world and tool frames are the URDF's only)
            origins = changed_joint_origins(robot.urdf_bytes, written_urdf_bytes(calibrated))
            origins = {j: o for j, o in origins.items() if j in robot.model.names or robot.model.existFrame(j)}
            out.write_text(calibration_path(out_urdf), calibration_yaml(
                robot.name, origins,
                {"nominal": Path(urdf).name, "calibrated": Path(out_urdf).name, "measurements": measurements,
                 "poses": rep["n_poses_fit"]}))
    click.echo(calibration_summary(rep))
    if tool is not None:
        click.echo(tool_summary(tool))
    if not result.converged:
        more = ", the --max-iter limit" if rep["reason"].startswith("no convergence in") else ""
        click.echo(f"not converged ({rep['reason']}{more}): wrote {report_path} only, no URDF", err=True)
        sys.exit(1)
    click.echo(f"wrote {out_urdf} (+ {sidecar_path(out_urdf).name}, {calibration_path(out_urdf).name}), "
               f"{report_path}" + (f", {plot_path}" if plot_path else "") + (f", {html_report}" if html_report else ""))


@click.command(short_help="Compare a model's passive joints with readings.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.argument("measurements", type=click.Path(path_type=Path))
@click.option("--report", "report", type=click.Path(path_type=Path), default=None,
              help="The JSON report calibrate --report wrote with URDF: each passive error gets its 95 % "
                   "interval (the report's recommended covariance and reading noise), and the errors "
                   "outside are named.")
@user_errors
def validate(urdf: Path, measurements: Path, report: Optional[Path]):
    """Predict each pose's passive joints from its active ones (forward displacement of URDF)
    and compare with MEASUREMENTS: a gauge-free measure of how good a model is.

    Each pose is predicted on its own, from the robot's working mode (its sidecar's
    working_mode, or the one found for the model): a one-pose file works."""
    from modular_pkm.experiment.validation import validate as _validate
    from modular_pkm.io.measurements import read_measurements
    from modular_pkm.kinematics import load_robot

    command_files(robots_in=[urdf], inputs=[measurements] + ([report] if report is not None else []))
    robot = load_robot(urdf)
    readings = read_measurements(measurements, robot, measured=True)
    intervals = None
    if report is not None:          # checked before the (longer) predictions
        from modular_pkm.calibration.report_intervals import read_report_intervals

        intervals = read_report_intervals(report, robot.kin)
    out = _validate(robot, readings, label=str(measurements))
    if out.failed == out.n_poses:     # an unreachable pose is a user mistake (README): exit 2
        raise UserError(f"{measurements}: none of its {out.n_poses} poses can be reached by the "
                        f"forward displacement of {urdf} (another robot's readings, or wrong units?)")
    by = ", ".join(f"{v:.3e} {u}" for u, v in out.rms_by_type.items())
    click.echo(f"{urdf}: {out.n_poses} poses, passive-joint RMS {by}; "
               f"{out.failed} of {out.n_poses} poses failed in the forward displacement")
    if intervals is not None:
        click.echo(interval_lines(out.with_intervals(intervals.passive_std(robot.kin, readings)), robot, report))


@click.command("plan-poses", short_help="Choose N calibration poses by optimal design.")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("-n", "n_poses", default=50, show_default=True, type=int, help="Number of poses to plan.")
@click.option("-o", "--out", "out_csv", required=True, type=click.Path(path_type=Path),
              help="Measurement CSV to write: active joints to command, passive joints the model expects.")
@click.option("--candidates", default=5000, show_default=True, type=int,
              help="Reachable, collision-free candidate poses to choose from: half random platform poses of "
                   "the region, half on its faces, edges and corners (extreme poses inform most).")
@click.option("--criterion", default="I", show_default=True, type=click.Choice(["I", "D", "O1", "cond"]),
              help="I: mean predicted variance of the passive joints over the region's poses (what a "
                   "held-out check measures); D: log det of the information; O1: observability index "
                   "(same poses as D); cond: condition number of the identification matrix.")
@click.option("--prior", "prior", default="catalogue", show_default=True, type=click.Choice(["catalogue", "none"]),
              help="Plan for the fit calibrate will run: catalogue (its default MAP fit, the module tolerances' "
                   "information added to the poses': a Bayesian design) or none (calibrate --prior none).")
@click.option("--noise", default=1e-4, show_default=True, type=float,
              help="Reading noise (rad) for the predicted parameter standard deviations.")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the candidate poses.")
@click.option("--trajectory", "trajectory", default=None, type=click.Path(path_type=Path), metavar="TOUR.yaml",
              help="Also write the poses in visiting order from home (short moves, each checked within the "
                   "limits along its straight joint-space line) as a ROS 2 FollowJointTrajectory goal, and "
                   "TOUR.csv beside it (pose, arrive_s, leave_s, active joints).")
@click.option("--dwell", default=2.0, show_default=True, type=float, metavar="S",
              help="--trajectory: seconds to hold still at each pose (record them all).")
@click.option("--joint-speed", default=0.2, show_default=True, type=float, metavar="RAD_S",
              help="--trajectory: the active joints' peak speed on the moves (rad/s, m/s).")
@click.option("--plot", "plot_path", default=None, type=click.Path(path_type=Path),
              help="PNG: the planned poses (numbered as the CSV's rows) beside the candidates: platform "
                   "position from above and the side, and its tilt against its turn.")
@click.option("--region", default=None, metavar="TRANSLATION_M,ROTATION_DEG|CSV",
              help="Where the robot will work: a box around home (e.g. 0.06,10: +-60 mm per axis, +-10 deg), or "
                   "a measurement CSV of the poses it will work at (those are the candidates). Candidates and the "
                   "held-out check come from it. Default: the box simulate samples (0.03,5).")
@force_option
@user_errors
def plan_poses(urdf: Path, n_poses: int, out_csv: Path, candidates: int, criterion: str, prior: str, noise: float,
               seed: int, trajectory, dwell: float, joint_speed: float, plot_path, region, force: bool):
    """Choose N calibration poses of URDF by optimal design (greedy exchange on the noise-whitened,
    gauge-fixed identification matrix). Candidates are reachable (every leg's IK within its
    limits, away from singularities) and collision-free (the robot's collision geometry)."""
    from modular_pkm.calibration.planning import plan_poses as _plan
    from modular_pkm.calibration.region import Region, parse_region
    from modular_pkm.io.measurements import read_measurements, write_measurements
    from modular_pkm.kinematics import load_robot

    tour_files = _tour_files(trajectory, dwell, joint_speed)
    csv_region = region is not None and Path(region).suffix.lower() == ".csv"
    with command_files(robots_in=[urdf], outputs=[out_csv, plot_path, *tour_files], force=force,
                       inputs=[Path(region)] if csv_region else []) as out:
        require_suffix(plot_path, "--plot", (".png",))
        robot = load_robot(urdf)
        where = (Region(joints=read_measurements(Path(region), robot)) if csv_region else parse_region(region))
        plan = _plan(robot, n=n_poses, candidates=candidates, criterion=criterion, sigma=noise, seed=seed,
                     region=where, prior=prior == "catalogue")
        write_measurements(out_csv, robot, plan.joints, out=out, planned=True)
        tour_line = _write_tour(robot, plan.joints, tour_files, dwell, joint_speed, out) if tour_files else None
        if plot_path:
            from modular_pkm.viz.figures import png_bytes       # matplotlib: only for --plot
            from modular_pkm.viz.plan_figure import plan_figure

            out.write_bytes(plot_path, png_bytes(plan_figure(plan, title=f"{urdf}: {out_csv}")))
    click.echo(f"wrote {out_csv}: {n_poses} poses chosen from {plan.n_candidates} "
               + ("given poses" if csv_region else f"reachable, collision-free candidates ({plan.region})")
               + f" by criterion {criterion} ({plan.exchanges} exchanges, rank {plan.rank})"
               + (f"; their figure {plot_path}" if plot_path else ""))
    click.echo(plan_summary(plan, robot, noise, prior=prior == "catalogue"))
    if tour_line:
        click.echo(tour_line)


def _tour_files(trajectory, dwell: float, joint_speed: float) -> list[Path]:
    """plan-poses --trajectory TOUR.yaml: [TOUR.yaml, TOUR.csv] (none without it), options checked."""
    if trajectory is None:
        return []
    if Path(trajectory).suffix.lower() not in (".yaml", ".yml"):
        raise UserError(f"--trajectory {trajectory}: writes a YAML goal (and a CSV beside it); "
                        "give a name ending in .yaml")
    if not (dwell > 0 and math.isfinite(dwell)):
        raise UserError(f"--dwell {dwell}: must be a positive number of seconds")
    if not (joint_speed > 0 and math.isfinite(joint_speed)):
        raise UserError(f"--joint-speed {joint_speed}: must be a positive speed in rad/s")
    return [Path(trajectory), Path(trajectory).with_suffix(".csv")]


def _write_tour(robot, joints, files: list[Path], dwell: float, joint_speed: float, out) -> str:
    """Order, check and time the planned poses (experiment.trajectory.plan_tour), write the goal
    and the CSV into ``out``; the line plan-poses prints about them."""
    import numpy as np

    from modular_pkm.experiment.trajectory import plan_tour, travel
    from modular_pkm.io.trajectory import joint_trajectory_yaml, tour_csv

    tour = plan_tour(robot, joints, dwell=dwell, max_speed=joint_speed)
    A = tour.joints[1:, tour.active_mask]
    arrive, leave = tour.arrive[1:], tour.leave[1:]
    in_order = travel(np.vstack([tour.joints[:1], joints])[:, tour.active_mask])     # home, then as planned
    comment = (f"modular-pkm plan-poses: {robot.name}, {len(A)} poses in visiting order from home "
               f"(start the goal there), {dwell:g} s dwells, peak joint speed {joint_speed:g} rad/s\n"
               f"home, where it starts (active joints, rad/m): "
               f"{[round(float(v), 9) for v in tour.joints[0, tour.active_mask]]}\n"
               f"pose k of the CSV beside this file is row k of the planned poses")
    out.write_text(files[0], joint_trajectory_yaml(tour.active_names, A, arrive, leave, comment))
    out.write_text(files[1], tour_csv(tour.active_names, (tour.order + 1).tolist(), A, arrive, leave))
    return (f"wrote {files[0]} (+ {files[1].name}): the poses in visiting order from home, {tour.duration:.0f} s "
            f"with {dwell:g} s dwells; travel {tour.travel:.3g} rad (largest joint move, summed; "
            f"{in_order:.3g} rad in planned order); {tour.checked_points} points along the straight "
            "moves checked within the limits")


#: ``calibrate --noise from-readings``: the noise of averaged readings, from their scatter columns.
NOISE_FROM_READINGS = "from-readings"


def _noise_value(noise, measurements: Path, robot):
    """The --noise value as calibrate() takes it: None, a float, a per-joint statement
    (``NAME=SIGMA,...``, passed on), or for ``from-readings`` the
    pooled standard error of the averaged readings in MEASUREMENTS (``sqrt(mean(std^2 / n))``,
    :func:`modular_pkm.io.recording.pooled_noise`)."""
    if noise is None:
        return None
    if str(noise).strip() == NOISE_FROM_READINGS:
        from modular_pkm.io.measurements import read_scatter
        from modular_pkm.io.recording import pooled_noise

        scatter = read_scatter(measurements, robot)
        if scatter is None:
            raise UserError(f"--noise {NOISE_FROM_READINGS}: {measurements} has no scatter columns (samples, "
                            "std_<joint>): only readings averaged by `modular-pkm readings` carry them; give "
                            "--noise SIGMA")
        samples, std = scatter
        sigma = pooled_noise(samples[:, None], std)
        if not sigma > 0:
            raise UserError(f"--noise {NOISE_FROM_READINGS}: {measurements} has zero scatter (every averaged "
                            "sample equal): give --noise SIGMA, your encoders' resolution")
        return sigma
    if "=" in str(noise):         # per joint or kind: calibrate() reads it (calibration.noise.joint_noise)
        return str(noise)
    try:
        return float(noise)
    except ValueError:
        raise UserError(f"--noise {noise}: expected a noise in rad (e.g. 1e-4), NAME=SIGMA,... or "
                        f"{NOISE_FROM_READINGS}") from None


def _read_tracker(path: Path, robot, n_readings: int, holdout: int):
    """The tracker CSV, refused (one line) when it has too few poses for the end-effector fit."""
    from modular_pkm.calibration.end_effector import minimum_poses
    from modular_pkm.io.tracker import read_tracker
    from modular_pkm.support.errors import MeasurementError

    data = read_tracker(path, robot, n_poses=n_readings)
    need = minimum_poses(data.kind, True)
    if data.n - holdout < need:
        raise MeasurementError.at(path, f"{data.n} tracker poses, {holdout} of them held out: the end-effector fit "
                                        f"of a {data.kind} target needs at least {need} ({3 * need} or more is "
                                        "better), at poses turned about different axes")
    return data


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


@click.command("check-calibration", short_help="Check a calibration file is plain data.")
@click.argument("calibration", type=click.Path(path_type=Path))
@click.option("--robot", "urdf", default=None, type=click.Path(path_type=Path),
              help="Also check it is a calibration of this URDF: its robot name, and only joints it has.")
@click.option("--xacro-arg", "xacro_arg", is_flag=True,
              help="Print only the xacro argument calibration:=... (for xacro robot.urdf.xacro \"$(...)\").")
def check_calibration(calibration: Path, urdf, xacro_arg: bool):
    """Check that CALIBRATION (a .calibration.yaml written by `modular-pkm calibrate`, or
    one someone sent you) is plain data: a robot name and joint origins of 3 + 3 finite
    numbers (m, rad), no YAML tags, nothing else. Exit 0 if so, 1 (one line on stderr)
    if the file is refused, 2 if it cannot be read.

    A generated robot.urdf.xacro is never given the file (xacro evaluates the tags of
    the YAML it loads): it takes the numbers as one argument, which --xacro-arg prints:

        xacro robot.urdf.xacro "$(modular-pkm check-calibration C.calibration.yaml --xacro-arg)"

    (if the file is refused nothing is printed and xacro fails: no silently nominal robot).
    """
    from modular_pkm.io.calibration_yaml import check_calibration as check, joint_origins, xacro_argument
    from modular_pkm.io.inputs import read_text
    from modular_pkm.io.safe_yaml import MAX_BYTES, load_yaml_text
    from modular_pkm.support.errors import ConfigError, one_line

    def fail(exc: Exception, status: int):
        click.echo(f"modular-pkm: error: {one_line(exc)}", err=True)
        sys.exit(status)

    try:
        text = read_text(calibration, ConfigError, limit=MAX_BYTES)
        robot_joints = joint_origins(urdf) if urdf is not None else None
        robot_name = _urdf_robot_name(urdf) if urdf is not None else None
    except UserError as exc:
        fail(exc, 2)
    try:
        robot, origins = check(load_yaml_text(text, calibration, ConfigError), calibration)
        if robot_joints is not None:
            if robot != robot_name:
                raise ConfigError.at(calibration, f"is a calibration of robot {robot}, not of {robot_name} ({urdf})")
            unknown = sorted(set(origins) - set(robot_joints))
            if unknown:
                raise ConfigError.at(calibration, f"joints {urdf} does not have: {' '.join(unknown)}")
    except UserError as exc:
        fail(exc, 1)
    if xacro_arg:
        click.echo(xacro_argument(robot, origins))
    else:
        click.echo(f"{calibration}: plain data, the joint origins of {len(origins)} joints of robot {robot}"
                   + (f" (all joints of {urdf})" if urdf is not None else ""))


def _urdf_robot_name(urdf: Path) -> str:
    from modular_pkm.io.urdf import parse_urdf

    _, root = parse_urdf(urdf)
    return str(root.get("name"))
