"""Benchmark: calibration that knows what it does not know (issue 21).

    python benchmarks/intervals.py [--robots paper_rrrs,rrrs_roll,prrs] [--sigmas 1e-4,1e-3]
                                   [--draws 100] [--effect-draws 10] [--clean-draws 20]
                                   [--parts coverage,effects,passive,clean,gain] [--fit-poses 60]

coverage: per robot the Table I actual robot (simulation seed 1, --sim-seed), 90 noise-free poses;
  per draw the first 60 get Gaussian noise sigma on every joint and are calibrated by the
  default MAP fit; the last 30 are unseen.  Printed: the fraction of the unseen poses'
  passive-joint errors (prediction from the exact active joints minus the truth) and of
  their leg-end distance errors inside the nominal 95 % interval (1.96 std) of the
  posterior (the recommended covariance) and of the sandwich covariance, the scatter /
  reported std of each, the held-out RMS over the Cramer-Rao floor (the passive-joint
  std an unbiased estimator has, sigma^2 (B^T B)^+ carried to the unseen poses) as median
  and worst draw, and the poses predicted far off (> 0.05 rad: another branch) or refused
  (failed forward displacement).
effects: readings with an error calibration does not model (1 % gain on leg1_q1; a
  deflection of leg2_q2 growing with the square of its reading, 0.3 rad per rad^2; a load
  deflection of every active joint with the platform's height, 0.05 rad per m; a cyclic
  error of 0.1 deg, 100 cycles per turn, on leg1_q2), noise estimated: how often calibrate
  fails the 'model' check (exit 1 on the command line), with the joint named, the noise it
  estimated, and the unseen passive-joint RMS against the truth, predicted from active
  readings that carry the same effect (as the robot is used).
passive: noise on the passive joints only: the estimated noise, the noise check with the
  noise stated for every joint (its diagnosis), and with it stated per kind; over
  --effect-draws draws, how often the noise estimated is said to be on the passive joints
  (and, as a false diagnosis, how often for noise on every joint).
clean: false alarms of the 'model' check on readings with nothing but noise (--clean-draws
  draws per sigma, noise estimated).
gain: a 1 % encoder gain (the reading times 1.01, counted from the joint's zero) over three
  regions (boxes around home: simulate's +-30 mm, +-5 deg, then +-60 mm, +-10 deg and
  +-100 mm, +-20 deg; 60 poses): per joint and for every encoder of a leg, the fraction of its
  whitened effect the geometry leaves (adequacy.unabsorbed) and the chi-square that part gives
  at sigma 1e-4 against the check's threshold; then, over --effect-draws draws at sigma
  1e-4 with the noise estimated, how often the gain on leg1_q1 (active), leg1_q2 (active),
  leg1_q3 (passive) and on all of leg 1's encoders is reported (the joint or the leg named
  first), and the unseen passive RMS with the gain over that without it (same noise; against
  the passive encoders' noise-free readings, a gain on them included, as validate compares;
  poses either fit predicts more than 0.05 rad off, on another branch, left out and counted).
Figures only; not a timed test.  The planning figures are benchmarks/plan_poses.py's.
"""
from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np

from modular_pkm import calibration as cal
from modular_pkm.calibration import adequacy
from modular_pkm.calibration.identification import Gauge
from modular_pkm.calibration.error_model import leg_end_distances
from modular_pkm.calibration.uncertainty import distance_prediction_std, passive_prediction_std, prediction_rows
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate, simulate_at
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.kinematics import load_robot, sample_poses
from modular_pkm.model.kinematic_model import anchor_distances

N_FIT, N_HELD = 60, 30
Z95 = 1.959963984540054
REGIONS = ((0.03, 5.0), (0.06, 10.0), (0.1, 20.0))
FAR = 0.05          # rad: a passive prediction this far off is on another branch, not an accuracy


def build(name: str, tmp: Path):
    return load_robot(generate(configs_dir() / f"{name}.yaml", tmp / name)["urdf"])


