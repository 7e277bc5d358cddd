"""File safety for every command's outputs: what it writes, and writing all of it or none.

Inputs are read by :mod:`modular_pkm.io.inputs` (never blocking on a FIFO); an
output that is one of a command's inputs is refused here.

Outputs go through an :class:`OutputSet`, a small transaction::

    with OutputSet(inputs=[urdf, sidecar_path(urdf), csv]) as out:
        out.declare(report, plot)            # refused now, before any work
        ...                                  # the work
        out.write_text(report, text)         # a private temp file beside report
        out.write_bytes(plot, png)
    # leaving the block renames every temp file into place; an exception
    # (or out.discard()) removes them instead: nothing new is left behind.

Every output is refused (:class:`~modular_pkm.support.errors.OutputError`) when it is an
input (same resolved path, or the same file through a symlink or a hard link),
another output of the set, a folder, a FIFO or device (``/dev/null``), in a
missing folder or in one we cannot write. Temp files are made by
:func:`tempfile.mkstemp` (``O_CREAT | O_EXCL``, a random name, mode 0600), so a
symlink planted in the folder is never followed. The renames run under an
``flock`` of each target folder (where the system has ``fcntl``), so two runs writing
the same folder at once leave one run's complete set, never a mix.

A temp file's name says whose it is: ``.NAME.mpkmPID-xxxxxxxx.tmp`` (and
``.NAME.mpkmPID-xxxxxxxxxxxx.bak`` for the moment a replaced file is kept to put back).
A run killed outright (SIGKILL, a power cut) cannot remove its own; the next set that
writes into that folder removes every such file whose process ``PID`` is no longer
running and that belongs to the same user (:func:`sweep_dead_temps`), and nothing else. A command may also refuse a symlink
at an output path (``declare(..., refuse_links=True)``, as ``generate`` does).

Every command's outputs follow one rule: an existing file is replaced only if
modular-pkm wrote it and it is of the kind being written there
(:mod:`modular_pkm.io.ours`: the mark each kind of file we write carries), or with
``--force`` (``OutputSet(only_ours=True)``, which
:func:`modular_pkm.cli.conventions.command_files` makes unless ``--force``). A hand-made CSV
of real readings at ``simulate -o`` is refused, never replaced.
"""
from __future__ import annotations

import os
import re
import stat
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Iterable, NamedTuple, Optional, Union

from modular_pkm.io.inputs import os_error_reason, same_file
from modular_pkm.io.ours import existing_kind, file_kind, written_by_modular_pkm
from modular_pkm.support.errors import OutputError, UserError
from modular_pkm.support.paths import StrPath

__all__ = ["OutputSet", "joined", "write_atomic", "written_by_modular_pkm", "sweep_dead_temps"]


class _Rules(NamedTuple):
    """How one declared output may be written (see :meth:`OutputSet.declare`)."""

    make_folders: bool = False
    refuse_links: bool = False
    only_ours: bool = False

    def merged(self, other: "_Rules") -> "_Rules":
        """Both declarations' rules (the stricter one where they differ)."""
        return _Rules(self.make_folders or other.make_folders, self.refuse_links or other.refuse_links,
                      self.only_ours or other.only_ours)


