"""Serving a scene on localhost and opening pages in a browser.

:func:`start_server` runs meshcat's own server in a child process
(:mod:`modular_pkm.viz.meshcat_server`) pointed at a private folder that holds
meshcat's ``main.min.js`` and our ``index.html`` (meshcat's page with the heads-up
panel), so the served page carries the legend too. A browser is only opened where
there is a display; otherwise the page is written and its path said.
"""
from __future__ import annotations

import atexit
import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from meshcat.visualizer import ViewerWindow

from modular_pkm.support.errors import UserError
from modular_pkm.viz.recorder import viewer_script

__all__ = ["MeshcatServer", "start_server", "default_html_path", "has_display", "open_in_browser"]

#: the served page (meshcat's index.html with the panel): the viewer connects to the server's websocket
_SERVED_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane"></div>
        <script type="text/javascript" src="main.min.js"></script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            try {{ viewer.connect(); }} catch (e) {{ console.info("Not connected to MeshCat websocket server: ", e); }}
        </script>
        <style>
            body {{ margin: 0; }}
            #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
        </style>
        {hud}
    </body>
</html>
"""


@dataclass
class MeshcatServer:
    """meshcat's server in a child process, serving the folder ``root`` on ``web_url``."""

    proc: subprocess.Popen
    zmq_url: str
    web_url: str
    root: Optional[tempfile.TemporaryDirectory]

    def window(self) -> ViewerWindow:
        """A meshcat window sending to this server (``server_proc`` and ``web_url`` set, as meshcat's own)."""
        with contextlib.redirect_stdout(io.StringIO()):    # meshcat prints the URL itself
            live = ViewerWindow(zmq_url=self.zmq_url, start_server=False, server_args=[])
        live.server_proc, live.web_url = self.proc, self.web_url
        return live

    def write_page(self, hud: str):
        """The served ``index.html`` with the heads-up panel ``hud`` (a browser sees it when it (re)loads)."""
        if self.root is not None:
            (Path(self.root.name) / "index.html").write_text(_SERVED_PAGE.format(hud=hud), encoding="utf-8")

    def wait(self, seconds: float | None = None):
        """Keep serving for ``seconds``, or until Ctrl-C (or SIGTERM, SIGHUP) if None."""
        end = None if seconds is None else time.monotonic() + seconds
        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):   # a kill stops it like Ctrl-C
                if sig is not None:
                    old[sig] = signal.signal(sig, _interrupt)
        try:
            while self.proc.poll() is None and (end is None or time.monotonic() < end):
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)

    def stop(self):
        """Stop the server and remove its folder."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if self.root is not None:
            self.root.cleanup()
            self.root = None


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def start_server() -> MeshcatServer:
    """meshcat's server serving a fresh private folder (our index.html + meshcat's main.min.js)."""
    root = tempfile.TemporaryDirectory(prefix="modular-pkm-serve-")
    try:
        shutil.copyfile(viewer_script(), Path(root.name) / "main.min.js")
        (Path(root.name) / "index.html").write_text(_SERVED_PAGE.format(hud=""), encoding="utf-8")
        proc, urls = _spawn(Path(root.name))
    except BaseException:
        root.cleanup()
        raise
    return MeshcatServer(proc=proc, zmq_url=urls["zmq_url"], web_url=urls["web_url"], root=root)


def _spawn(root: Path) -> tuple[subprocess.Popen, dict[str, str]]:
    """The server process and the two URLs it prints (``zmq_url=...``, ``web_url=...``)."""
    env = dict(os.environ)           # the child imports this package however this process found it
    here = str(Path(__file__).resolve().parent.parent.parent)
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    proc = subprocess.Popen([sys.executable, "-u", "-m", "modular_pkm.viz.meshcat_server", str(root)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True)
    urls: dict[str, str] = {}
    assert proc.stdout is not None          # stdout=PIPE
    while len(urls) < 2:
        line = proc.stdout.readline().decode("utf-8").strip()
        if not line and proc.poll() is not None:
            raise UserError(f"the meshcat server did not start (exit status {proc.returncode})")
        key, sep, value = line.partition("=")
        if sep and key in ("zmq_url", "web_url"):
            urls[key] = value

    def cleanup():
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    atexit.register(cleanup)
    return proc, urls


def has_display() -> bool:
    """Whether a browser window can be opened here (on X11/Wayland systems: a display is set)."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def open_in_browser(target: str) -> bool:
    """Open the URL ``target`` in a new browser tab; whether a browser took it."""
    try:
        return bool(webbrowser.open(target, new=2))
    except webbrowser.Error:
        return False


def default_html_path(robot=None) -> Path:
    """Where a page goes when one is needed and no path was given: ``view.html`` in a
    fresh private temp folder (never a name taken from the robot's files)."""
    return Path(tempfile.mkdtemp(prefix="modular-pkm-view-")) / "view.html"