def coverage(robot, sim, sigma: float, draws: int, seed: int = 0) -> dict:
    clean = sim.readings
    held = clean[N_FIT:]
    Qs = [held[:, sl] for sl in robot.kin.joint_slices]
    passive = ~robot.kin.active_mask
    rng = np.random.default_rng(seed)
    z = {"posterior": [], "sandwich": []}
    zd = {"posterior": [], "sandwich": []}
    ratios, far, failed, not_ok = [], 0, 0, 0
    for _ in range(draws):
        M = clean[:N_FIT] + rng.normal(0.0, sigma, (N_FIT, clean.shape[1]))
        res = cal.calibrate(robot, M)
        not_ok += not res.converged
        v = predict_passive(res.model, held)
        ok = v.ok
        failed += int((~ok).sum())
        far += int(np.sum(np.abs(v.errors[ok]).max(axis=1) > 0.05))
        A, Jq = prediction_rows(res.model.chains, Qs)
        ed = res.distances[None] - leg_end_distances(res.model.chains, Qs)
        for key, cov in (("posterior", res.fit.covariance), ("sandwich", res.fit.covariance_sandwich)):
            s, _ = passive_prediction_std(A, Jq, passive, cov, 0.0)
            z[key].append((v.errors / s)[ok].ravel())
            sd, _ = distance_prediction_std(A, Jq, cov, 0.0)
            zd[key].append((ed / sd).ravel())
        floor, _ = passive_prediction_std(A, Jq, passive, res.fit.covariance_data, 0.0)
        ratios.append(float(np.sqrt(np.mean(v.errors[ok] ** 2)) / np.sqrt(np.mean(floor[ok] ** 2))))
    out = {"not_converged": not_ok, "far": far, "failed": failed, "ratio_median": float(np.median(ratios)),
           "ratio_max": float(np.max(ratios))}
    for key in z:
        a, b = np.concatenate(z[key]), np.concatenate(zd[key])
        out[key] = (float(np.mean(np.abs(a) <= Z95)), float(np.std(a)), float(np.mean(np.abs(b) <= Z95)),
                    float(np.std(b)))
    return out


def effects(robot, sim, sigma: float, draws: int) -> list[tuple]:
    clean = sim.readings
    names = list(robot.joint_names)
    act = robot.kin.active_mask
    z = sim.actual_poses[:, 2, 3]

    def gain(R):
        R[:, 0] *= 1.01
        return "leg1_q1"

    def bend(R):
        c = clean[:, 4] - clean[:N_FIT, 4].mean()
        R[:, 4] += 0.3 * c ** 2
        return "leg2_q2"

    def load(R):
        R[:, act] += 0.05 * (z - z[:N_FIT].mean())[:, None]
        return "the active joints"

    def cyclic(R):
        R[:, 1] += np.deg2rad(0.1) * np.sin(100 * clean[:, 1] + 0.3)
        return "leg1_q2"

    rows = []
    for label, effect in (("1 % gain", gain), ("deflection ~ q^2", bend), ("load ~ height", load),
                          ("cyclic 0.1 deg", cyclic)):
        flagged, named, sig, held_rms = 0, 0, [], []
        rng = np.random.default_rng(5)
        for _ in range(draws):
            R = clean + rng.normal(0.0, sigma, clean.shape)
            joint = effect(R)
            res = cal.calibrate(robot, R[:N_FIT])
            check = next(c for c in res.trust_checks if c.name == "model")
            flagged += not check.ok
            found = [f["joint"] for f in check.figures.get("findings", [])]
            named += bool(found) and found[0] == joint
            sig.append(res.noise)
            # judged as the robot is used: the active readings carry the effect, the truth's passive joints
            E = clean.copy()
            effect(E)
            E[:, ~act] = clean[:, ~act]
            held_rms.append(predict_passive(res.model, E[N_FIT:]).rms)
        rows.append((label, joint, flagged, named, float(np.median(sig)), float(np.median(held_rms))))
    _ = names
    return rows


