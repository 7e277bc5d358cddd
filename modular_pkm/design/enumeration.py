"""Enumerating a design space: every design evaluated once (cached), serially or on Dask,
and the table of the results (Markdown, CSV, JSON).

A row is cached under a hash of what it depends on (the design's configuration text, the
module library, the package and evaluation versions), so a cached design never reaches a
worker; :func:`works` and :func:`design_score` read a row.
"""
from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from modular_pkm.description.modules import library_dir
from modular_pkm.design.evaluation import EVALUATION_VERSION, evaluate
from modular_pkm.design.legs import LegDesign, config_text, design_config, library_catalogue
from modular_pkm.io.inputs import read_text
from modular_pkm.io.outputs import write_atomic
from modular_pkm.support.errors import OutputError, UserError
from modular_pkm.support.progress import progress as make_progress
from modular_pkm.support.version import __version__

TABLE_COLUMNS = ["design", "axes", "assembles", "mobility", "actuation_condition", "payload_kg", "speed_m_s",
                 "reachable_fraction",
                 "collision_free_home", "collision_free_fraction", "dx_m", "dy_m", "dz_m",
                 "rx_deg", "ry_deg", "rz_deg", "rank", "n_parameters",
                 "condition_number", "scale_observable", "reason"]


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


def _run_on_dask(args, index, jobs: int, scheduler: str | None):
    """Yield (index, row) as each job finishes on a Dask cluster (local or at ``scheduler``)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UserError("enumerate on more than one worker needs Dask: pip install 'modular-pkm[dask]'") from None

    with contextlib.ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            except (OSError, TimeoutError) as exc:
                raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        else:
            cluster = stack.enter_context(LocalCluster(n_workers=min(jobs, len(args)), threads_per_worker=1,
                                                       processes=True, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        futures = [client.submit(_evaluate_job, a, key=f"design-{i}-{a[0].slug}", pure=False)
                   for i, a in zip(index, args)]
        where = {f.key: i for f, i in zip(futures, index)}
        for fut in as_completed(futures):
            yield where[fut.key], fut.result()


def design_score(row: dict) -> float:
    """How good a working design is, for picking defaults: the fraction of the workspace box
    reached without a collision over the actuation condition number at home."""
    free = float(row.get("collision_free_fraction", 1.0)) if row.get("collision_free_home", True) else 0.0
    return float(row["reachable_fraction"]) * free / float(row["actuation_condition"])


def works(row: dict) -> bool:
    """A design works when it assembles with as many platform DOF as active joints (6), a
    finite actuation condition at home, and holds its own weight there within every effort
    limit with the platform free to move (a positive speed)."""
    return (bool(row.get("assembles")) and not row.get("reason") and math.isfinite(row.get("actuation_condition", math.inf))
            and row.get("home_effort_fraction", math.inf) <= 1.0 and row.get("home_speed_m_s", 0.0) > 0.0)


def table_json(rows: list[dict]) -> str:
    """The rows (with each working design's home pose) as JSON."""
    return json.dumps({"generated_by": f"modular-pkm {__version__}: modular-pkm enumerate",
                       "columns": TABLE_COLUMNS, "rows": rows}, indent=1) + "\n"


def format_table(rows: list[dict], fmt: str = "md") -> str:
    """The enumeration as a Markdown or CSV table (one row per design)."""
    def cell(row, col):
        v = row.get(col, "")
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v + 0.0:.3g}"      # + 0.0: no '-0'
        if isinstance(v, list):
            return "[" + ", ".join(f"{x + 0.0:g}" for x in v) + "]"
        return str(v)

    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(TABLE_COLUMNS)
        for row in rows:
            w.writerow([cell(row, c) for c in TABLE_COLUMNS])
        return buf.getvalue()
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    lines += ["| " + " | ".join(cell(r, c).replace("|", "\\|") for c in TABLE_COLUMNS) + " |" for r in rows]
    return "\n".join(lines) + "\n"
