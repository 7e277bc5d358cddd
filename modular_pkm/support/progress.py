"""Progress of long work: a bar on a terminal, periodic one-line log lines otherwise.

On a terminal ``tqdm`` draws its bar. Anywhere else (CI, a log file, ``!modular-pkm``
in Jupyter) a bar is noise, and silence for minutes looks like a hang, so a line

    modular-pkm: designs 40/216 (18.5%), 1.52 design/s, ETA 1m56s

goes out every ``interval`` seconds (and one at the end with the total time).
Use it as a context manager::

    with progress(len(jobs), "designs", unit="design") as bar:
        for job in jobs:
            run(job)
            bar.update()

The rate is the count over the time since the start; the ETA is the rest of the
count at that rate.
"""
from __future__ import annotations

import math
import os
import sys
import time
from typing import Any, Callable, Literal, Optional, TextIO

#: Seconds between log lines when the stream is not a terminal (env MODULAR_PKM_PROGRESS_INTERVAL).
DEFAULT_INTERVAL = 10.0


def env_interval() -> float:
    """Seconds between log lines: ``MODULAR_PKM_PROGRESS_INTERVAL`` if set, else
    :data:`DEFAULT_INTERVAL`; a UserError (one line) if it is not a positive finite number.

    >>> os.environ["MODULAR_PKM_PROGRESS_INTERVAL"] = "abc"
    >>> env_interval()
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: MODULAR_PKM_PROGRESS_INTERVAL=abc: must be a number of seconds > 0
    >>> del os.environ["MODULAR_PKM_PROGRESS_INTERVAL"]
    """
    from modular_pkm.support.errors import UserError

    text = os.environ.get("MODULAR_PKM_PROGRESS_INTERVAL")
    if text is None:
        return DEFAULT_INTERVAL
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise UserError(f"MODULAR_PKM_PROGRESS_INTERVAL={text[:40]!s}: must be a number of seconds > 0")
    return value


def format_duration(seconds: float) -> str:
    """``75`` -> ``'1m15s'``, ``3700`` -> ``'1h01m'``, ``4.2`` -> ``'4.2s'``.

    >>> format_duration(75), format_duration(3700), format_duration(4.2), format_duration(float("nan"))
    ('1m15s', '1h01m', '4.2s', '?')
    """
    if seconds != seconds or seconds == float("inf"):
        return "?"
    if seconds < 10:
        return f"{seconds:.1f}s"
    s = int(round(seconds))
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Progress:
    """Counts done items of ``total`` and reports them on ``stream`` (see the module docstring).

    ``enabled=False`` reports nothing. ``clock`` (seconds, monotonic) is for tests.
    """

    def __init__(self, total: int, desc: str, unit: str = "item", stream: Optional[TextIO] = None,
                 enabled: bool = True, interval: float | None = None, clock: Callable[[], float] = time.monotonic):
        self.total, self.desc, self.unit = int(total), desc, unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(enabled) and self.total > 0
        if interval is None:
            interval = env_interval()
        self.interval = interval
        self.clock = clock
        self.n = 0
        self.skipped = 0
        self.start = clock()
        self._last = self.start
        self._bar: Any = None        # a tqdm bar on a terminal (tqdm is untyped)
        self._closed = False
        if self.enabled and _is_terminal(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=desc, unit=unit, file=self.stream)

    def line(self, now: float | None = None) -> str:
        """The log line for the count so far (the rate counts only work done here, not skipped)."""
        now = self.clock() if now is None else now
        elapsed = max(now - self.start, 1e-12)
        rate = (self.n - self.skipped) / elapsed
        pct = 100.0 * self.n / self.total if self.total else 100.0
        head = f"modular-pkm: {self.desc} {self.n}/{self.total} ({pct:.1f}%)"
        head += f", {self.skipped} from cache" if self.skipped else ""
        head += f", {rate:.3g} {self.unit}/s" if self.n > self.skipped else ""
        if self.n >= self.total:
            return f"{head}, done in {format_duration(elapsed)}"
        eta = (self.total - self.n) / rate if rate > 0 else float("inf")
        return f"{head}, ETA {format_duration(eta)}"

    def skip(self, n: int) -> None:
        """Count ``n`` items as done without work (e.g. found in a cache): not in the rate."""
        self.skipped += int(n)
        self.update(n)

    def update(self, n: int = 1) -> None:
        self.n += int(n)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(int(n))
            return
        now = self.clock()
        if now - self._last >= self.interval and self.n < self.total:
            self._last = now
            self._write(self.line(now))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        else:
            self._write(self.line())

    def _write(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        self.close()
        return False


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def progress(total: int, desc: str, unit: str = "item", stream: Optional[TextIO] = None, enabled: bool = True,
             interval: float | None = None) -> Progress:
    """A :class:`Progress` for ``total`` items: the one way long commands report progress.

    Off a terminal a line goes out every ``interval`` seconds and one at the end:

    >>> import io
    >>> out = io.StringIO()
    >>> with progress(4, "poses", unit="pose", stream=out, interval=1e9) as bar:
    ...     bar.skip(1)
    ...     bar.update(3)
    >>> out.getvalue().split(",")[0]
    'modular-pkm: poses 4/4 (100.0%)'
    """
    return Progress(total, desc, unit=unit, stream=stream, enabled=enabled, interval=interval)
