"""A calibration file is data, a xacro file is code (issue 22, item 1).

xacro's only file readers evaluate what they read: ``xacro.load_yaml`` runs the text of a
``!radians`` / ``!degrees`` tag as a Python expression (the payloads below reach
``os.system`` and read other files through it), and an included file is xacro code. So the
generated ``robot.urdf.xacro`` is never given a calibration file: ``modular-pkm
check-calibration FILE --xacro-arg`` checks the file is plain numbers and prints them as one
``calibration:=...`` argument, which the xacro splits and parses with ``float()`` only.

The payloads are first shown to work on xacro's own loader (so these tests could fail), then
sent through every documented route: nothing runs, nothing else is read, xacro writes no URDF.
"""
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import cli_run
from modular_pkm.description.modules import expand_xacro_file
from modular_pkm.io.calibration_yaml import calibration_yaml, check_calibration, joint_origins, xacro_argument
from modular_pkm.support.errors import ConfigError, UserError

LOADER = "xacro.load_yaml"
#: A ``!radians`` text that reaches ``os.system`` through xacro's exposed builtins
#: (``vars``/``type`` give a slot wrapper that reads a function's ``__globals__``: the module
#: xacro runs in, which imported ``os``), ``MARK`` replaced by the file it creates.
SYSTEM = (f"python.vars(python.type(python.vars(python.type({LOADER}))['__globals__']))['__get__']"
          f"(python.vars(python.type({LOADER}))['__globals__'], {LOADER})['os'].system('touch MARK')")
SECRET = "w22-secret-content"


def _payloads(tmp_path: Path) -> dict[str, str]:
    """name -> a calibration file whose one tagged value runs a command or reads another file."""
    (tmp_path / "secret.yaml").write_text(f"{SECRET}: 1\n")
    mark = tmp_path / "RAN"
    texts = {
        "system": f'!radians "{SYSTEM.replace("MARK", str(mark))}"',
        "read": f"!degrees \"str({LOADER}('{tmp_path / 'secret.yaml'}'))\"",   # float() error shows it
        "nan": ".nan", "string": "'0.1'", "big": "1.0e+999",
    }
    files = {}
    for name, value in texts.items():
        f = tmp_path / f"{name}.calibration.yaml"
        f.write_text("robot: paper_rrrs\njoint_origins:\n"
                     f"  leg1_q1: {{xyz: [0.0, 0.0, {value}], rpy: [0.0, 0.0, 0.0]}}\n")
        files[name] = str(f)
    f = tmp_path / "unknown.calibration.yaml"
    f.write_text(calibration_yaml("paper_rrrs", {"no_such_joint": ([0.0, 0.0, 0.1], [0.0, 0.0, 0.0])}, {}))
    files["unknown"] = str(f)
    return files


