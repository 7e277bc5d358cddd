"""The ``enumerate`` command: which symmetric leg designs work (the design space, tabulated)."""
from __future__ import annotations

import os
from pathlib import Path

import click

from modular_pkm.cli.conventions import command_files, force_option, user_errors
from modular_pkm.support.errors import UserError


@click.command("enumerate", short_help="Tabulate which symmetric leg designs work.")
@click.option("--catalogue", type=click.Path(path_type=Path), default=None,
              help="Module catalogue to build from (default: the shipped urdf_modules/catalogue.yaml).")
@click.option("--joints", default="RP", show_default=True,
              help="Joint kinds to combine: R, P or RP (only those the catalogue has).")
@click.option("--spec", "spec_path", type=click.Path(path_type=Path), default=None,
              help="Design-space spec (YAML): leg types, axes, link lengths, stroke, mount/platform radii "
              "and rotary cube models as lists or {min, max, n} ranges; every combination is built.")
@click.option("-o", "--out", "out", type=click.Path(path_type=Path), default=None,
              help="Write the table to TABLE.md (Markdown), TABLE.csv or TABLE.json (rows with each "
              "working design's home pose); default: print it.")
@click.option("--jobs", default=1, show_default=True, type=int,
              help="Worker processes: more than 1 runs the uncached designs on a Dask LocalCluster "
              "of that many workers (needs modular-pkm[dask]).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run the uncached designs on the Dask cluster at ADDRESS (tcp://HOST:PORT, e.g. "
              "tcp://host:8786); checked first: a scheduler must answer there within 10 s.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress on stderr: a bar on a terminal, a log line every 10 s otherwise.")
@click.option("--cache", "cache_dir", type=click.Path(path_type=Path), default=None,
              help="Cache folder for the per-design results (default: ~/.cache/modular-pkm/enumerate).")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the sampled poses.")
@force_option
@user_errors
def enumerate_cmd(catalogue, joints: str, spec_path, out, jobs: int, scheduler, progress: bool, cache_dir,
                  seed: int, force: bool):
    """Build every symmetric leg design the catalogue allows and tabulate which work.

    For each design (three identical legs; joint types x axis arrangements) it
    reports whether it assembles (a home pose within joint limits), the platform
    mobility at home (6 expected), the actuation condition number, the payload
    capacity (kg, platform origin) and slowest platform speed (m/s) over the sampled
    workspace, a workspace estimate and the calibration identifiability (rank of the identification
    matrix over 50 generic poses, parameters, condition number, scale observable).
    Results are cached per design; cached designs are never sent to a worker.
    """
    import tempfile

    from modular_pkm.description.modules import library_with_catalogue, load_catalogue
    from modular_pkm.design import (
        all_designs,
        catalogue_joint_letters,
        check_jobs,
        design_space,
        enumerate_designs,
        format_table,
        load_spec,
        summary,
        table_json,
    )

    if out is not None and out.suffix not in (".md", ".csv", ".json"):
        raise UserError(f"{out}: the table must be .md, .csv or .json")
    files = command_files(inputs=[catalogue, spec_path], outputs=[out], force=force)
    if cache_dir is not None and os.path.exists(cache_dir) and not os.path.isdir(cache_dir):
        raise UserError(f"{cache_dir}: is not a folder (--cache takes the cache folder)")
    check_jobs(jobs)
    if scheduler is not None:        # before any work: a Dask scheduler answers there within 10 s
        from modular_pkm.design.scheduler import check_scheduler
        check_scheduler(scheduler)
    cores = os.cpu_count() or 1
    if jobs > cores and scheduler is None:     # a local cluster: more workers than cores only thrash
        click.echo(f"modular-pkm: warning: --jobs {jobs}: this machine has {cores} cores; using {cores}",
                   err=True)
        jobs = cores
    spec = load_spec(spec_path) if spec_path is not None else None
    with tempfile.TemporaryDirectory(prefix="modular-pkm-lib-") as tmp:
        library = library_with_catalogue(catalogue, Path(tmp)) if catalogue else None
        allowed = catalogue_joint_letters(load_catalogue(str(catalogue) if catalogue else None))
        letters = "".join(sorted(set(joints.upper()) & set(allowed)))
        if not letters:
            raise UserError(f"--joints {joints}: the catalogue only builds {allowed or 'no'} joints")
        if spec is None:
            designs = all_designs(letters)
            click.echo(f"{len(designs)} designs ({', '.join(sorted({d.joints for d in designs}))} x 27 axis "
                       "arrangements)", err=True)
        else:
            designs = design_space(spec, letters)
            if not designs:
                raise UserError(f"{spec_path}: no design left (joint types vs --joints {joints} and the catalogue)")
            click.echo(f"{len(designs)} designs from {spec_path}", err=True)
        rows = enumerate_designs(designs, cache_dir=cache_dir, seed=seed, jobs=jobs, scheduler=scheduler,
                                 progress=progress, library=library)
    fmt = out.suffix[1:] if out is not None else "md"
    table = table_json(rows) if fmt == "json" else format_table(rows, fmt)
    if out is None:
        click.echo(table, nl=False)
    else:
        with files:
            files.write_text(out, table)
        click.echo(f"wrote {out}")
    click.echo(summary(rows), err=True)
