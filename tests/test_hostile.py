"""Hostile files and options on the command line (issue 9, the file side).

Every case: exit status 2, exactly one stderr line ``modular-pkm: error: ...``, no
traceback, no new (or changed) file in the folder, every input byte-identical.
Most run in-process (conftest's ``cli_run``); the FIFO cases (which would block
forever if a file were opened before its type is checked) run as real processes
(``cli_process``) with a timeout.
"""
import errno
import os
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import cli_process, cli_run, one_error_line
from modular_pkm.description.modules import configs_dir
from modular_pkm.experiment.simulation import simulate
from modular_pkm.io.measurements import (
    MeasurementWarning,
    assembled_axis,
    legacy_fingerprint,
    read_measurements,
    robot_fingerprint,
    write_measurements,
)
from modular_pkm.kinematics import load_robot
from modular_pkm.model.robot import read_tree, write_robot
from modular_pkm.support.errors import MeasurementError, UserError

# ---------------------------------------------------------------- fixtures and helpers

@pytest.fixture(scope="module")
def readings(paper_robot, generated):
    """45 simulated poses of the paper robot, and 6 of the PRRS robot (same joint names)."""
    prrs = load_robot(generated("prrs"))
    return {"paper": simulate(paper_robot, 45, seed=1).readings, "prrs": (prrs, simulate(prrs, 6, seed=1).readings)}


@pytest.fixture
def w(tmp_path, paper_urdf, paper_robot, readings):
    """A working folder: robot.urdf/.yaml, m.csv (with its robot line), prrs.csv, a folder,
    a symlink loop."""
    for src in (paper_urdf, paper_urdf.with_suffix(".yaml")):
        shutil.copy(src, tmp_path / src.name)
    robot = load_robot(tmp_path / "robot.urdf")
    write_measurements(tmp_path / "m.csv", robot, readings["paper"])
    prrs, M = readings["prrs"]
    write_measurements(tmp_path / "prrs.csv", prrs, M)
    (tmp_path / "dir").mkdir()
    os.symlink("loop2", tmp_path / "loop1")
    os.symlink("loop1", tmp_path / "loop2")
    return tmp_path