def _xacro(args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "import xacro; xacro.main()", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_the_payloads_run_in_xacros_own_yaml_loader(tmp_path):
    """The threat is real: xacro.load_yaml of the tampered files runs `touch` and reads secret.yaml."""
    files = _payloads(tmp_path)
    probe = ("import sys, xacro; xacro.init_stacks(None)\n"
             "try:\n    print(xacro.load_yaml(sys.argv[1]))\nexcept Exception as e:\n    print(e)\n")
    for name in ("read", "system"):
        out = subprocess.run([sys.executable, "-c", probe, files[name]], capture_output=True, text=True, timeout=60)
        assert (name == "system") == (tmp_path / "RAN").exists(), out
        assert (name == "read") == (SECRET in out.stdout + out.stderr), out


def test_documented_route_runs_nothing(generated, tmp_path):
    """check-calibration refuses every tampered file (exit 1, one line, nothing on stdout), so
    `xacro robot.urdf.xacro "$(modular-pkm check-calibration F --xacro-arg)"` gets "" and fails."""
    folder = Path(generated("paper_rrrs")).parent
    files = _payloads(tmp_path)
    for name, f in files.items():
        res = cli_run("check-calibration", f, "--xacro-arg", "--robot", folder / "robot.urdf")
        assert res.exit_code == 1 and res.stdout == "", (name, res.output)
        assert len(res.stderr.splitlines()) == 1 and res.stderr.startswith(f"modular-pkm: error: {f}: "), res.stderr
        proc = _xacro(["robot.urdf.xacro", res.stdout.strip()], cwd=folder)
        assert proc.returncode == 2 and proc.stdout == ""
    assert not (tmp_path / "RAN").exists()
    why = {n: cli_run("check-calibration", f).stderr for n, f in files.items()}
    assert "YAML tags" in why["system"] and "YAML tags" in why["read"] and SECRET not in why["read"]
    assert "nan is not a finite number" in why["nan"] and "'0.1' is not a number" in why["string"]
    assert "inf is not a finite number" in why["big"]
    assert "joints" in cli_run("check-calibration", files["unknown"], "--robot", folder / "robot.urdf").stderr


def test_xacro_given_the_file_itself_reads_nothing(generated, tmp_path):
    """The old route `calibration:=FILE` (a user who skips the check) now fails before any read."""
    folder = Path(generated("paper_rrrs")).parent
    for name, f in _payloads(tmp_path).items():
        if name not in ("system", "read"):
            continue
        proc = _xacro(["robot.urdf.xacro", f"calibration:={f}"], cwd=folder)
        assert proc.returncode == 2 and proc.stdout == "", name
        assert "check-calibration" in proc.stderr and SECRET not in proc.stderr
    assert not (tmp_path / "RAN").exists()


@pytest.mark.parametrize("arg, problem", [
    ("robot=paper_rrrs leg1_q1=0,0,0,0,0," + SYSTEM, "is not robot=paper_rrrs"),
    ("robot=paper_rrrs leg1_q1=0,0,0,0,0,xacro.load_yaml('/etc/passwd')", "other than 6 plain numbers"),
    ("robot=paper_rrrs leg1_q1=.nan,0,0,0,0,0", "other than 6 plain numbers"),
    ("robot=paper_rrrs leg1_q1=1e999,0,0,0,0,0", "not finite"),
    ("robot=paper_rrrs leg1_q1=0,0,0,0,0", "other than 6 plain numbers"),
    ("robot=paper_rrrs nothing=0,0,0,0,0,0", "does not have: nothing"),
    ("robot=paper_rrrs leg1_q1=0,0,0,0,0,0 leg1_q1=0,0,0,0,0,0", "leg1_q1 twice"),
    ("robot=prrs", "calibration of robot prrs not of paper_rrrs"),
    ("leg1_q1=0,0,0,0,0,0", "(none: no robot=NAME)"),
])
def test_bad_arguments_fail_xacro(generated, tmp_path, arg, problem):
    folder = Path(generated("paper_rrrs")).parent
    arg = arg.replace("MARK", str(tmp_path / "RAN"))
    with pytest.raises(UserError, match="xacro failed") as err:
        expand_xacro_file(folder / "robot.urdf.xacro", {"calibration": arg})
    assert problem in str(err.value)
    assert not (tmp_path / "RAN").exists()


def test_our_yaml_loader_keeps_refusing_tags_after_xacro_ran(tmp_path):
    """xacro.load_yaml adds its evaluating tags to yaml.SafeLoader for the whole process; the
    project's loaders keep their own table (the pure-Python one inherited SafeLoader's)."""
    from modular_pkm.io.safe_yaml import DataLoader, LOADER as FAST
    import xacro

    (tmp_path / "a.yaml").write_text("a: 1\n")
    xacro.init_stacks(None)
    xacro.load_yaml(str(tmp_path / "a.yaml"))
    assert yaml.safe_load('a: !radians "2*3"') == {"a": 6.0}          # the process is now exposed
    for loader in (DataLoader, FAST):
        with pytest.raises(yaml.constructor.ConstructorError):
            yaml.load('a: !radians "2*3"', Loader=loader)


# ---- fuzz ---------------------------------------------------------------------------------------

_numbers = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**30, 10**30) | st.booleans()
_values = _numbers | st.text(max_size=8) | st.none() | st.lists(_numbers, max_size=4)
_names = st.sampled_from(["leg1_q1", "leg2_q3", "anchor1_joint", "x", "1bad", "a b", "q=1"])
_triple = st.lists(st.floats(-1, 1) | st.integers(-2, 2), min_size=3, max_size=3)
_good_origin = st.fixed_dictionaries({"xyz": _triple, "rpy": _triple})
_bad_origin = st.dictionaries(st.sampled_from(["xyz", "rpy", "abc"]),
                              st.lists(_values, min_size=2, max_size=4) | _values, max_size=3)
