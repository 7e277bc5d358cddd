"""A meshcat scene kept in memory, and the self-contained page that replays it.

meshcat's own server keeps the scene tree it was sent and serves it to each browser
that connects; :class:`SceneRecorder` keeps the same tree without a server (and can
forward every command to one), so a :class:`~modular_pkm.viz.viewer.Viewer` records
what its ``display``/``play`` calls drew and :meth:`SceneRecorder.get_scene` writes
it as one page: meshcat's viewer script and the recorded commands, which opens
offline. :class:`DiscreteAnimation` is meshcat's Animation with each pose held
until the next.
"""
from __future__ import annotations

import base64
import re
from pathlib import Path

import meshcat
import umsgpack
from meshcat.animation import Animation
from meshcat.servers.tree import SceneTree, find_node, walk

__all__ = ["SceneRecorder", "DiscreteAnimation", "decode_static_commands", "HUD_SLOT", "KEYS_PER_SECOND", "key_frame"]

#: three.js THREE.InterpolateDiscrete: hold each pose, no blending between poses
INTERPOLATE_DISCRETE = 2300
#: animation frames per unit of player time: pose keys sit on half-integer times
KEYS_PER_SECOND = 2


def key_frame(row: int) -> int:
    """The animation frame of the key of 0-based pose ``row``: player time ``row + 1/2``, where pose
    ``row + 1`` starts, so that it is shown around time ``row + 1`` (the pose number).

    >>> key_frame(0) / KEYS_PER_SECOND, key_frame(3) / KEYS_PER_SECOND
    (0.5, 3.5)
    """
    return KEYS_PER_SECOND * int(row) + KEYS_PER_SECOND // 2


#: where the heads-up panel goes in the static page
HUD_SLOT = "<!--modular-pkm-hud-->"


class SceneRecorder:
    """A meshcat "window" that keeps the scene tree in memory, as meshcat's server does.

    ``meshcat.Visualizer(window=SceneRecorder())`` then works as usual, and
    ``vis.static_html()`` returns the same self-contained page the server would,
    without starting a server. With ``forward`` (a meshcat ``ViewerWindow``)
    every command is also sent on to that live server.
    """

    def __init__(self, forward=None):
        self.tree = SceneTree()
        self.forward = forward
        self.web_url = getattr(forward, "web_url", None)

    def send(self, command):
        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data.get("path", "").split("/") if p]
        kind = data["type"]
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            # the last value of each property is the one a page needs (a toggled node stays small)
            node.properties = [p for p in node.properties
                               if umsgpack.unpackb(p).get("property") != data["property"]] + [packed]
        elif kind == "set_animation":
            node.animation = packed if data["animations"] else None      # an empty one clears the player
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        if self.forward is not None:
            self.forward.send(command)

    def get_scene(self) -> str:
        """The static page: meshcat's viewer script and the recorded commands (as meshcat's server)."""
        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(_fetch_command(node.object))
            commands.extend(_fetch_command(p) for p in node.properties)
            if node.transform is not None:
                commands.append(_fetch_command(node.transform))
            if node.animation is not None:
                commands.append(_fetch_command(node.animation))
        return _PAGE.format(mainminjs=viewer_script().read_text(encoding="utf-8"), commands="".join(commands))

    def nodes(self, *path) -> list[str]:
        """Names of the children of the node at ``path`` (e.g. ``nodes("meshcat", "robot", "links")``)."""
        node = self.tree
        for p in path:
            if p not in node:
                return []
            node = node[p]
        return list(node.keys())


def viewer_script() -> Path:
    """meshcat's viewer (three.js and its scene tree) as one script, from the installed package."""
    return Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"


def _fetch_command(data: bytes) -> str:
    """One packed command replayed by the page (as ``meshcat.servers.zmqserver.create_command``)."""
    return ('\nfetch("data:application/octet-binary;base64,{}")\n'
            "    .then(res => res.arrayBuffer())\n"
            "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
            ).format(base64.b64encode(data).decode("utf-8"))


def decode_static_commands(page: str) -> list[dict]:
    """The meshcat commands embedded in a static page (for tests and tools): a list of dicts."""
    return [umsgpack.unpackb(base64.b64decode(b64))
            for b64 in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', page)]


_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <meta name="generator" content="modular-pkm"> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            {commands}
        </script>
         <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
        """ + HUD_SLOT + """
    </body>
</html>
"""


class DiscreteAnimation:
    """A ``meshcat.animation.Animation`` whose tracks hold each frame until the next.

    Poses are separate configurations, not a trajectory: blending two poses link
    by link would tear the loops open between frames. The tracks are marked with
    three.js' discrete interpolation; everything else is meshcat's Animation.
    """

    def __init__(self, fps: int = 1):
        self.inner = Animation(default_framerate=fps)

    def at_frame(self, vis, frame: int):
        return self.inner.at_frame(vis, frame)

    @property
    def clips(self):
        return self.inner.clips

    def lower(self):
        out = self.inner.lower()
        for anim in out:
            for track in anim["clip"]["tracks"]:
                track["interpolation"] = INTERPOLATE_DISCRETE
        return out
