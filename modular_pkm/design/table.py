"""The enumeration table: which designs work, the best first, and why the rest do not.

A row is what :func:`modular_pkm.design.evaluation.evaluate` returns. :func:`works` and
:func:`design_score` read a row; :func:`sorted_rows` orders a table (working designs by
score, best first, then the rest by the check that failed them, cheapest check first);
:func:`failed_check` names that check. :func:`format_table` writes Markdown (a few short
columns, the reasons grouped below the table) or CSV (every column of :data:`TABLE_COLUMNS`
and any other plain value the rows carry); :func:`table_json` the rows as JSON.

The Markdown columns are :data:`SUMMARY_COLUMNS`, (header, cell) pairs: a value added to the
rows gets a column by adding a pair there; CSV takes it without a change.
"""
from __future__ import annotations

import csv
import io
import json
import math
import re
from typing import Callable

from modular_pkm.support.version import __version__

TABLE_COLUMNS = ["design", "axes", "assembles", "mobility", "actuation_condition", "payload_kg", "speed_m_s",
                 "reachable_fraction",
                 "collision_free_home", "collision_free_fraction", "dx_m", "dy_m", "dz_m",
                 "rx_deg", "ry_deg", "rz_deg", "rank", "n_parameters",
                 "condition_number", "scale_observable", "reason", "works", "score"]

#: The checks a design must pass, cheapest first (``evaluate`` runs them in this order), and
#: how the reason of a design that fails one starts.
CHECKS = [("leg mobility", "the leg end moves in only"),
          ("home pose", "no level platform pose"),
          ("home pose", "every reachable level platform pose"),
          ("home pose", "no home"),
          ("6-DOF platform", "platform has"),
          ("finite condition", "the actuation Jacobian is singular"),
          ("holds its own weight", "it cannot hold its own weight"),
          ("room to move", "simulate's pose sampling fails"),
          ("identifiability", "identifiability")]
CHECK_NAMES = list(dict.fromkeys(name for name, _ in CHECKS))
#: Row keys that are not table cells (poses, lists of pairs, nested sizes).
_NOT_CELLS = {"home_T_BA", "home_joints", "home_collisions", "sizes", "joints", "closure_rank"}


def works(row: dict) -> bool:
    """A design works when it passes every check of :data:`CHECKS`: each leg end moves in
    space, a home pose within the joint limits, as many platform DOF as active joints (6) and
    a finite actuation condition there, its own weight held within every effort limit at home
    with the platform free to move (a positive speed), room for `simulate`'s poses around home
    and an identification matrix."""
    return (bool(row.get("assembles")) and not row.get("reason") and math.isfinite(row.get("actuation_condition", math.inf))
            and row.get("home_effort_fraction", math.inf) <= 1.0 and row.get("home_speed_m_s", 0.0) > 0.0)


def design_score(row: dict) -> float:
    """How good a working design is: the fraction of the workspace box reached (every leg
    within its limits) times the fraction of those poses without a collision (0 when home
    collides), over the actuation condition number at home. Higher is better; 0 for a
    design that does not work."""
    if not works(row):
        return 0.0
    free = float(row.get("collision_free_fraction", 1.0)) if row.get("collision_free_home", True) else 0.0
    return float(row["reachable_fraction"]) * free / float(row["actuation_condition"])


def failed_check(row: dict) -> str:
    """The name of the check (:data:`CHECK_NAMES`) that failed a design, '' when it works."""
    if works(row):
        return ""
    reason = str(row.get("reason", ""))
    return next((name for name, start in CHECKS if reason.startswith(start)), "other")


def sorted_rows(rows: list[dict]) -> list[dict]:
    """Working designs by :func:`design_score`, best first, then the others by the check that
    failed them (cheapest last: they got least far); ties keep the table's order."""
    def key(item):
        k, row = item
        if works(row):
            return (0, -design_score(row), k)
        check = failed_check(row)
        order = CHECK_NAMES.index(check) if check in CHECK_NAMES else len(CHECK_NAMES)
        return (1, -order, k)
    return [row for _, row in sorted(enumerate(rows), key=key)]


def summary(rows: list[dict]) -> str:
    """One line: how many designs work and, per failed check, how many it failed."""
    counts: dict[str, int] = {}
    for row in rows:
        if not works(row):
            counts[failed_check(row)] = counts.get(failed_check(row), 0) + 1
    n_ok = len(rows) - sum(counts.values())
    line = f"{n_ok} of {len(rows)} designs work (checks: {', '.join(CHECK_NAMES)})"
    if counts:
        order = {name: k for k, name in enumerate(CHECK_NAMES)}
        line += "; failed " + ", ".join(f"{name} {n}" for name, n in
                                        sorted(counts.items(), key=lambda kv: order.get(kv[0], 99)))
    return line


def _num(v, fmt: str = ".3g") -> str:
    return "" if v is None or v == "" else f"{float(v) + 0.0:{fmt}}"      # + 0.0: no '-0'


