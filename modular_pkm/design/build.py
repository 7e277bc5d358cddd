"""A robot built in memory from a configuration: no file written, none read back.

What :func:`modular_pkm.design.generate.generate` writes to a folder and loads again, done
in memory: the :class:`~modular_pkm.description.assembly.Assembly` (from a configuration
mapping or file), its URDF text and sidecar mapping, and from those the Pinocchio tree and
the legs (:func:`modular_pkm.model.robot.tree_from_urdf`). The URDF comes from the
catalogue and the assembly straight (:mod:`modular_pkm.description.urdf_text`, the macros
in Python: xacro was most of a design's build); :func:`expand_xacro` expands the xacro
document with the library's macros as ``generate`` does, the reference it is checked
against. Both are byte for byte the URDF ``generate`` writes (tests/test_design_build.py
checks every shipped configuration, every module type and a sample of designs);
:func:`modular_pkm.design.evaluation.evaluate` and ``new --check`` use it.
"""
from __future__ import annotations

import re
from pathlib import Path

from modular_pkm.description import modules
from modular_pkm.description.assembly import Assembly, assembly_from_dict, sidecar, to_xacro
from modular_pkm.description.urdf_text import urdf_text, xacro_banner
from modular_pkm.design.legs import LegDesign, design_config, library_catalogue
import numpy as np

from modular_pkm.io.urdf import parse_xml_bytes
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import LegSet
from modular_pkm.model.poe_urdf import chain_from_urdf
from modular_pkm.model.robot import RobotTree, tree_from_urdf
from modular_pkm.support.errors import ConfigError, UserError, one_line
from modular_pkm.support.native_stderr import captured_native_stderr


def design_assembly(design: LegDesign, library: Path | None = None) -> Assembly:
    """The assembly of a design's configuration (:func:`~modular_pkm.design.legs.design_config`),
    named ``SLUG.yaml`` as the file ``modular-pkm new`` would write for it."""
    cfg = design_config(design, catalogue=library_catalogue(library))
    return assembly_from_dict(cfg, Path(f"{design.slug}.yaml"), library)


def expand_xacro(assembly: Assembly, library: Path | None = None, stem: str = "robot") -> str:
    """The URDF text of ``assembly``: its xacro document expanded in memory.

    xacro resolves a relative ``<xacro:include>`` against the file being processed, so the
    document is processed as if it were the file ``LIBRARY/STEM.urdf.xacro`` including
    ``./FAMILY.xacro``; the macros then load ``catalogue.yaml`` beside themselves as usual.
    The banner names ``STEM.urdf.xacro``, as ``xacro STEM.urdf.xacro`` in a folder written by
    ``generate`` does. A library path with ``*``, ``?`` or ``[`` is refused: xacro would take
    the macros' own includes there for file patterns.
    """
    import xacro  # here, not at the top: `new --no-check` and a fully cached `enumerate` build no robot

    library = Path(library or modules.library_dir()).resolve()
    if re.search(r"[*?[]", str(library)):
        raise ConfigError.at(library, "a module library path with '*', '?' or '[' (xacro reads them as "
                             "a file pattern); move or rename the folder")
    name = f"{stem}.urdf.xacro"
    # xacro keeps the file being processed in a module-level stack: start it at the virtual file
    xacro.init_stacks(str(library / name))
    del xacro.all_includes[:]
    try:
        doc = xacro.parse(to_xacro(assembly, "."))
        xacro.process_doc(doc)
    except xacro.XacroException as exc:
        raise ConfigError.at(assembly.source, f"xacro failed on the generated robot: {one_line(exc)}") from None
    except Exception as exc:  # xacro lets NameError etc. through for bad expressions
        raise ConfigError.at(assembly.source, "xacro failed on the generated robot: "
                             f"{type(exc).__name__}: {one_line(exc)}") from None
    first = doc.firstChild
    for line in xacro_banner(name):
        doc.insertBefore(doc.createComment(line), first)
    return doc.toprettyxml(indent="  ")


def robot_description(assembly: Assembly, library: Path | None = None, stem: str = "robot") -> tuple[str, dict]:
    """The URDF text and the sidecar mapping of ``assembly`` (no working mode): the text
    :func:`expand_xacro` gives, made without xacro
    (:func:`modular_pkm.description.urdf_text.urdf_text`, from the catalogue read once)."""
    return urdf_text(assembly, library_catalogue(library) or modules.load_catalogue(), stem), sidecar(assembly)


def build_tree(assembly: Assembly, library: Path | None = None, stem: str = "robot") -> tuple[RobotTree, LegSet]:
    """The Pinocchio tree and the legs of ``assembly``, built in memory (its working mode is the
    caller's to find: :func:`modular_pkm.design.evaluation.assess` searches it)."""
    urdf_text, side = robot_description(assembly, library, stem)
    return tree_of_description(assembly, urdf_text, side, stem)


def tree_of_description(assembly: Assembly, urdf_text: str, side: dict, stem: str = "robot") -> tuple[RobotTree, LegSet]:
    """:func:`build_tree` from the URDF text and sidecar :func:`robot_description` gave."""
    try:
        with captured_native_stderr():
            tree, legs, _ = tree_from_urdf(urdf_text.encode("utf-8"), side, Path(f"{stem}.urdf"))
    except UserError as exc:
        raise ConfigError.at(assembly.source, f"the generated robot does not load: {exc}") from None
    return tree, legs


def leg_chains(urdf_text: str, side: dict) -> list[tuple[poe.Chain, np.ndarray, np.ndarray]]:
    """Each leg's POE chain and joint limits (lower, upper) read from the URDF text with lxml
    alone: what the cheapest test of a design (its legs' mobility) needs, before Pinocchio
    builds the robot."""
    root = parse_xml_bytes(urdf_text.encode("utf-8"), "robot.urdf")
    out = []
    for leg in side["legs"]:
        chain = chain_from_urdf(root, tip=leg["end"])
        limits = [root.find(f"joint[@name='{j}']/limit") for j in chain.joint_names]
        lower = np.array([float(el.get("lower", "-inf")) if el is not None else -np.inf for el in limits])
        upper = np.array([float(el.get("upper", "inf")) if el is not None else np.inf for el in limits])
        out.append((chain, lower, upper))
    return out
