"""Mistakes a new user makes on the way through the README (a walk-through, 2026-12-16).

Each one used to end in a traceback, a misleading message, or a file that is not what its
name says; now each is one line ``modular-pkm: error: <file or option>: <problem>`` with
exit status 2 and nothing written.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from conftest import cli_run, one_error_line
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate


@pytest.fixture(scope="module")
def two_legged(tmp_path_factory) -> Path:
    """The paper robot with two mounts and two anchors: a configuration generate accepts."""
    tmp = tmp_path_factory.mktemp("two_legs")
    text = (configs_dir() / "paper_rrrs.yaml").read_text()
    assert text.count("angles_deg: [240, 0, 120]") == 2
    cfg = tmp / "two.yaml"
    cfg.write_text(text.replace("angles_deg: [240, 0, 120]", "angles_deg: [240, 0]"))
    return generate(cfg, tmp / "two")["urdf"]


def test_plan_poses_of_a_two_legged_robot(two_legged, tmp_path):
    out = tmp_path / "poses.csv"
    one_error_line(cli_run("plan-poses", two_legged, "-n", "20", "--candidates", "100", "-o", out),
                   str(two_legged), "three legs with one passive joint each", "has 2 legs")
    assert not out.exists()


def test_configs_lists_each_description_whole():
    """`configs` printed each file's first comment line, which for rrrs_roll stops mid-sentence
    ('... (vertical axis, active), a'); it prints the configuration's own description."""
    from modular_pkm.io.safe_yaml import load_yaml_file

    result = cli_run("configs")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    shipped = sorted(configs_dir().glob("*.yaml"))
    assert len(lines) == len(shipped)
    for line, path in zip(lines, shipped):
        name, about = line.split(None, 1)
        assert name == path.stem and about == load_yaml_file(path)["description"]


@pytest.fixture(scope="module")
def paper_files(paper_urdf, tmp_path_factory) -> tuple[Path, Path]:
    """The paper robot and 30 of its simulated poses."""
    csv = tmp_path_factory.mktemp("meas") / "m.csv"
    assert cli_run("simulate", paper_urdf, "--poses", "30", "-o", csv).exit_code == 0
    return paper_urdf, csv


@pytest.mark.parametrize("option, name, want", [("--plot", "cal.pdf", ".png"), ("--plot", "cal.jpg", ".png"),
                                                ("--html-report", "cal.png", ".html")])
def test_calibrate_output_named_as_another_format(paper_files, tmp_path, option, name, want):
    """--plot cal.pdf wrote PNG bytes into cal.pdf, --html-report cal.png an HTML page into
    cal.png (swapped arguments): refused before any work, nothing written."""
    urdf, csv = paper_files
    one_error_line(cli_run("calibrate", urdf, csv, "-o", tmp_path / "c.urdf", "--report", tmp_path / "c.json",
                       option, tmp_path / name), name, option, want)
    assert list(tmp_path.iterdir()) == []


def test_view_html_named_as_another_format(paper_files, tmp_path):
    one_error_line(cli_run("view", paper_files[0], "--html", tmp_path / "v.png"), "v.png", "--html", ".html")
    assert list(tmp_path.iterdir()) == []
    result = cli_run("view", paper_files[0], "--html", tmp_path / "v.HTM")     # any case of .html or .htm
    assert result.exit_code == 0 and (tmp_path / "v.HTM").read_text().lstrip().startswith("<")


@pytest.mark.parametrize("cmd", ["calibrate", "simulate"])
def test_urdf_output_named_yaml(paper_files, tmp_path, cmd):
    """A URDF output called X.yaml has itself as sidecar: it was refused as 'X.yaml: is also
    the output X.yaml', which does not say what to change."""
    urdf, csv = paper_files
    bad = tmp_path / "X.yaml"
    args = {"calibrate": ["calibrate", urdf, csv, "-o", bad, "--report", tmp_path / "c.json"],
            "simulate": ["simulate", urdf, "--poses", "3", "-o", tmp_path / "m.csv", "--truth", bad]}[cmd]
    one_error_line(cli_run(*args), "X.yaml", "a URDF cannot be named .yaml", ".urdf")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("cmd", ["info", "validate", "export"])
