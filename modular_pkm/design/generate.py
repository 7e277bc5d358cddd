"""Generate a robot description folder from a configuration: xacro expanded, the robot
loaded, its working mode found once and written into the sidecar, all files or none.

The orchestration above :mod:`modular_pkm.description` (which knows no Pinocchio):
it needs the model (to check the generated robot loads) and the kinematics (the
home search).
"""
from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Any

from modular_pkm.description import modules
from modular_pkm.description.assembly import MACROS_DIR, Assembly, load_config, sidecar, to_xacro
from modular_pkm.description.layout import description_layout
from modular_pkm.io.outputs import OutputSet
from modular_pkm.io.sidecar import dump_sidecar
from modular_pkm.kinematics.modes import resolve_working_mode
from modular_pkm.model.kinematic_model import LegSet
from modular_pkm.model.robot import RobotTree, read_tree
from modular_pkm.model.working_mode import sidecar_with_mode
from modular_pkm.support.errors import ConfigError, UserError
from modular_pkm.support.native_stderr import captured_native_stderr


def generate(config_path: Any, out_dir: Any, *, force: bool = False, stem: str = "robot",
             library: Path | None = None, ros_package: str | None = None,
             find_home: bool = True) -> dict[str, Path]:
    """Write a self-contained robot description folder OUT from a configuration.

    ``OUT/robot.urdf``, its sidecar ``OUT/robot.yaml`` and ``OUT/robot.urdf.xacro``
    with the macros it uses copied to ``OUT/urdf_modules/`` (relative includes), so
    ``xacro robot.urdf.xacro`` in OUT, or in a copy of it anywhere, gives ``robot.urdf``
    again, byte for byte. With ``ros_package`` OUT is a ROS 2 description package
    instead (see :func:`modular_pkm.description.layout.description_layout`; the URDF is ``OUT/urdf/robot.urdf``).

    The URDF is expanded and loaded (Pinocchio, sidecar) in a private temporary folder
    first; the files are then written as a set: all of them or, on any error, none.
    The sidecar gets the nominal robot's working mode (``working_mode``: home pose,
    home joints, branch signs; :func:`modular_pkm.kinematics.search_home`), so no
    later command searches it again; ``find_home=False`` skips that (a robot that
    is only assessed, with its own search), as does a robot with no home pose (its
    commands then say so).
    A file that exists and was not written by modular-pkm is left alone unless
    ``force``; the configuration file itself is never overwritten. Returns the paths
    (``urdf``, ``sidecar``, ``xacro``, ``macros``; ``package`` for a ROS package).
    """
    config_path = Path(config_path)
    assembly = load_config(config_path, library)
    library = Path(library or modules.library_dir())
    files = description_layout(assembly, library, stem, ros_package)
    sub = "urdf/" if ros_package else ""
    with tempfile.TemporaryDirectory(prefix="modular-pkm-generate-") as tmp_name:
        tmp = Path(tmp_name)
        staged = dict(files)
        if ros_package:  # expand the same document with relative includes: no ROS needed here
            staged[f"urdf/{stem}.urdf.xacro"] = to_xacro(assembly, "modules")
        for rel, text in staged.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_text(text)
        xacro_file = tmp / f"{sub}{stem}.urdf.xacro"
        try:
            urdf_text = _as_if_run_beside(modules.expand_xacro_file(xacro_file), xacro_file)
        except UserError as exc:
            raise ConfigError(f"{config_path}: xacro failed on the generated robot: "
                              f"{str(exc).split('xacro failed: ', 1)[-1]}") from None
        (tmp / f"{sub}{stem}.urdf").write_text(urdf_text)
        urdf_path = tmp / f"{sub}{stem}.urdf"
        try:
            with captured_native_stderr():
                tree, legs, _ = read_tree(urdf_path)
        except UserError as exc:
            raise ConfigError(f"{config_path}: the generated robot does not load: "
                              f"{str(exc).replace(str(tmp) + '/', '')}") from None
        if find_home:
            files[f"{sub}{stem}.yaml"] = _sidecar_with_mode(assembly, tree, legs)
    files[f"{sub}{stem}.urdf"] = urdf_text
    out_dir = Path(out_dir)
    with OutputSet(inputs=[config_path]) as out:
        targets = out.declare(*(out_dir / rel for rel in files), make_folders=True, distinct=True,
                              refuse_links=True, only_ours=not force)
        for path, text in zip(targets, files.values()):
            out.write_text(path, text)
    paths = {"xacro": out_dir / f"{sub}{stem}.urdf.xacro", "urdf": out_dir / f"{sub}{stem}.urdf",
             "sidecar": out_dir / f"{sub}{stem}.yaml",
             "macros": out_dir / ("urdf/modules" if ros_package else MACROS_DIR)}
    if ros_package:
        paths["package"] = out_dir / "package.xml"
    return paths


def _sidecar_with_mode(assembly: Assembly, tree: RobotTree, legs: LegSet) -> str:
    """The sidecar text with the nominal robot's working mode, or without one if it has no
    home pose (found once here: the search is the slowest part of loading a robot)."""
    side = sidecar(assembly)
    try:
        mode = resolve_working_mode(tree, legs, None)
    except UserError:
        pass
    else:
        side = sidecar_with_mode(side, mode, legs.joint_names, [leg.name for leg in legs.legs])
    return dump_sidecar(side, assembly.source.name)


def _as_if_run_beside(urdf_text: str, xacro_file: Path) -> str:
    """xacro's output names the input file in its banner; name it as ``xacro NAME`` run in
    its own folder would, so the URDF does not depend on where it was expanded."""
    line = " |    This document was autogenerated by xacro from %-30s | "
    old = line % re.sub(r"-+", "-", str(xacro_file))
    return urdf_text.replace(old, line % re.sub(r"-+", "-", xacro_file.name), 1)
