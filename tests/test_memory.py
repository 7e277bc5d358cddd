"""Bounded memory: sizes beyond the machine refused up front (one line, nothing written), and the
calibration's streamed route (poses in blocks) equal to the dense one."""
import pytest

from conftest import cli_run, one_error_line
from modular_pkm.support import memory


def test_available_memory_is_capped_by_the_environment(monkeypatch):
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "100M")
    assert memory.available_bytes() <= 100 * 2 ** 20
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "0")
    with pytest.raises(memory.UserError, match="not a size"):
        memory.available_bytes()


@pytest.mark.parametrize("args, words", [
    (["simulate", "{urdf}", "--poses", "100000000", "-o", "{out}"], ["100000000 poses", "of memory", "a pose"]),
    (["plan-poses", "{urdf}", "--candidates", "200000000", "-o", "{out}"],
     ["--candidates 200000000", "of memory", "a candidate"]),
])
def test_huge_sizes_are_refused_up_front(paper_urdf, tmp_path, monkeypatch, args, words):
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "64G")      # the same answer on a bigger machine
    out = tmp_path / "out.csv"
    result = cli_run(*[a.format(urdf=paper_urdf, out=out) for a in args])
    line = one_error_line(result, *words)
    assert "available" in line
    assert not out.exists() and not list(tmp_path.iterdir())


def _numbers(report, path=""):
    """Every number of a report (nested dicts and lists) by its path."""
    if isinstance(report, dict):
        for k, v in report.items():
            yield from _numbers(v, f"{path}/{k}")
    elif isinstance(report, (list, tuple)):
        for i, v in enumerate(report):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(report, (int, float)) and not isinstance(report, bool):
        yield path, float(report)


def _streamed(monkeypatch):
    """Make every fit of more than 100 poses stream its rows, in blocks of 64 poses."""
    from modular_pkm.calibration import batch, pose_rows
    monkeypatch.setattr(pose_rows, "STREAM_POSES", 100)
    monkeypatch.setattr(batch, "POSE_BLOCK", 64)


@pytest.mark.parametrize("config", ["paper_rrrs", "prrs"])
def test_streamed_calibration_equals_the_dense_one(generated, monkeypatch, config):
    """The same readings calibrated with the rows kept (dense) and streamed over 5 pose blocks: every
    figure of the report agrees to round-off, amplified by the problem's condition (measured: 4e-10
    relative for paper_rrrs, 2e-8 for prrs, whose scale the prismatic joints fix), the model too."""
    import numpy as np

    import modular_pkm as mp
    from modular_pkm.calibration.pose_rows import streams
    robot = mp.load_robot(generated(config))
    readings = mp.simulate(robot, 300, seed=4, noise=1e-4).readings
    dense = mp.calibrate(robot, readings)
    assert dense.fit.jacobians is not None          # kept: 300 poses are far below STREAM_POSES
    _streamed(monkeypatch)
    assert streams(300)
    streamed = mp.calibrate(robot, readings)
    assert streamed.fit.jacobians is None           # made block by block, not kept
    assert dense.converged and streamed.converged
    a, b = dict(_numbers(dense.report)), dict(_numbers(streamed.report))
    assert a.keys() == b.keys()
    scale = {p.split("[")[0]: max(abs(v) for q, v in a.items() if q.split("[")[0] == p.split("[")[0]) for p in a}
    off = {p: (a[p], b[p]) for p in a if abs(a[p] - b[p]) > 1e-7 * max(abs(a[p]), 1e-3 * scale[p.split("[")[0]], 1e-300)}
    assert not off, off
    for leg_a, leg_b in zip(dense.model.chains, streamed.model.chains):
        assert np.allclose(leg_a.frames, leg_b.frames, rtol=0, atol=1e-10)     # m, rad: sub-nanometre


