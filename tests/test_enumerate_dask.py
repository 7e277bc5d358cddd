"""enumerate on Dask: same table as serial, cache read before any worker starts, --jobs bounded."""
import pytest

from conftest import cli_run, one_error_line
from modular_pkm import design as D
from modular_pkm.design import enumeration

SMALL = [D.LegDesign("RRR", "xzy"), D.LegDesign("RRR", "yyy")]


@pytest.mark.slow
def test_local_cluster_table_equals_the_serial_one(tmp_path):
    pytest.importorskip("dask.distributed")
    serial = D.enumerate_designs(SMALL, cache_dir=tmp_path / "serial", progress=False)
    seen = []
    on_dask = D.enumerate_designs(SMALL, cache_dir=tmp_path / "dask", jobs=2, progress=False,
                                  on_row=lambda i, row: seen.append(i))
    assert sorted(seen) == [0, 1]                       # every row streamed in once
    assert [r["design"] for r in on_dask] == [d.name for d in SMALL]   # table order, not finish order
    assert on_dask == serial
    assert D.works(serial[0]) and not D.works(serial[1])   # a mixed table, so equality means something


def test_cached_designs_never_reach_a_worker(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    rows = D.enumerate_designs(SMALL[1:2], cache_dir=cache, progress=False)

    def no_cluster(*a, **k):
        raise AssertionError("a worker was started for a cached design")

    monkeypatch.setattr(enumeration, "_run_on_dask", no_cluster)
    assert D.enumerate_designs(SMALL[1:2], cache_dir=cache, jobs=100, progress=False) == rows


@pytest.mark.parametrize("jobs", ["0", "-1", "100000"])
def test_jobs_out_of_range_is_refused(tmp_path, jobs):
    one_error_line(cli_run("enumerate", "--jobs", jobs, "--cache", tmp_path), "--jobs must be a whole number from 1 to")


@pytest.mark.slow
def test_scheduler_address_runs_on_that_cluster(tmp_path):
    """--scheduler ADDRESS sends the uncached designs to an existing cluster; a bad address is one line."""
    distributed = pytest.importorskip("dask.distributed")
    spec = tmp_path / "s.yaml"
    spec.write_text("joints: [RRR]\naxes: [yyy]\n")            # degenerate: quick to evaluate
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = cli_run("enumerate", "--spec", spec, "--cache", tmp_path / "c", "--scheduler", cluster.scheduler_address,
                      "-o", tmp_path / "t.csv")
        with distributed.Client(cluster) as client:
            prefixes = client.run_on_scheduler(lambda dask_scheduler: sorted(dask_scheduler.task_prefixes))
    assert res.exit_code == 0, res.output
    assert "RRR/yyy" in (tmp_path / "t.csv").read_text()
    assert "design" in prefixes            # the design task ran on that cluster's scheduler
    one_error_line(cli_run("enumerate", "--spec", spec, "--cache", tmp_path / "d", "--scheduler", "tcp://127.0.0.1:9"),
                   "--scheduler tcp://127.0.0.1:9: cannot connect")


def test_a_killed_run_resumes_from_its_cache(tmp_path):
    """enumerate killed (SIGKILL) half-way leaves only whole rows in its cache; the rerun takes
    them as they are (not recomputed: same files, same times) and computes the rest."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "s.yaml"
    spec.write_text("joints: [RRR]\naxes: [yyy, xyx, xzy, yyz]\n")   # two quick (degenerate), two slow
    cache = tmp_path / "cache"
    cmd = [sys.executable, "-m", "modular_pkm.cli", "enumerate", "--spec", str(spec), "--cache", str(cache),
           "-o", str(tmp_path / "t.csv")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(cache.glob("*.json"))) < 2 and proc.poll() is None:
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    first = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    assert 2 <= len(first) < 4 and not (tmp_path / "t.csv").exists()     # killed before the end
    assert all(json.loads(p.read_text())["design"] for p in cache.glob("*.json"))   # whole rows only
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert {p: cache.joinpath(p).stat().st_mtime_ns for p in first} == first   # taken, not recomputed
    assert len(list(cache.glob("*.json"))) == 4
    table = (tmp_path / "t.csv").read_text().splitlines()
    assert len(table) == 5 and {ln.split(",")[0] for ln in table[1:]} == {"RRR/yyy", "RRR/xyx", "RRR/xzy", "RRR/yyz"}


@pytest.mark.slow
def test_a_cluster_that_fails_mid_run_is_one_line(tmp_path):
    """The scheduler of --scheduler shut down while enumerate runs: exit 2, one line that names the
    cluster and the cache the finished rows are in, no traceback; the rerun resumes from them."""
    import subprocess
    import sys
    import time

    distributed = pytest.importorskip("dask.distributed")
    spec = tmp_path / "s.yaml"
    spec.write_text("joints: [RRR]\naxes: [yyy, xyx, xzy, yyz, xxy, xxz]\n")
    cache = tmp_path / "cache"
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
    address = cluster.scheduler_address
    cmd = [sys.executable, "-m", "modular_pkm.cli", "enumerate", "--spec", str(spec), "--cache", str(cache),
           "--scheduler", address, "-o", str(tmp_path / "t.csv"), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(cache.glob("*.json"))) < 2 and proc.poll() is None:
            time.sleep(0.05)
    finally:
        cluster.close()
    _, err = proc.communicate(timeout=300)
    lines = [ln for ln in err.splitlines() if ln.startswith("modular-pkm: error:")]
    assert proc.returncode == 2 and len(lines) == 1, err
    assert f"the Dask cluster {address} failed" in lines[0] and str(cache) in lines[0], lines[0]
    assert "Traceback" not in err and not (tmp_path / "t.csv").exists()
