"""The seed paper's measurement simulation (section 5) on any robot.

1. sample reachable poses on the nominal robot; its IK gives the active joints;
2. perturb the nominal kinematics with the errors of Table I (the "actual" robot);
3. the actual robot's numerical forward displacement at those active readings
   gives the passive readings;
4. add Gaussian encoder noise.

The actual robot is built in memory (:func:`modular_pkm.model.robot.with_kinematics`: a
copy of the nominal Pinocchio model with the perturbed joint placements) and keeps the
nominal robot's working mode. Nothing here writes a file: :func:`simulate` returns a
:class:`Simulation`, whose ``actual`` robot :func:`~modular_pkm.model.robot.write_robot`
writes and whose ``readings`` :func:`~modular_pkm.io.measurements.write_measurements` does.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, Optional, Sequence, TypeVar, Union, overload

import numpy as np

from modular_pkm import kinematics as kin
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import KinematicModel, ModelLike, as_model
from modular_pkm.model.robot import Robot, with_kinematics
from modular_pkm.support.arrays import BoolArray, FloatArray
from modular_pkm.support.errors import UserError
from modular_pkm.support.memory import require_memory

if TYPE_CHECKING:
    from modular_pkm.support.progress import Progress

#: Table I of the seed paper in SI units (m, rad).
TABLE1: dict[str, Any] = {
    "dt": (0.002, 0.002, 0.002, 0.02, 0.02, 0.02),  # dt_ij = (dv, dw): T^a(0) = T(0) e^{dt}
    "ds_angle": 0.02,      # ds_ij: the axis w = z tilts to (0, sin .02, cos .02)
    "dq_active": 0.02,     # dq_ij, j != 3 (active joints), rad
    "dq_passive": 0.0,     # dq_i3
    "dq_prismatic": 0.002, # not in the paper: a prismatic active joint's offset, m
    "dp": (0.002, 0.002, 0.002),  # dp'_i on the leg-end point p'_i
    "da": (0.002, 0.002, 0.002),  # da_12, da_23, da_31 on the anchor distances
}

ERROR_MODES = ("table1", "random", "none")

#: bytes a simulated pose takes at the peak (tracemalloc, paper robot, 1,000-4,000 poses: 5.5 kB; the
#: sampled candidates, their IK and the four per-pose results): a size beyond the machine is refused
BYTES_PER_POSE = 6000.0

#: Encoder noise above this (rad for revolute joints, m for prismatic ones), or above
#: NOISE_RANGE_FRACTION of the smallest joint range of that kind, is warned about: no encoder
#: is that bad, it is rather a value in the wrong unit (degrees, mm) or a typo.
NOISE_DOUBTFUL = {"rad": 0.05, "m": 0.01}
NOISE_RANGE_FRACTION = 0.1


class NoiseWarning(UserWarning):
    """A simulated encoder noise no real encoder has (the command line shows it as one line)."""


def check_noise(model: KinematicModel, noise: float) -> None:
    """Refuse a negative or non-finite ``noise``; warn (:class:`NoiseWarning`) when it is more
    than NOISE_DOUBTFUL or NOISE_RANGE_FRACTION of the smallest limited joint range of a kind.

    >>> check_noise(paper_robot.kin, 1e-4)           # a good encoder: nothing to say
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as seen:
    ...     warnings.simplefilter("always")
    ...     check_noise(paper_robot.kin, 0.5)        # degrees taken for radians?
    >>> print(seen[0].message)
    noise 0.5 rad on the revolute joints is more than 0.05 rad: no encoder is that noisy (a value in degrees or mm, or a typo?)
    >>> check_noise(paper_robot.kin, -1.0)
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: noise must be a finite number >= 0, got -1.0
    """
    if not np.isfinite(noise) or noise < 0:
        raise UserError(f"noise must be a finite number >= 0, got {noise}")
    span = np.asarray(model.upper, dtype=float) - np.asarray(model.lower, dtype=float)
    for mask, kind, unit in ((model.revolute_mask, "revolute", "rad"), (model.prismatic_mask, "prismatic", "m")):
        if not np.any(mask):
            continue
        limited = np.flatnonzero(np.asarray(mask, dtype=bool) & np.isfinite(span))
        cap, why = NOISE_DOUBTFUL[unit], f"{NOISE_DOUBTFUL[unit]:g} {unit}"
        if limited.size:
            j = int(limited[np.argmin(span[limited])])
            if NOISE_RANGE_FRACTION * span[j] < cap:
                cap = float(NOISE_RANGE_FRACTION * span[j])
                why = (f"a tenth of the smallest {kind} joint range ({model.joint_names[j]}: "
                       f"{span[j]:.4g} {unit})")
        if noise > cap:
            warnings.warn(f"noise {noise:g} {unit} on the {kind} joints is more than {why}: no encoder is that "
                          f"noisy (a value in degrees or mm, or a typo?)", NoiseWarning, stacklevel=3)
            return


def tilt_rotation(axis: Sequence[float] | FloatArray, angle: float) -> FloatArray:
    """The rotation R_t that tilts a unit joint axis ``axis`` by ``angle``.

    For the local z axis it is Rx(-angle), taking z to (0, sin a, cos a): Table I's
    ds = (0, 0, 0, 0, sin .02, -1 + cos .02). In general the rotation is about
    axis x e_y (or axis x e_z when axis is along y), normalised.

    >>> R = tilt_rotation([0, 0, 1], 0.02)
    >>> np.round(R @ [0, 0, 1], 6)                   # (0, sin .02, cos .02)
    array([0.      , 0.019999, 0.9998  ])
    >>> float(np.round(np.degrees(np.arccos((R @ [1, 0, 0]) @ [1, 0, 0])), 9))   # x, the tilt axis, stays
    0.0
    """
    w = np.asarray(axis, dtype=float)
    w = w / np.linalg.norm(w)
    u = np.cross(w, [0.0, 1.0, 0.0])
    if np.linalg.norm(u) < 1e-9:
        u = np.cross(w, [0.0, 0.0, 1.0])
    u = u / np.linalg.norm(u)
    R: FloatArray = poe.twist_exp(np.concatenate([np.zeros(3), u]), angle)[:3, :3]
    return R


def _hom(R: Optional[FloatArray] = None, p: Optional[FloatArray] = None) -> FloatArray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def perturb_chain(chain: poe.Chain, dt: FloatArray, tilt: FloatArray, dq: FloatArray,
                  dp: Sequence[float] | FloatArray) -> poe.Chain:
    """A chain whose nominal twists and readings realise the paper's perturbed leg.

    Paper (sec. 5, step 3): T^a_{j-1,j}(0) = T_{j-1,j}(0) e^{dt_j}, tilted twists
    s'_j = (R_t,j v_j, R_t,j w_j), joint offsets dq_j and p'^a = p' + dp' (Table I
    calls it dp''_i; the text's step 3 puts it on p'_i, and so do we). Its leg end is

        p = prod_j T^a_{j-1,j}(0) e^{s'_j (q_j + dq_j)} p'^a.

    The URDF keeps the nominal axes, so fold the errors into the frames exactly:
    e^{s' q} = R_t e^{s q} R_t^T (conjugation) and e^{s (q + dq)} = e^{s dq} e^{s q}:

        F_j  = R_t,j-1^T T_{j-1,j}(0) e^{dt_j} R_t,j e^{s_j dq_j}    (R_t,0 = I)
        tip  = R_t,n^T [tip rotation, p' + dp']

    ``dt`` (n,6), ``tilt`` (n,) angles, ``dq`` (n,), ``dp`` (3,).

    Only a joint offset: the leg end at q is the nominal one at q + dq.

    >>> leg = paper_robot.kin.legs[0].chain
    >>> moved = perturb_chain(leg, np.zeros((3, 6)), np.zeros(3), np.array([0.02, 0, 0]), np.zeros(3))
    >>> q = np.array([[0.1, 0.2, 0.3]])
    >>> bool(np.allclose(poe.chain_points(moved, q), poe.chain_points(leg, q + [0.02, 0, 0]), atol=1e-15))
    True
    """
    frames = []
    prev = np.eye(4)
    for j in range(chain.n):
        s = chain.twists[j]
        axis = s[3:] if chain.revolute[j] else s[:3]
        Rt = _hom(tilt_rotation(axis, float(tilt[j])))
        F = prev @ chain.frames[j] @ poe.twist_exp(dt[j], 1.0) @ Rt @ poe.twist_exp(s, float(dq[j]))
        frames.append(F)
        prev = poe.inv_se3(Rt)
    tip = chain.tip.copy()
    tip[:3, 3] = tip[:3, 3] + np.asarray(dp, dtype=float)
    return poe.replace_chain(chain, frames=np.array(frames), tip=prev @ tip)


def actual_robot_chains(robot: ModelLike, errors: str = "table1",
                        seed: int = 0) -> tuple[list[poe.Chain], FloatArray]:
    """The "actual" robot of the paper's simulation: (chains, anchor_points (k,3)).

    ``table1``: Table I's values on every leg -- dt on every dyad, the 0.02 rad
    axis tilt on every joint, dq = 0.02 rad on active joints (0 on passive ones;
    2 mm on a prismatic active joint, our choice), dp' = 2 mm on each leg-end
    point and 2 mm on each anchor distance. ``random``: the same magnitudes with
    random signs drawn from ``seed``. ``none``: the nominal robot.

    Table I lengthens each anchor distance by 2 mm:

    >>> from modular_pkm.model.kinematic_model import anchor_pairs
    >>> chains, anchors = actual_robot_chains(paper_robot, "table1")
    >>> a0 = [float(np.linalg.norm(np.subtract(*paper_robot.anchor_points[[j, i]]))) for i, j in anchor_pairs(3)]
    >>> a = [float(np.linalg.norm(anchors[j] - anchors[i])) for i, j in anchor_pairs(3)]
    >>> np.round(np.subtract(a, a0), 12).tolist()
    [0.002, 0.002, 0.002]
    """
    if errors not in ERROR_MODES:
        raise UserError(f"unknown error model '{errors}' (choose from {', '.join(ERROR_MODES)})")
    model = as_model(robot)
    chains = model.chains
    anchors = model.anchor_points.copy()
    if errors == "none":
        return chains, anchors
    if len(model.legs) != 3:
        raise UserError(f"{model.source}: the Table I errors are defined for three legs, "
                        f"this robot has {len(model.legs)}")
    rng = np.random.default_rng(seed)

    def sign(shape: int | tuple[int, ...]) -> FloatArray:
        return np.ones(shape) if errors == "table1" else rng.choice([-1.0, 1.0], size=shape)

    out = []
    for leg in model.legs:
        c = leg.chain
        dt = np.asarray(TABLE1["dt"]) * sign((c.n, 6))
        tilt = TABLE1["ds_angle"] * sign(c.n)
        dq = np.where(leg.active_mask, np.where(c.revolute, TABLE1["dq_active"], TABLE1["dq_prismatic"]),
                      TABLE1["dq_passive"]) * sign(c.n)
        dp = np.asarray(TABLE1["dp"]) * sign(3)
        out.append(perturb_chain(c, dt, tilt, dq, dp))
    a0 = np.array([np.linalg.norm(anchors[j] - anchors[i]) for i, j in model.anchor_pairs])
    placed: FloatArray = kin.anchors_with_distances(anchors, a0 + np.asarray(TABLE1["da"]) * sign(3))
    return out, placed


def actual_model(robot: ModelLike, errors: str = "table1", seed: int = 0) -> KinematicModel:
    """The "actual" robot's kinematic model (:func:`actual_robot_chains`), in the nominal
    robot's working mode (the machine is assembled as the nominal model says).

    >>> actual = actual_model(paper_robot, "table1")
    >>> actual.mode.branches == paper_robot.kin.mode.branches
    True
    >>> actual.source.endswith("(simulated actual robot, errors=table1, seed=0)")
    True
    """
    model = as_model(robot)
    chains, anchors = actual_robot_chains(model, errors, seed)
    return kin.with_geometry(model, chains=chains, anchor_points=anchors,
                             source=f"{model.source} (simulated actual robot, errors={errors}, seed={seed})")


def _progress(total: int, enabled: bool) -> Optional[Progress]:
    if not enabled:
        return None
    from modular_pkm.support.progress import progress
    return progress(total, "forward displacement", unit="pose")


#: what the actual robot of a simulation is: a Robot for a Robot, else a kinematic model
Actual = TypeVar("Actual", bound=Union[Robot, KinematicModel], covariant=True)


@dataclass(frozen=True, eq=False, repr=False)
class Simulation(Generic[Actual]):
    """What :func:`simulate` made: the readings of an "actual" robot and that robot.

    ``readings`` (n, N): what the encoders read, in ``robot.joint_names`` order:
    ``actual_joints`` plus the Gaussian noise. ``actual``: the actual robot (a
    :class:`~modular_pkm.model.robot.Robot` built in memory when :func:`simulate` was
    given one, else its kinematic model), in the nominal robot's working mode;
    :func:`~modular_pkm.model.robot.write_robot` writes it (``note`` says what it is).
    ``nominal_poses`` (n, 4, 4): the platform poses T_B,A sampled on the nominal robot;
    ``nominal_joints`` (n, N): their nominal IK; ``actual_joints`` (n, N): the actual
    robot's joints at the same active joints (noise-free), its platform at
    ``actual_poses`` (n, 4, 4). ``passive_rms``: RMS of actual minus nominal passive
    joints (rad): how far the errors move them. ``resampled``: poses replaced because
    the actual robot's forward displacement failed there.

    The actual robot predicts its own noise-free joints; written, its URDF says what it is:

    >>> sim = mp.simulate(paper_robot, 3, seed=1, noise=1e-5)
    >>> bool(mp.validate(sim.actual, sim.actual_joints).rms < 1e-9)
    True
    >>> path = mp.write_robot(sim.actual, tmp / "actual.urdf", note=sim.note)
    >>> "simulated actual robot, errors=table1, seed=1 by modular-pkm" in path.read_text()
    True
    """

    readings: FloatArray
    actual: Actual
    nominal_poses: FloatArray
    actual_poses: FloatArray
    nominal_joints: FloatArray
    actual_joints: FloatArray
    passive_rms: float
    resampled: int
    errors: str
    noise: float
    seed: int

    @property
    def n_poses(self) -> int:
        return int(self.readings.shape[0])

    @property
    def note(self) -> str:
        """What the actual robot is, for the header of its URDF (``write_robot(..., note=)``)."""
        return f"simulated actual robot, errors={self.errors}, seed={self.seed}"

    def __repr__(self) -> str:
        return (f"Simulation({self.n_poses} poses of {as_model(self.actual).name!r}, errors={self.errors}, "
                f"seed={self.seed}, noise {self.noise:g}: passive joints moved {self.passive_rms:.3g} rad RMS, "
                f"{self.resampled} resampled)")


@overload
def simulate(robot: Robot, n_poses: int, *, seed: int = 0, noise: float = 0.0, errors: str = "table1",
             progress: Optional[bool] = None, chunk: int = 500) -> Simulation[Robot]: ...


@overload
def simulate(robot: KinematicModel, n_poses: int, *, seed: int = 0, noise: float = 0.0, errors: str = "table1",
             progress: Optional[bool] = None, chunk: int = 500) -> Simulation[KinematicModel]: ...


def simulate(robot: ModelLike, n_poses: int, *, seed: int = 0, noise: float = 0.0, errors: str = "table1",
             progress: Optional[bool] = None, chunk: int = 500) -> Simulation[Robot] | Simulation[KinematicModel]:
    """Simulated joint readings of the "actual" robot (the paper's section 5 protocol);
    nothing is written (:func:`~modular_pkm.model.robot.write_robot` writes ``.actual``).

    The active joints come from the nominal IK of ``n_poses`` random reachable
    poses (:func:`~modular_pkm.kinematics.sample_poses`, in the working mode; for a
    Robot also collision-free), the passive ones from the actual robot's
    (:func:`actual_model`: errors ``table1``, ``random`` or ``none``) numerical
    forward displacement at those active joints, started from the nominal joints; a
    pose where it fails is replaced by a fresh one. Then Gaussian noise of standard
    deviation ``noise`` (rad, or m for prismatic joints) on every joint (a
    :class:`NoiseWarning` when no encoder is that noisy, :func:`check_noise`). Progress
    on stderr (:mod:`modular_pkm.support.progress`) when ``progress`` is True, or by
    default beyond 2,000 poses; ``chunk`` poses per forward-displacement batch.

    >>> sim = mp.simulate(paper_robot, 4, seed=0)
    >>> sim.readings.shape, sim.resampled
    ((4, 9), 0)
    >>> sim
    Simulation(4 poses of 'paper_rrrs', errors=table1, seed=0, noise 0: passive joints moved 0.0081 rad RMS,
               0 resampled)

    The active readings are the nominal IK's; the passive ones are the actual robot's,
    8 mrad RMS away from the nominal IK's:

    >>> act = paper_robot.kin.active_mask
    >>> bool(np.array_equal(sim.readings[:, act], sim.nominal_joints[:, act]))
    True
    >>> d = sim.readings[:, ~act] - sim.nominal_joints[:, ~act]
    >>> float(np.sqrt(np.mean(d ** 2)))
    0.0081
    """
    robot = kin.as_robot(robot)          # a Robot, a model, or a URDF path
    if n_poses < 1:
        raise UserError(f"n_poses must be at least 1, got {n_poses}")
    require_memory(f"{n_poses} poses", n_poses, BYTES_PER_POSE, "pose",
                   advice="simulate fewer poses per run (another --seed each) and join the CSVs")
    model = as_model(robot)
    check_noise(model, noise)
    if np.all(model.active_mask):   # `active: true` on every joint: nothing follows the actual robot
        raise UserError(f"{model.source}: every joint is active; simulate needs passive joints, "
                        "whose readings follow the actual robot's forward displacement")
    actual_kin = actual_model(model, errors, seed)
    actual: Robot | KinematicModel = with_kinematics(robot, actual_kin) if isinstance(robot, Robot) else actual_kin
    rng = np.random.default_rng(seed)
    home = kin.home_pose(model)
    act, pas, _ = kin.index_sets(model)
    bar = _progress(n_poses, n_poses > 2000 if progress is None else progress)
    keep: dict[str, list[FloatArray]] = {"nominal_poses": [], "nominal_joints": [], "actual_joints": [],
                                         "actual_poses": []}
    got, rounds, resampled = 0, 0, 0
    while got < n_poses:
        rounds += 1
        if rounds > 20:
            raise UserError(f"{model.source}: the actual robot's forward displacement failed for "
                            f"too many poses ({got} of {n_poses} found)")
        need = n_poses - got
        # the robot itself, not only its model: the sampler drops poses where its bodies collide
        poses, nominal = kin.sample_poses(robot, need, seed=int(rng.integers(2 ** 31)), home=home)
        for s in range(0, need, chunk):
            sl = slice(s, min(s + chunk, need))
            J, T, ok = kin.forward_displacement_batch(actual_kin, nominal[sl][:, act], nominal[sl])
            resampled += int((~ok).sum())
            for k, v in (("nominal_poses", poses[sl]), ("nominal_joints", nominal[sl]),
                         ("actual_joints", J), ("actual_poses", T)):
                keep[k].append(v[ok])
            got += int(ok.sum())
            if bar is not None:
                bar.update(int(ok.sum()))
    if bar is not None:
        bar.close()
    out = {k: np.concatenate(v)[:n_poses] for k, v in keep.items()}
    exact = out["actual_joints"]
    readings = exact + rng.normal(0.0, noise, exact.shape) if noise > 0 else exact.copy()
    d = exact[:, pas] - out["nominal_joints"][:, pas]
    common: dict[str, Any] = dict(
        readings=readings, nominal_poses=out["nominal_poses"], actual_poses=out["actual_poses"],
        nominal_joints=out["nominal_joints"], actual_joints=exact,
        passive_rms=float(np.sqrt(np.mean(d ** 2))) if d.size else 0.0, resampled=resampled, errors=errors,
        noise=float(noise), seed=seed)
    if isinstance(actual, Robot):
        return Simulation(actual=actual, **common)
    return Simulation(actual=actual_kin, **common)


def simulate_at(robot: ModelLike, joints: FloatArray, noise: float = 0.0, errors: str = "table1",
                seed: int = 0) -> tuple[FloatArray, BoolArray]:
    """Readings of the "actual" robot (:func:`actual_model`) at given poses: its forward
    displacement at the active joints of ``joints`` (n, N), started from them, plus Gaussian
    noise.  For planned poses (``modular-pkm plan-poses``).  Returns (readings, ok).

    At the nominal home joints the actual robot's active joints are those commanded:

    >>> home = paper_robot.kin.mode.home_joints[None]
    >>> readings, ok = simulate_at(paper_robot, home)
    >>> ok.tolist(), bool(np.array_equal(readings[:, paper_robot.active_mask], home[:, paper_robot.active_mask]))
    ([True], True)
    """
    model = as_model(robot)
    check_noise(model, noise)
    actual_kin = actual_model(model, errors, seed)
    joints = np.asarray(joints, dtype=float)
    act = model.active_mask
    X, _, ok = kin.forward_displacement_batch(actual_kin, joints[:, act], joints)
    rng = np.random.default_rng(seed)
    readings: FloatArray = X + rng.normal(0.0, noise, X.shape) if noise > 0 else X
    return readings, np.asarray(ok, dtype=bool)