class OutputSet:
    """The outputs of one command, written to private temp files and committed together.

    ``inputs``: paths the command reads (``None`` entries are skipped); no output may
    be one of them. ``only_ours``: every output of the set (declared or just written)
    may replace an existing file only if :func:`written_by_modular_pkm` (a command
    without ``--force``). Use as a context manager (commit on success, discard on any
    exception) or call :meth:`commit` / :meth:`discard` yourself.
    """

    def __init__(self, inputs: Iterable[Optional[StrPath]] = (), only_ours: bool = False) -> None:
        self.only_ours = only_ours
        self.inputs: list[Path] = []
        self._declared: dict[Path, _Rules] = {}   # output -> how it may be written
        self._temps: dict[Path, str] = {}     # target -> temp file path
        self._made_dirs: list[Path] = []      # folders we created, deepest last
        self._swept: set[Path] = set()        # folders whose dead runs' temp files are removed
        self._done = False
        self.add_inputs(*inputs)

    # -- declaring

    def add_inputs(self, *paths: Optional[StrPath]) -> None:
        """Declare more inputs; an already declared output that is one of them is refused."""
        for p in paths:
            if p is None:
                continue
            p = Path(p)
            self.inputs.append(p)
            for out in self._declared:
                if same_file(out, p):
                    raise self._is_input(out, p)

    def declare(self, *paths: Optional[StrPath], make_folders: bool = False, distinct: bool = False,
                refuse_links: bool = False, only_ours: bool = False) -> list[Path]:
        """Check outputs now (before the work): see the module docstring for what is refused.

        ``make_folders``: a missing folder is created when the first file goes into it
        (and removed again if the set is discarded). ``distinct``: a path declared
        before is refused (two of a command's outputs on one file); otherwise declaring
        it again is a no-op (an API function confirming what its caller declared; the
        stricter rules of the two hold). ``refuse_links``: a symlink at the path is
        refused instead of replaced. ``only_ours``: an existing file is replaced only
        if :func:`written_by_modular_pkm` (always so in a set made ``only_ours``).
        ``None`` entries are skipped.
        """
        rules = _Rules(make_folders, refuse_links, only_ours or self.only_ours)
        out = []
        for p in paths:
            if p is None:
                continue
            p = Path(p)
            known = self._declared_as(p)
            if known is not None and not distinct:
                merged = self._declared[known].merged(rules)
                if merged != self._declared[known]:      # new rules: check it by them
                    self._check_output(known, merged)
                    self._declared[known] = merged
                out.append(known)
                continue
            if known is not None:
                raise OutputError.at(p, f"is also the output {known}; give each output its own path")
            self._check_output(p, rules)
            self._declared[p] = rules
            out.append(p)
        return out

    def _declared_as(self, p: Path) -> Path | None:
        """The declared output that is the file ``p`` (however spelt), or None."""
        if p in self._declared:
            return p
        return next((d for d in self._declared if same_file(d, p)), None)

    def _is_input(self, out: Path, inp: Path) -> UserError:
        what = "an input" if os.path.normpath(out) == os.path.normpath(inp) else f"the input {inp}"
        return OutputError.at(out, f"would overwrite {what}; choose another output path")

    def _check_output(self, p: Path, rules: _Rules) -> None:
        if not str(p) or p.name in ("", ".", ".."):
            raise OutputError.at(p, "is a folder, expected a file name")
        try:
            st = os.stat(p)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise OutputError.at(p, f"cannot write: {os_error_reason(exc)}") from None
        if st is not None:
            if stat.S_ISDIR(st.st_mode):
                raise OutputError.at(p, "is a folder, expected a file name")
            if not stat.S_ISREG(st.st_mode):
                raise OutputError.at(p, "is not a regular file (a FIFO, socket or device); "
                                 "choose a file path")
        for inp in self.inputs:
            if same_file(p, inp):
                raise self._is_input(p, inp)
        if rules.refuse_links and os.path.islink(p):
            raise OutputError.at(p, "exists and is not a regular file (a symlink)")
        if st is not None and rules.only_ours and not written_by_modular_pkm(p):
            raise OutputError.at(p, "exists and was not written by modular-pkm (--force replaces it)")
        folder = self._existing_folder(p, rules.make_folders)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise OutputError.at(p, f"cannot write: folder {folder} is read-only")

    @staticmethod
    def _existing_folder(p: Path, make_folders: bool) -> Path:
        """The nearest existing ancestor of ``p`` (must be the parent unless ``make_folders``)."""
        folder = p.parent
        while True:
            try:
                st = os.stat(folder)
            except FileNotFoundError:
                if not make_folders:
                    raise OutputError.at(p, f"folder {folder} does not exist") from None
                if folder == folder.parent:
                    raise OutputError.at(p, f"folder {folder} does not exist") from None
                folder = folder.parent
                continue
            except OSError as exc:
                raise OutputError.at(p, f"cannot write: {folder}: {os_error_reason(exc)}") from None
            if not stat.S_ISDIR(st.st_mode):
                raise OutputError.at(p, f"{folder} is not a folder")
            return folder

    # -- writing

    def write_text(self, path: StrPath, text: str) -> Path:
        """Write ``text`` (UTF-8) for ``path`` into a private temp file beside it."""
        return self.write_bytes(path, text.encode("utf-8"))

    def write_bytes(self, path: StrPath, data: bytes) -> Path:
        """Write ``data`` for ``path`` into a private temp file beside it (declared if not yet)."""
        if self._done:
            raise RuntimeError("OutputSet already committed or discarded")
        path = Path(path)
        known = self._declared_as(path)
        if known is not None:           # check again: the file system may have changed meanwhile
            path = known
            self._check_output(path, self._declared[path])
        else:
            self.declare(path)
        rules = self._declared[path]
        if rules.only_ours and os.path.lexists(path):
            old_kind, new_kind = existing_kind(path), file_kind(bytes(data[:1 << 16]))
            if new_kind is not None and old_kind != new_kind:
                raise OutputError.at(path, f"exists and is a {old_kind} modular-pkm wrote, not a {new_kind} "
                                     "(--force replaces it)")
        self._make_folders(path.parent)
        if path.parent not in self._swept:
            self._swept.add(path.parent)
            sweep_dead_temps(path.parent)
        old = self._temps.pop(path, None)
        if old is not None:
            _unlink_quietly(old)
        try:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{TEMP_TAG}{os.getpid()}-",
                                       suffix=".tmp")
        except OSError as exc:
            raise OutputError.at(path, f"cannot write: {os_error_reason(exc)}") from None
        self._temps[path] = tmp
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise OutputError.at(path, f"cannot write: {os_error_reason(exc)}") from None
        return path

    def _make_folders(self, folder: Path) -> None:
        missing = []
        while not folder.exists():
            missing.append(folder)
            folder = folder.parent
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputError.at(d, f"cannot create the folder: {os_error_reason(exc)}") from None
            self._made_dirs.append(d)

    # -- committing

    def commit(self) -> list[Path]:
        """Rename every temp file into place (under a lock of each folder); the targets.

        If a rename fails, the files already renamed are put back as they were and
        OutputError is raised.
        """
        if self._done:
            raise RuntimeError("OutputSet already committed or discarded")
        folders = sorted({str(p.parent.resolve()) for p in self._temps})
        locks = []
        placed: list[tuple[Path, str | None]] = []     # (target, backup of the old file or None)
        current: Path | str = "output"
        try:
            for f in folders:
                fd = _lock_folder(f)
                if fd is not None:
                    locks.append(fd)
            for target, tmp in self._temps.items():
                current = target
                os.chmod(tmp, _mode_for(target))
                backup = _backup(target)
                try:
                    os.replace(tmp, target)
                except OSError:
                    if backup:
                        _unlink_quietly(backup)
                    raise
                placed.append((target, backup))
            for lock in locks:
                _fsync_quietly(lock)
        except OSError as exc:
            for target, backup in reversed(placed):
                if backup:
                    os.replace(backup, target)
                else:
                    _unlink_quietly(target)
            placed = []
            self.discard()
            raise OutputError.at(current, f"cannot write: {os_error_reason(exc)}") from None
        finally:
            for _, backup in placed:
                if backup:
                    _unlink_quietly(backup)
            for fd in locks:
                os.close(fd)
        targets = list(self._temps)
        self._temps = {}
        self._done = True
        return targets

    def discard(self) -> None:
        """Remove every temp file and every folder this set created; nothing is left behind."""
        for tmp in self._temps.values():
            _unlink_quietly(tmp)
        self._temps = {}
        for d in reversed(self._made_dirs):
            try:
                d.rmdir()
            except OSError:
                pass
        self._made_dirs = []
        self._done = True

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type: Optional[type[BaseException]], exc: Optional[BaseException],
                 tb: Optional[TracebackType]) -> None:
        if self._done:
            return
        if exc_type is None:
            self.commit()
        else:
            self.discard()


