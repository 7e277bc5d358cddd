# The user documentation: `pip install -e '.[docs]' && mkdocs build` (strict: every warning fails
# the build; .ci/run builds it). `mkdocs serve` for a live preview. The site goes to build/site
# (build/ is ignored by git).
site_name: modular-pkm
site_description: >-
  Modular reconfigurable three-legged parallel robots: URDF from modules, Pinocchio kinematics,
  local-POE self-calibration from joint readings, meshcat views.
site_dir: build/site
strict: true
# pages as files (tutorial.html, not tutorial/), so the built site also browses from the file
# system; its search needs a web server (`python -m http.server -d build/site`). Material's offline
# plugin is left out on purpose: it loads a script from unpkg.com, and this site fetches nothing.
use_directory_urls: false
# docs/hooks/ holds the build's own Python (the API pages list each layer's modules): not pages
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/api_modules.py

theme:
  name: material
  # no web fonts: the site is built and read without a network (system fonts instead)
  font: false
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: light mode}
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - content.tabs.link
    - search.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # the package from this checkout, read from its source (nothing is imported)
          paths: [.]
          options:
            # the docstrings' >>> examples as Python sessions, not Markdown quotes
            extensions:
              - docs/hooks/doctest_fences.py:DoctestFences
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            heading_level: 2
            separate_signature: true
            show_signature_annotations: true
            merge_init_into_class: true
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.tabbed:
      alternate_style: true
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  # `--8<-- "urdf_modules/configs/paper_rrrs.yaml"`: the shipped files themselves, not copies
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  # `::: mkdocs-click` blocks: the CLI reference straight from the click commands
  - mkdocs-click

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to guides:
      - Calibrate your own robot: how-to/calibrate-your-robot.md
      - "From the lab: plan, record, calibrate": how-to/lab-loop.md
      - Calibrate the end effector: how-to/end-effector-calibration.md
      - Design a leg: how-to/design-a-leg.md
      - Export to ROS 2 and MuJoCo: how-to/export.md
      - Loads, payload and speed: how-to/loads.md
  - Concepts:
      - Local POE: concepts/local-poe.md
      - The gauge: concepts/gauge.md
      - Identifiability: concepts/identifiability.md
      - The working mode: concepts/working-mode.md
      - What is code and what is data: concepts/trust.md
  - Reference:
      - Configuration format: reference/configuration.md
      - Module catalogue: reference/catalogue.md
      - Sidecar robot.yaml: reference/sidecar.md
      - Measurement CSV: reference/measurements.md
      - Command line: reference/cli.md
      - Python API:
          - modular_pkm: reference/api/index.md
          - support and io: reference/api/support-io.md
          - description: reference/api/description.md
          - model: reference/api/model.md
          - kinematics: reference/api/kinematics.md
          - experiment: reference/api/experiment.md
          - calibration: reference/api/calibration.md
          - design and export: reference/api/design-export.md
          - viz: reference/api/viz.md
  - Benchmarks: benchmarks.md
