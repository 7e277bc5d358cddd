"""``enumerate --scheduler ADDRESS``: the address checked, and the service there asked whether
it is a Dask scheduler, before any work and within a stated deadline.

Dask's own client turns a malformed address into a ``ValueError``/``TypeError``, waits for
minutes on a port that accepts and never answers (a dashboard's HTTP port), and allocates
what the first 8 bytes of a junk answer say (a 3 EiB ``MemoryError``). So the address must be
``tcp://HOST:PORT`` (or ``HOST:PORT``; HOST a name, an IPv4 or a ``[bracketed]`` IPv6
address), and :func:`check_scheduler` opens one connection with a raw socket and reads what a
Dask scheduler sends first on every connection: its handshake, one message of Dask's TCP
framing (an 8-byte little-endian length, then at most :data:`MAX_HANDSHAKE` bytes holding
msgpack keys such as ``pickle-protocol``). Anything else within :data:`DEADLINE` seconds
(connecting included) is one :class:`~modular_pkm.support.errors.UserError` line.
"""
from __future__ import annotations

import re
import socket
import struct
import time

from modular_pkm.support.errors import UserError, one_line

__all__ = ["parse_scheduler", "check_scheduler", "DEADLINE"]

#: Seconds from the start of the connection to the end of the scheduler's handshake.
DEADLINE = 10.0
#: Largest handshake accepted (bytes; Dask's is about 200).
MAX_HANDSHAKE = 65536
_ADDRESS = re.compile(r"(?:tcp://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?):([0-9]{1,5})")


def parse_scheduler(address: str) -> tuple[str, int]:
    """``(host, port)`` of a scheduler ``address`` (``tcp://HOST:PORT`` or ``HOST:PORT``), else a
    UserError that says what is accepted.

    >>> parse_scheduler("tcp://10.0.0.5:8786"), parse_scheduler("[::1]:8786")
    (('10.0.0.5', 8786), ('::1', 8786))
    >>> parse_scheduler("ucx://h:1")
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: --scheduler 'ucx://h:1': give tcp://HOST:PORT (ucx:// is not supported)
    """
    m = _ADDRESS.fullmatch(address) if isinstance(address, str) else None
    port = int(m.group(2)) if m else 0
    if m is None or not 1 <= port <= 65535:
        scheme = address.split("://", 1)[0] if isinstance(address, str) and "://" in address else None
        why = f" ({scheme}:// is not supported)" if scheme not in (None, "tcp") else ""
        raise UserError(f"--scheduler {address!r}: give tcp://HOST:PORT{why}")
    return m.group(1).strip("[]"), port


def check_scheduler(address: str, deadline: float = DEADLINE) -> str:
    """``tcp://HOST:PORT`` for ``address`` once the service there has sent a Dask scheduler's
    handshake within ``deadline`` seconds; a UserError if the address is malformed
    (:func:`parse_scheduler`), cannot be reached, does not answer in time, or answers with
    something else."""
    host, port = parse_scheduler(address)
    where = f"--scheduler {address}"
    end = time.monotonic() + deadline
    try:
        sock = socket.create_connection((host, port), timeout=deadline)
    except (OSError, UnicodeError) as exc:      # UnicodeError: a host name IDNA cannot encode
        raise UserError(f"{where}: cannot connect ({one_line(getattr(exc, 'strerror', None) or exc)})") from None
    with sock:
        try:
            head = _read(sock, 8, end)
            (size,) = struct.unpack("<Q", head)
            if not 0 < size <= MAX_HANDSHAKE:
                raise UserError(f"{where}: answers, but not as a Dask scheduler")
            body = _read(sock, size, end)
        except TimeoutError:
            raise UserError(f"{where}: did not answer as a Dask scheduler within {deadline:g} s "
                            "(a dashboard or another service's port?)") from None
        except ConnectionResetError:
            raise UserError(f"{where}: closed the connection: not a Dask scheduler") from None
        except OSError as exc:
            raise UserError(f"{where}: cannot connect ({exc.strerror or exc})") from None
    if b"pickle-protocol" not in body:
        raise UserError(f"{where}: answers, but not as a Dask scheduler")
    bracket = f"[{host}]" if ":" in host else host
    return f"tcp://{bracket}:{port}"


def _read(sock: socket.socket, n: int, end: float) -> bytes:
    """Exactly ``n`` bytes from ``sock`` before the monotonic time ``end`` (TimeoutError after)."""
    data = b""
    while len(data) < n:
        left = end - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionResetError("the connection was closed")
        data += chunk
    return data
