"""Design: leg templates for any R/P joint string (:mod:`.legs`), the design space of a spec
(:mod:`.spec`), a robot built in memory from a configuration (:mod:`.build`), the evaluation
of one design (:mod:`.evaluation`) and the enumeration of many, on Dask when asked
(:mod:`.enumeration`), and their table (:mod:`.table`); generating a robot description folder with its home (:mod:`.generate`).

The public names of the first five are re-exported here, so ``from modular_pkm import design
as D; D.evaluate(D.LegDesign("RRR", "xzy"))`` works; the private helpers stay in their modules.
``generate`` is not: the name is its module's (``from modular_pkm.design.generate import generate``).
"""
from modular_pkm.design.build import build_tree, design_assembly, expand_xacro, robot_description
from modular_pkm.design.enumeration import (
    MAX_JOBS,
    cached_row,
    check_jobs,
    default_cache_dir,
    enumerate_designs,
    evaluate_cached,
)
from modular_pkm.design.evaluation import (
    EVALUATION_VERSION,
    HOME_SEARCH,
    IDENT_POSES,
    SIMULATE_POSES,
    SIMULATE_TRIES,
    WORKSPACE_BOX,
    assess,
    closure_mobility,
    evaluate,
    identifiability_at,
    leg_dof,
    simulate_feasibility,
    workspace_estimate,
)
from modular_pkm.design.legs import (
    DEFAULT_AXES,
    LegDesign,
    all_designs,
    axis_vector,
    catalogue_joint_letters,
    config_text,
    design_config,
    leg_template,
    library_catalogue,
)
from modular_pkm.design.spec import MAX_SPEC_DESIGNS, SPEC_LENGTHS, design_space, load_spec
from modular_pkm.design.table import (
    CHECK_NAMES,
    SUMMARY_COLUMNS,
    TABLE_COLUMNS,
    design_score,
    failed_check,
    format_table,
    sorted_rows,
    summary,
    table_json,
    works,
)

__all__ = [
    "DEFAULT_AXES", "LegDesign", "all_designs", "axis_vector", "catalogue_joint_letters", "config_text",
    "design_config", "leg_template", "library_catalogue",
    "MAX_SPEC_DESIGNS", "SPEC_LENGTHS", "design_space", "load_spec",
    "build_tree", "design_assembly", "expand_xacro", "robot_description",
    "EVALUATION_VERSION", "HOME_SEARCH", "IDENT_POSES", "SIMULATE_POSES", "SIMULATE_TRIES", "WORKSPACE_BOX",
    "assess", "closure_mobility", "evaluate", "identifiability_at", "leg_dof", "simulate_feasibility",
    "workspace_estimate",
    "MAX_JOBS", "cached_row", "check_jobs", "default_cache_dir", "enumerate_designs", "evaluate_cached",
    "CHECK_NAMES", "SUMMARY_COLUMNS", "TABLE_COLUMNS", "design_score", "failed_check", "format_table",
    "sorted_rows", "summary", "table_json", "works",
]
