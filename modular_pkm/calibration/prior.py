"""The prior on the corrections: manufacturing and assembly tolerances of the modules (MAP).

A module is mounted with a small error at its joint frame j: ``T(0) exp(e)``
with ``e = (e_v, e_w) ~ N(0, diag(tau_p^2 I, tau_a^2 I))`` (position and
orientation tolerance of the module, from ``urdf_modules/catalogue.yaml``,
section ``tolerances``).  The calibration's parameters correct frames on the
left, in frame j-1 (eq. 30): ``exp(x) T(0) = T(0) exp(e)``, so
``x = Ad_{T(0)} e`` and the prior's square-root information is

    L_j = diag(1/tau) Ad_{T(0)^-1},        -2 log p(x) = |L x|^2 + const.

The leg-end points get ``tau_tip`` per axis and the anchor distances
``tau_distance``.  The MAP estimate minimises ``|W y|^2 / sigma^2 + |L x|^2``;
directions that the distance errors cannot see stay at the prior's mean (no
correction), as the paper's minimum-norm step leaves them.
"""
from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np
import numpy.typing as npt

from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import KinematicModel, ModelLike, as_model
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.errors import UserError

#: which catalogue tolerance applies to a joint frame
FRAME_MODULE = {("revolute", True): "rotary_actuator", ("prismatic", True): "linear_actuator",
                ("revolute", False): "passive_joint", ("prismatic", False): "passive_joint"}


@dataclass(frozen=True)
class Prior:
    """Gaussian prior on x (eq. 27 layout): ``sqrt_info`` L (n, n), the marginal std (n,) and
    where each tolerance comes from (``sources``: the catalogue's notes, per module)."""

    sqrt_info: FloatArray
    std: FloatArray
    sources: Mapping[str, Any] = field(default_factory=dict)

    def whitened(self, x: npt.ArrayLike) -> FloatArray:
        """``L x``: each component in tolerance standard deviations.

        >>> Prior(np.diag([1e3, 1e2]), np.array([1e-3, 1e-2])).whitened([2e-3, -1e-2])
        array([ 2., -1.])
        """
        Lx: FloatArray = self.sqrt_info @ np.asarray(x, dtype=float)
        return Lx


def adjoint(T: FloatArray) -> FloatArray:
    """``Ad_T`` (6, 6) for twists ordered (v, w): ``[[R, p^ R], [0, R]]``: the twist of frame
    T's coordinates in the outer frame, ``exp((Ad_T e)^) = T exp(e^) T^-1``.

    A rotation about z seen from a frame 1 m along x moves that frame's origin along y:

    >>> T = np.eye(4); T[0, 3] = 1.0
    >>> adjoint(T) @ [0, 0, 0, 0, 0, 1]
    array([ 0., -1.,  0.,  0.,  0.,  1.])
    """
    R, p = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[:3, 3:] = poe.skew(p) @ R
    A[3:, 3:] = R
    return A


def catalogue_tolerances(catalogue: Optional[Mapping[str, Any]] = None) -> dict[str, Any]:
    """The ``tolerances`` section of the module catalogue, checked (positive numbers, a source).
    Default: the installed catalogue's (read once per file version: parsing the YAML costs
    more than a calibration).

    >>> tol = catalogue_tolerances()
    >>> sorted(tol)[:3], tol["platform"]["distance"] > 0
    (['linear_actuator', 'passive_joint', 'platform'], True)
    >>> catalogue_tolerances({"modules": {}})
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: catalogue.yaml: no 'tolerances' section (needed for the calibration prior;
    use --prior none for the paper's plain least squares)
    """
    if catalogue is None:
        from modular_pkm.description.modules import library_dir
        path = library_dir() / "catalogue.yaml"
        return _installed_tolerances(str(path), path.stat().st_mtime_ns)
    return _checked_tolerances(catalogue)


@functools.lru_cache(maxsize=4)
def _installed_tolerances(path: str, mtime_ns: int) -> dict[str, Any]:
    from modular_pkm.description.modules import load_catalogue
    return _checked_tolerances(load_catalogue(path))


