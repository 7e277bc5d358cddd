"""Hostile input, second round (issue 22): signals and leftover temp files (item 3), replacing
only what modular-pkm wrote *of the same kind* (item 4), portability and reproducibility (7)."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import cli_run, one_error_line

SCRIPT = [sys.executable, "-m", "modular_pkm.cli"]


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*") if p.suffix in (".tmp", ".bak"))


def test_sigterm_while_writing_removes_the_temp_files(tmp_path):
    """SIGTERM arriving while an OutputSet holds its temp files: they are removed (as on Ctrl-C),
    exit status 143, and the output is not written."""
    code = ("import sys, time\n"
            "from modular_pkm.cli.conventions import clean_up_on_sigterm\n"
            "from modular_pkm.io.outputs import OutputSet\n"
            "clean_up_on_sigterm()\n"
            "with OutputSet() as out:\n"
            f"    out.write_text({str(tmp_path / 'a.txt')!r}, 'a')\n"
            "    print('written', flush=True)\n"
            "    time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "written"
    assert len(_leftovers(tmp_path)) == 1                  # the temp file exists now ...
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    assert list(tmp_path.iterdir()) == []                 # ... and is gone, with no output


@pytest.mark.parametrize("delay", [0.8, 2.5])
def test_sigterm_during_generate_leaves_nothing_behind(tmp_path, delay):
    out = tmp_path / "d"
    proc = subprocess.Popen([*SCRIPT, "generate", "paper_rrrs", "-o", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=60)
    assert rc in (0, 143, -signal.SIGTERM), proc.stderr.read()   # -15: before Python set the handler
    assert "Traceback" not in proc.stderr.read()
    if out.exists():
        assert _leftovers(out) == []
        # all or nothing: no robot.urdf without its sidecar and xacro (a SIGTERM after the set was
        # renamed into place, on a loaded machine, exits 143 with the whole set written)
        if rc != 0 and (out / "robot.urdf").exists():
            assert (out / "robot.yaml").exists() and (out / "robot.urdf.xacro").exists()


def test_the_next_run_sweeps_what_a_killed_run_left_and_only_that(tmp_path, paper_urdf):
    """A run killed outright (SIGKILL: no handler runs) leaves its temp file; the next command
    writing into that folder removes it, but not a live process's, nor a name we do not make."""
    code = ("import os, signal\n"
            "from modular_pkm.io.outputs import OutputSet\n"
            "out = OutputSet()\n"
            f"out.write_text({str(tmp_path / 'm.csv')!r}, 'x')\n"
            "os.kill(os.getpid(), signal.SIGKILL)\n")
    subprocess.run([sys.executable, "-c", code], timeout=60)
    dead = _leftovers(tmp_path)
    assert len(dead) == 1 and ".m.csv.mpkm" in dead[0]
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / f".r.csv.mpkm{live.pid}-abcdefgh.tmp").write_text("a live run's")
        (tmp_path / ".r.csv.abcdefgh.tmp").write_text("not a name modular-pkm makes")
        (tmp_path / ".r.csv.mpkm1x-abcdefgh.tmp").write_text("not a pid")
        res = cli_run("simulate", paper_urdf, "--poses", 3, "-o", tmp_path / "m.csv")
        assert res.exit_code == 0, res.output
        assert _leftovers(tmp_path) == sorted([f".r.csv.mpkm{live.pid}-abcdefgh.tmp", ".r.csv.abcdefgh.tmp",
                                               ".r.csv.mpkm1x-abcdefgh.tmp"])
    finally:
        live.kill()
        live.wait()


# ---- item 4: ours and of this kind -------------------------------------------------------------

@pytest.fixture(scope="module")
def folder(tmp_path_factory, paper_urdf):
    """A generated folder, readings, a calibration report: files modular-pkm wrote, of five kinds."""
    d = tmp_path_factory.mktemp("kinds")
    assert cli_run("generate", "paper_rrrs", "-o", d / "g").exit_code == 0
    assert cli_run("simulate", d / "g" / "robot.urdf", "--poses", 20, "-o", d / "m.csv").exit_code == 0
    res = cli_run("calibrate", d / "g" / "robot.urdf", d / "m.csv", "-o", d / "C.urdf", "--report", d / "rep.json",
                  "--prior", "none", "--robust", "none")
    assert res.exit_code in (0, 1), res.output
    return d


