"""What every command shares: one-line errors and warnings, and its files declared up front.

Every user mistake (missing file, bad YAML/URDF/CSV, unknown name, unreachable
pose, a bad option) is one line on stderr, ``modular-pkm: error: <file or
option>: <problem>``, and exit status 2 (:func:`user_errors`). Every command names
its inputs and outputs up front with :func:`command_files` (an
:class:`~modular_pkm.io.outputs.OutputSet`), so no output can be an input and a
command writes all of its outputs or none.
"""
from __future__ import annotations

import errno
import functools
import sys
import warnings
from pathlib import Path

import click

from modular_pkm.support.errors import OutputError, UserError, one_line


#: errno values of a disk that is full or read-only (ENOSPC, EDQUOT, EROFS).
_FULL_OR_READ_ONLY = {errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC), errno.EROFS}


def user_errors(fn):
    """Turn UserError into 'modular-pkm: error: ...' and exit status 2 (no traceback); the
    environment the command reads (MODULAR_PKM_PROGRESS_INTERVAL) is checked first."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from modular_pkm.support.progress import env_interval

        try:
            env_interval()          # a bad MODULAR_PKM_PROGRESS_INTERVAL is refused before any work
            with warnings.catch_warnings():
                warnings.showwarning = functools.partial(_warning_line, warnings.showwarning)
                return fn(*args, **kwargs)
        except UserError as exc:
            click.echo(f"modular-pkm: error: {one_line(exc)}", err=True)
            sys.exit(2)
        except OSError as exc:
            # a file the system refused (disk full, read-only, ...) that no check caught: the
            # user's environment, not a bug, so one line too; without a file name it is a bug
            if exc.filename is None and exc.errno in _FULL_OR_READ_ONLY:
                # a write that names no file (a full or read-only disk, mid-write): say where the
                # temporary files go, the usual culprit, and how to move them
                import tempfile

                click.echo(f"modular-pkm: error: {one_line(exc.strerror or exc)} while writing (temporary files go "
                           f"to {tempfile.gettempdir()}: set TMPDIR to a folder with room)", err=True)
                sys.exit(2)
            if exc.filename is None:
                raise
            click.echo(f"modular-pkm: error: {exc.filename}: {one_line(exc.strerror or exc)}", err=True)
            sys.exit(2)

    return wrapper


def clean_up_on_sigterm() -> None:
    """Make SIGTERM (``kill PID``, a CI timeout, a closing terminal's SIGHUP) end a command as
    Ctrl-C does: an exception that unwinds every ``with`` block, so each
    :class:`~modular_pkm.io.outputs.OutputSet` removes its temp files and no output is
    half-written; then exit status 128 + the signal (143 for SIGTERM). Only the main thread
    can set a handler: elsewhere (a command run from a worker thread) this does nothing."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def terminate(signum, frame):
        signal.signal(signum, signal.SIG_DFL)     # a second signal ends at once
        raise SystemExit(128 + signum)

    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), terminate)


def _warning_line(show, message, category, filename, lineno, file=None, line=None):
    """A UserWarning (doubtful input, e.g. a CSV's old robot line) as one line
    ``modular-pkm: warning: ...``; any other warning as ``show`` (Python's) shows it."""
    if issubclass(category, UserWarning):
        click.echo(f"modular-pkm: warning: {one_line(message)}", err=True)
    else:
        show(message, category, filename, lineno, file, line)


def command_files(inputs=(), outputs=(), robots_in=(), robots_out=(), make_folders: bool = False,
                  force: bool = False):
    """Check a command's files before any work; the :class:`OutputSet` to write its outputs into.

    ``inputs``: files it reads (each must be a readable regular file);
    ``robots_in`` / ``robots_out``: URDFs read / written together with their sidecar;
    ``outputs``: files it writes. ``None`` entries are skipped. An existing output (or
    one written into the set later) is replaced only if modular-pkm wrote it, unless
    ``force`` (:func:`~modular_pkm.io.outputs.written_by_modular_pkm`). Use as
    ``with command_files(...) as out: ... out.write_text(path, text)``.
    """
    from modular_pkm.io.inputs import check_input, same_file
    from modular_pkm.io.outputs import OutputSet
    from modular_pkm.io.sidecar import sidecar_path

    ins = [p for p in inputs if p is not None]
    for p in ins:
        check_input(p)
    for p in robots_in:
        if p is not None:
            ins += [check_input(p), check_input(sidecar_path(p), missing_ok=True)]
    robots_out = [p for p in robots_out if p is not None]
    for r in robots_out:
        if sidecar_path(r) == Path(r):     # NAME.yaml's sidecar would be NAME.yaml itself
            raise OutputError(f"{r}: a URDF cannot be named {Path(r).suffix} (its sidecar "
                              f"{sidecar_path(r).name} goes beside it); give a name ending in .urdf")
    for p in outputs:
        for r in robots_out:
            if p is not None and same_file(p, sidecar_path(r)):
                raise OutputError(f"{p}: is the sidecar of the output {r} (written beside it); "
                                "give each output its own path")
    outs = [q for p in robots_out for q in (p, sidecar_path(p))] + list(outputs)
    out = OutputSet(inputs=ins, only_ours=not force)
    out.declare(*outs, make_folders=make_folders, distinct=True)
    return out


#: ``--force`` of the commands that write files (generate and demo say it of their folder).
force_option = click.option("--force", is_flag=True,
                            help="Replace output files that exist and were not written by modular-pkm.")


def require_suffix(path, option: str, suffixes: tuple[str, ...]) -> None:
    """OutputError unless ``path`` (None: skipped) ends in one of ``suffixes``: the file's name
    must say what it holds (--plot a.pdf got PNG bytes, --html-report a.png an HTML page)."""
    if path is not None and Path(path).suffix.lower() not in suffixes:
        raise OutputError(f"{path}: {option} writes {suffixes[0][1:].upper()}; "
                          f"give a name ending in {' or '.join(suffixes)}")
