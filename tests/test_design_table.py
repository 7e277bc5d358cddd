"""enumerate's table: a works column, the best design first by the documented score, the
checks that failed the others named and their reasons grouped below short rows."""
import csv

from modular_pkm import design as D


def _row(name, **kw):
    base = {"design": name, "axes": "", "assembles": True, "reason": "", "mobility": 6, "actuation_condition": 2.0,
            "reachable_fraction": 0.5, "collision_free_home": True, "collision_free_fraction": 0.5,
            "dx_m": [-0.1, 0.1], "dy_m": [-0.05, 0.1], "dz_m": [-0.1, 0.02], "rx_deg": [-20, 20], "ry_deg": [-20, 20],
            "rz_deg": [-3, 20], "rank": 41, "n_parameters": 66, "condition_number": 1e4, "scale_observable": False,
            "home_effort_fraction": 0.5, "home_speed_m_s": 0.3, "payload_kg": 12.0, "speed_m_s": 0.2}
    base.update(kw)
    return base


ROWS = [
    _row("RRR/xyx", assembles=False, reason="the leg end moves in only 2 dimension(s): its axes and links are degenerate"),
    _row("RRR/good", actuation_condition=4.0),                                # score 0.0625
    _row("PRR/zyz", reason="simulate's pose sampling fails: found only 4 of 50 reachable, well-conditioned, "
                            "collision-free poses within 0.03 m / 5.0 deg of home"),
    _row("RRR/best", actuation_condition=1.0),                                # score 0.25
    _row("PRR/xzy", reason="simulate's pose sampling fails: found only 0 of 50 reachable, well-conditioned, "
                            "collision-free poses within 0.03 m / 5.0 deg of home"),
    _row("RPR/zyz", assembles=False, reason="the leg end moves in only 1 dimension(s): its axes and links are degenerate"),
]


def test_best_first_then_the_failed_by_check():
    order = [r["design"] for r in D.sorted_rows(ROWS)]
    assert order[:2] == ["RRR/best", "RRR/good"]
    assert D.design_score(ROWS[3]) == 0.25 * 1.0 and D.design_score(ROWS[1]) == 0.25 / 4.0
    # the rest: the later a check failed them, the nearer the top; table order within a check
    assert order[2:] == ["PRR/zyz", "PRR/xzy", "RRR/xyx", "RPR/zyz"]
    assert [D.failed_check(r) for r in D.sorted_rows(ROWS)][2:] == ["room to move"] * 2 + ["leg mobility"] * 2


def test_markdown_has_a_works_column_short_rows_and_grouped_reasons():
    md = D.format_table(ROWS, "md")
    lines = md.splitlines()
    heads = [c.strip() for c in lines[0].strip("|").split("|")]
    assert heads[:4] == ["design", "works", "score", "failed check"] and len(heads) == len(D.SUMMARY_COLUMNS) <= 13
    body = lines[2:2 + len(ROWS)]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in body]
    assert [c[1] for c in cells] == ["yes", "yes", "no", "no", "no", "no"]
    assert cells[0][heads.index("± mm (x / y / z)")] == "100 / 50 / 20" and cells[0][heads.index("± deg (x / y / z)")] == "20 / 20 / 3"       # symmetric reach about home
    assert max(len(line) for line in body) < 140                 # no reason in a row: one screen line
    assert "simulate's" not in "\n".join(body)
    summary = D.summary(ROWS)
    assert summary.startswith("2 of 6 designs work (checks: leg mobility, home pose,")
    assert "failed leg mobility 2, room to move 2" in summary and summary in md
    grouped = sorted(line for line in lines if line.startswith("- "))
    assert len(grouped) == 2                                     # numbers read '#': one group per reason
    assert grouped[0].startswith("- 2 x simulate's pose sampling fails: found only # of #") and "PRR/zyz, PRR/xzy" in grouped[0]
    assert grouped[1].startswith("- 2 x the leg end moves in only # dimension(s)") and "RRR/xyx, RPR/zyz" in grouped[1]


def test_csv_keeps_every_column_and_takes_new_row_keys():
    rows = [dict(r, stiffness_n_m=1.5) if r["design"] == "RRR/best" else r for r in ROWS]
    table = list(csv.reader(D.format_table(rows, "csv").splitlines()))
    assert table[0][:len(D.TABLE_COLUMNS)] == D.TABLE_COLUMNS and table[0][-1] == "stiffness_n_m"
    best = dict(zip(table[0], table[1]))
    assert best["design"] == "RRR/best" and best["works"] == "yes" and best["score"] == "0.25"
    assert best["stiffness_n_m"] == "1.5" and best["payload_kg"] == "12"
    assert dict(zip(table[0], table[-1]))["stiffness_n_m"] == ""


def test_cli_summary_names_the_failed_checks(tmp_path):
    from conftest import cli_run

    spec = tmp_path / "s.yaml"
    spec.write_text("joints: [RRR]\naxes: [yyy, xyx]\n")            # degenerate: quick to evaluate
    res = cli_run("enumerate", "--spec", spec, "--cache", tmp_path / "c", "-o", tmp_path / "t.md")
    assert res.exit_code == 0, res.output
    assert "0 of 2 designs work (checks: leg mobility" in res.output and "failed leg mobility 2" in res.output
    assert "| RRR/yyy | no |  | leg mobility |" in (tmp_path / "t.md").read_text()
