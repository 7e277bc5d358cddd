"""A self-contained robot description folder: what `generate` writes besides the URDF.

Plain: ``robot.urdf.xacro`` with copies of the macro files and catalogue it uses
in ``urdf_modules/`` (relative includes), and the sidecar ``robot.yaml``. Or a
ROS 2 description package (``package.xml``, ``CMakeLists.txt``, ``urdf/``)
whose xacro includes ``$(find PKG)/urdf/modules/...``. Either way
the folder reproduces its ``robot.urdf`` without this package installed, and an
upgrade of modular-pkm cannot change it. ``generate`` writes the folder as one
:class:`~modular_pkm.io.outputs.OutputSet`: all of its files or none.
"""
from __future__ import annotations

import re
from pathlib import Path

from lxml import etree

from modular_pkm.description import modules
from modular_pkm.description.assembly import MACROS_DIR, Assembly, sidecar, to_xacro, xml_comment_text
from modular_pkm.io.sidecar import GENERATED_MARK, dump_sidecar
from modular_pkm.support.errors import ConfigError

#: ROS 2 package names (REP 144): lower-case letters, digits and _, starting with a letter.
ROS_PACKAGE_PATTERN = re.compile(r"[a-z][a-z0-9_]{1,63}")


def _macro_copies(library: Path) -> dict[str, str]:
    """The library's macro files and catalogue, each marked as a copy (file name -> text)."""
    from modular_pkm.support.version import __version__

    mark = f"{GENERATED_MARK} {__version__}: a copy of its module library file"
    out = {}
    for f in modules.MACRO_FILES:
        text = (library / f).read_text()
        decl_end = text.find("?>") + 2 if text.startswith("<?xml") else 0
        out[f] = text[:decl_end] + f"\n<!-- {mark} {f} -->" + text[decl_end:]
    out["catalogue.yaml"] = f"# {mark} catalogue.yaml\n" + (library / "catalogue.yaml").read_text()
    return out


def _package_xml(package: str, assembly: Assembly) -> str:
    """A ROS 2 ``package.xml`` (format 3) for the description package ``package``."""
    root = etree.Element("package", format="3")
    root.addprevious(etree.Comment(xml_comment_text(f"{GENERATED_MARK} from {assembly.source.name}")))
    for tag, text in [("name", package), ("version", "0.0.0"),
                      ("description", f"Robot description (URDF, xacro, module macros) of the modular "
                                      f"parallel robot {assembly.name}"),
                      ("maintainer", "TODO"), ("license", "BSD-3-Clause"),
                      ("buildtool_depend", "ament_cmake"), ("exec_depend", "xacro")]:
        el = etree.SubElement(root, tag)
        el.text = text
        if tag == "maintainer":
            el.set("email", "todo@example.com")
    etree.SubElement(etree.SubElement(root, "export"), "build_type").text = "ament_cmake"
    return etree.tostring(etree.ElementTree(root), xml_declaration=True, encoding="UTF-8",
                          pretty_print=True).decode("utf-8")


def _cmakelists(package: str) -> str:
    return (f"# {GENERATED_MARK}: installs the description into share/{package}\n"
            "cmake_minimum_required(VERSION 3.8)\n"
            f"project({package} NONE)\n"
            "find_package(ament_cmake REQUIRED)\n"
            "install(DIRECTORY urdf DESTINATION share/${PROJECT_NAME})\n"
            "ament_package()\n")


def description_layout(assembly: Assembly, library: Path, stem: str = "robot",
                       ros_package: str | None = None) -> dict[str, str]:
    """Every file of a self-contained description folder except the URDF (relative path -> text).

    Plain: ``STEM.urdf.xacro`` with ``urdf_modules/*.xacro`` (+ catalogue) beside it and
    the sidecar ``STEM.yaml``. ROS 2 package ``ros_package``: ``package.xml``,
    ``CMakeLists.txt``, ``urdf/STEM.urdf.xacro`` (including ``$(find PKG)/urdf/modules/...``),
    ``urdf/modules/`` and ``urdf/STEM.yaml``. The package's xacro reads no calibration file
    (xacro would evaluate its tags): a launch file passes the ``calibration:=...`` argument
    that ``modular-pkm check-calibration FILE --xacro-arg`` prints.
    """
    macros = _macro_copies(library)
    side = dump_sidecar(sidecar(assembly), assembly.source.name)
    if ros_package is None:
        files = {f"{stem}.urdf.xacro": to_xacro(assembly, MACROS_DIR), f"{stem}.yaml": side}
        files.update({f"{MACROS_DIR}/{f}": t for f, t in macros.items()})
        return files
    if not ROS_PACKAGE_PATTERN.fullmatch(ros_package):
        raise ConfigError(f"ROS package name {ros_package!r}: use lower-case letters, digits and _, "
                          "starting with a letter (REP 144), 2 to 64 characters")
    files = {"package.xml": _package_xml(ros_package, assembly), "CMakeLists.txt": _cmakelists(ros_package),
             f"urdf/{stem}.urdf.xacro": to_xacro(assembly, f"$(find {ros_package})/urdf/modules"),
             f"urdf/{stem}.yaml": side}
    files.update({f"urdf/modules/{f}": t for f, t in macros.items()})
    return files
