"""Griffe extension for the API reference: a docstring's ``>>>`` examples shown as Python sessions.

The docstrings carry worked examples in plain doctest form (run by pytest's --doctest-modules).
Markdown would read their ``>>>`` as nested quotes, so each run of lines from a ``>>>`` line at the
docstring's own indentation to the next blank line is fenced as a ``pycon`` block before
mkdocstrings renders it. Indented examples (inside a literal block) are code already and stay.
"""
from __future__ import annotations

from typing import Any

import griffe


def fenced(text: str) -> str:
    """``text`` with every doctest run (``>>>`` at column 0, up to a blank line) in a pycon fence."""
    out: list[str] = []
    in_fence = in_run = False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        if not in_fence and not in_run and line.startswith(">>>"):
            if out and out[-1].strip():
                out.append("")
            out.append("```pycon")
            in_run = True
        elif in_run and not line.strip():
            out.append("```")
            in_run = False
        out.append(line)
    if in_run:
        out.append("```")
    return "\n".join(out)


class DoctestFences(griffe.Extension):
    """Fence the ``>>>`` examples of every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None and ">>>" in obj.docstring.value:
            obj.docstring.value = fenced(obj.docstring.value)