def passive_only(robot, sim, sigma: float, draws: int) -> tuple:
    """Noise on the passive joints only: one draw's estimated noise and noise check text, the
    noise check with the noise stated for every joint and per kind; then, over ``draws`` draws,
    how often the noise estimated says the noise is on the passive joints, and how often it says
    so (wrongly) for the same noise on every joint."""
    act = robot.kin.active_mask
    e = np.random.default_rng(9).normal(0.0, sigma, sim.readings.shape)
    e[:, act] = 0.0
    R = (sim.readings + e)[:N_FIT]
    est = cal.calibrate(robot, R)
    est_text = next(c.text for c in est.trust_checks if c.name == "noise")
    stated = cal.calibrate(robot, R, noise=sigma)
    kinds = cal.calibrate(robot, R, noise=f"active={sigma * 1e-3:g},passive={sigma:g}")
    text = next(c.text for c in stated.trust_checks if c.name == "noise")
    said = {"passive-only": 0, "common": 0}
    rng = np.random.default_rng(13)
    for _ in range(draws):
        for kind in said:
            e = rng.normal(0.0, sigma, sim.readings.shape)
            if kind == "passive-only":
                e[:, act] = 0.0
            check = next(c for c in cal.calibrate(robot, (sim.readings + e)[:N_FIT]).trust_checks if c.name == "noise")
            said[kind] += "on the passive joints" in check.figures.get("kinds_differ", "")
    return est.noise, est_text, stated.converged, text, kinds.converged, kinds.noise, said

def _model_check(res):
    check = next(c for c in res.trust_checks if c.name == "model")
    return check, check.figures.get("findings", [])


def clean_alarms(robot, sim, sigma: float, draws: int) -> tuple[int, list[str], float]:
    """(false alarms of the model check in ``draws`` clean draws, what they named, the largest
    share of the residual a shape significant at the check's p took, without the share rule (0 if
    no shape was significant))."""
    rng = np.random.default_rng(11)
    a = anchor_distances(robot)
    gauge = Gauge("perimeter", perimeter_m=float(a.sum()))
    alarms, what, worst = 0, [], 0.0
    for _ in range(draws):
        R = (sim.readings + rng.normal(0.0, sigma, sim.readings.shape))[:N_FIT]
        res = cal.calibrate(robot, R)
        check, found = _model_check(res)
        alarms += not check.ok
        what += [f"{f['joint']} {f['shape']} (share {f['share']:.2f})" for f in found[:1]]
        floor, adequacy.SHARE_FLOOR = adequacy.SHARE_FLOOR, -1.0     # every significant shape, whatever its share
        try:
            Qs = [R[:, sl] for sl in robot.kin.joint_slices]
            all_found = adequacy.residual_structure(res.fit.chains, res.fit.a, Qs, gauge, res.noise,
                                                    list(robot.joint_names), weights=res.fit.pose_weights,
                                                    estimated=True, active=robot.kin.active_mask).findings
        finally:
            adequacy.SHARE_FLOOR = floor
        worst = max([worst] + [f.share for f in all_found])
    return alarms, what, worst


def region_readings(robot, translation: float, rotation_deg: float) -> np.ndarray:
    """N_FIT + N_HELD noise-free readings of the Table I actual robot (seed 1) at poses of a box."""
    _, J = sample_poses(robot, 2 * (N_FIT + N_HELD), seed=1, translation=translation, rotation_deg=rotation_deg)
    R, ok = simulate_at(robot, J, errors="table1", seed=1)
    return R[ok][:N_FIT + N_HELD]


