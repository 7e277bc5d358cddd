"""modular_pkm.validation scales linearly in memory (issue 12) and still predicts right.

* the chunked nearest-guess search equals a brute-force search, for any chunk
  size, and never holds an N x N distance matrix (tracemalloc peak);
* per-pose sub-step counts: the true robot predicts its own noise-free passive
  joints to round-off, and a pose whose neighbour is far still gets there.
"""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from modular_pkm.simulation import simulate
from modular_pkm.validation import nearest_guesses, predict_passive, validate


@pytest.fixture(scope="module")
def readings(paper_robot):
    return simulate(paper_robot, 300, seed=3, errors="none")[0]


def brute_force_nearest(robot, pool, targets, exclude_self):
    act = robot.active_mask
    D = np.linalg.norm(targets[:, None, act] - pool[None, :, act], axis=2)
    if exclude_self:
        np.fill_diagonal(D, np.inf)
    return pool[np.argmin(D, axis=1)]


@pytest.mark.parametrize("chunk_bytes", [1, 8 * 300 * 7, 2 ** 20])
@pytest.mark.parametrize("exclude_self", [False, True])
def test_chunked_nearest_guesses_equal_brute_force(paper_robot, readings, chunk_bytes, exclude_self):
    pool, targets = readings, readings if exclude_self else readings[::7] + 0.01
    got = nearest_guesses(paper_robot, pool, targets, exclude_self=exclude_self, chunk_bytes=chunk_bytes)
    np.testing.assert_array_equal(got, brute_force_nearest(paper_robot, pool, targets, exclude_self))
    if exclude_self:
        assert not np.any(np.all(got == readings, axis=1))      # never its own reading


def test_nearest_guesses_memory_is_linear(paper_robot):
    """3,000 poses: an N x N float matrix would be 72 MB (x 6 for the old difference tensor)."""
    rng = np.random.default_rng(0)
    M = rng.uniform(-1, 1, (3000, len(paper_robot.joint_names)))
    tracemalloc.start()
    try:
        nearest_guesses(paper_robot, M, M, exclude_self=True)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2 ** 20, f"peak {peak / 2 ** 20:.1f} MB"


def test_true_robot_predicts_its_own_passive_joints(paper_robot, readings):
    out = validate(paper_robot, readings)
    assert out["failed"] == 0 and out["n_poses"] == len(readings)
    assert out["rms"] < 1e-9


def test_each_pose_walks_its_own_number_of_substeps(paper_robot, readings):
    """One guess far off (every pose starts from pose 0) and the rest next to their targets:
    every pose still lands on its measured passive joints."""
    guesses = np.broadcast_to(readings[0], readings.shape).copy()
    guesses[1::2] = readings[1::2]                      # half start at their own reading (0 sub-steps' walk)
    out = predict_passive(paper_robot, readings, guesses)
    assert out["failed"] == 0
    assert np.max(np.abs(out["errors"])) < 1e-9
