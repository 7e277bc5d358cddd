"""Batched 3-vector and 3x3 algebra, written out component by component.

numpy's general routines (``np.cross``, ``einsum``, stacked ``matmul``,
``linalg.det``/``solve``/``svd``) pay a per-call or per-matrix overhead that
dominates for thousands of 3-vectors; the forward displacement and the IK run
on exactly such batches. Each function here is the textbook formula on the
last axis, broadcasting over the leading ones.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from modular_pkm.model import poe


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis of (...,3) arrays.

    >>> cross(np.array([1.0, 0.0, 0.0]), np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
    array([[ 0.,  0.,  1.],
           [ 0., -1.,  0.]])
    """
    out = np.empty(np.broadcast_shapes(np.shape(a), np.shape(b)))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a . b over the last axis of (...,3) arrays.

    >>> dot(np.array([[1.0, 2.0, 3.0], [1.0, 0.0, 0.0]]), np.array([4.0, 5.0, 6.0]))
    array([32.,  4.])
    """
    out: np.ndarray = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]
    return out


def matvec(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R x for (...,3,3) R and (...,3) x (columns of R weighted by the entries of x).

    A quarter turn about z takes x to y:

    >>> matvec(poe.twist_exp([0, 0, 0, 0, 0, 1], np.pi / 2)[:3, :3], np.array([1.0, 0.0, 0.0])).round(12)
    array([0., 1., 0.])
    """
    out: np.ndarray = R[..., 0] * x[..., 0:1] + R[..., 1] * x[..., 1:2] + R[..., 2] * x[..., 2:3]
    return out


def vecmat(x: np.ndarray, J: np.ndarray) -> np.ndarray:
    """x^T J for (m,3) x and (m,3,k) J: (m,k) (rows of J weighted by the entries of x).

    >>> vecmat(np.array([[1.0, 0.0, 2.0]]), np.arange(6.0).reshape(1, 3, 2))
    array([[ 8., 11.]])
    """
    out: np.ndarray = x[:, 0, None] * J[:, 0] + x[:, 1, None] * J[:, 1] + x[:, 2, None] * J[:, 2]
    return out


def det3(J: np.ndarray) -> np.ndarray:
    """det J = r_0 . (r_1 x r_2) for (...,3,3) J with rows r_i.

    >>> det3(np.diag([2.0, 4.0, 8.0])), det3(np.ones((3, 3)))
    (np.float64(64.0), np.float64(0.0))
    """
    return dot(J[..., 0, :], cross(J[..., 1, :], J[..., 2, :]))


def solve3(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """x with J x = e for (m,3,3) J, (m,3) e by the adjugate (Cramer's rule):

        x = (e_0 (r_1 x r_2) + e_1 (r_2 x r_0) + e_2 (r_0 x r_1)) / det J

    Rows with det J = 0 come back inf/NaN (the caller falls back to least squares).

    >>> solve3(np.diag([2.0, 4.0, 8.0])[None], np.array([[2.0, 4.0, 8.0]]))
    array([[1., 1., 1.]])
    """
    r0, r1, r2 = J[:, 0], J[:, 1], J[:, 2]
    c0 = cross(r1, r2)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: np.ndarray = (c0 * e[:, 0:1] + cross(r2, r0) * e[:, 1:2] + cross(r0, r1) * e[:, 2:3]) / dot(r0, c0)[:, None]
    return out


def unit(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x / |x| over the last axis, and |x| (rows with |x| = 0 give NaN).

    >>> unit(np.array([[3.0, 4.0, 0.0]]))
    (array([[0.6, 0.8, 0. ]]), array([5.]))
    """
    n = np.sqrt(dot(x, x))
    with np.errstate(invalid="ignore", divide="ignore"):
        return x / n[..., None], n


def rotate_about(w: npt.ArrayLike, r: npt.ArrayLike, theta: npt.ArrayLike, x: np.ndarray) -> np.ndarray:
    """Points x (...,3) turned by theta (...) about the axis with unit direction w
    through r (Rodrigues: r + cos u + sin (w x u) + (1 - cos)(u . w) w, u = x - r).

    (2, 0, 0) a quarter turn about the vertical through (1, 0, 0):

    >>> rotate_about([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], np.pi / 2, np.array([2.0, 0.0, 0.0])).round(12)
    array([1., 1., 0.])
    """
    through = np.asarray(r, dtype=float)
    u = x - through
    th = np.asarray(theta, dtype=float)
    c, s = np.cos(th)[..., None], np.sin(th)[..., None]
    axis = np.broadcast_to(np.asarray(w, dtype=float), u.shape)
    out: np.ndarray = through + c * u + s * cross(axis, u) + (1.0 - c) * dot(u, axis)[..., None] * axis
    return out


def rotvec_to_matrix(v: npt.ArrayLike) -> np.ndarray:
    """Rotation matrices (m,3,3) from rotation vectors (m,3) (Rodrigues, eq. 6).

    A quarter turn about z takes x to y; the zero vector is no turn:

    >>> rotvec_to_matrix([[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]]).round(12)[:, :, 0]
    array([[0., 1., 0.],
           [1., 0., 0.]])
    """
    vectors = np.asarray(v, dtype=float)
    th = np.linalg.norm(vectors, axis=1)
    W = poe.skew(vectors / np.where(th > 0, th, 1.0)[:, None])
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    out: np.ndarray = np.eye(3) + s * W + (1 - c) * W @ W
    return out
