"""mkdocs hooks: ``<!-- api-modules: PACKAGE -->`` becomes one ``::: PACKAGE.MODULE`` block per module,
and the docstrings' Sphinx roles (``:func:`x```) show as plain code.

The API reference pages list a layer's modules from the source tree at build time, so a module
that is added, split or renamed appears in the reference without editing the page (a page that
named a module gone since would fail the strict build instead).
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]        # docs/hooks/ -> the checkout
MARK = re.compile(r"^<!-- api-modules: ([A-Za-z_][\w.]*) -->$", re.MULTILINE)


def modules(package: str) -> list[str]:
    """The public modules and subpackages of ``package`` (``a.b``), in file-name order."""
    folder = ROOT.joinpath(*package.split("."))
    names = sorted(p.stem for p in folder.glob("*.py") if not p.stem.startswith("_"))
    names += sorted(p.name for p in folder.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith("_"))
    return [f"{package}.{name}" for name in names]


def on_page_markdown(markdown: str, **_) -> str:
    return MARK.sub(lambda m: "\n\n".join(f"::: {name}" for name in modules(m.group(1))), markdown)


#: ``:func:`name``` and friends: the docstrings' Sphinx roles, which Markdown renders as the role's
#: text before the code. The page shows the code alone (``~a.b.c`` as ``c``, as Sphinx does).
ROLE = re.compile(r":(?:mod|func|class|meth|attr|data|exc|obj):<code>(~?)([^<]*)</code>")


def _code(m: re.Match) -> str:
    name = m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2)
    return f"<code>{name}</code>"


def on_page_content(html: str, **_) -> str:
    return ROLE.sub(_code, html)
