"""Poses from a recorded joint-state stream: still segments, averaged, with their scatter.

A lab records the joints while the robot is driven through the planned poses and dwells at each
(``ros2 bag record /joint_states``). A stream is a time series of messages, each carrying some
joints' positions (rad, m), as :class:`JointStates` holds it; :mod:`modular_pkm.io.rosbag` reads
one from a bag. This module is the pure part, numpy only:

* :func:`check_clock`: the message times increase, without jumps (a clock step, a gap);
* :func:`select_joints`: the robot's joints found among the recorded names (``--map`` renames);
* :func:`joint_speeds`: each joint's speed at each message, over a centred window of half-width
  h (:data:`WINDOW_S`): ``|q(t + h) - q(t - h)| / 2h``, each joint interpolated from its own
  samples, so encoder noise sigma contributes only ``sigma / (sqrt 2 h)`` and a message that
  lacks a joint is no gap;
* :func:`still_segments`: maximal runs of messages at which every joint's speed is below a
  threshold, lasting at least a dwell time, less h at each end. A sample just after a motion
  starts can still read slow (its window sees only the motion's first, slow part); trimmed by h,
  every sample kept has its whole window, and so itself, inside the still run;
* :func:`average_segments`: each segment's mean (one pose), the samples' standard deviation
  and count per joint;
* :func:`standard_error`, :func:`pooled_noise`: the noise of the averaged readings,
  ``std / sqrt(n)`` for independent samples, and its root mean square over poses and joints,
  the one sigma ``calibrate --noise from-readings`` uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np
import numpy.typing as npt

from modular_pkm.support.arrays import BoolArray, FloatArray, IntArray
from modular_pkm.support.errors import MeasurementError

#: Half-width (s) of the window over which a joint's speed is measured.
WINDOW_S = 0.1
#: A step between consecutive message times longer than this (s) is a clock jump (or a gap in
#: the recording), which no still segment may span.
JUMP_S = 1.0
#: Defaults of ``modular-pkm readings``: the dwell time (s) and the speed (rad/s, m/s) below
#: which a joint counts as still.
MIN_STILL_S = 1.0
MAX_SPEED = 0.01


@dataclass(frozen=True)
class JointStates:
    """A joint-state stream: ``times`` (k,) s, increasing; ``names`` (J,) of the recorded joints;
    ``positions`` (k, J), NaN where a message did not carry that joint; ``source``: the file (and
    topic) the errors name."""

    times: FloatArray
    names: tuple[str, ...]
    positions: FloatArray
    source: str


@dataclass(frozen=True)
class Averaged:
    """One pose per still segment: ``mean`` (m, N) and ``std`` (m, N) of its samples, ``samples``
    (m, N) how many were averaged per joint, ``spans`` (m, 2) the segment's first and last time (s)."""

    mean: FloatArray
    std: FloatArray
    samples: IntArray
    spans: FloatArray


def check_clock(times: npt.ArrayLike, source: str, jump: float = JUMP_S) -> None:
    """MeasurementError (``SOURCE: problem``) when message times go back (out of order) or
    step by more than ``jump`` s (a clock jump, forward or back, or a gap in the recording).

    >>> check_clock([0.0, 0.01, 0.02], "run.bag")
    >>> check_clock([0.0, 0.02, 0.01], "run.bag")
    Traceback (most recent call last):
    modular_pkm.support.errors.MeasurementError: run.bag: messages out of order: message 3 is stamped 0.01 s before message 2 ...
    """
    t = np.asarray(times, dtype=float)
    if not np.all(np.isfinite(t)):
        raise MeasurementError.at(source, f"message {int(np.flatnonzero(~np.isfinite(t))[0]) + 1} has no valid time")
    dt = np.diff(t)
    big = np.flatnonzero(np.abs(dt) > jump)
    back = np.flatnonzero(dt < 0)
    if big.size and (not back.size or big[0] <= back[0]):
        i = int(big[0])
        way = "forward" if dt[i] > 0 else "back"
        raise MeasurementError.at(source, f"the clock jumps {way} by {abs(dt[i]):.3g} s between messages {i + 1} and "
                                  f"{i + 2} (t = {t[i] - t[0]:.3f} s into the recording; steps over {jump:g} s are "
                                  "a clock step or a gap): record again, or cut the bag there")
    if back.size:
        i = int(back[0])
        raise MeasurementError.at(source, f"messages out of order: message {i + 2} is stamped {-dt[i]:.3g} s before "
                                  f"message {i + 1} (t = {t[i] - t[0]:.3f} s into the recording; two publishers "
                                  "on the topic, or header stamps not from one clock?)")