def gain_columns(robot, clean: np.ndarray, sigma: float = 1e-4) -> list[tuple[str, float, float]]:
    """Per joint and per leg (every encoder): (name, fraction of a 1 % gain's whitened effect the
    geometry leaves, the chi-square that part gives at ``sigma`` on the fit poses)."""
    Q = clean[:N_FIT]
    Qs = [Q[:, sl] for sl in robot.kin.joint_slices]
    a = anchor_distances(robot)
    gauge = Gauge("perimeter", perimeter_m=float(a.sum()))
    names, act = list(robot.joint_names), robot.kin.active_mask
    sets = [(f"{n}{'*' if act[j] else ''}", [j]) for j, n in enumerate(names)]
    sets += [(f"leg{i + 1} all", list(range(sl.start, sl.stop))) for i, sl in enumerate(robot.kin.joint_slices)]
    out = []
    for label, idx in sets:
        E = np.zeros_like(Q)
        E[:, idx] = 0.01 * Q[:, idx]
        left, chi2 = adequacy.unabsorbed(robot.kin.chains, a, Qs, gauge, E)
        out.append((label, left, chi2 / sigma ** 2))
    return out


def chi2_threshold(n_tests: int = 410, dof: int = 1) -> float:
    """The chi-square a single test needs to pass the check's family-wise p (bisection)."""
    lo, hi = 0.0, 500.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if adequacy._chi2_sf(mid, dof) * n_tests > adequacy.ADEQUACY_P else (lo, mid)
    return hi


def gain_detection(robot, clean: np.ndarray, sigma: float, draws: int) -> list[tuple]:
    """Per setup (leg1_q1, leg1_q2, leg1_q3, all of leg 1): (label, reported, named first,
    the first finding's shape, median estimated noise / sigma, median unseen passive RMS with
    the gain / without it)."""
    names = list(robot.joint_names)
    leg1 = list(range(robot.kin.joint_slices[0].start, robot.kin.joint_slices[0].stop))
    rows = []
    for label, idx in [(names[j], [j]) for j in leg1] + [("leg1 (every encoder)", leg1)]:
        rng = np.random.default_rng(5)
        flagged = named = far = 0
        shapes, sig, ratio = [], [], []
        for _ in range(draws):
            noisy = clean + rng.normal(0.0, sigma, clean.shape)
            G = noisy.copy()
            G[:, idx] *= 1.01
            base, res = cal.calibrate(robot, noisy[:N_FIT]), cal.calibrate(robot, G[:N_FIT])
            check, found = _model_check(res)
            flagged += not check.ok
            top = found[0]["joint"] if found else ""
            named += bool(found) and (top in [names[j] for j in idx] or top.startswith("leg1"))
            shapes += [found[0]["shape"]] if found else []
            sig.append(res.noise / sigma)
            E = clean.copy()                        # as the robot is used and validated: the encoders' noise-free
            E[:, idx] *= 1.01                       # readings, the gain included
            vg, v0 = predict_passive(res.model, E[N_FIT:]), predict_passive(base.model, clean[N_FIT:])
            near = vg.ok & v0.ok & (np.abs(vg.errors).max(axis=1) < FAR) & (np.abs(v0.errors).max(axis=1) < FAR)
            far += int(near.size - near.sum())
            ratio.append(float(np.sqrt(np.mean(vg.errors[near] ** 2) / np.mean(v0.errors[near] ** 2))))
        top_shape = max(set(shapes), key=shapes.count) if shapes else "-"
        rows.append((label, flagged, named, top_shape, float(np.median(sig)), float(np.median(ratio)), far))
    return rows