def _reach(row: dict, prefix: str, scale: float, unit: str) -> str:
    """The symmetric range about home along (or about) x, y, z: min(-lo, hi) per axis."""
    ranges = [row.get(f"{prefix}{a}_{unit}") for a in "xyz"]
    if not all(isinstance(r, list) and len(r) == 2 for r in ranges):
        return ""
    return " / ".join(f"{min(-r[0], r[1]) * scale + 0.0:g}" for r in ranges if r is not None)


#: The Markdown table's columns: (header, cell of a row).
SUMMARY_COLUMNS: list[tuple[str, Callable[[dict], str]]] = [
    ("design", lambda r: str(r.get("design", ""))),
    ("works", lambda r: "yes" if works(r) else "no"),
    ("score", lambda r: _num(design_score(r)) if works(r) else ""),
    ("failed check", failed_check),
    ("condition", lambda r: _num(r.get("actuation_condition"))),
    ("payload kg", lambda r: _num(r.get("payload_kg"))),
    ("speed m/s", lambda r: _num(r.get("speed_m_s"))),
    ("reached", lambda r: _num(r.get("reachable_fraction"), ".2f")),
    ("collision-free", lambda r: ("home, " if r.get("collision_free_home") else "not home, ")
     + _num(r.get("collision_free_fraction"), ".2f") if "collision_free_fraction" in r else ""),
    ("± mm (x / y / z)", lambda r: _reach(r, "d", 1000.0, "m")),
    ("± deg (x / y / z)", lambda r: _reach(r, "r", 1.0, "deg")),
    ("identified", lambda r: f"{r['rank']} of {r['n_parameters']}" if "rank" in r and "n_parameters" in r else ""),
    ("ident. condition", lambda r: _num(r.get("condition_number"))),
]


def _cell(row: dict, col: str) -> str:
    """A CSV cell: yes/no, 3 significant digits, [a, b] for a range."""
    v = design_score(row) if col == "score" else works(row) if col == "works" else row.get(col, "")
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v + 0.0:.3g}"      # + 0.0: no '-0'
    if isinstance(v, list):
        return "[" + ", ".join(f"{x + 0.0:g}" for x in v) + "]"
    return str(v)


def csv_columns(rows: list[dict]) -> list[str]:
    """:data:`TABLE_COLUMNS`, then any other plain value the rows carry (in the order first seen)."""
    extra: dict[str, None] = {}
    for row in rows:
        for k, v in row.items():
            if k not in TABLE_COLUMNS and k not in _NOT_CELLS and isinstance(v, (int, float, str, bool)):
                extra[k] = None
    return TABLE_COLUMNS + list(extra)


def _grouped_reasons(rows: list[dict], shown: int = 6) -> list[str]:
    """The reasons of the designs that do not work, grouped (numbers in a reason read '#'),
    most designs first, each with the first ``shown`` designs it stopped."""
    groups: dict[str, list[str]] = {}
    for row in rows:
        if not works(row):
            text = re.sub(r"\d+(\.\d+)?(e-?\d+)?", "#", str(row.get("reason") or "no reason given"))
            groups.setdefault(text, []).append(str(row.get("design", "")))
    lines = []
    for text, names in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        more = f" and {len(names) - shown} more" if len(names) > shown else ""
        lines.append(f"- {len(names)} x {text}: {', '.join(names[:shown])}{more}")
    return lines


def format_table(rows: list[dict], fmt: str = "md") -> str:
    """The enumeration as Markdown or CSV, best first (:func:`sorted_rows`).

    Markdown: the :data:`SUMMARY_COLUMNS`, then the reasons of the designs that do not work,
    grouped. CSV: one row per design, every column (:func:`csv_columns`)."""
    rows = sorted_rows(rows)
    if fmt == "csv":
        cols = csv_columns(rows)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(cols)
        for row in rows:
            w.writerow([_cell(row, c) for c in cols])
        return buf.getvalue()
    heads = [h for h, _ in SUMMARY_COLUMNS]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    lines += ["| " + " | ".join(f(r).replace("|", "\\|") for _, f in SUMMARY_COLUMNS) + " |" for r in rows]
    lines += ["", summary(rows) + ". Score: reached fraction x collision-free fraction / actuation condition "
              "(modular_pkm.design.table.design_score).", ""]
    reasons = _grouped_reasons(rows)
    if reasons:
        lines += ["Why the others do not work (numbers shown as #):", ""] + reasons
    return "\n".join(lines) + "\n"


def table_json(rows: list[dict]) -> str:
    """The rows (with each working design's home pose) as JSON, best first, each with its
    ``works`` and ``score``."""
    out = [dict(r, works=works(r), score=design_score(r)) for r in sorted_rows(rows)]
    return json.dumps({"generated_by": f"modular-pkm {__version__}: modular-pkm enumerate",
                       "columns": TABLE_COLUMNS, "rows": out}, indent=1) + "\n"
