"""File safety for every command's inputs: a file is checked before it is opened, and read
without blocking.

Inputs are checked before they are opened (:func:`check_input`): a folder, a
FIFO, a device or a symlink loop is refused with one line instead of a
traceback or a read that blocks forever; :func:`read_bytes` / :func:`read_text`
open with ``O_NONBLOCK`` and check the opened file again, so a FIFO swapped in
between cannot hang us either. Outputs: :mod:`modular_pkm.io.outputs`.
"""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from modular_pkm.support.errors import UserError
from modular_pkm.support.paths import StrPath

__all__ = ["check_input", "read_bytes", "read_text", "same_file"]


def os_error_reason(exc: OSError) -> str:
    """What went wrong, in a few words, for a one-line message (``symlink loop``, ``Permission denied``)."""
    if exc.errno == errno.ELOOP:
        return "symlink loop"
    return exc.strerror or str(exc)


def check_input(path: StrPath, kind: type[UserError] = UserError, missing_ok: bool = False) -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is a readable regular file (symlinks followed).

    ``kind`` (a UserError subclass) for a missing file (unless ``missing_ok``),
    a folder, a FIFO/device/socket, a symlink loop or a file we may not read.
    The file is never opened, so a FIFO cannot block.

    >>> check_input(tmp)
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: ...: is a folder, not a file
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if missing_ok:
            return path
        raise kind.at(path, "file not found") from None
    except OSError as exc:
        raise kind.at(path, f"cannot read: {os_error_reason(exc)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise kind.at(path, "is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise kind.at(path, "is not a regular file (a FIFO, socket or device)")
    if not os.access(path, os.R_OK):
        raise kind.at(path, "cannot read: Permission denied")
    return path


def read_bytes(path: StrPath, kind: type[UserError] = UserError, limit: int | None = None) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit`` bytes, else ``kind``).

    >>> _ = (tmp / "a.txt").write_bytes(b"12345")
    >>> read_bytes(tmp / "a.txt")
    b'12345'
    >>> read_bytes(tmp / "a.txt", limit=4)
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: ...a.txt: larger than 4 bytes
    """
    path = check_input(path, kind)
    data = read_regular(path, kind, None if limit is None else limit + 1)
    if limit is not None and len(data) > limit:
        raise kind.at(path, f"larger than {limit} bytes")
    return data


def read_regular(path: StrPath, kind: type[UserError], most: int | None) -> bytes:
    """The first ``most`` bytes (None: all) of ``path``, opened ``O_NONBLOCK`` and refused
    (``kind``) unless the opened file is a regular one: a FIFO swapped in cannot block."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise kind.at(path, f"cannot read: {os_error_reason(exc)}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):        # swapped since it was checked
            raise kind.at(path, "is not a regular file (a FIFO, socket or device)")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read() if most is None else fh.read(most)
    except OSError as exc:
        raise kind.at(path, f"cannot read: {os_error_reason(exc)}") from None
    finally:
        os.close(fd)


def read_text(path: StrPath, kind: type[UserError] = UserError, limit: int | None = None) -> str:
    """:func:`read_bytes` decoded as UTF-8; ``kind`` for a binary file.

    >>> _ = (tmp / "a.txt").write_bytes(b"\\xef\\xbb\\xbfq1,q2")      # a UTF-8 BOM is dropped
    >>> read_text(tmp / "a.txt")
    'q1,q2'
    """
    data = read_bytes(path, kind, limit)
    if b"\0" in data:
        raise kind.at(path, "is a binary file, not text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise kind.at(path, f"is not UTF-8 text (byte {exc.start})") from None


def same_file(a: StrPath, b: StrPath) -> bool:
    """True if ``a`` and ``b`` name one file: the same resolved path, or (both existing)
    the same inode (a hard link, a bind mount).

    >>> _ = (tmp / "a.txt").write_text("x"); os.link(tmp / "a.txt", tmp / "b.txt")
    >>> same_file(tmp / "a.txt", tmp / "b.txt"), same_file(tmp / "a.txt", tmp / "sub" / ".." / "a.txt")
    (True, True)
    """
    try:
        if os.path.realpath(a) == os.path.realpath(b):
            return True
    except OSError:
        pass
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


# ------------------------------------------------------------------ outputs
