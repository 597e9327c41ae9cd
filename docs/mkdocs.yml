site_name: jaxtraj
site_description: UAV trajectory planning by Chebyshev pseudospectral optimal control with JAX derivatives and IPOPT
repo_url: https://github.com/jaxtraj/jaxtraj
edit_uri: ""
strict: true
# the pages; this file and the griffe extension sit beside them in docs/
docs_dir: pages

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    scheme: default

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Command line: cli.md
  - Concepts:
      - Refinement and success: refinement.md
      - Guess levels and the paper's tables: guess-levels.md
      - The generic OCP: ocp.md
      - 3D worlds: worlds-3d.md
      - Path planning: path-planning.md
      - Studies on Dask: studies.md
      - Export for a flight stack: export.md
      - JSON output and its schema: schema.md
  - Notebooks:
      - Quickstart: notebooks/quickstart.ipynb
      - Guess levels: notebooks/guess_levels.ipynb
      - 3D worlds: notebooks/worlds_3d.ipynb
  - Measurements:
      - Performance and reproducibility: performance.md
      - Differences from the paper: paper-differences.md
      - Design decisions: design-decisions.md
      - Benchmark results:
          - What was measured: bench-results/README.md
          - Convergence grid: bench-results/convergence.md
          - Guess levels: bench-results/guess_levels.md
          - 3D worlds: bench-results/worlds_3d.md
          - Textbook suite: bench-results/textbook.md
          - Against CasADi: bench-results/vs_casadi.md
          - IPOPT backends: bench-results/backends.md
          - CasADi from the simple guess: bench-results/vs_casadi_simple.md
          - Start-up: bench-results/startup.md
          - PSEM scaling: bench-results/psem_scaling.md
          - KKT rank: bench-results/kkt_rank.md
          - KKT rank (orientation): bench-results/kkt_rank_orientation.md
          - Check rows' cost: bench-results/safety.md
          - Bad inputs: bench-results/bad_inputs.md
          - 3D duals: bench-results/worlds_3d_duals.md
          - Study scaling: bench-results/study_scaling.md
          - Columns study: bench-results/study_columns/summary.md
          - Cross-CPU 3D table: bench-results/cross_cpu/worlds_3d_epyc.md
          - Cross-CPU CasADi: bench-results/cross_cpu/vs_casadi_epyc.md
  - API reference:
      - jaxtraj: api/jaxtraj.md
      - jaxtraj.ocp: api/ocp.md
      - jaxtraj.uav: api/uav.md
      - jaxtraj.planning: api/planning.md
      - jaxtraj.worlds: api/worlds.md
  - Layout: layout.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      # the tables of bench/results/ are included as they are, not copied by hand
      base_path: [!relative $config_dir/..]
      check_paths: true

plugins:
  - search
  - mkdocs-jupyter:
      execute: true
      include: ["notebooks/*.ipynb"]
      allow_errors: false
      # every build runs the notebooks on the code as it is
      cache: false
  - mkdocstrings:
      handlers:
        python:
          paths: [".."]
          options:
            extensions:
              - griffe_comments.py:CommentDocstrings
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: alphabetical
            filters: ["!^_"]
            show_submodules: false
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            show_if_no_docstring: true
