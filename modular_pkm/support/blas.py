"""How many threads BLAS/LAPACK may use in modular-pkm's hot paths: one, decided here.

Our linear algebra is many small matrices (batches of 3x3 leg Jacobians, 66-column
identification matrices). Waking OpenBLAS's worker threads for each of them costs
more than the work, and on a shared machine the threads fight over the same cores:
measured on 2 cores, the generic-rank check of a calibration took 120-940 ms
multi-threaded and 2-7 ms single-threaded, a whole calibration 40 ms against 18 ms.
In ``enumerate``'s worker processes every worker would otherwise start its own
BLAS threads too.

So every entry point that does heavy numerics (``calibrate``, the forward
displacement, a design evaluation, ``validate``) runs inside
:func:`single_threaded_blas` (``@single_threaded_blas()`` or ``with single_threaded_blas():``).
The limit is set by the outermost wrapped call and restored when it returns, so
a user's own numpy code outside our calls keeps its threads, and nested calls
cost nothing. threadpoolctl does the work; this module only owns the decision.
"""
from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["single_threaded_blas"]

_lock = threading.Lock()
_depth = 0
_controller: Any = None      # a threadpoolctl.ThreadpoolController (untyped)
_modules_seen = -1


def _blas_controller() -> Any:
    """threadpoolctl's view of the loaded BLAS libraries (a scan costs ~2-4 ms).

    Rescanned only when modules were imported since the last scan: a library
    loaded later (scipy brings its own OpenBLAS) comes with a new extension module.
    """
    global _controller, _modules_seen
    n = len(sys.modules)
    if _controller is None or n != _modules_seen:
        from threadpoolctl import ThreadpoolController

        _controller, _modules_seen = ThreadpoolController(), n
    return _controller


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """A context (or, called, a decorator: ``@single_threaded_blas()``) in which BLAS/LAPACK
    run single-threaded. Re-entrant: only the outermost level changes and later restores
    the thread counts.

    >>> with single_threaded_blas():
    ...     with single_threaded_blas():          # nested: nothing more to do
    ...         float(np.linalg.det(2.0 * np.eye(3)))
    8.0
    """
    global _depth
    with _lock:
        outer = _depth == 0
        _depth += 1
    limiter = _blas_controller().limit(limits=1, user_api="blas") if outer else None
    try:
        yield
    finally:
        if limiter is not None:
            limiter.restore_original_limits()
        with _lock:
            _depth -= 1
