"""The text the commands print about a robot, its home pose, its collisions, a calibration
and a pose plan's criterion: a few lines each, computed by the layers below."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from modular_pkm.support.errors import UserError

if TYPE_CHECKING:
    from modular_pkm.model.robot import Robot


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


#: lengths below this (1 pm) are round-off for a metre-sized robot: printed as 0
ROUND_OFF_M = 1e-12
#: a reading noise estimated below this (rad) is the round-off of exact readings
ROUND_OFF_NOISE = 1e-12


def length_text(v_m: float, pinned: bool = False) -> str:
    """A small length (m) for people: µm below a millimetre, mm above; round-off as 0, a value the
    gauge fixes as "0 (pinned)".

    >>> length_text(9.96e-14), length_text(3.6e-5), length_text(0.0, pinned=True), length_text(2e-3)
    ('0 \u00b5m', '36 \u00b5m', '0 (pinned)', '2 mm')
    """
    if pinned:
        return "0 (pinned)"
    v = abs(float(v_m))
    if v < ROUND_OFF_M:
        return "0 \u00b5m"
    return f"{v * 1e6:.3g} \u00b5m" if v < 1e-3 else f"{v * 1e3:.3g} mm"


def _signed_length(d_m: float) -> str:
    """A change of length with its sign and unit: ``+2 mm``, ``-36 µm``, ``0`` at round-off."""
    return "0" if abs(d_m) < ROUND_OFF_M else ("+" if d_m > 0 else "-") + length_text(d_m)


def calibration_summary(rep: dict) -> str:
    """A few lines on a calibration report: RMS per iteration, rank, gauge, distances."""
    from modular_pkm.calibration.trust import cyclic_limits_text, gain_limits_text

    lines = ["iteration  RMS leg-end distance error (eq. 31)"]
    lines += [f"  {k:3d}      {v:.3e} m" for k, v in enumerate(rep["rms_history_m"])]
    lines.append(f"converged: {rep['converged']} ({rep['reason']}), {rep['iterations']} iterations")
    lines.append(f"rank {rep['rank']} of {rep['n_parameters']} (nominal model: {rep['rank_initial']}; "
                 f"tolerance {rep['rank_tolerance']['relative']:g} s_max), condition number "
                 f"{rep['condition_number']:.3g}, observability O1 {rep['observability_index']:.3g}")
    lines.append(rep["gauge"]["text"])
    lines.append("leg-end distances: " + ", ".join(
        f"{k} {v:.9f} m ({_signed_length(v - rep['nominal_leg_end_distances_m'][k])})"
        for k, v in rep["leg_end_distances_m"].items()))
    u = rep.get("uncertainty")
    if u:
        # the distance std, not the leg-end position std: distances fix no position (the gauge's
        # directions keep the prior's tolerance there), so the position figure reads as an error
        # the calibration does not have; it stays in the JSON report with its note
        known = (rep.get("gauge") or {}).get("known_distances_m") or {}
        unit = str(u.get("unit", "rad")).split(":")[0]
        if u["sigma"] < ROUND_OFF_NOISE:     # exact (simulated) readings: the std is round-off too
            lines.append(f"{rep['estimator']['kind']} fit; reading noise {u['sigma']:.1g} {unit} "
                         f"({u['sigma_source']}): noise-free readings, leg-end distance std 0 (round-off)")
        else:
            lines.append(f"{rep['estimator']['kind']} fit; reading noise {u['sigma']:.3g} {unit} "
                         f"({u['sigma_source']}); predicted leg-end distance std " + ", ".join(
                             f"{k} {length_text(v, pinned=k in known)}" for k, v in u["distance_std_m"].items()))
    if rep.get("outliers", {}).get("flagged_poses"):
        lines.append("suspect poses (residual beyond {:.1f} sigma): {}".format(
            rep["outliers"]["threshold_sigmas"], ", ".join(map(str, rep["outliers"]["flagged_poses"]))))
    for c in rep.get("trust_checks", []):
        if not c["ok"]:
            lines.append(f"FAILED check {c['check']}: {c['text']}")
        elif c["check"] == "model" and c.get("gain_limits") and u and u["sigma"] >= ROUND_OFF_NOISE:
            # what a passed check cannot see: the encoder gains the geometry absorbs in these poses
            lines.append(f"model check passed ({c['tests']} tests); {gain_limits_text(c['gain_limits'])}")
            if c.get("cyclic_limits"):
                lines.append(f"  and {cyclic_limits_text(c['cyclic_limits'])}")
    h = rep.get("heldout_passive_rms_rad")
    if h:
        lines.append(f"held-out {h['n_poses']} poses, passive RMS: nominal {h['before']:.3e} {h['unit']} "
                     f"({h['failed_before']} failed), calibrated {h['after']:.3e} {h['unit']} "
                     f"({h['failed_after']} failed)")
        if "within_95" in h and u and u["sigma"] < ROUND_OFF_NOISE:
            # exact readings: errors and intervals are both round-off, and which is larger is chance
            lines.append("held-out passive errors: round-off of noise-free readings (no intervals to check)")
        elif "within_95" in h:
            lines.append(f"held-out passive errors inside their 95 % intervals: {h['n_inside_95']} of {h['n_intervals']} "
                         f"({100 * h['coverage_95']:.0f} %; about 95 % expected)")
    return "\n".join(lines)


#: validate --report names at most this many errors outside their intervals, the largest first
OUTSIDE_SHOWN = 5


def interval_lines(v, robot, report) -> str:
    """``validate --report``'s lines: how many passive errors ``v`` (a validation with intervals)
    has inside their 95 % intervals, and the largest outside, in standard deviations."""
    import numpy as np

    passive = [n for n, a in zip(robot.kin.joint_names, robot.kin.active_mask) if not a]
    n = int(v.ok.sum()) * v.errors.shape[1]
    inside = int(v.within[v.ok].sum())
    share = inside / n if n else float("nan")
    lines = [f"passive errors inside their 95 % intervals ({report}): {inside} of {n} "
             f"({100 * share:.0f} %; about 95 % expected)"]
    z = np.abs(v.errors) / np.where(v.std > 0, v.std, np.inf)
    out = [(float(z[i, j]), i, j) for i, j in zip(*np.nonzero(~v.within & v.ok[:, None]))]
    if out:
        shown = ", ".join(f"pose {i + 1} {passive[j]} {v.errors[i, j]:+.3g} ({zz:.1f} std)"
                          for zz, i, j in sorted(out, reverse=True)[:OUTSIDE_SHOWN])
        lines.append(f"outside: {shown}" + (f" and {len(out) - OUTSIDE_SHOWN} more" if len(out) > OUTSIDE_SHOWN else ""))
    if n >= 20 and share < 0.8:
        lines.append("far fewer inside than expected: these readings do not fit the calibrated model as it "
                     "was measured (another robot or a changed one, readings noisier than the calibration's, "
                     "or an effect the model lacks)")
    return "\n".join(lines)


def plan_summary(plan, robot, noise: float, prior: bool = True) -> str:
    """plan-poses' lines on a plan: its criterion, the parameter std and passive-joint error it
    predicts, the held-out check over the region and the gains its model check will not see,
    each beside as many random poses of the region's (``prior``: planned for the MAP fit)."""
    from modular_pkm.calibration.planning import predicted_std_by_kind
    from modular_pkm.calibration.trust import gain_limits_range, gain_limits_text

    n = len(plan.chosen)
    std = predicted_std_by_kind(plan, robot)
    (t_median, t_max), (r_median, r_max) = std["translation"], std["rotation"]
    gain = 1 - plan.heldout_passive_rms / plan.heldout_random_passive_rms
    return "\n".join([
        criterion_line(plan.criterion, plan.value, plan.random_value, n, prior=prior),
        f"predicted parameter std at noise {noise:g} rad: translations median {t_median * 1e3:.3g} mm, max "
        f"{t_max * 1e3:.3g} mm; rotations median {r_median:.3g} rad, max {r_max:.3g} rad "
        "(identifiable subspace" + (", with the catalogue prior)" if prior else ")"),
        f"predicted passive-joint RMS error of the calibrated model over the region's candidates: "
        f"{plan.predicted_passive_rms:.3g} rad = {plan.predicted_passive_rms / noise:.3g} x the noise "
        f"({n} random poses of the region: {plan.random_passive_rms:.3g} rad)",
        f"held-out check over the region ({plan.region}): predicted passive-joint RMS "
        f"{plan.heldout_passive_rms:.3g} rad, {n} random poses {plan.heldout_random_passive_rms:.3g} "
        f"rad ({100 * gain:.0f} % lower)",
        f"model check on these poses at noise {noise:g}: {gain_limits_text(plan.gain_limits)} "
        f"({n} random poses of the region: {gain_limits_range(plan.random_gain_limits)})"])