def snapshot(folder: Path) -> dict:
    """Every entry under ``folder`` (symlinks not followed): its type and its bytes."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root) / name
            st_ = os.lstat(p)
            if stat.S_ISLNK(st_.st_mode):
                out[str(p)] = ("link", os.readlink(p))
            elif stat.S_ISREG(st_.st_mode):
                out[str(p)] = ("file", p.read_bytes(), st_.st_mode)
            else:
                out[str(p)] = ("other", stat.S_IFMT(st_.st_mode))
    return out


def assert_refused(result, folder, before, *words):
    """Exit 2, one stderr line naming the problem, no traceback, the folder unchanged."""
    one_error_line(result, *words, alone_on="stderr")
    assert isinstance(result.exception, SystemExit), result.exception
    assert snapshot(folder) == before


def refused(folder, args, *words, **kw):
    before = snapshot(folder)
    result = cli_run(*args, **kw)
    assert_refused(result, folder, before, *words)
    return result


# ---------------------------------------------------------------- inputs destroyed (issue list 3)

@pytest.mark.parametrize("target", ["robot.urdf", "robot.yaml", "m.csv"])
def test_view_html_onto_an_input(w, target):
    refused(w, ["view", w / "robot.urdf", "--poses", w / "m.csv", "--html", w / target], "would overwrite")


def test_view_html_onto_the_compared_robot(w):
    refused(w, ["view", w / "robot.urdf", "--compare", w / "robot.urdf", "--html", w / "robot.yaml"],
            "would overwrite")


def test_simulate_csv_onto_the_truths_sidecar(w):
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "X.yaml", "--truth", w / "X.urdf"],
            "X.yaml", "sidecar of the output")


def test_simulate_truth_onto_the_input(w):
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "a.csv", "--truth", w / "robot.urdf"],
            "would overwrite")


def test_simulate_through_a_hard_link_and_a_symlink(w):
    os.link(w / "robot.yaml", w / "hard.csv")
    os.symlink(w / "robot.urdf", w / "soft.csv")
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "hard.csv"], "would overwrite the input")
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "soft.csv"], "would overwrite the input")


@pytest.mark.parametrize("where", ["-o csv", "--report urdf", "--plot sidecar", "-o same as report",
                                   "--html-report csv"])
def test_calibrate_outputs_onto_inputs(w, where):
    out, rep, plot, page = w / "cal.urdf", w / "r.json", None, None
    if where == "-o csv":
        out = w / "m.csv"
    elif where == "--report urdf":
        rep = w / "robot.urdf"
    elif where == "--plot sidecar":
        plot = w / "robot.yaml"
    elif where == "--html-report csv":
        page = w / "m.csv"
    else:
        rep = w / "cal.urdf"
    args = ["calibrate", w / "robot.urdf", w / "m.csv", "-o", out, "--report", rep]
    refused(w, args + (["--plot", plot] if plot else []) + (["--html-report", page] if page else []))


def test_enumerate_table_onto_its_catalogue(w):
    shutil.copy(configs_dir().parent / "catalogue.yaml", w / "c.json")
    refused(w, ["enumerate", "--catalogue", w / "c.json", "-o", w / "c.json"], "would overwrite")


def test_demo_keeps_a_users_files(w):
    (w / "demo").mkdir()
    (w / "demo" / "measurements.csv").write_text("leg1_q1\n0.1\n")     # the user's own readings
    refused(w, ["demo", "-o", w / "demo"], "measurements.csv", "not written by modular-pkm")


def test_demo_reruns_and_a_failed_rerun_keeps_the_last_demo(w, monkeypatch):
    r = cli_run("demo", "-o", w / "demo")
    assert r.exit_code == 0, r.output
    first = snapshot(w)
    assert {Path(p).name for p in first} >= {"robot.urdf", "measurements.csv", "calibration.json", "calibrated.yaml"}
    assert not [p for p in first if Path(p).name.startswith(".")]                   # no temp left
    real = os.replace

    def replace(src, dst):
        if str(dst).endswith("calibrated.yaml"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    # the rerun gets past the check of existing files (they are the demo's own) and fails at the
    # very last rename: every file the rerun had already replaced is the first demo's again
    refused(w, ["demo", "-o", w / "demo"], "calibrated.yaml", "No space left")


def test_demo_recognises_its_own_files(w):
    """A rerun of the demo may replace what modular-pkm wrote (report, plot, CSV), nothing else."""
    from modular_pkm.io.outputs import written_by_modular_pkm as _written_by_modular_pkm
    r = cli_run("calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json",
            "--plot", w / "p.png")
    assert r.exit_code == 0, r.output
    for name in ("cal.urdf", "cal.yaml", "r.json", "p.png", "m.csv", "robot.urdf", "robot.yaml"):
        assert _written_by_modular_pkm(w / name), name
    (w / "user.json").write_text('{"a": 1}')
    (w / "user.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    (w / "user.csv").write_text("leg1_q1\n0.1\n")
    for name in ("user.json", "user.png", "user.csv", "dir", "loop1"):
        assert not _written_by_modular_pkm(w / name), name


# ---------------------------------------------------------------- half-written results (list 4)

def test_calibrate_writes_all_its_outputs_together(w):
    before = set(os.listdir(w))
    r = cli_run("calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json",
            "--plot", w / "p.png")
    assert r.exit_code == 0, r.output
    assert set(os.listdir(w)) - before == {"cal.urdf", "cal.yaml", "cal.calibration.yaml", "r.json", "p.png"}  # no temp


@pytest.mark.parametrize("errno_", [errno.ENOSPC, errno.EACCES])
def test_calibrate_failing_on_the_urdf_leaves_no_report(w, monkeypatch, errno_):
    """The URDF is renamed into place after the report and the plot: a failure there takes both back."""
    real = os.replace

    def replace(src, dst):
        if str(dst).endswith("cal.urdf"):
            raise OSError(errno_, os.strerror(errno_))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    refused(w, ["calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json",
                "--plot", w / "p.png", "--html-report", w / "r.html"], "cal.urdf", os.strerror(errno_))


def test_calibrate_sidecar_path_a_folder(w):
    (w / "cal.yaml").mkdir()
    refused(w, ["calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json"],
            "cal.yaml", "folder")


def test_simulate_disk_full_mid_way_leaves_nothing(w, monkeypatch):
    real, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 2:                 # the truth URDF got written, its sidecar does not
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "s.csv", "--truth", w / "t.urdf"],
            "No space left on device")


# ---------------------------------------------------------------- bad places and files (list 2, 6)

@pytest.mark.parametrize("out", ["/dev/null", "/dev/null/x.csv", "dir", "nope/x.csv", "loop1", "."])
def test_simulate_output_in_a_bad_place(w, out):
    path = out if out.startswith("/") else w / out
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", path], str(path))


def test_output_in_a_read_only_folder(w, monkeypatch):
    (w / "ro").mkdir()
    real = os.access       # as root a chmod 555 folder stays writable: pretend, as EACCES would
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if str(p) == str(w / "ro") else real(p, m, **k))
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "ro" / "x.csv"], "read-only")
    refused(w, ["view", w / "robot.urdf", "--html", w / "ro" / "v.html"], "read-only")


def test_output_where_the_write_itself_is_refused(w, monkeypatch):
    import tempfile

    def mkstemp(*a, **k):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    refused(w, ["simulate", w / "robot.urdf", "--poses", 3, "-o", w / "x.csv"], "Permission denied")


@pytest.mark.parametrize("cmd", ["info", "validate", "view"])
def test_symlink_loop_inputs(w, cmd):
    args = {"info": ["info", w / "loop1"], "validate": ["validate", w / "robot.urdf", w / "loop1"],
            "view": ["view", w / "robot.urdf", "--poses", w / "loop1", "--html", w / "v.html"]}[cmd]
    refused(w, args, "loop1", "symlink loop")


@pytest.mark.parametrize("sidecar", ["folder", "binary", "latin-1", "symlink loop"])
def test_bad_sidecars(w, sidecar):
    shutil.copy(w / "robot.urdf", w / "s.urdf")
    side = w / "s.yaml"
    if sidecar == "folder":
        side.mkdir()
    elif sidecar == "binary":
        side.write_bytes(b"\x7fELF\x02\x01\x01\x00" + bytes(64))
    elif sidecar == "latin-1":
        side.write_bytes("legs: [caf\xe9]\n".encode("latin-1"))
    else:
        os.symlink("s.yaml", side)
    refused(w, ["info", w / "s.urdf"], "s.yaml")
    refused(w, ["view", w / "s.urdf", "--html", w / "v.html"], "s.yaml")


def test_view_of_a_urdf_with_a_mesh(w):
    text = (w / "robot.urdf").read_text()
    i = text.index("<box ")
    j = text.index("/>", i) + 2
    (w / "mesh.urdf").write_text(text[:i] + '<mesh filename="package://nowhere/part.stl"/>' + text[j:])
    shutil.copy(w / "robot.yaml", w / "mesh.yaml")
    refused(w, ["view", w / "mesh.urdf", "--html", w / "v.html"], "mesh.urdf", "visuals")


@pytest.mark.parametrize("value", ["a12=1e-300", "a12=nan", "a12=-1", "a12=1e300", "a12", "a12=x", "a99=0.7"])
def test_bad_known_distance(w, value):
    refused(w, ["calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json",
                "--known-distance", value])


def test_new_onto_a_folder_or_an_existing_file(w, monkeypatch):
    monkeypatch.chdir(w)
    refused(w, ["new", ".", "--force", "--legs", "RRR", "--no-check"], "folder")
    refused(w, ["new", "dir", "--force", "--legs", "RRR", "--no-check"], "folder")
    refused(w, ["new", "robot.yaml", "--legs", "RRR", "--no-check"], "exists")


def test_enumerate_bad_catalogue_cache_and_jobs(w):
    refused(w, ["enumerate", "--catalogue", w / "dir"], "is a folder")
    refused(w, ["enumerate", "--catalogue", w / "loop1"], "symlink loop")
    refused(w, ["enumerate", "--cache", w / "m.csv"], "not a folder")
    refused(w, ["enumerate", "--jobs", "0"], "--jobs")
    refused(w, ["enumerate", "--jobs", "-1"], "--jobs")
    refused(w, ["enumerate", "-o", w / "table.txt"], "table.txt")


def test_enumerate_caps_jobs_at_the_cores(w, monkeypatch):
    import modular_pkm.design as design
    seen = {}

    def fake(designs, **kw):
        seen.update(kw)
        return []

    monkeypatch.setattr(design, "enumerate_designs", fake)
    r = cli_run("enumerate", "--jobs", 200, "--cache", w / "cache")
    assert r.exit_code == 0, r.output
    assert seen["jobs"] == (os.cpu_count() or 1) and "warning: --jobs 200" in r.stderr
    refused(w, ["enumerate", "--jobs", "1000", "--cache", w / "cache"], "--jobs")


def test_truncated_cache_file_is_computed_again(tmp_path, monkeypatch):
    import modular_pkm.design.enumeration as design
    d = design.LegDesign("RRR", "zyz")
    path = design._cache_path(d, tmp_path, 0)
    path.write_text('{"assembles": tr')                     # cut off mid-write
    monkeypatch.setattr(design, "evaluate", lambda *a, **k: {"assembles": True, "design": d.name})
    assert design.evaluate_cached(d, tmp_path) == {"assembles": True, "design": d.name}
    assert design.evaluate_cached(d, tmp_path) == {"assembles": True, "design": d.name}   # now cached
    assert path.read_text().startswith('{"assembles": true')


def test_an_unforeseen_file_error_is_one_line(w, monkeypatch):
    import modular_pkm.kinematics as kinematics

    def load(path, **options):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    monkeypatch.setattr(kinematics, "load_robot", load)
    refused(w, ["info", w / "robot.urdf"], "robot.urdf: Read-only file system")


def test_usage_errors_are_one_line(w):
    refused(w, ["simulate", w / "robot.urdf", "--poses", "abc", "-o", w / "x.csv"], "--poses")
    refused(w, ["simulate", w / "robot.urdf", "--errors", "huge", "-o", w / "x.csv"], "--errors")
    refused(w, ["calibrate", w / "robot.urdf", w / "m.csv"], "--out")
    refused(w, ["validate", w / "robot.urdf", w / "nope.csv"], "nope.csv", "not found")
    refused(w, ["simulate", w / "robot.urdf", "--poses", 0, "-o", w / "x.csv"], "--poses")
    refused(w, ["simulate", w / "robot.urdf", "--noise", "nan", "-o", w / "x.csv"], "--noise")
    refused(w, ["no-such-command"], "no-such-command")


# ---------------------------------------------------------------- garbage accepted (list 7)

@pytest.mark.parametrize("cmd", ["validate", "calibrate", "view"])
def test_another_robots_csv_is_refused(w, cmd):
    args = {"validate": ["validate", w / "robot.urdf", w / "prrs.csv"],
            "calibrate": ["calibrate", w / "robot.urdf", w / "prrs.csv", "-o", w / "c.urdf", "--report", w / "r.json"],
            "view": ["view", w / "robot.urdf", "--poses", w / "prrs.csv", "--html", w / "v.html"]}[cmd]
    refused(w, args, "prrs.csv", "recorded from robot 'prrs'")


def test_fingerprint_is_the_joint_structure(paper_robot, generated, readings):
    prrs = readings["prrs"][0]
    assert paper_robot.joint_names == prrs.joint_names                  # why names alone cannot tell
    assert robot_fingerprint(paper_robot) != robot_fingerprint(prrs)
    assert robot_fingerprint(paper_robot) == robot_fingerprint(load_robot(generated("paper_rrrs")))
    fewer = load_robot(generated("paper_rrrs"))
    fewer.legs = fewer.legs[:2]                                          # a joint list of its own
    assert robot_fingerprint(fewer) != robot_fingerprint(paper_robot)


def test_fingerprint_covers_the_joint_axes(w, paper_robot, generated):
    """paper_rrrs and rrrs_roll share joint names, types, active flags and URDF <axis>
    (all local z): only the axes as assembled (through the fixed joints) tell them apart."""
    roll = load_robot(generated("rrrs_roll"))
    assert roll.joint_names == paper_robot.joint_names
    assert [leg.chain.joint_types for leg in roll.legs] == [leg.chain.joint_types for leg in paper_robot.legs]
    assert all(np.array_equal(a.chain.twists, b.chain.twists) for a, b in zip(roll.legs, paper_robot.legs))
    assert legacy_fingerprint(roll) == legacy_fingerprint(paper_robot)          # the old gap
    assert robot_fingerprint(roll) != robot_fingerprint(paper_robot)
    np.testing.assert_allclose(assembled_axis(paper_robot.legs[0].chain, 0), [0.5, np.sqrt(3) / 2, 0], atol=1e-12)
    write_measurements(w / "roll.csv", roll, simulate(roll, 6, seed=1).readings)
    r = refused(w, ["validate", w / "robot.urdf", w / "roll.csv"], "roll.csv", "recorded from robot 'rrrs_roll'",
                "axes")
    assert "Traceback" not in r.output
    # one URDF <axis> turned: a fingerprint of its own
    text = (w / "robot.urdf").read_text()
    i = text.index("<axis", text.index('<joint name="leg1_q3"'))
    j = text.index("/>", i)
    (w / "turned.urdf").write_text(text[:i] + '<axis xyz="0 1 0"' + text[j:])
    shutil.copy(w / "robot.yaml", w / "turned.yaml")
    # the nominal working mode does not fit the turned leg: refused where the model is made
    with pytest.raises(UserError, match="turned.urdf: leg leg1 cannot reach the working mode's home pose"):
        load_robot(w / "turned.urdf")
    _tree, turned, _mode = read_tree(w / "turned.urdf")      # its legs, before any working mode
    assert robot_fingerprint(turned) != robot_fingerprint(paper_robot)


def test_calibration_and_simulation_keep_the_fingerprint(w, paper_robot, readings):
    """Calibration rewrites joint origins, never axes: the calibrated robot (in memory and
    read back from its file) and the simulated actual robot keep the nominal fingerprint."""
    from modular_pkm.calibration import calibrate

    cal = calibrate(paper_robot, readings["paper"]).robot
    moved = [np.abs(a.chain.frames - b.chain.frames).max() for a, b in zip(cal.legs, paper_robot.legs)]
    assert min(moved) > 1e-3                                                 # the frames did change
    assert robot_fingerprint(cal) == robot_fingerprint(paper_robot)
    write_robot(simulate(paper_robot, 3, seed=2).actual, w / "truth.urdf")
    assert robot_fingerprint(load_robot(w / "truth.urdf")) == robot_fingerprint(paper_robot)
    r = cli_run("calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json")
    assert r.exit_code == 0, r.output
    assert robot_fingerprint(load_robot(w / "cal.urdf")) == robot_fingerprint(paper_robot)
    r = cli_run("validate", w / "cal.urdf", w / "m.csv")
    assert r.exit_code == 0, r.output
    assert "modular-pkm: warning" not in r.stderr


def test_a_csv_with_the_older_fingerprint_is_read_with_a_warning(w, paper_robot, readings):
    """CSVs written before the axes were covered: this robot's old hash is read with one
    warning line saying how to update line 1; another robot's old hash is still refused."""
    lines = (w / "m.csv").read_text().splitlines()
    (w / "old.csv").write_text("\n".join([f"# robot: paper_rrrs sha256:{legacy_fingerprint(paper_robot)}"]
                                         + lines[1:]) + "\n")
    with pytest.warns(MeasurementWarning, match="older robot fingerprint"):
        np.testing.assert_array_equal(read_measurements(w / "old.csv", paper_robot), readings["paper"])
    r = cli_run("validate", w / "robot.urdf", w / "old.csv")
    assert r.exit_code == 0, r.output
    warn = [ln for ln in r.stderr.splitlines() if "warning" in ln]
    assert len(warn) == 1 and warn[0].startswith("modular-pkm: warning: ")
    # the line to write instead: without the mark of our own files, so theirs stays theirs
    assert f"make line 1 '{lines[0].removesuffix(' (written by modular-pkm)')}'" in warn[0]
    prrs = readings["prrs"][0]
    (w / "old_prrs.csv").write_text("\n".join([f"# robot: prrs sha256:{legacy_fingerprint(prrs)}"]
                                              + lines[1:]) + "\n")
    refused(w, ["validate", w / "robot.urdf", w / "old_prrs.csv"], "old_prrs.csv", "recorded from robot 'prrs'")


