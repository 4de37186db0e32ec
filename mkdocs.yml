# The documentation site: pip install ".[docs]" && mkdocs serve (README, "Documentation").
site_name: rbcflow
site_description: >-
  Immersed-boundary lattice-Boltzmann simulation of a red blood cell: loading and relaxation
  under stretching, shear and four-roll-mill flow
repo_name: rbcflow
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.suggest

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

# The configuration keys of reference/configuration.md are generated from rbcflow.config.SCHEMA
# at build time (no hand-copied table to drift).
hooks:
  - tools/docs_hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["tutorials/*.py"]
      # The site shows the tutorials executed. RBCFLOW_DOCS_EXECUTE=false builds without running
      # them (a few seconds instead of minutes): the test suite's strict build does so, and runs
      # each tutorial in its own test (tests/test_tutorials.py).
      execute: !ENV [RBCFLOW_DOCS_EXECUTE, true]
      allow_errors: false
      kernel_name: python3
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Getting started:
      - Installation and first run: getting-started.md
      - "Tutorial 1: the first run": tutorials/first_run.py
      - "Tutorial 2: a sweep and its report": tutorials/sweep_and_report.py
      - "Tutorial 3: your own cell and load": tutorials/own_cell_and_load.py
      - "Tutorial 4: calibrate a cell": tutorials/calibrate_a_cell.py
  - User guide:
      - Run configuration: configuration.md
      - Loading, relaxation and stopping: protocol.md
      - Units, lattice and time acceleration: units.md
      - Sweeps and the report: study.md
      - "Calibration: kS and mu_m from a measurement": calibration.md
      - Python API: api.md
  - Model and validation:
      - The model: model.md
      - Fluid: fluid.md
      - Membrane: membrane.md
      - Immersed boundary: ibm.md
      - Fits of t_L and t_R: fitting.md
      - Validation: validation.md
      - "The quick study's results": results/results.md
  - Performance:
      - "Today's figures": performance.md
      - Performance log: performance-log.md
  - Reference:
      - Python API: reference/api.md
      - Configuration keys: reference/configuration.md
      - Exceptions: reference/errors.md
      - Architecture: architecture.md
      - Code conventions: conventions.md
