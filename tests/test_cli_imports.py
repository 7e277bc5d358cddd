"""Heavy libraries are imported only where they are used (issue 12: command latency).

Each check runs a fresh interpreter (``sys.modules`` of this test process already
holds everything) and looks at which modules the command left loaded. No timing
is asserted; the figures are in ``benchmarks/commands.py``.
"""
import json
import subprocess
import sys

import pytest

HEAVY = ("pinocchio", "matplotlib", "scipy", "numpy.ma")
#: What loading a robot, calibrating and validating do without (each cost ms per command):
#: generating (assembly: xacro, the module library), collision geometry, design
#: evaluation, figures, the viewer, simulation; importlib.resources (library_dir).
NOT_ON_THE_CALIBRATE_PATH = ("modular_pkm.description.assembly", "modular_pkm.description.layout", "modular_pkm.model.collisions",
                             "modular_pkm.design.space", "modular_pkm.viz.figures", "modular_pkm.viz.scene",
                             "modular_pkm.experiment.simulation", "modular_pkm.viz.report_html", "xacro", "importlib.resources")
#: Run inside a probe: fail if the working mode is searched (a generated robot's sidecar has it).
NO_HOME_SEARCH = ("import modular_pkm.kinematics.modes as W\n"
                  "def _searched(*a, **k):\n    raise AssertionError('search_home ran')\n"
                  "W.search_home = _searched\n")


def loaded_after(code: str, modules=HEAVY) -> dict:
    """Run ``code`` in a fresh interpreter; which of ``modules`` it left in sys.modules."""
    probe = code + f"\nimport json, sys\nprint(json.dumps({{m: m in sys.modules for m in {tuple(modules)!r}}}))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_importing_the_cli_loads_no_heavy_library():
    assert loaded_after("import modular_pkm.cli.app") == {m: False for m in HEAVY}


def test_help_of_every_command_loads_no_heavy_library():
    code = (
        "from modular_pkm.cli.app import main\n"
        "for cmd in [[]] + [[name] for name in main.commands]:\n"
        "    try:\n"
        "        main(cmd + ['--help'], standalone_mode=False)\n"
        "    except SystemExit:\n"
        "        pass\n"
    )
    assert loaded_after(code) == {m: False for m in HEAVY}


def test_package_names_load_on_first_use():
    got = loaded_after("import modular_pkm\nassert 'load_robot' in dir(modular_pkm)")
    assert not got["pinocchio"]
    got = loaded_after("import modular_pkm\nfrom modular_pkm import Robot, load_robot\n"
                       "assert Robot.__module__ == 'modular_pkm.model.robot' and callable(load_robot)")
    assert got["pinocchio"]
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        import modular_pkm

        modular_pkm.nonexistent  # noqa: B018


@pytest.mark.parametrize("plot", [False, True])
def test_calibrate_imports_matplotlib_only_with_plot(paper_robot, paper_urdf, tmp_path, plot):
    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.io.measurements import write_measurements

    readings = simulate(paper_robot, 50, seed=0, errors="table1").readings
    csv = tmp_path / "m.csv"
    write_measurements(csv, paper_robot, readings)
    args = [str(paper_urdf), str(csv), "-o", str(tmp_path / "cal.urdf"), "--report", str(tmp_path / "r.json")]
    if plot:
        args += ["--plot", str(tmp_path / "fig.png")]
    got = loaded_after(NO_HOME_SEARCH + f"from modular_pkm.cli.app import main\n"
                       f"main(['calibrate'] + {args!r}, standalone_mode=False)", HEAVY + NOT_ON_THE_CALIBRATE_PATH)
    assert (tmp_path / "cal.urdf").is_file() and json.loads((tmp_path / "r.json").read_text())["converged"]
    assert got["pinocchio"]                          # the command did load the robot
    assert got["matplotlib"] is plot
    if not plot:                                       # (matplotlib itself uses numpy.ma)
        assert not got["scipy"] and not got["numpy.ma"]   # numpy.linalg suffices; no np.unique(axis=0)
    assert (tmp_path / "fig.png").is_file() is plot
    lazy = {m: got[m] for m in NOT_ON_THE_CALIBRATE_PATH       # (matplotlib uses importlib.resources)
            if m != "modular_pkm.viz.figures" and not (plot and m == "importlib.resources")}
    assert lazy == {m: False for m in lazy}
    assert got["modular_pkm.viz.figures"] is plot


def test_validate_loads_neither_generation_nor_collisions_nor_searches_home(paper_robot, paper_urdf, tmp_path):
    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.io.measurements import write_measurements

    csv = tmp_path / "m.csv"
    write_measurements(csv, paper_robot, simulate(paper_robot, 50, seed=0, errors="table1").readings)
    got = loaded_after(NO_HOME_SEARCH + "from modular_pkm.cli.app import main\n"
                       f"main(['validate', {str(paper_urdf)!r}, {str(csv)!r}], standalone_mode=False)",
                       HEAVY + NOT_ON_THE_CALIBRATE_PATH)
    assert got["pinocchio"]
    assert {m: v for m, v in got.items() if m != "pinocchio"} == {m: False for m in got if m != "pinocchio"}


def test_the_probe_would_see_a_home_search(paper_robot, tmp_path):
    """NO_HOME_SEARCH does catch a search: a sidecar without working_mode makes calibrate search."""
    import yaml

    from modular_pkm.experiment.simulation import simulate
    from modular_pkm.io.measurements import write_measurements
    from modular_pkm.model.robot import write_robot

    urdf = write_robot(paper_robot, tmp_path / "old.urdf")
    side = yaml.safe_load(urdf.with_suffix(".yaml").read_text())
    del side["working_mode"]                                     # a sidecar from before generate wrote it
    urdf.with_suffix(".yaml").write_text(yaml.safe_dump(side))
    csv = tmp_path / "m.csv"
    write_measurements(csv, paper_robot, simulate(paper_robot, 50, seed=0, errors="table1").readings)
    code = NO_HOME_SEARCH + ("from modular_pkm.cli.app import main\n"
                             f"main(['calibrate', {str(urdf)!r}, {str(csv)!r}, '-o', {str(tmp_path / 'c.urdf')!r}, "
                             f"'--report', {str(tmp_path / 'r.json')!r}], standalone_mode=False)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode != 0 and "search_home ran" in out.stderr


def test_count_distinct_rows_equals_numpy_unique():
    import numpy as np

    from modular_pkm.model.readings import count_distinct_rows

    rng = np.random.default_rng(0)
    M = rng.normal(size=(200, 9))
    M = np.vstack([M, M[:17], M[:3] + 1e-14, np.zeros((1, 9)), -np.zeros((1, 9))])
    assert count_distinct_rows(M) == np.unique(np.round(M, 12), axis=0).shape[0] == 201