def criterion_line(criterion: str, value: float, random_value: float, n: int, prior: bool = True) -> str:
    """plan-poses' criterion in words, with its figure
    (:func:`~modular_pkm.calibration.planning.criterion_figure`) for the plan and for as many
    random poses of the region (``prior``: the figures include the catalogue prior's information,
    the Bayesian design); a criterion value that is not finite (the poses identify nothing) is "singular"."""
    from modular_pkm.calibration.planning import criterion_figure

    def fig(v):
        return "singular" if not math.isfinite(v) else f"{criterion_figure(criterion, v):.4g}"

    with_prior = ", the catalogue prior's included" if prior else ""
    text, unit, better = {
        "I": (f"the passive joints' predicted variance (sum over the joints, mean over the region's poses{with_prior}) "
              "in units of the reading noise's sigma^2", " sigma^2", "smaller is better"),
        "D": (f"log det of the information matrix (noise-whitened, identifiable subspace{with_prior})", "",
              "larger is better"),
        "O1": ("observability index (s_1...s_r)^(1/r)/sqrt(m) of the noise-whitened identification matrix",
               "", "larger is better"),
        "cond": ("condition number s_1/s_r of the noise-whitened identification matrix", "", "smaller is better"),
    }[criterion]
    return (f"criterion {criterion}: {text}: {fig(value)}{unit} ({n} random poses of the region: "
            f"{fig(random_value)}{unit}; {better})")


