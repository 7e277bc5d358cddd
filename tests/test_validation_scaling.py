"""modular_pkm.experiment.validation scales linearly (issue 12) and still predicts right.

* memory: validating N poses holds no N x N array (tracemalloc peak), and each
  pose walks its own number of forward-displacement sub-steps;
* the true robot predicts its own noise-free passive joints to round-off, and a
  pose whose start is far still gets there.
"""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from modular_pkm.experiment.simulation import simulate
from modular_pkm.experiment.validation import predict_passive, validate


@pytest.fixture(scope="module")
def readings(paper_robot):
    return simulate(paper_robot, 300, seed=3, errors="none").readings


def test_validate_memory_is_linear(paper_robot, readings):
    """1,200 poses: an N x N float matrix alone would be 11.5 MB, the old nearest-guess
    difference tensor 6 times that; the peak stays near a few per-pose arrays."""
    M = simulate(paper_robot, 1200, seed=5, errors="none").readings
    validate(paper_robot, M[:10])                   # warm caches (home, geometry)
    peaks = []
    for n in (300, 1200):
        tracemalloc.start()
        try:
            out = validate(paper_robot, M[:n])
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert out.failed == 0
    assert peaks[1] < 8 * 2 ** 20, f"peak {peaks[1] / 2 ** 20:.1f} MB"
    assert peaks[1] < 6 * peaks[0]                  # 4x the poses: about 4x the memory, not 16x


def test_true_robot_predicts_its_own_passive_joints(paper_robot, readings):
    out = validate(paper_robot, readings)
    assert out.failed == 0 and out.n_poses == len(readings)
    assert out.rms < 1e-9


def test_each_pose_walks_its_own_number_of_substeps(paper_robot, readings):
    """Half the poses start from pose 0 (a long walk), half from their own reading (one
    sub-step): every pose lands on its measured passive joints."""
    guesses = np.broadcast_to(readings[0], readings.shape).copy()
    guesses[1::2] = readings[1::2]
    out = predict_passive(paper_robot, readings, guesses)
    assert out.failed == 0
    assert np.max(np.abs(out.errors)) < 1e-9