def test_robot_line_is_numpy_readable_and_optional(w, paper_robot, readings):
    lines = (w / "m.csv").read_text().splitlines()
    assert lines[0] == f"# robot: paper_rrrs sha256:{robot_fingerprint(paper_robot)} (written by modular-pkm)"
    M = np.loadtxt(w / "m.csv", delimiter=",", comments="#", skiprows=2)
    np.testing.assert_array_equal(M, readings["paper"])
    (w / "hand.csv").write_text("\n".join(lines[1:]) + "\n")               # a user's file: no robot line
    np.testing.assert_array_equal(read_measurements(w / "hand.csv", paper_robot), readings["paper"])
    named = load_robot(w / "robot.urdf")
    named.name = "a robot\nwith blanks"                                  # a hand-written URDF's name
    write_measurements(w / "named.csv", named, readings["paper"])
    assert (w / "named.csv").read_text().startswith("# robot: a_robot_with_blanks sha256:")
    np.testing.assert_array_equal(read_measurements(w / "named.csv", named), readings["paper"])
    (w / "bad.csv").write_text("# robot: paper_rrrs md5:abc\n" + "\n".join(lines[1:]))
    with pytest.raises(MeasurementError, match="line 1"):
        read_measurements(w / "bad.csv", paper_robot)