@pytest.mark.parametrize("args, target, kinds", [
    (("export", "{g}/robot.urdf", "--mjcf", "{g}/robot.urdf.xacro"), "g/robot.urdf.xacro",
     "xacro <robot> modular-pkm wrote, not a XML <mujoco>"),
    (("simulate", "{g}/robot.urdf", "--poses", "2", "-o", "{g}/robot.urdf.xacro"), "g/robot.urdf.xacro",
     "not a joint readings (CSV)"),
    (("plan-poses", "{g}/robot.urdf", "-n", "14", "--candidates", "40", "-o", "{g}/urdf_modules/catalogue.yaml"),
     "g/urdf_modules/catalogue.yaml", "library file catalogue.yaml modular-pkm wrote, not a joint readings"),
    (("simulate", "{g}/robot.urdf", "--poses", "2", "-o", "{d}/s.csv", "--truth", "{d}/rep.json"), "rep.json",
     "calibration report (JSON) modular-pkm wrote, not a XML <robot>"),
    (("calibrate", "{g}/robot.urdf", "{d}/m.csv", "-o", "{d}/C2.urdf", "--report", "{g}/urdf_modules/common.xacro",
      "--prior", "none", "--robust", "none", "--max-iter", "2"), "g/urdf_modules/common.xacro",
     "library file common.xacro modular-pkm wrote, not a calibration report (JSON)"),
])
def test_an_output_replaces_only_a_file_of_its_kind(folder, args, target, kinds):
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    res = cli_run(*[a.format(g=folder / "g", d=folder) for a in args])
    one_error_line(res, f"{folder / target}: exists and is a", kinds, "(--force replaces it)")
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    assert _leftovers(folder) == []


def test_same_kind_is_still_replaced_and_force_replaces_any(folder, tmp_path):
    res = cli_run("simulate", folder / "g" / "robot.urdf", "--poses", 2, "-o", folder / "m2.csv")
    assert res.exit_code == 0
    res = cli_run("simulate", folder / "g" / "robot.urdf", "--poses", 3, "-o", folder / "m2.csv")   # same kind
    assert res.exit_code == 0, res.output
    victim = tmp_path / "x.json"
    victim.write_bytes((folder / "rep.json").read_bytes())
    res = cli_run("simulate", folder / "g" / "robot.urdf", "--poses", 2, "-o", tmp_path / "s.csv",
                  "--truth", victim, "--force")
    assert res.exit_code == 0, res.output
    assert victim.read_text().lstrip().startswith("<")


# ---- item 7 ----------------------------------------------------------------------------------------

def test_the_package_imports_without_fcntl(tmp_path):
    """As on Windows: `import fcntl` fails; the package, and an OutputSet commit, still work."""
    code = ("import sys; sys.modules['fcntl'] = None\n"
            "import modular_pkm.io.outputs as o, modular_pkm.cli.app\n"
            f"o.write_atomic({str(tmp_path / 'a.txt')!r}, 'x'); print('ok')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip() == "ok", proc.stderr
    assert (tmp_path / "a.txt").read_text() == "x"


def test_colliding_pairs_come_in_one_order(tmp_path):
    """The variant with its clevis offset 0 collides at home, leg by leg in mirror image: pairs of
    equal depth are listed by name, and a design row lists its pairs by name (a table that is the
    same from run to run, whatever float noise reorders)."""
    from modular_pkm.design.evaluation import evaluate
    from modular_pkm.model import collisions as C
    from test_collisions import _paper_variant

    robot = _paper_variant(tmp_path, offset=0.0)
    hits = C.home_collisions(robot)
    depths = [round(d, 12) for _, _, d in hits]
    assert len(set(depths)) < len(depths)                  # there are ties ...
    assert hits == sorted(hits, key=lambda t: (round(t[2], 12), t[0], t[1]))   # ... broken by name
    row = evaluate(tmp_path / "variant.yaml")
    assert row["home_collisions"] == sorted(row["home_collisions"]) and len(row["home_collisions"]) > 3