def _checked_tolerances(catalogue: Mapping[str, Any]) -> dict[str, Any]:
    tol = catalogue.get("tolerances") if isinstance(catalogue, dict) else None
    need = {"rotary_actuator": ("position", "angle"), "linear_actuator": ("position", "angle"),
            "passive_joint": ("position", "angle"), "spherical_joint": ("position",), "platform": ("distance",)}
    if not isinstance(tol, dict):
        raise UserError("catalogue.yaml: no 'tolerances' section (needed for the calibration prior; "
                        "use --prior none for the paper's plain least squares)")
    for mod, keys in need.items():
        entry = tol.get(mod)
        if not isinstance(entry, dict):
            raise UserError(f"catalogue.yaml: tolerances.{mod} is missing")
        for key in keys:
            v = entry.get(key)
            if not isinstance(v, (int, float)) or not v > 0:
                raise UserError(f"catalogue.yaml: tolerances.{mod}.{key} must be a positive number, got {v!r}")
        src = entry.get("source")
        missing = [key for key in keys if not (isinstance(src, dict) and str(src.get(key) or "").strip())]
        if missing:
            raise UserError(f"catalogue.yaml: tolerances.{mod}.{missing[0]} needs a source "
                            f"(under source: '{missing[0]}: \"estimated: why\"')")
    return tol


def tolerance_prior(robot: ModelLike, tolerances: Optional[Mapping[str, Any]] = None) -> Prior:
    """The prior of the module docstring for ``robot``'s legs (nominal frames).

    With the catalogue's tolerances, once per (frozen) model and catalogue version.

    The paper robot's 66 parameters; an anchor distance's std is the platform's tolerance:

    >>> prior = tolerance_prior(paper_robot)
    >>> prior.sqrt_info.shape, bool(prior.std[-1] == catalogue_tolerances()["platform"]["distance"])
    ((66, 66), True)
    """
    tol = catalogue_tolerances() if tolerances is None else tolerances
    robot = as_model(robot)
    if tolerances is not None:
        return _tolerance_prior(robot, tol)
    cached = _CATALOGUE_PRIORS.get(robot)
    if cached is None or cached[0] is not tol:      # catalogue_tolerances gives one dict per file version
        cached = _CATALOGUE_PRIORS[robot] = (tol, _tolerance_prior(robot, tol))
    return cached[1]


#: catalogue priors by model: a model is frozen, its prior a function of it and the catalogue
_CATALOGUE_PRIORS: weakref.WeakKeyDictionary[KinematicModel, tuple[Mapping[str, Any], Prior]] = \
    weakref.WeakKeyDictionary()


def _tolerance_prior(robot: KinematicModel, tol: Mapping[str, Any]) -> Prior:
    chains = robot.chains
    layout = ParameterLayout(tuple(c.n for c in chains))
    L = np.zeros((layout.n, layout.n))
    std = np.zeros(layout.n)
    for i, (leg, c) in enumerate(zip(robot.legs, chains)):
        o = layout.leg_offsets[i]
        for j in range(c.n):
            t = tol[FRAME_MODULE[(c.joint_types[j], bool(leg.active[j]))]]
            tau = np.array([t["position"]] * 3 + [t["angle"]] * 3, dtype=float)
            sl = slice(o + 6 * j, o + 6 * j + 6)
            L[sl, sl] = adjoint(poe.inv_se3(c.frames[j])) / tau[:, None]
            A = adjoint(c.frames[j])
            std[sl] = np.sqrt(np.einsum("ij,j,ij->i", A, tau ** 2, A))
        s = slice(o + 6 * c.n, o + 6 * c.n + 3)
        L[s, s] = np.eye(3) / tol["spherical_joint"]["position"]
        std[s] = tol["spherical_joint"]["position"]
    ds = layout.distance_slice
    L[ds, ds] = np.eye(layout.n_pairs) / tol["platform"]["distance"]
    std[ds] = tol["platform"]["distance"]
    L.setflags(write=False)         # shared by every calibration of this model
    std.setflags(write=False)
    return Prior(sqrt_info=L, std=std, sources={k: v.get("source") for k, v in tol.items() if isinstance(v, dict)})
