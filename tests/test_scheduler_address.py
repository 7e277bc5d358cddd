"""`enumerate --scheduler ADDRESS` (issue 22 item 2): every address that is not a working Dask
scheduler is one line and exit 2, within the stated deadline, before any design is built.
Real local sockets play the services: one that accepts and never answers (a dashboard's HTTP
port waiting for a request), one that answers junk, one that closes at once, a closed port."""
import socket
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import cli_run, one_error_line
from modular_pkm.design.scheduler import DEADLINE, check_scheduler, parse_scheduler
from modular_pkm.support.errors import UserError


class Service:
    """A TCP listener on 127.0.0.1 that does ``answer(conn)`` with each connection."""

    def __init__(self, answer):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.answer = answer
        self.conns = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            self.answer(conn)

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


SILENT = lambda conn: None                                             # noqa: E731
JUNK = lambda conn: conn.sendall(b"\xff" * 64)                         # noqa: E731  (a 2**64-1 byte "length")
HTTP = lambda conn: conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")  # noqa: E731
CLOSE = lambda conn: conn.close()                                      # noqa: E731


@pytest.mark.parametrize("answer, problem", [
    (JUNK, "answers, but not as a Dask scheduler"),
    (HTTP, "answers, but not as a Dask scheduler"),
    (CLOSE, "closed the connection: not a Dask scheduler"),
])
def test_a_service_that_is_not_a_scheduler(tmp_path, answer, problem):
    service = Service(answer)
    try:
        address = f"tcp://127.0.0.1:{service.port}"
        res = cli_run("enumerate", "--joints", "R", "--cache", tmp_path / "c", "--scheduler", address)
        one_error_line(res, f"--scheduler {address}: {problem}", alone_on="output")
    finally:
        service.close()
    assert not (tmp_path / "c").exists()          # refused before any design ran


def test_a_port_that_never_answers_is_refused_within_the_deadline(tmp_path):
    service = Service(SILENT)
    try:
        start = time.monotonic()
        with pytest.raises(UserError, match="did not answer as a Dask scheduler within 0.5 s"):
            check_scheduler(f"127.0.0.1:{service.port}", deadline=0.5)
        assert time.monotonic() - start < 3
    finally:
        service.close()
    assert DEADLINE == 10.0              # what --help states


def test_a_closed_port(tmp_path):
    s = socket.create_server(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    one_error_line(cli_run("enumerate", "--scheduler", f"tcp://127.0.0.1:{port}", "--cache", tmp_path / "c"),
                   f"--scheduler tcp://127.0.0.1:{port}: cannot connect", alone_on="output")


@pytest.mark.parametrize("address", ["notaurl", "tcp://[::1", "ucx://host:1", "tls://host:8786", "inproc://x",
                                     "tcp://host:0", "tcp://host:99999", "tcp://host", ":8786", "tcp://a b:1", ""])
def test_malformed_addresses(tmp_path, address):
    line = one_error_line(cli_run("enumerate", "--scheduler", address, "--cache", tmp_path / "c"),
                          "--scheduler", "give tcp://HOST:PORT", alone_on="output")
    if "://" in address and not address.startswith("tcp"):
        assert f"({address.split('://')[0]}:// is not supported)" in line


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=40) | st.from_regex(r"(tcp|tls|ucx|ws)://\[?[0-9a-f:.]{0,12}\]?:[0-9]{0,6}", fullmatch=True))
def test_fuzz_scheduler_addresses(address):
    """Any text: a (host, port) the socket library can take, or one UserError line (no other
    exception); nothing is connected to here."""
    try:
        host, port = parse_scheduler(address)
    except UserError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("--scheduler ")
        return
    assert 1 <= port <= 65535 and host and " " not in host and "\n" not in host
    assert address.removeprefix("tcp://").rsplit(":", 1) == [f"[{host}]" if ":" in host else host, str(port)] \
        or address.removeprefix("tcp://").rsplit(":", 1)[1].lstrip("0") == str(port)


def test_a_real_scheduler_passes():
    """The probe reads a real Dask scheduler's handshake (so the refusals above could fail)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=None) as cluster:
        assert check_scheduler(cluster.scheduler_address, deadline=5) == cluster.scheduler_address