def select_joints(recorded: Sequence[str], wanted: Sequence[str], mapping: Mapping[str, str],
                  source: str) -> list[int]:
    """For each of the robot's joints ``wanted``, its column among the ``recorded`` names, after
    renaming by ``mapping`` (recorded name -> robot joint). Recorded joints that are not the
    robot's (a gripper, a conveyor) are ignored.

    MeasurementError naming a ``mapping`` key that was not recorded or value that is not a robot
    joint, and the robot joints never published (with the recorded names that matched none).

    >>> select_joints(["j3", "a", "j1"], ["j1", "q2", "j3"], {"a": "q2"}, "run.bag")
    [2, 1, 0]
    >>> select_joints(["j1", "b"], ["j1", "q2"], {}, "run.bag")
    Traceback (most recent call last):
    modular_pkm.support.errors.MeasurementError: run.bag: robot joints never published: q2; recorded joints ... b ...
    """
    bad_from = [k for k in mapping if k not in recorded]
    if bad_from:
        raise MeasurementError.at(source, f"--map renames {', '.join(bad_from)}, not recorded "
                                  f"(recorded joints: {', '.join(recorded)})")
    bad_to = [v for v in mapping.values() if v not in wanted]
    if bad_to:
        raise MeasurementError.at(source, f"--map names {', '.join(bad_to)}, not a joint of the robot "
                                  f"(its joints: {', '.join(wanted)})")
    renamed = [mapping.get(n, n) for n in recorded]
    twice = sorted({n for n in renamed if n in wanted and renamed.count(n) > 1})
    if twice:
        raise MeasurementError.at(source, f"joints recorded under two names: {', '.join(twice)} (check --map)")
    missing = [n for n in wanted if n not in renamed]
    if missing:
        others = [n for n, r in zip(recorded, renamed) if r not in wanted]
        hint = (f"; recorded joints that are not the robot's: {', '.join(others)} (rename them with "
                f"--map RECORDED=ROBOT,...)") if others else ""
        raise MeasurementError.at(source, f"robot joints never published: {', '.join(missing)}{hint}")
    return [renamed.index(n) for n in wanted]


def unwrap_revolute(positions: npt.ArrayLike, revolute: npt.ArrayLike) -> FloatArray:
    """``positions`` (k, N) with each revolute column (``revolute`` (N,) mask) unwrapped over its
    own samples (NaN kept): a joint standing at pi and read as +-pi averages to pi, not 0.

    >>> unwrap_revolute([[3.14], [-3.14], [np.nan], [3.13]], [True]).round(4).ravel().tolist()
    [3.14, 3.1432, nan, 3.13]
    """
    X = np.array(positions, dtype=float)
    for j in np.flatnonzero(np.asarray(revolute, dtype=bool)):
        ok = np.isfinite(X[:, j])
        X[ok, j] = np.unwrap(X[ok, j])
    return X


def joint_speeds(times: npt.ArrayLike, positions: npt.ArrayLike, half_window: float = WINDOW_S) -> FloatArray:
    """Each joint's speed (k, N) at each message time: ``|q(t + h) - q(t - h)| / 2h`` with q
    interpolated linearly from the joint's own samples (held at the ends; NaN: not carried).

    A joint moving at 0.5 rad/s reads 0.5 away from the ends:

    >>> t = np.arange(0.0, 1.0, 0.01)
    >>> v = joint_speeds(t, 0.5 * t[:, None])
    >>> bool(np.allclose(v[10:-10], 0.5))
    True
    """
    t = np.asarray(times, dtype=float)
    X = np.asarray(positions, dtype=float)
    v = np.empty(X.shape)
    for j in range(X.shape[1]):
        ok = np.isfinite(X[:, j])
        tj, qj = t[ok], X[ok, j]
        if tj.size == 0:
            v[:, j] = np.nan
            continue
        v[:, j] = np.abs(np.interp(t + half_window, tj, qj) - np.interp(t - half_window, tj, qj)) / (2 * half_window)
    return v


def still_mask(times: npt.ArrayLike, positions: npt.ArrayLike, max_speed: float,
               half_window: float = WINDOW_S) -> BoolArray:
    """Whether every joint's :func:`joint_speeds` is below ``max_speed`` at each message (k,)."""
    v = joint_speeds(times, positions, half_window)
    return np.asarray(np.all(v < max_speed, axis=1), dtype=bool)


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """(start, stop) index ranges (stop exclusive) of the True runs of ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def still_segments(times: npt.ArrayLike, positions: npt.ArrayLike, max_speed: float = MAX_SPEED,
                   min_still: float = MIN_STILL_S, half_window: float = WINDOW_S) -> list[tuple[int, int]]:
    """(start, stop) index ranges (stop exclusive) of the samples to average: the runs of
    messages at which every joint is still (:func:`still_mask`) lasting at least ``min_still`` s
    (first to last message time), each less ``half_window`` s at both ends (module docstring).

    Two dwells of 1.5 s joined by a 1 s move at 0.2 rad/s (100 Hz): still 0.0-1.4 s and 2.6-3.99 s,
    averaged 0.1-1.3 s and 2.7-3.89 s:

    >>> t = np.arange(0.0, 4.0, 0.01)
    >>> q = np.clip(t - 1.5, 0.0, 1.0)[:, None] * 0.2
    >>> [(round(float(t[a]), 2), round(float(t[b - 1]), 2)) for a, b in still_segments(t, q)]
    [(0.1, 1.3), (2.7, 3.89)]
    """
    t = np.asarray(times, dtype=float)
    out = []
    for a, b in _runs(still_mask(t, positions, max_speed, half_window)):
        if t[b - 1] - t[a] < min_still:
            continue
        lo = int(np.searchsorted(t, t[a] + half_window - 1e-9, side="left"))
        hi = int(np.searchsorted(t, t[b - 1] - half_window + 1e-9, side="right"))
        if hi > lo:
            out.append((lo, hi))
    return out


def longest_still(times: npt.ArrayLike, positions: npt.ArrayLike, max_speed: float,
                  half_window: float = WINDOW_S) -> float:
    """The longest still run's duration (s; 0 if no message is still): what an error says."""
    t = np.asarray(times, dtype=float)
    runs = _runs(still_mask(t, positions, max_speed, half_window))
    return max((float(t[b - 1] - t[a]) for a, b in runs), default=0.0)


