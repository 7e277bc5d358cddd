"""Enumerating a design space: every design evaluated once (cached), serially or on Dask;
the table of the results is :mod:`modular_pkm.design.table`.

A row is cached under a hash of what it depends on (the design's configuration text, the
module library, the package and evaluation versions), so a cached design never reaches a
worker, and a run that was stopped (Ctrl-C, a kill, a lost worker) resumes where it was:
each row is written (atomically) as it arrives.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import json
import logging
import os
from pathlib import Path

import numpy as np

from modular_pkm.description.modules import library_dir
from modular_pkm.design.evaluation import EVALUATION_VERSION, evaluate
from modular_pkm.design.legs import LegDesign, config_text, design_config, library_catalogue
from modular_pkm.design.scheduler import check_scheduler
from modular_pkm.io.inputs import read_text
from modular_pkm.io.outputs import write_atomic
from modular_pkm.support.errors import OutputError, UserError, one_line
from modular_pkm.support.progress import progress as make_progress
from modular_pkm.support.version import __version__


def _plain(value):
    """numpy scalars and arrays to plain Python (for JSON and tables)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _cache_key(design: LegDesign, library=None) -> str:
    """Hash of what a row depends on: the configuration text, the catalogue and our version."""
    h = hashlib.sha256()
    h.update(config_text(design_config(design, catalogue=library_catalogue(library)), design).encode())
    h.update(_library_digest(str(Path(library) if library else library_dir())))
    h.update(f"{__version__}/{EVALUATION_VERSION}".encode())
    return h.hexdigest()[:20]


@functools.lru_cache(maxsize=8)
def _library_digest(lib: str) -> bytes:
    """The bytes of a module library's macros and catalogue, hashed once per process (a
    10,000-design spec would read them 20,000 times)."""
    h = hashlib.sha256()
    for f in sorted(Path(lib).glob("*.xacro")) + [Path(lib) / "catalogue.yaml"]:
        h.update(f.read_bytes())
    return h.digest()


def default_cache_dir() -> Path:
    """Where `enumerate` caches its rows unless told: $XDG_CACHE_HOME (or ~/.cache)/modular-pkm/enumerate."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "modular-pkm" / "enumerate"


def check_cache_dir(cache_dir) -> Path:
    """``cache_dir`` (a Path) if rows can be stored there: a folder, or a path whose nearest
    existing folder we may write into (the rest is made when the first row is stored); else an
    OutputError now, before the first design is built (a read-only cache would otherwise fail
    only once a design's row is computed)."""
    cache_dir = Path(cache_dir)
    folder = cache_dir
    while not os.path.lexists(folder) and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"{cache_dir}: cannot use as the cache folder ({folder} is not a folder)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{cache_dir}: cannot use as the cache folder ({folder} is read-only)")
    return cache_dir


def _cache_path(design: LegDesign, cache_dir, seed: int, library=None):
    return Path(cache_dir) / f"{design.slug}-{seed}-{_cache_key(design, library)}.json"


def cached_row(design: LegDesign, cache_dir, seed: int = 0, library=None) -> dict | None:
    """The design's cached table row, or None (also for a truncated or foreign cache file:
    the row is then computed again and the file replaced)."""
    path = _cache_path(design, cache_dir, seed, library)
    if not path.exists():
        return None
    try:
        row = json.loads(read_text(path))
    except (UserError, ValueError):
        return None
    return row if isinstance(row, dict) else None


def evaluate_cached(design: LegDesign, cache_dir, seed: int = 0, library=None) -> dict:
    """:func:`evaluate` with its row stored in ``cache_dir`` under a hash of the design's
    configuration, the module library and the package version."""
    row = cached_row(design, cache_dir, seed, library)
    if row is not None:
        return row
    row = _plain(evaluate(design, seed=seed, library=library))
    path = _cache_path(design, cache_dir, seed, library)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot use as the cache folder ({exc.strerror or exc})") from None
    write_atomic(path, json.dumps(row))
    return row


def _evaluate_job(args):
    return evaluate_cached(*args)


#: Most worker processes `enumerate` starts on this machine.
MAX_JOBS = 256