def main(argv=None) -> int:
    global N_FIT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="paper_rrrs,rrrs_roll,prrs")
    ap.add_argument("--sigmas", default="1e-4,1e-3")
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--effect-draws", type=int, default=10)
    ap.add_argument("--clean-draws", type=int, default=20)
    ap.add_argument("--sim-seed", type=int, default=1, help="simulation seed of the poses and the actual robot")
    ap.add_argument("--fit-poses", type=int, default=N_FIT, help="poses each calibration fits")
    ap.add_argument("--parts", default="coverage,effects,passive,clean,gain")
    args = ap.parse_args(argv)
    N_FIT = args.fit_poses
    warnings.simplefilter("ignore")
    sigmas = [float(s) for s in args.sigmas.split(",")]
    parts = args.parts.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots.split(","):
            robot = build(name, Path(tmp))
            sim = simulate(robot, N_FIT + N_HELD, seed=args.sim_seed)
            if "coverage" in parts:
                print(f"\n{name}: {args.draws} draws, {N_FIT} poses fitted, {N_HELD} unseen; coverage of the nominal "
                      "95 % intervals (passive joints | distances), scatter/std, held-out RMS / Cramer-Rao floor")
                for sigma in sigmas:
                    c = coverage(robot, sim, sigma, args.draws)
                    for key in ("posterior", "sandwich"):
                        p, ps, d, ds = c[key]
                        print(f"  sigma {sigma:g} {key:9s}: passive {100 * p:5.1f} % (scatter/std {ps:.2f}) | "
                              f"distances {100 * d:5.1f} % ({ds:.2f})")
                    print(f"  sigma {sigma:g} RMS/floor median {c['ratio_median']:.2f}, worst {c['ratio_max']:.2f}; "
                          f"far-off predictions {c['far']}, refused poses {c['failed']}, fits failing a check "
                          f"{c['not_converged']}")
            if "effects" in parts:
                for sigma in sigmas:
                    print(f"\n{name}, sigma {sigma:g}, noise estimated, {args.effect_draws} draws: unmodelled effects")
                    for label, joint, flagged, named, sig, held in effects(robot, sim, sigma, args.effect_draws):
                        print(f"  {label:17s} on {joint:20s}: model check failed {flagged}/{args.effect_draws}, "
                              f"joint named first {named}; estimated noise {sig:.2e} (x{sig / sigma:.1f}); "
                              f"unseen passive RMS {held:.2e}")
            if "passive" in parts:
                for sigma in sigmas:
                    est, est_text, stated_ok, text, kinds_ok, kinds_noise, said = passive_only(
                        robot, sim, sigma, args.effect_draws)
                    print(f"\n{name}, noise {sigma:g} on the passive joints only: estimated {est:.2e} "
                          f"(x{est / sigma:.2f}): {est_text}; stated for every joint: passes={stated_ok}: {text}; "
                          f"stated per kind: passes={kinds_ok} (sigma {kinds_noise:.2e}); noise estimated, "
                          f"'on the passive joints' said in {said['passive-only']}/{args.effect_draws} draws, "
                          f"and in {said['common']}/{args.effect_draws} draws of noise on every joint")
            if "clean" in parts:
                for sigma in sigmas:
                    alarms, what, worst = clean_alarms(robot, sim, sigma, args.clean_draws)
                    print(f"\n{name}, sigma {sigma:g}, clean readings, noise estimated: model check failed "
                          f"{alarms}/{args.clean_draws}" + (f" ({'; '.join(what)})" if what else "")
                          + (f"; largest share of a shape significant at p {adequacy.ADEQUACY_P:g}: {worst:.2f} "
                             f"(the rule asks {adequacy.SHARE_FLOOR:g})" if worst > 0 else
                             f"; no shape significant at p {adequacy.ADEQUACY_P:g}"))
            if "gain" in parts:
                crit = chi2_threshold()
                for tr, rot in REGIONS:
                    clean = region_readings(robot, tr, rot)
                    cols = gain_columns(robot, clean)
                    print(f"\n{name}, box +-{tr * 1e3:g} mm, +-{rot:g} deg, {N_FIT} poses: a 1 % gain, fraction "
                          f"of its effect the geometry leaves | chi-square at 1e-4 (threshold ~{crit:.0f}; * active)")
                    print("  " + "; ".join(f"{lab} {left:.1e} | {chi2:.3g}" for lab, left, chi2 in cols))
                    for label, flagged, named, shape, sig, ratio, far in gain_detection(robot, clean, 1e-4,
                                                                                        args.effect_draws):
                        print(f"  gain on {label:20s}: reported {flagged}/{args.effect_draws}, named first {named} "
                              f"(shape {shape}); estimated noise x{sig:.2f}; unseen passive RMS x{ratio:.2f} "
                              f"of the fit without the gain" + (f" ({far} pose-draws > {FAR} rad off left out)"
                                                                 if far else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