@pytest.mark.parametrize("which", ["config", "sidecar"])
def test_yaml_given_as_the_urdf(paper_files, tmp_path, cmd, which):
    """`info CONFIG.yaml` said "missing key 'closed_loop'" (the file was read as its own
    sidecar), `info robot.yaml` "malformed XML: Start tag expected"."""
    urdf, csv = paper_files
    given = configs_dir() / "paper_rrrs.yaml" if which == "config" else urdf.with_suffix(".yaml")
    args = {"info": ["info", given], "validate": ["validate", given, csv],
            "export": ["export", given, "--mjcf", tmp_path / "x.xml"]}[cmd]
    one_error_line(cli_run(*args), str(given), "is YAML, not a URDF", "modular-pkm generate")
    assert list(tmp_path.iterdir()) == []


def test_generate_a_misspelt_shipped_name(tmp_path):
    """`generate paper_rrs` said only 'paper_rrs: file not found'; it names the shipped examples."""
    one_error_line(cli_run("generate", "paper_rrs", "-o", tmp_path / "out"), "paper_rrs", "no such file",
                   "paper_rrrs", "prrs", "rrrs_roll")
    assert list(tmp_path.iterdir()) == []
    one_error_line(cli_run("generate", tmp_path / "mine.yaml", "-o", tmp_path / "out"), "mine.yaml", "not found")


@pytest.mark.parametrize("check", ["--check", "--no-check"])
def test_new_with_radii_too_large(tmp_path, check):
    """`new --mount-radius 50` named a temp file (/tmp/modular-pkm-new-.../x.yaml: base.radius ...),
    and with --no-check wrote a configuration that generate refuses."""
    cfg = tmp_path / "big.yaml"
    line = one_error_line(cli_run("new", cfg, "--legs", "PRR", "--mount-radius", "50", check),
                          "--mount-radius 50", "big.yaml", "base.radius", "outside the accepted range")
    assert "modular-pkm-new-" not in line
    assert not cfg.exists()


@pytest.mark.parametrize("name", ["robot.urdf", "my_prr"])
def test_new_config_not_named_yaml(tmp_path, name):
    """`new my.urdf` wrote YAML into a .urdf file."""
    one_error_line(cli_run("new", tmp_path / name, "--legs", "PRR", "--no-check"), name, ".yaml")
    assert list(tmp_path.iterdir()) == []


