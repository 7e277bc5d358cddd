"""What the docstring examples (doctests) of the package see: numpy as ``np``, the package as
``mp``, a fresh temporary folder ``tmp`` and the seed paper's robot ``paper_robot``, generated
once per test session."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def _doctest_paper_robot(tmp_path_factory):
    from modular_pkm.design.generate import generate
    from modular_pkm.description.modules import configs_dir
    from modular_pkm.kinematics import load_robot

    out = tmp_path_factory.mktemp("doctest-paper")
    return load_robot(generate(configs_dir() / "paper_rrrs.yaml", out / "paper")["urdf"])


@pytest.fixture(autouse=True)
def _doctest_names(request, doctest_namespace, tmp_path):
    if not isinstance(request.node, pytest.DoctestItem):
        return
    import modular_pkm

    doctest_namespace.update(np=np, mp=modular_pkm, tmp=tmp_path,
                             paper_robot=request.getfixturevalue("_doctest_paper_robot"))
