"""The best similarity between point sets (Umeyama), against a second route: generic nonlinear least squares."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from modular_pkm.viz.alignment import gauge_free_residuals, scale_is_free, similarity_fit


def _least_squares_fit(P, Q, scale):
    """Minimise sum |P - (s R Q + t)|^2 over (rotation vector, t, log s) from the identity."""
    def res(x):
        s = np.exp(x[6]) if scale else 1.0
        return (P - (s * Q @ Rotation.from_rotvec(x[:3]).as_matrix().T + x[3:6])).ravel()

    x = least_squares(res, np.zeros(7), xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    return (np.exp(x[6]) if scale else 1.0), Rotation.from_rotvec(x[:3]).as_matrix(), x[3:6]


@pytest.mark.parametrize("scale", [True, False])
def test_umeyama_equals_nonlinear_least_squares(scale):
    rng = np.random.default_rng(4)
    Q = rng.normal(size=(30, 3)) * 0.3
    R_true = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix()
    P = 1.003 * Q @ R_true.T + [0.01, -0.02, 0.005] + 1e-4 * rng.normal(size=Q.shape)
    g = similarity_fit(P, Q, scale=scale)
    s, R, t = _least_squares_fit(P, Q, scale)
    assert g.s == pytest.approx(s, rel=1e-9)
    np.testing.assert_allclose(g.R, R, atol=1e-8)
    np.testing.assert_allclose(g.t, t, atol=1e-9)
    assert np.linalg.det(g.R) == pytest.approx(1.0)
    if not scale:
        assert g.s == 1.0


def test_exact_similarity_is_recovered_and_leaves_zero_residual():
    rng = np.random.default_rng(1)
    Q = rng.normal(size=(9, 3))
    R = Rotation.from_rotvec([1.0, 2.0, -0.5]).as_matrix()
    P = 0.8 * Q @ R.T + [1.0, 2.0, 3.0]
    r, g = gauge_free_residuals(P, Q)
    assert r.max() < 1e-12 and g.s == pytest.approx(0.8)
    np.testing.assert_allclose(g.matrix[:3, :3], 0.8 * R, atol=1e-12)
    # the rigid fit cannot absorb the scale: a residual remains
    assert gauge_free_residuals(P, Q, scale=False)[0].max() > 1e-2


def test_a_mirror_image_is_not_fitted_by_a_reflection():
    Q = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    P = Q * [1, 1, -1]                                    # reflected: no rotation maps it exactly
    g = similarity_fit(P, Q)
    assert np.linalg.det(g.R) == pytest.approx(1.0)
    assert np.linalg.norm(P - g.apply(Q), axis=1).max() > 0.1


def test_scale_is_free_only_without_linear_joints(paper_robot, generated):
    from modular_pkm.kinematics import load_robot

    assert scale_is_free(paper_robot)
    assert not scale_is_free(load_robot(generated("prrs")))
