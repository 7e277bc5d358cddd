"""meshcat's server, serving the viewer page from another folder: ``python -m modular_pkm.viz.meshcat_server ROOT``.

meshcat's ``zmqserver`` serves ``index.html`` and ``main.min.js`` from its own
package folder; this runs the same server with ``VIEWER_ROOT`` pointed at ``ROOT``
(prepared by :func:`modular_pkm.viz.serving.start_server`: meshcat's ``main.min.js`` and an
``index.html`` that adds the heads-up panel), so the served page carries the
legend too. Everything else (ports, websocket, zmq) is meshcat's own.
"""
from __future__ import annotations

import sys


def main(argv=None) -> None:
    from meshcat.servers import zmqserver

    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        raise SystemExit("usage: python -m modular_pkm.viz.meshcat_server ROOT [meshcat server options]")
    zmqserver.VIEWER_ROOT = args[0]
    sys.argv = [sys.argv[0]] + args[1:]
    zmqserver.main()


if __name__ == "__main__":
    main()
