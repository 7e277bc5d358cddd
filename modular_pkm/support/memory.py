"""How much memory a job may take, and the refusal of one that cannot fit, before any work.

A command that would need more memory than the machine has dies minutes later with a
``MemoryError`` traceback (or is killed by the kernel). Each job that grows with its size
(poses simulated, candidates planned, rows calibrated) states its bytes per item; here that is
compared with the memory available (:func:`available_bytes`: the kernel's ``MemAvailable``,
capped by the process's address-space limit) and refused up front in one line
(:func:`require_memory`), saying how much it needs, how much there is and what to do instead.
"""
from __future__ import annotations

import os
import resource
from typing import Optional

from modular_pkm.support.errors import UserError

#: the share of the available memory one job may plan to take (the rest: the interpreter,
#: Pinocchio, the other programs of the machine, the allocator's slack)
USABLE_FRACTION = 0.8

#: ``MODULAR_PKM_MEMORY_LIMIT`` (bytes, or with a k/M/G suffix) caps what a job may take below
#: what the machine has (a shared machine, a container without a memory cgroup view, tests)
LIMIT_VARIABLE = "MODULAR_PKM_MEMORY_LIMIT"

_SUFFIXES = {"": 1, "k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30, "t": 2 ** 40}


def _meminfo_available() -> Optional[int]:
    """``MemAvailable`` of /proc/meminfo in bytes (Linux), else the free physical pages."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def parse_size(text: str) -> int:
    """Bytes of a size such as ``512M``, ``1.5G`` or ``1000000``.

    >>> parse_size("512M"), parse_size("1.5g"), parse_size("1000")
    (536870912, 1610612736, 1000)
    >>> parse_size("lots")
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: MODULAR_PKM_MEMORY_LIMIT='lots': not a size (bytes, or a number with k, M, G or T)
    """
    t = text.strip().lower().removesuffix("b")
    unit = t[-1:] if t[-1:] in _SUFFIXES else ""
    try:
        value = float(t[:len(t) - len(unit)])
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise UserError(f"{LIMIT_VARIABLE}={text!r}: not a size (bytes, or a number with k, M, G or T)")
    return int(value * _SUFFIXES[unit])


def available_bytes() -> Optional[int]:
    """Bytes a job may plan to use: :data:`USABLE_FRACTION` of the memory available now, capped
    by the address-space limit (``ulimit -v``) and by :data:`LIMIT_VARIABLE`; None when the
    machine does not say (then nothing is refused).

    >>> available_bytes() is None or available_bytes() > 0
    True
    """
    caps = []
    avail = _meminfo_available()
    if avail is not None:
        caps.append(int(USABLE_FRACTION * avail))
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
        caps.append(int(USABLE_FRACTION * soft))
    env = os.environ.get(LIMIT_VARIABLE)
    if env:
        caps.append(parse_size(env))
    return min(caps) if caps else None


def human_bytes(n: float) -> str:
    """``n`` bytes for people: ``47 GB``, ``1.2 MB``, ``512 B``, ``2.5 B`` (powers of 1000).

    >>> human_bytes(47.2e9), human_bytes(1234567), human_bytes(512), human_bytes(2.5)
    ('47 GB', '1.2 MB', '512 B', '2.5 B')
    """
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            v = n / size
            return f"{v:.2g} {unit}" if v < 10 else f"{v:.0f} {unit}"
    return f"{n:.2g} B" if n < 10 else f"{n:.0f} B"


def require_memory(what: object, count: int, per_item: float, unit: str, fixed: float = 0.0, *,
                   advice: str = "", kind: type[UserError] = UserError) -> None:
    """``kind`` (a UserError), before any work, when ``count`` items of ``per_item`` bytes (plus
    ``fixed``) exceed :func:`available_bytes`: ``WHAT: needs about X of memory (Y a UNIT), Z
    available; ADVICE``. ``what`` names the input (``--poses 100000000``, a file).

    >>> import os
    >>> os.environ["MODULAR_PKM_MEMORY_LIMIT"] = "1G"
    >>> require_memory("--poses 10", 10, 500.0, "pose")                 # 5 kB: nothing to say
    >>> require_memory("--poses 100000000", 100_000_000, 500.0, "pose", advice="simulate fewer poses")
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: --poses 100000000: needs about 50 GB of memory (500 B a pose), 1.1 GB available; ...
    >>> del os.environ["MODULAR_PKM_MEMORY_LIMIT"]
    """
    have = available_bytes()
    need = fixed + count * per_item
    if have is None or need <= have:
        return
    raise kind.at(what, f"needs about {human_bytes(need)} of memory ({human_bytes(per_item)} a {unit}), "
                        f"{human_bytes(have)} available" + (f"; {advice}" if advice else ""))