def test_generate_given_a_urdf_or_broken_yaml(paper_urdf, tmp_path):
    """`generate robot.urdf` said 'not valid YAML at line 6'; a broken file said only the line."""
    one_error_line(cli_run("generate", paper_urdf, "-o", tmp_path / "out"), str(paper_urdf), "is XML (a URDF?), not YAML")
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\nbase: {radius: 0.44\nmounts: 1\n")
    line = one_error_line(cli_run("generate", broken, "-o", tmp_path / "out"), "broken.yaml", "not valid YAML at line")
    assert line.split("not valid YAML at line ", 1)[1].split(":", 1)[1].strip()    # PyYAML's problem text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.yaml"]


@pytest.mark.parametrize("form", ["no header", "semicolons", "tabs"])
def test_csv_whose_header_is_not_one(paper_files, form):
    """A CSV without its header row, or separated by ';' or tabs (a spreadsheet's export),
    was refused with every joint listed as unknown and missing; the message says what it is."""
    urdf, csv = paper_files
    lines = csv.read_text().splitlines()
    header, rows = lines[1], lines[2:]
    bad = csv.with_name(f"{form.replace(' ', '_')}.csv")
    if form == "no header":
        bad.write_text("\n".join(rows) + "\n")
        words = ["line 1", "numbers where the header row", header]
    else:
        sep = ";" if form == "semicolons" else "\t"
        bad.write_text("\n".join(ln.replace(",", sep) for ln in [header] + rows) + "\n")
        words = ["line 1", f"separated by {form}", "commas"]
    for cmd in (["validate", urdf, bad], ["calibrate", urdf, bad, "-o", bad.with_suffix(".urdf"),
                                          "--report", bad.with_suffix(".json")]):
        one_error_line(cli_run(*cmd), str(bad), *words)
    assert not bad.with_suffix(".json").exists()


@pytest.mark.parametrize("kp", ["-5", "0", "nan"])
def test_export_bad_kp_names_the_option(paper_urdf, tmp_path, kp):
    one_error_line(cli_run("export", paper_urdf, "--mjcf", tmp_path / "x.xml", "--kp", kp), f"--kp {float(kp)!r}",
                   "positive")
    assert list(tmp_path.iterdir()) == []


def _rewrite(csv: Path, out: Path, change) -> Path:
    """``csv`` with each reading row's cells passed through ``change(j, value)``."""
    lines = csv.read_text().splitlines()
    rows = [",".join(repr(change(j, float(c))) for j, c in enumerate(ln.split(","))) for ln in lines[2:]]
    out.write_text("\n".join(lines[:2] + rows) + "\n")
    return out


def test_readings_in_degrees_or_mm_get_a_hint(paper_files, generated, tmp_path):
    """A file of degrees was refused as '-109.592 rad is outside its limits'; when most of a
    column is outside and all of it fits read as degrees (mm for a linear joint), say so."""
    import math

    urdf, csv = paper_files
    deg = _rewrite(csv, tmp_path / "deg.csv", lambda j, v: math.degrees(v))
    one_error_line(cli_run("validate", urdf, deg), "deg.csv", "outside its limits", "(degrees? readings are in rad)")
    typo = _rewrite(csv, tmp_path / "typo.csv", lambda j, v: v)
    lines = typo.read_text().splitlines()
    cells = lines[2].split(",")
    lines[2] = ",".join(cells[:2] + ["9.0"] + cells[3:])          # one wild reading of leg1_q3 (pivot, +-2.6 rad)
    typo.write_text("\n".join(lines) + "\n")
    line = one_error_line(cli_run("validate", urdf, typo), "typo.csv", "leg1_q3: 9 rad is outside its limits")
    assert "degrees?" not in line

    prrs = generated("prrs")
    m = tmp_path / "prrs.csv"
    assert cli_run("simulate", prrs, "--poses", "5", "-o", m).exit_code == 0
    from modular_pkm.kinematics import load_robot

    kinds = [t for leg in load_robot(prrs).legs for t in leg.chain.joint_types]
    mm = _rewrite(m, tmp_path / "mm.csv", lambda j, v: 1e3 * v if kinds[j] == "prismatic" else v)
    one_error_line(cli_run("validate", prrs, mm), "mm.csv", "(mm? readings are in m)")


def test_validate_an_underactuated_robot(two_legged, tmp_path):
    """Two legs of two actuators leave the platform 2 DOF: validate on the robot's own
    noise-free readings printed a passive RMS of 6.5e-2 rad and '0 failed' (exit 0)."""
    m = tmp_path / "m.csv"
    assert cli_run("simulate", two_legged, "--errors", "none", "--poses", "5", "-o", m).exit_code == 0
    one_error_line(cli_run("validate", two_legged, m), str(two_legged), "4 active joints", "6 degrees of freedom")


@pytest.mark.parametrize("form", ["pandas index", "trailing comma"])
def test_csv_with_an_unnamed_column(paper_files, tmp_path, form):
    """`DataFrame.to_csv(path)` writes an unnamed index column first, a spreadsheet a trailing
    comma: refused as "unknown columns ['']"; the message says which column and why."""
    urdf, csv = paper_files
    lines = csv.read_text().splitlines()
    if form == "pandas index":
        body = ["," + lines[1]] + [f"{i},{ln}" for i, ln in enumerate(lines[2:])]
        col = "column 1"
    else:
        body = [ln + "," for ln in lines[1:]]
        col = f"column {len(lines[1].split(',')) + 1}"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(body) + "\n")
    one_error_line(cli_run("validate", urdf, bad), "bad.csv", "line 1", col, "has no name", "index=False")


@pytest.fixture(scope="module")
def all_active(tmp_path_factory) -> Path:
    """The paper robot with `active: true` on its passive pivot joints: every joint active."""
    tmp = tmp_path_factory.mktemp("all_active")
    text = (configs_dir() / "paper_rrrs.yaml").read_text()
    old = "{module: pivot_joint, rpy_deg: [90, 90, 0], offset: 0.12}"
    assert text.count(old) == 1
    cfg = tmp / "all_active.yaml"
    cfg.write_text(text.replace(old, old[:-1] + ", active: true}"))
    return generate(cfg, tmp / "all_active")["urdf"]


def test_every_joint_active(all_active, paper_files, tmp_path):
    """simulate ended in numpy's 'zero-size array to reduction operation maximum' traceback;
    validate has nothing to predict."""
    out = tmp_path / "m.csv"
    one_error_line(cli_run("simulate", all_active, "--poses", "5", "-o", out), str(all_active), "every joint is active")
    assert not out.exists()
    lines = paper_files[1].read_text().splitlines()     # the paper robot's readings, fingerprint line dropped
    out.write_text("\n".join(lines[1:]) + "\n")
    one_error_line(cli_run("validate", all_active, out), str(all_active), "no passive joints")
    one_error_line(cli_run("plan-poses", all_active, "-n", "20", "--candidates", "100", "-o", tmp_path / "p.csv"),
                   str(all_active), "one passive joint each", "0 passive joints")
    assert not (tmp_path / "p.csv").exists()
