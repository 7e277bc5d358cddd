"""Batched 3-vector and 3x3 algebra, written out component by component.

numpy's general routines (``np.cross``, ``einsum``, stacked ``matmul``,
``linalg.det``/``solve``/``svd``) pay a per-call or per-matrix overhead that
dominates for thousands of 3-vectors; the forward displacement and the IK run
on exactly such batches. Each function here is the textbook formula on the
last axis, broadcasting over the leading ones.
"""
from __future__ import annotations

import numpy as np

from modular_pkm.model import poe


def cross(a, b):
    """a x b over the last axis of (...,3) arrays."""
    out = np.empty(np.broadcast_shapes(np.shape(a), np.shape(b)))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def dot(a, b):
    """a . b over the last axis of (...,3) arrays."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def matvec(R, x):
    """R x for (...,3,3) R and (...,3) x (columns of R weighted by the entries of x)."""
    return R[..., 0] * x[..., 0:1] + R[..., 1] * x[..., 1:2] + R[..., 2] * x[..., 2:3]


def vecmat(x, J):
    """x^T J for (m,3) x and (m,3,k) J: (m,k) (rows of J weighted by the entries of x)."""
    return x[:, 0, None] * J[:, 0] + x[:, 1, None] * J[:, 1] + x[:, 2, None] * J[:, 2]


def det3(J):
    """det J = r_0 . (r_1 x r_2) for (...,3,3) J with rows r_i."""
    return dot(J[..., 0, :], cross(J[..., 1, :], J[..., 2, :]))


def solve3(J, e):
    """x with J x = e for (m,3,3) J, (m,3) e by the adjugate (Cramer's rule):

        x = (e_0 (r_1 x r_2) + e_1 (r_2 x r_0) + e_2 (r_0 x r_1)) / det J

    Rows with det J = 0 come back inf/NaN (the caller falls back to least squares).
    Example: J = diag(2, 4, 8), e = (2, 4, 8) gives x = (1, 1, 1)."""
    r0, r1, r2 = J[:, 0], J[:, 1], J[:, 2]
    c0 = cross(r1, r2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (c0 * e[:, 0:1] + cross(r2, r0) * e[:, 1:2] + cross(r0, r1) * e[:, 2:3]) / dot(r0, c0)[:, None]


def unit(x):
    """x / |x| over the last axis, and |x| (rows with |x| = 0 give NaN)."""
    n = np.sqrt(dot(x, x))
    with np.errstate(invalid="ignore", divide="ignore"):
        return x / n[..., None], n


def rotate_about(w, r, theta, x):
    """Points x (...,3) turned by theta (...) about the axis with unit direction w
    through r (Rodrigues: r + cos u + sin (w x u) + (1 - cos)(u . w) w, u = x - r)."""
    u = x - r
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    w = np.broadcast_to(w, u.shape)
    return r + c * u + s * cross(w, u) + (1.0 - c) * dot(u, w)[..., None] * w


def rotvec_to_matrix(v) -> np.ndarray:
    """Rotation matrices (m,3,3) from rotation vectors (m,3) (Rodrigues, eq. 6)."""
    v = np.asarray(v, dtype=float)
    th = np.linalg.norm(v, axis=1)
    W = poe.skew(v / np.where(th > 0, th, 1.0)[:, None])
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3) + s * W + (1 - c) * W @ W
