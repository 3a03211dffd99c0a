# The docs site: `pip install -e ".[docs]" && mkdocs build --strict` (CI) or `mkdocs serve` (a local preview).
# A new page: a Markdown file under docs/ and one line under the nav section it belongs to.
site_name: aligncore
site_description: Differentiable JAX simulator for the initial alignment of rotating inertial navigation systems
docs_dir: docs
exclude_docs: |
  _ext/
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  # the five notebooks (docs/notebooks links to ../notebooks) as pages, with their committed outputs; never run here
  - mkdocs-jupyter:
      execute: false
      include: ["notebooks/*.ipynb"]
      ignore_h1_titles: true
  # the API reference (docs/api/) from the Google docstrings, read statically (griffe: nothing is imported)
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/_ext/example_sections.py:ExampleSections
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # the units and shapes are in the prose; not every argument is annotated
              warn_unknown_params: false  # a NamedTuple's Args are its fields
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
validation:
  omitted_files: info  # a page left out of the nav is still built and found by search
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Commands: guide.md
      - Aligning a log that starts moving: coarse_alignment.md
      - An IMU's noise from a still log: characterize.md
      - More than one machine: distributed.md
      - Scheme design: design.md
  - Results:
      - Simulation and the estimator: results.md
      - Coarse alignment tables: coarse_tables.md
      - Consistency of the log path: log_consistency.md
      - The coarse start in studies: coarse_start_tables.md
      - Design on a swaying base and from a coarse start: design_moving_base_tables.md
      - Covariance analysis on a swaying base, against Monte Carlo: analysis_moving_base_tables.md
      - compare's sigma against its errors: honest_sigma.md
      - Allan fit coverage: allan_coverage.md
      - A 10-hour log characterized: characterize_10h.md
  - Notebooks:
      - Error terms one at a time: notebooks/01_error_terms.ipynb
      - Scheme comparison: notebooks/02_scheme_comparison.ipynb
      - Scheme design: notebooks/03_scheme_design.ipynb
      - Error budget and observability: notebooks/04_error_budget.ipynb
      - Design for practice: notebooks/05_design_for_practice.ipynb
  - Reliability: reliability.md
  - Performance:
      - Overview: performance.md
      - The per-run covariance mode: per_run_covariance.md
      - Reading big logs: log_memory.md
      - Aligning a 10-hour log: log_align_memory.md
  - Tests and CI: tests_and_ci.md
  - API reference:
      - aligncore: api/aligncore.md
      - optimize: api/optimize.md