def test_calibrated_robot_reads_the_nominal_robots_csv(w):
    r = cli_run("calibrate", w / "robot.urdf", w / "m.csv", "-o", w / "cal.urdf", "--report", w / "r.json")
    assert r.exit_code == 0, r.output
    r = cli_run("validate", w / "cal.urdf", w / "m.csv")
    assert r.exit_code == 0, r.output


def test_readings_outside_the_joint_limits(w, paper_robot, readings):
    M = readings["paper"].copy()
    k = paper_robot.joint_names.index("leg2_q3")                       # limits [-2.6, 2.6] rad
    M[4, k] = 2.9
    write_measurements(w / "far.csv", paper_robot, M)
    refused(w, ["validate", w / "robot.urdf", w / "far.csv"], "pose 5", "leg2_q3", "outside its limits")
    M[4, k] = 2.65                                                      # within the margin: accepted
    M[5, k] = M[5, k] + 2 * np.pi                                      # the same angle, one turn on
    write_measurements(w / "near.csv", paper_robot, M)
    assert read_measurements(w / "near.csv", paper_robot)[4, k] == 2.65


def test_validate_with_every_pose_unreachable_exits_2(w, paper_robot, readings):
    M = readings["paper"][:3].copy()
    M[:, paper_robot.joint_names.index("leg1_q2")] += 1.5             # an active joint far off
    write_measurements(w / "far.csv", paper_robot, M)
    refused(w, ["validate", w / "robot.urdf", w / "far.csv"], "far.csv", "none of its 3 poses")