class _Joined:
    """Context manager of :func:`joined`: the outer set if given (it commits), else a new one."""

    def __init__(self, out: OutputSet | None, inputs: Iterable[Optional[StrPath]]):
        self.outer = out
        self.set = out if out is not None else OutputSet()
        self.set.add_inputs(*inputs)

    def __enter__(self) -> OutputSet:
        return self.set

    def __exit__(self, exc_type: Optional[type[BaseException]], exc: Optional[BaseException],
                 tb: Optional[TracebackType]) -> None:
        if self.outer is None:
            self.set.__exit__(exc_type, exc, tb)


def joined(out: OutputSet | None, inputs: Iterable[Optional[StrPath]] = ()) -> _Joined:
    """``with joined(out, inputs) as o:`` writes into ``out`` (committed by its owner) or,
    when ``out`` is None, into a new set committed at the end of the block. Lets an API
    function be used alone or as one part of a command's outputs.

    A failure anywhere in the set leaves none of its files:

    >>> try:
    ...     with OutputSet() as out:
    ...         with joined(out) as o:
    ...             _ = o.write_text(tmp / "a.txt", "a")
    ...         raise RuntimeError("the work failed")
    ... except RuntimeError:
    ...     pass
    >>> sorted(p.name for p in tmp.iterdir())
    []
    """
    return _Joined(out, inputs)


