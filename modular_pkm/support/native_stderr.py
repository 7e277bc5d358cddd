"""Keep C++ libraries' stderr (urdfdom, Pinocchio) off the user's terminal.

urdfdom prints its parse errors with ``fprintf(stderr, ...)`` before Pinocchio
raises, so a user sees a dozen C++ lines above our one-line error. Those lines
go to file descriptor 2 directly, past :data:`sys.stderr`; the only way to catch
them is to point fd 2 somewhere else around the call.
"""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator


@contextlib.contextmanager
def captured_native_stderr() -> Iterator[list[str]]:
    """Point file descriptor 2 at a temporary file for the duration of the block.

    Yields a list that, after the block, holds the captured lines (for an error
    message that wants the first of them). Not for threads that write to
    stderr meanwhile: fd 2 is the process's.
    """
    lines: list[str] = []
    try:
        if sys.stderr is not None:
            sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no fd 2 at all: nothing to protect
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read(100_000).decode("utf-8", "replace").splitlines())