def check_jobs(jobs: int) -> int:
    """``jobs`` if it is a usable worker count (1..MAX_JOBS), else a UserError."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise UserError(f"--jobs must be a whole number from 1 to {MAX_JOBS}, got {jobs}")
    return jobs


def enumerate_designs(designs, cache_dir=None, seed: int = 0, jobs: int = 1, progress: bool = True,
                      library=None, scheduler: str | None = None, on_row=None) -> list[dict]:
    """Evaluate every design (cached), in order, with progress on stderr.

    The cache is read first: cached designs never reach a worker, and with every
    design cached no worker starts. The rest run here one by one (``jobs`` 1), or
    on Dask (``dask.distributed``): a ``LocalCluster`` of ``jobs`` single-threaded
    worker processes, or the existing cluster at ``scheduler`` ('tcp://host:8786').
    Rows are stored in the cache and passed to ``on_row(index, row)`` as they
    finish. ``library``: a module library folder (e.g. from
    :func:`modular_pkm.description.modules.library_with_catalogue`), default the installed one;
    on a remote cluster it must be a path the workers can read.
    """
    check_jobs(jobs)
    cache_dir = cache_dir or default_cache_dir()
    designs = list(designs)
    rows: list = [cached_row(d, cache_dir, seed, library) for d in designs]
    todo = [i for i, r in enumerate(rows) if r is None]
    if todo:                 # rows will be stored: a read-only cache is refused now, not after a design
        check_cache_dir(cache_dir)

    def done(i, row):
        rows[i] = row
        if on_row is not None:
            on_row(i, row)

    with make_progress(len(designs), "designs", unit="design", enabled=progress) as bar:
        bar.skip(len(designs) - len(todo))
        args = [(designs[i], cache_dir, seed, library) for i in todo]
        if not todo:
            pass
        elif jobs == 1 and scheduler is None:
            for i, a in zip(todo, args):
                done(i, _evaluate_job(a))
                bar.update()
        else:
            for i, row in _run_on_dask(args, todo, jobs, scheduler):
                done(i, row)
                bar.update()
    return rows


#: Designs in flight per worker on Dask: enough to keep each busy, few enough that the
#: scheduler of a 10,000-design spec is not buried under futures (it was: its comms timed out).
IN_FLIGHT_PER_WORKER = 4
#: Dask's comm timeouts for enumerate: a loaded machine answers slowly, not never.
DASK_TIMEOUTS = {"distributed.comm.timeouts.connect": "120s", "distributed.comm.timeouts.tcp": "600s"}


def _run_on_dask(args, index, jobs: int, scheduler: str | None):
    """Yield (index, row) as each job finishes on a Dask cluster (local or at ``scheduler``),
    at most :data:`IN_FLIGHT_PER_WORKER` designs per worker submitted at a time."""
    try:
        from concurrent.futures import CancelledError

        import dask
        from dask.distributed import Client, KilledWorker, LocalCluster, as_completed
        from distributed.comm.core import CommClosedError
    except ImportError:
        raise UserError("enumerate on more than one worker needs Dask: pip install 'modular-pkm[dask]'") from None

    with contextlib.ExitStack() as stack:
        stack.enter_context(dask.config.set(DASK_TIMEOUTS))
        # a lost scheduler is reported once, in the error below, not also as distributed's log lines
        client_log = logging.getLogger("distributed.client")
        stack.callback(client_log.setLevel, client_log.level)
        client_log.setLevel(logging.CRITICAL)
        if scheduler:
            address = check_scheduler(scheduler)         # a Dask scheduler answers there, within 10 s
            try:
                client = stack.enter_context(Client(address, timeout="10s"))
            except Exception as exc:     # dask's ValueError, TypeError, OSError, ...: one line
                raise UserError(f"--scheduler {scheduler}: cannot connect ({one_line(exc)})") from None
            workers = max(1, len(client.scheduler_info().get("workers", {})))
        else:
            workers = min(jobs, len(args))
            cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1,
                                                       processes=True, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        todo = iter(zip(index, args))
        where: dict = {}
        running = as_completed()

        def submit(n: int) -> None:
            for i, a in itertools.islice(todo, n):
                fut = client.submit(_evaluate_job, a, key=f"design-{i}-{a[0].slug}", pure=False)
                where[fut.key] = i
                running.add(fut)

        submit(IN_FLIGHT_PER_WORKER * workers)
        for fut in running:
            try:
                row = fut.result()
            except (CancelledError, KilledWorker, CommClosedError, TimeoutError) as exc:
                # the cluster failed (its scheduler gone, a worker killed): one line, and where the
                # finished rows are; an error inside a design's evaluation is not caught here
                raise UserError(f"the Dask cluster {scheduler or '(local)'} failed: {one_line(exc).rstrip('.')}; "
                                f"the designs finished so far are cached in {args[0][1]}: the same command "
                                "resumes from them") from None
            yield where.pop(fut.key), row
            fut.release()
            submit(1)