def write_atomic(path: StrPath, data: Union[str, bytes], inputs: Iterable[Optional[StrPath]] = ()) -> Path:
    """Write ``data`` (str -> UTF-8, or bytes) to ``path`` as a set of one output.

    >>> write_atomic(tmp / "r.json", "{}").read_text()
    '{}'
    >>> write_atomic(tmp / "r.json", "{}", inputs=[tmp / "r.json"])
    Traceback (most recent call last):
    modular_pkm.support.errors.OutputError: ...r.json: would overwrite an input; choose another output path
    """
    with OutputSet(inputs) as out:
        if isinstance(data, str):
            out.write_text(path, data)
        else:
            out.write_bytes(path, bytes(data))
    return Path(path)


# ------------------------------------------------------------------ helpers

def _mode_for(target: Path) -> int:
    """The mode of the file ``target`` replaces, else ``0o666 & ~umask``."""
    try:
        return os.stat(target).st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _backup(target: Path) -> str | None:
    """A hard link to the file ``target`` replaces (to put it back if the commit fails)."""
    if not os.path.lexists(target):
        return None
    for _ in range(5):
        name = str(target.parent / f".{target.name}.{TEMP_TAG}{os.getpid()}-{os.urandom(6).hex()}.bak")
        try:
            os.link(target, name, follow_symlinks=False)
            return name
        except FileExistsError:
            continue
        except OSError:
            return None
    return None


#: What the names of our temp files say after the target's name: ``.NAME.mpkmPID-...``.
TEMP_TAG = "mpkm"
_TEMP_NAME = re.compile(rf"\..+\.{TEMP_TAG}([0-9]+)-[A-Za-z0-9_]+\.(tmp|bak)")


def sweep_dead_temps(folder: StrPath) -> list[Path]:
    """Remove the temp files that a modular-pkm run killed outright left in ``folder``: regular
    files named ``.NAME.mpkmPID-....tmp`` / ``.bak`` (:data:`TEMP_TAG`), owned by this user,
    whose process ``PID`` is not running. Nothing else is touched (a live run's files, another
    user's, a name we do not make). POSIX only (Windows has no harmless "is it alive" probe).
    The files removed."""
    if os.name != "posix":
        return []
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    for entry in entries:
        m = _TEMP_NAME.fullmatch(entry.name)
        if m is None or int(m.group(1)) == os.getpid():
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or _alive(int(m.group(1))):
            continue
        _unlink_quietly(entry.path)
        removed.append(Path(entry.path))
    return removed


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (signal 0 checks without sending anything)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True          # someone else's (or not a pid at all): not ours to remove
    return True


def _lock_folder(folder: str) -> int | None:
    """An open descriptor of ``folder`` holding an exclusive ``flock``, or None where there is
    no such lock (Windows: no ``fcntl``; the renames happen unlocked)."""
    try:
        import fcntl        # POSIX only: imported here so the package imports on Windows
    except ImportError:
        return None
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:         # a file system without flock: the renames still happen
        pass
    return fd


def _unlink_quietly(path: StrPath) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _fsync_quietly(fd: int) -> None:
    try:
        os.fsync(fd)
    except OSError:
        pass