# ---------------------------------------------------------------- files written where nobody asked

def test_headless_view_writes_only_into_a_fresh_temp_folder(w, monkeypatch, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tmpdir")
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    side = (w / "robot.yaml").read_text()
    before = snapshot(w)
    r = cli_run("view", w / "robot.urdf")
    assert r.exit_code == 0, r.output
    assert snapshot(w) == before and "../" not in side
    (page,) = tmp.glob("modular-pkm-view-*/view.html")
    assert str(page) in r.output


# ---------------------------------------------------------------- FIFOs: real processes, with a timeout

def test_fifos_never_block(w):
    os.mkfifo(w / "fifo.yaml")
    os.mkfifo(w / "fifo.csv")
    shutil.copy(w / "robot.urdf", w / "f.urdf")
    os.mkfifo(w / "f.yaml")
    before = snapshot(w)
    for args in (["generate", w / "fifo.yaml", "-o", w / "out"], ["validate", w / "robot.urdf", w / "fifo.csv"],
                 ["simulate", w / "robot.urdf", "--poses", "2", "-o", w / "fifo.csv"], ["info", w / "f.urdf"]):
        one_error_line(cli_process(*args, timeout=120), "not a regular file", alone_on="stderr")
    assert snapshot(w) == before


def test_real_process_one_line_and_nothing_written(w):
    before = snapshot(w)
    p = cli_process("view", w / "robot.urdf", "--html", w / "robot.urdf", timeout=120)
    one_error_line(p, alone_on="stderr")
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("modular-pkm: error: ")
    assert snapshot(w) == before


# ---------------------------------------------------------------- fuzzing CSVs

def _mutate(text: bytes, ops) -> bytes:
    data = bytearray(text)
    for kind, pos, byte in ops:
        pos = pos % (len(data) + 1)
        if kind == "insert":
            data[pos:pos] = bytes([byte])
        elif kind == "delete" and data:
            del data[pos % len(data)]
        elif kind == "replace" and data:
            data[pos % len(data)] = byte
        elif kind == "truncate":
            del data[pos:]
        elif kind == "dup line":
            lines = bytes(data).split(b"\n")
            k = pos % len(lines)
            data = bytearray(b"\n".join(lines[:k + 1] + lines[k:]))
    return bytes(data)


_BYTES = st.sampled_from(list(b",.-+e#\n\r \t0159") + [0, 0xE9, 0xFF, ord("n"), ord('"')]) | st.integers(0, 255)
_OPS = st.lists(st.tuples(st.sampled_from(["insert", "delete", "replace", "truncate", "dup line"]),
                          st.integers(0, 10_000), _BYTES), min_size=1, max_size=6)


@settings(max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=_OPS)
def test_fuzzed_csvs_never_traceback_never_leave_a_file(w, ops):
    base = b"\n".join((w / "m.csv").read_bytes().split(b"\n")[:6]) + b"\n"     # robot line, header, 4 poses
    (w / "fuzz.csv").write_bytes(_mutate(base, ops))
    html = w / "v.html"
    html.unlink(missing_ok=True)
    before = snapshot(w)
    r = cli_run("view", w / "robot.urdf", "--poses", w / "fuzz.csv", "--html", html)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    if r.exit_code == 0:
        assert html.exists()
    else:
        assert_refused(r, w, before)


@settings(max_examples=300, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=_OPS)
def test_fuzzed_csvs_raise_only_measurement_errors(w, paper_robot, ops):
    """The Python API: a mutated CSV reads (finite, right shape) or raises MeasurementError."""
    base = (w / "m.csv").read_bytes()[:2000]
    (w / "fuzz.csv").write_bytes(_mutate(base, ops))
    try:
        M = read_measurements(w / "fuzz.csv", paper_robot)
    except MeasurementError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(w / "fuzz.csv") + ": ")
    else:
        assert M.shape[1] == 9 and np.all(np.isfinite(M))