def test_streamed_fit_with_per_joint_noise_equals_the_dense_one(generated, monkeypatch):
    """A noise stated per kind of joint (each pose whitened by its own joints' noise) and the
    uncertainty's sandwich and per-pose prediction std: streamed as dense (measured: 3e-10 relative)."""
    import numpy as np

    import modular_pkm as mp
    robot = mp.load_robot(generated("paper_rrrs"))
    readings = mp.simulate(robot, 300, seed=3, noise=1e-4).readings
    noise = "active=1e-4,passive=5e-5"
    dense = mp.calibrate(robot, readings, noise=noise)
    _streamed(monkeypatch)
    streamed = mp.calibrate(robot, readings, noise=noise)
    assert dense.fit.jacobians is not None and streamed.fit.jacobians is None
    ud, us = dense.uncertainty, streamed.uncertainty
    for a, b in [(dense.rms, streamed.rms), (ud.parameter_std_sandwich, us.parameter_std_sandwich),
                 (list(ud.distance_std.values()), list(us.distance_std.values())),
                 (list(ud.distance_std_sandwich.values()), list(us.distance_std_sandwich.values())),
                 (ud.pose_distance_std, us.pose_distance_std), (ud.pose_passive_std, us.pose_passive_std)]:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape and np.max(np.abs(a - b)) <= 1e-7 * np.max(np.abs(a))
    assert [(c.name, c.ok) for c in dense.trust_checks] == [(c.name, c.ok) for c in streamed.trust_checks]


def test_streamed_fit_of_exact_readings_reaches_round_off(paper_robot, monkeypatch):
    """Exact readings (the fit ends at round-off, where the directions the distances cannot see are
    fixed by round-off alone): streamed, the fit still converges to the same residual and model."""
    import numpy as np

    import modular_pkm as mp
    readings = mp.simulate(paper_robot, 200, seed=2).readings
    dense = mp.calibrate(paper_robot, readings)
    _streamed(monkeypatch)
    streamed = mp.calibrate(paper_robot, readings)
    assert streamed.converged and streamed.rms < 1e-12 and dense.rms < 1e-12
    assert streamed.rank == dense.rank and streamed.rank_gauged == dense.rank_gauged
    assert np.allclose(streamed.distances, dense.distances, rtol=0, atol=1e-9)
    assert np.allclose(streamed.fit.d_final, dense.fit.d_final, rtol=0, atol=1e-12)


def test_validation_in_pose_blocks_equals_one_batch(paper_robot, monkeypatch):
    """Each pose is predicted on its own, so blocks of 7 poses give every pose's error exactly as
    one batch of all 30 does."""
    import numpy as np

    import modular_pkm as mp
    from modular_pkm.experiment import validation
    readings = mp.simulate(paper_robot, 30, seed=8, noise=1e-4).readings
    whole = mp.validate(paper_robot, readings)
    monkeypatch.setattr(validation, "POSE_BLOCK", 7)
    blocked = mp.validate(paper_robot, readings)
    assert np.array_equal(blocked.errors, whole.errors) and np.array_equal(blocked.ok, whole.ok)
    assert whole.failed == 0 and 1e-4 < whole.rms < 1e-1


@pytest.mark.parametrize("limit, words", [
    ("20M", ["needs about 30 MB of memory (1 kB a pose)", "calibrate from a subset"]),   # the fit
    ("4M", ["of memory (2.5 B a byte of the file)", "split the file"]),                 # reading the file
])
def test_calibrating_more_than_the_machine_holds_is_refused_up_front(paper_robot, paper_urdf, tmp_path,
                                                                      monkeypatch, limit, words):
    """30,000 poses with 20 MB to spare: refused after reading the file, before the fit (one line,
    exit 2, nothing written); with 4 MB the file is not even read."""
    import numpy as np

    import modular_pkm as mp
    base = mp.simulate(paper_robot, 50, seed=9).readings
    rows = np.tile(base, (600, 1)) + np.random.default_rng(0).normal(0.0, 1e-6, (30000, base.shape[1]))
    csv = mp.write_readings(tmp_path / "m.csv", paper_robot, rows)
    monkeypatch.setenv(memory.LIMIT_VARIABLE, limit)
    out = tmp_path / "out"
    out.mkdir()
    result = cli_run("calibrate", paper_urdf, csv, "-o", out / "c.urdf", "--report", out / "r.json")
    line = one_error_line(result, str(csv), *words)
    assert "available" in line and not list(out.iterdir())