def tool_summary(tool) -> str:
    """A few lines on an end-effector calibration: the frames, the scale, the held-out tool error."""
    from modular_pkm.io.urdf import origin_to_xyz_rpy

    lines = [f"end effector ({tool.kind} target, {tool.n_fit} tracker poses, tracker noise "
             f"{tool.noise_m * 1e6:.3g} um {'given' if tool.noise_given else 'estimated'}):"]
    for what, T, key in (("world -> base", tool.world_to_base, "world"), ("platform -> tool", tool.platform_to_tool,
                                                                         "tool")):
        xyz, rpy = origin_to_xyz_rpy(T)
        std = max(tool.std(f"{key}_{c}") for c in "xyz")
        lines.append(f"  {what}: xyz {' '.join(f'{v:.6f}' for v in xyz)} m (std <= {std * 1e6:.3g} um), "
                     f"rpy {' '.join(f'{v:.6f}' for v in rpy)} rad")
    lines.append(f"  scale {tool.scale:.9f}" + (f" (std {tool.std('scale'):.2g})" if tool.scale_identified
                                                else " (not identified: the joint readings fix it)"))
    if tool.heldout is not None:
        h = tool.heldout["position_rms_m"]
        before = f"before {h['before'] * 1e6:.1f} um, " if "before" in h else ""
        lines.append(f"  held-out tool position error ({tool.heldout['n_poses']} poses): {before}after "
                     f"{h['after'] * 1e6:.1f} um (expected {h['expected_residual'] * 1e6:.1f} um with the tracker's "
                     f"noise; the tool itself {h['predicted_after'] * 1e6:.1f} um)")
        if "orientation_rms_rad" in tool.heldout:
            o = tool.heldout["orientation_rms_rad"]
            lines.append("  held-out tool orientation error: " + (f"before {o['before']:.3g} rad, " if "before" in o
                         else "") + f"after {o['after']:.3g} rad (expected {o['expected_residual']:.3g} rad)")
    return "\n".join(lines)


def _unit(robot, joint: str) -> str:
    kind = robot.legs[0].chain.joint_types[0]
    for leg in robot.legs:
        if joint in leg.joint_names:
            kind = leg.chain.joint_types[leg.joint_names.index(joint)]
    return "N" if kind == "prismatic" else "N m"


