"""Text labels in the 3-D view: a word drawn into a PNG and shown on a sprite (it always faces the camera).

meshcat sends three.js JSON; a three.js ``Sprite`` with a ``SpriteMaterial`` whose map is an
image texture is a label that keeps its size in the scene and turns with the view. The text is
drawn here (Pillow, with matplotlib's DejaVu Sans), white with a dark outline, so it reads on
meshcat's light-to-dark background and over the parts. A name from a file is only ever pixels
in that PNG: it is not markup anywhere.
"""
from __future__ import annotations

import functools
import io
from pathlib import Path
from typing import NamedTuple

import meshcat.geometry as mg
import numpy as np

__all__ = ["LabelPng", "label_png", "load_label"]

#: pixel height of the drawn text (the PNG is this plus the outline and a margin)
_FONT_PX = 40
_STROKE_PX = 4
#: three.js draws higher render orders later: labels come after every part, the platform included
LABEL_RENDER_ORDER = 20


class LabelPng(NamedTuple):
    """A label's PNG bytes and its aspect (width / height), for the sprite's scale."""

    data: bytes
    aspect: float


@functools.lru_cache(maxsize=1)
def _font():
    import matplotlib
    from PIL import ImageFont

    return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans-Bold.ttf"), _FONT_PX)


@functools.lru_cache(maxsize=256)
def label_png(text: str) -> LabelPng:
    """``text`` drawn white with a black outline on a transparent PNG.

    >>> png = label_png("leg1_q2")
    >>> png.data[:8] == b"\\x89PNG\\r\\n\\x1a\\n", png.aspect > 3
    (True, True)
    """
    from PIL import Image, ImageDraw

    font = _font()
    left, top, right, bottom = font.getbbox(text, stroke_width=_STROKE_PX)
    pad = 2
    size = (right - left + 2 * pad, bottom - top + 2 * pad)
    image = Image.new("RGBA", size, (0, 0, 0, 0))
    ImageDraw.Draw(image).text((pad - left, pad - top), text, font=font, fill=(255, 255, 255, 255),
                               stroke_width=_STROKE_PX, stroke_fill=(0, 0, 0, 255))
    out = io.BytesIO()
    image.save(out, format="PNG")
    return LabelPng(out.getvalue(), size[0] / size[1])


class _SpriteMaterial(mg.GenericMaterial):
    _type = "SpriteMaterial"


class _Sprite(mg.Object):
    # three.js's ObjectLoader makes a Sprite from the material alone; the geometry is unused
    _type = "Sprite"

    def lower(self):
        data = super().lower()
        # drawn after the translucent platform (three.js sorts by renderOrder first), so it does not tint them
        data["object"]["renderOrder"] = LABEL_RENDER_ORDER
        return data


def load_label(node, text: str, height: float, offset=(0.0, 0.0, 0.0)):
    """Show ``text`` at ``offset`` (3,) in ``node``'s frame, ``height`` tall (m), drawn on top of the parts.

    The sprite's scale is its size in the scene (a three.js sprite is a unit square); its
    transform is relative to ``node``, so a label on a joint frame moves with that frame.
    """
    png = label_png(str(text))
    texture = mg.ImageTexture(image=mg.PngImage(png.data))
    material = _SpriteMaterial(map=texture, transparent=True, opacity=1.0, depthTest=False, depthWrite=False)
    node.set_object(_Sprite(mg.Box([1.0, 1.0, 1.0]), material))
    T = np.diag([height * png.aspect, height, 1.0, 1.0])
    T[:3, 3] = offset
    node.set_transform(T)