def average_segments(positions: npt.ArrayLike, segments: Sequence[tuple[int, int]],
                     times: Optional[npt.ArrayLike] = None) -> Averaged:
    """Each segment's mean, sample standard deviation (ddof 1) and sample count per joint (NaN:
    not carried, not counted); ``spans`` from ``times`` (NaN without).

    >>> avg = average_segments([[1.0, 0.0], [3.0, np.nan], [5.0, 2.0], [9.0, 9.0]], [(0, 3)])
    >>> avg.mean.tolist(), avg.std.tolist(), avg.samples.tolist()
    ([[3.0, 1.0]], [[2.0, 1.4142135623730951]], [[3, 2]])
    """
    X = np.asarray(positions, dtype=float)
    t = np.full(X.shape[0], np.nan) if times is None else np.asarray(times, dtype=float)
    m, N = len(segments), X.shape[1]
    mean, std, n, spans = np.empty((m, N)), np.empty((m, N)), np.empty((m, N), dtype=np.intp), np.empty((m, 2))
    for i, (a, b) in enumerate(segments):
        S = X[a:b]
        ok = np.isfinite(S)
        n[i] = ok.sum(axis=0)
        mean[i] = np.where(ok, S, 0.0).sum(axis=0) / np.maximum(n[i], 1)
        dev = np.where(ok, S - mean[i], 0.0)
        std[i] = np.sqrt((dev ** 2).sum(axis=0) / np.maximum(n[i] - 1, 1))
        spans[i] = t[a], t[b - 1]
    return Averaged(mean=mean, std=std, samples=n, spans=spans)


def poses_from_joint_states(states: JointStates, joint_names: Sequence[str], revolute: npt.ArrayLike,
                            mapping: Optional[Mapping[str, str]] = None, max_speed: float = MAX_SPEED,
                            min_still: float = MIN_STILL_S) -> Averaged:
    """The averaged still poses of ``states`` in ``joint_names`` order: :func:`check_clock`,
    :func:`select_joints`, revolute joints unwrapped, :func:`still_segments` (a segment where
    some joint has fewer than 2 samples is dropped), :func:`average_segments`.

    MeasurementError for a clock that goes back or jumps, a joint never published (also: only
    NaN), or no still segment (with the longest still stretch found)."""
    src = states.source
    if states.times.size == 0:
        raise MeasurementError.at(src, "no messages")
    check_clock(states.times, src)
    cols = select_joints(states.names, joint_names, dict(mapping or {}), src)
    X = unwrap_revolute(states.positions[:, cols], revolute)
    empty = [n for n, c in zip(joint_names, X.T) if not np.any(np.isfinite(c))]
    if empty:
        raise MeasurementError.at(src, f"robot joints never published (no finite position): {', '.join(empty)}")
    segments = still_segments(states.times, X, max_speed, min_still)
    avg = average_segments(X, segments, states.times)
    keep = np.all(avg.samples >= 2, axis=1)
    if not np.any(keep):
        longest = longest_still(states.times, X, max_speed)
        raise MeasurementError.at(src, f"no still segment: no stretch of {min_still:g} s with every joint slower than "
                                  f"{max_speed:g} rad/s (m/s); the longest still stretch lasts {longest:.3g} s "
                                  "(--min-still, --max-speed)")
    return Averaged(mean=avg.mean[keep], std=avg.std[keep], samples=avg.samples[keep], spans=avg.spans[keep])


def standard_error(samples: npt.ArrayLike, std: npt.ArrayLike) -> FloatArray:
    """The noise of each averaged reading (m, N): ``std / sqrt(n)`` (independent samples).

    >>> standard_error([[100, 4]], [[1e-4, 2e-4]]).tolist()
    [[1e-05, 0.0001]]
    """
    se: FloatArray = np.asarray(std, dtype=float) / np.sqrt(np.asarray(samples, dtype=float))
    return se


def pooled_noise(samples: npt.ArrayLike, std: npt.ArrayLike) -> float:
    """One reading noise (rad, m) for a table of averaged readings: the root mean square of their
    :func:`standard_error` over poses and joints, ``sqrt(mean(std^2 / n))``.

    >>> pooled_noise([[100, 100]], [[1e-4, 1e-4]])
    1e-05
    """
    se = standard_error(samples, std)
    return float(math.sqrt(float(np.mean(se ** 2))))