def loads_table(robot, result) -> str:
    """One line per pose: platform position (mm), each active effort / its limit, the largest,
    the uniform platform speed (m/s)."""
    names = robot.active_names
    width = max(7, max(len(n) for n in names))
    head = f"{'pose':>4} {'x mm':>7} {'y mm':>7} {'z mm':>7}  " + " ".join(f"{n:>{width}}" for n in names)
    lines = ["effort / limit at each pose (limits: " + ", ".join(
        f"{n} {lim:g} {_unit(robot, n)}" for n, lim in zip(names, _limits(robot))) + ")",
        head + f"  {'largest':>7}  {'speed m/s':>9}"]
    for k, (T, f, s) in enumerate(zip(result.poses, result.fractions, result.speed.linear)):
        x, y, z = T[:3, 3] * 1e3
        cells = " ".join(f"{v:>{width}.3f}" if math.isfinite(v) else f"{'singular':>{width}}" for v in f)
        top = f"{max(f):7.3f}" if all(math.isfinite(v) for v in f) else f"{'-':>7}"
        flag = "  OVER" if all(math.isfinite(v) for v in f) and max(f) > 1 else ""
        lines.append(f"{k:4d} {x:7.1f} {y:7.1f} {z:7.1f}  {cells}  {top}  {s:9.3f}{flag}")
    return "\n".join(lines)


def _limits(robot):
    from modular_pkm.kinematics.statics import effort_limits

    return effort_limits(robot)


def loads_summary(robot, result, where: str = "") -> str:
    """A few lines on a :class:`~modular_pkm.kinematics.statics.Loads`: the largest effort, the
    capacity, the slowest speed (translation and rotation) and where each is."""
    import numpy as np

    pay, cap, sp = result.payload, result.capacity, result.speed
    names = robot.active_names
    com = ", ".join(f"{c:g}" for c in cap.com)
    k, j = result.worst
    f = result.fractions[k, j]
    many = len(result.poses) > 1

    def at(i):
        return f" at pose {i}" if many else ""

    lines = []
    if math.isfinite(f):
        lines.append(f"largest effort{where}: {f:.3f} of {names[j]}'s limit "
                     f"({abs(result.efforts[k, j]):.4g} of {_limits(robot)[j]:g} {_unit(robot, names[j])}){at(k)}; "
                     + (f"the {pay.mass:g} kg payload" if pay.mass > 0 else "its own weight")
                     + (" is held" if result.holds else " is NOT held") + (" at every pose" if many else ""))
    else:
        lines.append(f"singular{at(k)}: no efforts hold it")
    if cap.holds_itself:
        lines.append(f"payload capacity{where}: {cap.mass:.4g} kg at ({com}) m in the platform frame "
                     f"({cap.joint}{at(cap.pose)} reaches its limit); the robot's own weight uses at most "
                     f"{100 * cap.self_fraction:.1f} % of a limit")
    else:
        lines.append(f"payload capacity{where}: 0 kg: the robot cannot hold its own weight "
                     f"({100 * cap.self_fraction:.0f} % of a limit)")
    for label, v, d, unit in (("platform speed", sp.linear, sp.linear_direction, "m/s"),
                              ("platform rotation speed", sp.angular, sp.angular_direction, "rad/s")):
        if not np.isfinite(v).any():
            lines.append(f"{label}{where}: none (singular, or not as many active joints as platform DOF)")
            continue
        i = int(np.nanargmin(v))
        lines.append(f"{label}{where}: {v[i]:.4g} {unit} in every direction" + (" at every pose" if many else "")
                     + (f" (slowest at pose {i}, " if many else " (")
                     + f"worst direction ({', '.join(f'{c:+.2f}' for c in d[i])}), "
                     f"limited by {names[(sp.linear_joint if unit == 'm/s' else sp.angular_joint)[i]]})")
    return "\n".join(lines)


def home_loads_summary(robot) -> str:
    """``loads_summary`` at the working mode's home, no payload (capacity at the platform origin),
    indented as :func:`robot_summary`'s lines."""
    from modular_pkm.kinematics.statics import loads

    mode = robot.kin.mode
    text = loads_summary(robot, loads(robot, mode.home_joints, mode.home_T_BA), where=" at home")
    return "\n".join("  " + line for line in text.splitlines())