# ---------------------------------------------------------------- the Python API: typed errors, no flags

def test_api_raises_typed_errors_without_cli_flags(w, paper_robot, readings, monkeypatch):
    from modular_pkm.calibration import calibrate
    from modular_pkm.model.robot import write_robot
    from modular_pkm.support.errors import OutputError, URDFError, UserError

    with pytest.raises(URDFError, match="nope.urdf: file not found"):
        load_robot(w / "nope.urdf")
    with pytest.raises(URDFError, match="symlink loop"):
        load_robot(w / "loop1")
    with pytest.raises(MeasurementError, match="recorded from robot 'prrs'"):
        read_measurements(w / "prrs.csv", paper_robot)
    robot = load_robot(w / "robot.urdf")
    with pytest.raises(OutputError, match="would overwrite"):
        write_robot(robot, w / "robot.urdf")
    with pytest.raises(OutputError, match="would overwrite"):     # the simulated truth written onto its nominal
        write_robot(simulate(robot, 2).actual, w / "robot.urdf")
    for call in (lambda: simulate(robot, 0), lambda: simulate(robot, 2, noise=float("nan")),
                 lambda: calibrate(robot, readings["paper"], known_distances={"a12": 1e-300}),
                 lambda: calibrate(robot, readings["paper"], holdout=-1)):
        with pytest.raises(UserError) as exc:
            call()
        assert "--" not in str(exc.value), str(exc.value)
    from modular_pkm.viz.scene import show
    with pytest.raises(OutputError, match="would overwrite"):
        show(robot, poses=w / "m.csv", html=w / "m.csv", echo=None)
    real = os.access       # an unreadable file (as root nothing is: pretend)
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if str(p).endswith("m.csv") else real(p, m, **k))
    with pytest.raises(MeasurementError, match="m.csv: cannot read: Permission denied"):
        read_measurements(w / "m.csv", paper_robot)
    assert "robot.urdf" in os.listdir(w) and not (w / "robot.urdf").is_symlink()
