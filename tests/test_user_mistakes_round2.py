"""Tracebacks and silent nonsense, second round (issue 22 item 5): each is one line, exit 2,
nothing written. (Oversized --poses / --candidates are refused elsewhere.)"""
import copy
import errno
import os

import pytest
import yaml

from conftest import cli_run, one_error_line
from modular_pkm.description.modules import library_dir


@pytest.mark.parametrize("command", [
    lambda urdf, d: ("simulate", urdf, "--poses", 2, "-o", d / "m.csv"),
    lambda urdf, d: ("enumerate", "--joints", "P", "--cache", d / "c", "-o", d / "t.md"),
])
def test_progress_interval_that_is_not_a_number(paper_urdf, tmp_path, monkeypatch, command):
    monkeypatch.setenv("MODULAR_PKM_PROGRESS_INTERVAL", "abc")
    one_error_line(cli_run(*command(paper_urdf, tmp_path)),
                   "MODULAR_PKM_PROGRESS_INTERVAL=abc: must be a number of seconds > 0", alone_on="stderr")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("noise", ["inf", "nan", "0", "-1e-4"])
def test_plan_poses_noise_must_be_finite_and_positive(paper_urdf, tmp_path, noise):
    one_error_line(cli_run("plan-poses", paper_urdf, "-n", 14, "--candidates", 30, "--noise", noise,
                           "-o", tmp_path / "p.csv"), f"--noise {float(noise)}: must be a positive, finite")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("change, problem", [
    (lambda c: c["rotary_actuators"].update({"${7*7}": c["rotary_actuators"]["PR70"]}),
     "rotary_actuators: model name '${7*7}' is not a name"),
    (lambda c: c["rotary_actuators"].update({"PR'70": c["rotary_actuators"]["PR70"]}),
     "rotary_actuators: model name \"PR'70\" is not a name"),
    (lambda c: c["linear_actuators"]["PL80"].update(width=1e300), "linear_actuators.PL80.width: 1e+300 is beyond"),
])
def test_a_bad_catalogue_is_named_not_a_temp_file(tmp_path, change, problem):
    cat = yaml.safe_load((library_dir() / "catalogue.yaml").read_text())
    bad = copy.deepcopy(cat)
    change(bad)
    (tmp_path / "cat.yaml").write_text(yaml.safe_dump(bad))
    (tmp_path / "spec.yaml").write_text("joints: [RRR]\naxes: [yxy]\n")
    one_error_line(cli_run("enumerate", "--catalogue", tmp_path / "cat.yaml", "--spec", tmp_path / "spec.yaml",
                           "--cache", tmp_path / "c", "--no-progress"), f"{tmp_path / 'cat.yaml'}: {problem}",
                   alone_on="output")
    assert not (tmp_path / "c").exists()


def test_an_output_folder_named_like_a_shipped_configuration(tmp_path, monkeypatch):
    """`generate paper_rrrs -o paper_rrrs`, twice: the folder does not hide the configuration."""
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        res = cli_run("generate", "paper_rrrs", "-o", "paper_rrrs")
        assert res.exit_code == 0, res.output
    assert (tmp_path / "paper_rrrs" / "robot.urdf").is_file()


def test_an_unusable_cache_is_noticed_before_the_first_design(tmp_path, monkeypatch):
    import modular_pkm.design.enumeration as en

    built = []
    monkeypatch.setattr(en, "evaluate", lambda *a, **k: built.append(a) or {})
    (tmp_path / "file").write_text("x")
    one_error_line(cli_run("enumerate", "--joints", "P", "--cache", tmp_path / "file" / "c", "--no-progress"),
                   f"{tmp_path / 'file' / 'c'}: cannot use as the cache folder")
    if os.geteuid() != 0:        # root writes into a read-only folder anyway
        (tmp_path / "ro").mkdir(mode=0o555)
        one_error_line(cli_run("enumerate", "--joints", "P", "--cache", tmp_path / "ro", "--no-progress"),
                       "is read-only")
    assert built == []


def test_a_full_disk_without_a_file_name_is_one_line(paper_urdf, tmp_path, monkeypatch):
    """ENOSPC from a write that names no file (as in a nearly full TMPDIR): one line, exit 2."""
    from modular_pkm.io import outputs

    def full(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(outputs.OutputSet, "commit", full)
    one_error_line(cli_run("simulate", paper_urdf, "--poses", 2, "-o", tmp_path / "m.csv"),
                   "No space left on device while writing (temporary files go to", "set TMPDIR",
                   alone_on="output")
