"""The one-dimensional leg IK (kinematics/sweep.py) for every leg type the catalogue builds,
checked against Pinocchio's forward kinematics and the iterative (damped least squares) solver."""
from __future__ import annotations

import numpy as np
import pytest

from modular_pkm import design as D
from modular_pkm.kinematics import ik, sweep
from modular_pkm.model.pinocchio_legs import pinocchio_leg_end

# one working leg of each type (the shipped table's default axes, DEFAULT_AXES), and RRR legs
# whose consecutive axes do not meet (yyz: 1 and 2 parallel) or do (xzy: the paper's)
LEGS = [("RRR", "yyz"), ("RRR", "xzy"), ("RRP", "xzz"), ("RPR", "xzy"), ("PRR", "zxz"),
        ("RPP", "yxy"), ("PRP", "zyy"), ("PPR", "zyy")]


@pytest.fixture(scope="module", params=LEGS, ids=lambda p: "/".join(p))
def leg_tree(request):
    tree, legs = D.build_tree(D.design_assembly(D.LegDesign(*request.param)))
    return tree, legs


def _wrapped(d, revolute):
    return np.where(revolute, (d + np.pi) % (2 * np.pi) - np.pi, d)


def _drawn_leg_ends(leg_tree, n: int, seed: int):
    """Leg 1, n joint vectors drawn within its limits (and +-pi), and their leg ends by Pinocchio."""
    tree, legs = leg_tree
    L = legs.legs[0]
    Q = np.random.default_rng(seed).uniform(np.maximum(L.lower, -np.pi), np.minimum(L.upper, np.pi), (n, L.n))
    return L, Q, np.array([pinocchio_leg_end(tree, 0, q) for q in Q])


def test_sweep_finds_the_joints_pinocchio_places(leg_tree):
    """Random joints within the limits -> the leg end by Pinocchio -> the sweep's branches:
    every branch puts the end there (POE and Pinocchio), and one of them is the joints we drew."""
    tree, legs = leg_tree
    L, Q, X = _drawn_leg_ends(leg_tree, 24, seed=7)
    branches = ik.leg_branches_batch(legs, 0, X, method="sweep")
    found = 0
    for q, x, sols in zip(Q, X, branches):
        assert sols, f"no branch for a reachable point {x}"
        for s in sols:
            assert np.linalg.norm(pinocchio_leg_end(tree, 0, s) - x) < 1e-9
            assert np.all(s >= L.lower - 1e-12) and np.all(s <= L.upper + 1e-12)
        found += any(np.max(np.abs(_wrapped(s - q, L.chain.revolute))) < 1e-6 for s in sols)
    assert found >= 23     # a drawn pose within ~1e-3 of a leg singularity may show as a double root


def test_sweep_agrees_with_damped_least_squares(leg_tree):
    """What the iterative solver finds from spread starts, the sweep finds too (a superset of
    branches); the nearest-to-seed pick of leg_ik_batch is a solution either way."""
    tree, legs = leg_tree
    L, Q, X = _drawn_leg_ends(leg_tree, 6, seed=3)
    by_sweep = ik.leg_branches_batch(legs, 0, X, method="sweep")
    by_dls = ik.leg_branches_batch(legs, 0, X, method="dls")
    for s_sols, d_sols in zip(by_sweep, by_dls):
        for d in d_sols:
            assert any(np.max(np.abs(_wrapped(s - d, L.chain.revolute))) < 1e-6 for s in s_sols)
    Qa, ok = ik.leg_ik_batch(legs, 0, X, seeds=Q + 0.01)
    assert ok.all()
    assert np.max(np.abs(_wrapped(Qa - Q, L.chain.revolute))) < 1e-6   # the branch next to the seed


def test_sweep_says_out_of_reach():
    tree, legs = D.build_tree(D.design_assembly(D.LegDesign("PRR", "zxz")))
    L = legs.legs[0]
    far = L.chain.frames[0][:3, 3] + [0.0, 0.0, 5.0]
    res = ik.leg_ik(legs, 0, far)
    assert not res.ok and "out of reach" in res.reason


def test_degenerate_legs_have_no_sweep():
    """A leg whose joint 3 cannot move its end relative to joint 2 (or a chain that is not
    three R/P joints) has no sweep: damped least squares stays its solver."""
    tree, legs = D.build_tree(D.design_assembly(D.LegDesign("PPP", "zzz")))
    L = legs.legs[0]
    assert sweep.sweep_geometry(L.chain, L.lower, L.upper) is None