_origins = st.dictionaries(_names, _good_origin | _bad_origin, max_size=3)
_files = st.fixed_dictionaries({"robot": st.sampled_from(["paper_rrrs", "prrs", "", 3]), "joint_origins": _origins},
                               optional={"units": st.just({"xyz": "mm", "rpy": "rad"}), "extra": _values})


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(_files)
def test_fuzz_calibration_files(generated, data):
    """Any file: refused with one ConfigError, or plain numbers that survive the argument
    exactly; through xacro, an accepted calibration of this robot's joints gives exactly those
    origins, and any other (another robot, a joint it does not have) makes xacro fail."""
    try:
        robot, origins = check_calibration(data, "F")
    except ConfigError as exc:
        assert str(exc).startswith("F: ") and "\n" not in str(exc)
        return
    assert all(math.isfinite(x) for xyz, rpy in origins.values() for x in xyz + rpy)
    arg = xacro_argument(robot, origins)
    tokens = arg.removeprefix("calibration:=").split(" ")
    assert tokens[0] == f"robot={robot}"
    back = {t.split("=")[0]: [float(x) for x in t.split("=")[1].split(",")] for t in tokens[1:]}
    assert back == {j: xyz + rpy for j, (xyz, rpy) in origins.items()}
    folder = Path(generated("paper_rrrs")).parent
    nominal = joint_origins(folder / "robot.urdf")
    fits = robot == "paper_rrrs" and set(origins) <= set(nominal)
    try:
        got = joint_origins(expand_xacro_file(folder / "robot.urdf.xacro", {"calibration": tokens and arg[13:]}))
    except UserError:
        assert not fits
        return
    assert fits and got == {**nominal, **origins}


_text = st.text(st.sampled_from(list("robot=paper_rrsleg1q,.e+-0123456789 ()'[]_x\t\n")), max_size=60)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(st.one_of(_text, st.builds(lambda xs: "robot=paper_rrrs leg1_q1=" + ",".join(xs),
                                  st.lists(st.sampled_from(["0", "1e-3", "-2.5", ".nan", "1e999", "1e", "x", ""]),
                                           min_size=5, max_size=7))))
def test_fuzz_calibration_argument_through_xacro(generated, arg):
    """Any argument text: xacro fails (a UserError from xacro), or the URDF has exactly the numbers."""
    folder = Path(generated("paper_rrrs")).parent
    try:
        urdf = expand_xacro_file(folder / "robot.urdf.xacro", {"calibration": arg})
    except UserError as exc:
        assert "xacro failed" in str(exc)
        return
    got, nominal = joint_origins(urdf), joint_origins(folder / "robot.urdf")
    pairs = [t.split("=") for t in arg.split()]
    wanted = {k: [float(x) for x in v.split(",")] for k, v in pairs if k != "robot"}
    for joint, origin in got.items():
        want = wanted.get(joint)
        assert origin == ((want[:3], want[3:]) if want else nominal[joint])
        assert all(math.isfinite(x) for x in origin[0] + origin[1])
