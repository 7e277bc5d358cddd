"""The type of a file path argument, as every layer's functions take one: a ``str`` or any
``os.PathLike[str]`` (a :class:`pathlib.Path`)."""
from __future__ import annotations

import os
from typing import Union

StrPath = Union[str, "os.PathLike[str]"]
